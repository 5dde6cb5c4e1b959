// Every float from 0 to 1: the table is the formula (about 10^9 values, some seconds).
#include <bit>
#include <cstdint>

#include <gtest/gtest.h>

#include "sim/srgb.h"

namespace scanmerge::sim {
namespace {

TEST(SrgbSlow, TableMatchesTheFormulaForEveryFloatInTheUnitInterval) {
  const uint32_t one = std::bit_cast<uint32_t>(1.0f);
  uint64_t mismatches = 0;
  for (uint32_t bits = 0; bits <= one; ++bits) {
    const float x = std::bit_cast<float>(bits);
    if (SrgbByte(x) != SrgbByteReference(x)) {
      if (++mismatches <= 10) ADD_FAILURE() << "mismatch at " << x << " (bits " << bits << ")";
    }
  }
  EXPECT_EQ(mismatches, 0u);
}

}  // namespace
}  // namespace scanmerge::sim
