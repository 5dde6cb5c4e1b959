// SplitMix64's finalizer: a cheap bijection of 64-bit words whose output bits each depend on every
// input bit, the same on every platform (std::hash and the <random> distributions are not).
#pragma once

#include <cstdint>

namespace scanmerge::geom {

inline uint64_t Mix64(uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

}  // namespace scanmerge::geom
