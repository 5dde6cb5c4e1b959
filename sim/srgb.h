// 8-bit sRGB encoding (IEC 61966-2-1) of linear values, clamped to [0, 1], as the synthetic
// world's camera writes its pixels. The formula costs a pow per channel; the table gives the same
// bytes (the 8-bit value is a step function of the input: 255 thresholds, at most one in each
// range of floats sharing their top 16 bits) at a fraction of the cost.
#pragma once

#include <cstdint>

namespace scanmerge::sim {

// round(255 * encode(clamp(linear, 0, 1))), by the formula.
uint8_t SrgbByteReference(float linear);

// The same value as SrgbByteReference for every float (tests/sim/srgb_slow_test checks them all).
uint8_t SrgbByte(float linear);

}  // namespace scanmerge::sim
