#include "sim/srgb.h"

#include <bit>
#include <cstdint>
#include <limits>
#include <random>

#include <gtest/gtest.h>

namespace scanmerge::sim {
namespace {

TEST(Srgb, KnownValues) {
  EXPECT_EQ(SrgbByteReference(0.0f), 0);
  EXPECT_EQ(SrgbByteReference(0.001f), 3);   // linear segment: 12.92 * 0.001 * 255 = 3.29
  EXPECT_EQ(SrgbByteReference(0.18f), 118);  // middle grey
  EXPECT_EQ(SrgbByteReference(0.5f), 188);
  EXPECT_EQ(SrgbByteReference(0.9f), 243);
  EXPECT_EQ(SrgbByteReference(1.0f), 255);
  EXPECT_EQ(SrgbByteReference(-3.0f), 0);  // clamped
  EXPECT_EQ(SrgbByteReference(7.0f), 255);
  for (float x : {0.0f, 0.001f, 0.18f, 0.5f, 0.9f, 1.0f, -3.0f, 7.0f}) {
    EXPECT_EQ(SrgbByte(x), SrgbByteReference(x)) << x;
  }
}

TEST(Srgb, SpecialValuesAsTheFormula) {
  constexpr float kInf = std::numeric_limits<float>::infinity();
  for (float x : {kInf, -kInf, std::numeric_limits<float>::quiet_NaN(), -0.0f,
                  std::numeric_limits<float>::denorm_min(), std::numeric_limits<float>::min(),
                  std::nextafter(1.0f, 0.0f)}) {
    EXPECT_EQ(SrgbByte(x), SrgbByteReference(x)) << x;
  }
}

TEST(Srgb, TableMatchesTheFormulaAroundEveryStep) {
  // Every float within 4096 of each step of the formula, found by walking up in strides.
  int steps = 0;
  uint32_t previous_bits = 0;
  uint8_t previous = SrgbByteReference(0.0f);
  const uint32_t one = std::bit_cast<uint32_t>(1.0f);
  for (uint32_t bits = 0; bits <= one; bits += 1024) {
    const uint8_t value = SrgbByteReference(std::bit_cast<float>(bits));
    if (value != previous) {
      ++steps;
      const uint32_t lo = previous_bits > 4096 ? previous_bits - 4096 : 0;
      for (uint32_t b = lo; b <= std::min(one, bits + 4096); ++b) {
        const float x = std::bit_cast<float>(b);
        ASSERT_EQ(SrgbByte(x), SrgbByteReference(x)) << x;
      }
    }
    previous = value;
    previous_bits = bits;
  }
  EXPECT_EQ(steps, 255);
}

TEST(Srgb, TableMatchesTheFormulaOnRandomValues) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> uniform(-0.1f, 1.1f);
  for (int i = 0; i < 1000000; ++i) {
    const float x = uniform(rng);
    ASSERT_EQ(SrgbByte(x), SrgbByteReference(x)) << x;
  }
}

}  // namespace
}  // namespace scanmerge::sim
