#include "sim/srgb.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

namespace scanmerge::sim {
namespace {

// Floats of (0, 1) sharing bits >> kShift form one bucket.
constexpr int kShift = 16;

struct Bucket {
  float next = std::numeric_limits<float>::infinity();  // first input giving value + 1, if any
  uint8_t value = 0;                                    // the value at the bucket's first float
};

// The least float in (0, 1] whose byte is at least k, by bisection on the bits (positive floats
// order as their bits do).
float Threshold(int k) {
  uint32_t lo = 0, hi = std::bit_cast<uint32_t>(1.0f);  // SrgbByteReference(1) = 255 >= k
  while (lo + 1 < hi) {
    const uint32_t mid = lo + (hi - lo) / 2;
    if (SrgbByteReference(std::bit_cast<float>(mid)) >= k) {
      hi = mid;
    } else {
      lo = mid;
    }
  }
  return std::bit_cast<float>(hi);
}

std::vector<Bucket> BuildTable() {
  std::vector<float> thresholds;  // thresholds[k - 1] starts value k
  for (int k = 1; k <= 255; ++k) thresholds.push_back(Threshold(k));
  const uint32_t buckets = (std::bit_cast<uint32_t>(1.0f) >> kShift) + 1;
  std::vector<Bucket> table(buckets);
  size_t passed = 0;  // thresholds at or below the current bucket's first float
  for (uint32_t q = 0; q < buckets; ++q) {
    const float first = std::bit_cast<float>(q << kShift);
    const float end = std::bit_cast<float>((q + 1) << kShift);
    while (passed < thresholds.size() && thresholds[passed] <= first) ++passed;
    table[q].value = static_cast<uint8_t>(passed);
    if (passed < thresholds.size() && thresholds[passed] < end) {
      table[q].next = thresholds[passed];
      // Two steps in one bucket would need a finer table.
      if (passed + 1 < thresholds.size() && thresholds[passed + 1] < end)
        throw std::logic_error("SrgbByte: two thresholds in one bucket");
    }
  }
  return table;
}

}  // namespace

uint8_t SrgbByteReference(float linear) {
  linear = std::clamp(linear, 0.0f, 1.0f);
  const float encoded =
      linear <= 0.0031308f ? 12.92f * linear : 1.055f * std::pow(linear, 1.0f / 2.4f) - 0.055f;
  return static_cast<uint8_t>(std::lround(255.0f * encoded));
}

uint8_t SrgbByte(float linear) {
  // The clamped ends and NaN by the formula.
  if (!(linear > 0.0f && linear < 1.0f)) return SrgbByteReference(linear);
  static const std::vector<Bucket> table = BuildTable();
  const Bucket& bucket = table[std::bit_cast<uint32_t>(linear) >> kShift];
  return static_cast<uint8_t>(bucket.value + (linear >= bucket.next ? 1 : 0));
}

}  // namespace scanmerge::sim
