// Nearest-neighbour filling of the pixels no point landed on (Sec. III-B of the paper: "nearest
// neighbor interpolation is performed to deal with the inevitable missing pixels").
//
// Every pixel that is not real (mask 0) takes the colour, depth and index of the nearest real pixel
// (mask 1), by exact Euclidean distance between pixel centres, if that pixel is within max_radius;
// otherwise it is empty ((0, 0, 0), +inf, -1). The mask is left as it is, so it still tells real
// pixels (1) from filled and empty ones (0), and filling again gives the same images. Among equally
// near real pixels the one with the smaller x wins, then the one with the smaller y.
//
// The distance transform is Felzenszwalb and Huttenlocher's ("Distance Transforms of Sampled
// Functions", Theory of Computing 8, 2012) in exact integer arithmetic: per column the nearest real
// row above and below, then per row the lower envelope of the parabolas (x - x')^2 + dy(x')^2. The
// column pass keeps its result in the index image of the pixels about to be filled, so no image-
// sized scratch is needed; both passes are split among threads.
#pragma once

#include <cstdint>

#include "render/splat.h"

namespace scanmerge::render {

struct HoleFillOptions {
  // Pixels; +inf fills every pixel of an image that has any real pixel.
  float max_radius = 16.0f;
  // Threads; 0 uses every hardware thread. The images do not depend on it.
  int threads = 0;

  // Throws std::invalid_argument unless max_radius >= 0 (and not NaN) and threads >= 0.
  void Check() const;
};

struct HoleFillSummary {
  int64_t real = 0;    // pixels with mask 1
  int64_t filled = 0;  // pixels that took a real pixel's values
  int64_t empty = 0;   // pixels beyond max_radius of every real pixel
};

// Fills output's images in place. Throws std::invalid_argument for options that fail Check(),
// images whose sizes differ, or sides beyond 2^20 (as SplatProjection's).
HoleFillSummary FillHoles(const HoleFillOptions& options, SplatOutput* output);

}  // namespace scanmerge::render
