// Exhaustive nearest-neighbour search between two sets of SIFT descriptors, the heart of the SfM
// simulator's matching. OpenCV rounds SIFT descriptors to integers 0..255, so squared distances are
// computed exactly in integers (|a|^2 + |b|^2 - 2 a.b, below 2^24): the same numbers a float
// distance matrix gives, whatever the order of summation, at several times the speed.
#pragma once

#include <cstdint>
#include <limits>
#include <span>
#include <vector>

namespace scanmerge::sim {

constexpr int kSiftDescriptorSize = 128;

struct NearestDescriptors {
  int32_t best = std::numeric_limits<int32_t>::max();    // squared distance to the nearest
  int32_t second = std::numeric_limits<int32_t>::max();  // to the second nearest (= best on a tie)
  int32_t arg = -1;  // the nearest's index, the lowest of equally near ones
};

// a and b hold kSiftDescriptorSize bytes per descriptor. (*of_a)[i] is the nearest of b's
// descriptors to a's i-th, (*of_b)[j] the nearest of a's to b's j-th; the vectors are resized to
// the counts. Throws std::invalid_argument when a size is not a multiple of kSiftDescriptorSize.
void DescriptorNeighbours(std::span<const uint8_t> a, std::span<const uint8_t> b,
                          std::vector<NearestDescriptors>* of_a,
                          std::vector<NearestDescriptors>* of_b);

}  // namespace scanmerge::sim
