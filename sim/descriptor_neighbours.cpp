#include "sim/descriptor_neighbours.h"

#include <algorithm>
#include <stdexcept>

namespace scanmerge::sim {
namespace {

constexpr int kRows = 4;  // descriptors of a per tile
constexpr int kCols = 2;  // of b: 4 x 2 accumulators stay in registers

// Descriptors widened to 16 bits for multiply-add, padded with zero rows to a whole tile.
struct Widened {
  std::vector<int16_t> values;
  std::vector<int32_t> squared_norms;
  int count = 0;
};

void Widen(std::span<const uint8_t> bytes, int tile, Widened* out) {
  out->count = static_cast<int>(bytes.size() / kSiftDescriptorSize);
  const int padded = (out->count + tile - 1) / tile * tile;
  out->values.assign(static_cast<size_t>(padded) * kSiftDescriptorSize, 0);
  out->squared_norms.assign(padded, 0);
  for (int i = 0; i < out->count; ++i) {
    int32_t norm = 0;
    for (int k = 0; k < kSiftDescriptorSize; ++k) {
      const int16_t v = bytes[static_cast<size_t>(i) * kSiftDescriptorSize + k];
      out->values[static_cast<size_t>(i) * kSiftDescriptorSize + k] = v;
      norm += int32_t{v} * v;
    }
    out->squared_norms[i] = norm;
  }
}

// A distance d of candidate `index`, offered in ascending index order.
inline void Offer(int32_t d, int32_t index, NearestDescriptors* n) {
  if (d < n->best) {
    n->second = n->best;
    n->best = d;
    n->arg = index;
  } else if (d < n->second) {
    n->second = d;
  }
}

// The kernel, written plainly for the compiler to vectorize; inlined into one function per
// instruction set below.
inline __attribute__((always_inline)) void NeighboursKernel(const Widened& a, const Widened& b,
                                                            NearestDescriptors* of_a,
                                                            NearestDescriptors* of_b) {
  const int padded_a = static_cast<int>(a.squared_norms.size());
  const int padded_b = static_cast<int>(b.squared_norms.size());
  // Rows ascending outside, columns ascending inside: every entry is offered candidates in
  // ascending order, as a scan of one row or column of the distance matrix would.
  for (int i = 0; i < padded_a; i += kRows) {
    const int16_t* ta = &a.values[static_cast<size_t>(i) * kSiftDescriptorSize];
    NearestDescriptors rows[kRows];  // in registers, not behind of_a, which might alias of_b
    const int live_rows = std::min(kRows, a.count - i);
    for (int j = 0; j < padded_b; j += kCols) {
      const int16_t* tb = &b.values[static_cast<size_t>(j) * kSiftDescriptorSize];
      int32_t dot[kRows][kCols] = {};
      for (int k = 0; k < kSiftDescriptorSize; ++k) {
        for (int r = 0; r < kRows; ++r) {
          for (int c = 0; c < kCols; ++c) {
            dot[r][c] += int32_t{ta[r * kSiftDescriptorSize + k]} * tb[c * kSiftDescriptorSize + k];
          }
        }
      }
      for (int r = 0; r < live_rows; ++r) {
        for (int c = 0; c < kCols && j + c < b.count; ++c) {
          const int32_t d = a.squared_norms[i + r] + b.squared_norms[j + c] - 2 * dot[r][c];
          Offer(d, j + c, &rows[r]);
          Offer(d, i + r, &of_b[j + c]);
        }
      }
    }
    std::copy_n(rows, live_rows, of_a + i);
  }
}

using Kernel = void (*)(const Widened&, const Widened&, NearestDescriptors*, NearestDescriptors*);

void NeighboursBaseline(const Widened& a, const Widened& b, NearestDescriptors* of_a,
                        NearestDescriptors* of_b) {
  NeighboursKernel(a, b, of_a, of_b);
}

// The kernel for the widest multiply-add the processor has: all give the same exact integers.
#if defined(__x86_64__) && defined(__GNUC__)
__attribute__((target("avx2"))) void NeighboursAvx2(const Widened& a, const Widened& b,
                                                    NearestDescriptors* of_a,
                                                    NearestDescriptors* of_b) {
  NeighboursKernel(a, b, of_a, of_b);
}

// VNNI fuses the 16-bit multiply-add and the accumulation (vpdpwssd).
__attribute__((target("avx512vnni,avx512vl,avx512bw"))) void NeighboursVnni(
    const Widened& a, const Widened& b, NearestDescriptors* of_a, NearestDescriptors* of_b) {
  NeighboursKernel(a, b, of_a, of_b);
}

Kernel ChooseKernel() {
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx512vnni") && __builtin_cpu_supports("avx512vl") &&
      __builtin_cpu_supports("avx512bw")) {
    return &NeighboursVnni;
  }
  if (__builtin_cpu_supports("avx2")) return &NeighboursAvx2;
  return &NeighboursBaseline;
}
#else
Kernel ChooseKernel() { return &NeighboursBaseline; }
#endif

}  // namespace

void DescriptorNeighbours(std::span<const uint8_t> a, std::span<const uint8_t> b,
                          std::vector<NearestDescriptors>* of_a,
                          std::vector<NearestDescriptors>* of_b) {
  if (a.size() % kSiftDescriptorSize != 0 || b.size() % kSiftDescriptorSize != 0) {
    throw std::invalid_argument("DescriptorNeighbours: sizes must be multiples of 128 bytes");
  }
  // Per thread, so that matching many pairs allocates once.
  thread_local Widened wide_a, wide_b;
  Widen(a, kRows, &wide_a);
  Widen(b, kCols, &wide_b);
  of_a->assign(wide_a.count, NearestDescriptors{});
  of_b->assign(wide_b.count, NearestDescriptors{});
  static const Kernel kernel = ChooseKernel();
  kernel(wide_a, wide_b, of_a->data(), of_b->data());
}

}  // namespace scanmerge::sim
