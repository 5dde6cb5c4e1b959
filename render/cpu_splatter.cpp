#include "render/cpu_splatter.h"

#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstring>
#include <exception>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>

#if defined(__linux__)
#include <sys/mman.h>
#endif
#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#if defined(__x86_64__)
#include <immintrin.h>
#endif

#include "render/parallel.h"

namespace scanmerge::render {

namespace {

// Tiles of 128 x 128 pixels: a tile's depth, index, colour and mask buffers (192 KB) stay in L2
// while its points are applied, and its rows are whole cache lines of every image. Resolving pays
// for each run, and runs are as many as tile edges crossed. Per frame of 20M points (bench_splat,
// paired runs), against 64 x 32 tiles that fit L1: 64 x 64 a tenth shorter, 128 x 128 a sixth
// (columns) to a fifth (rings) shorter; 256 x 128 and 256 x 256 lose some of that again.
constexpr int kTileWidthBits = 7;
constexpr int kTileHeightBits = 7;
constexpr int kTileWidth = 1 << kTileWidthBits;
constexpr int kTileHeight = 1 << kTileHeightBits;
constexpr int kTilePixels = kTileWidth * kTileHeight;

// A sub-chunk is at most 2^24 points, so that offsets in it fit 32 bits with room to spare, and
// ends early once its entries pass 2^23 or its runs 2^21 (64 MB each, binned and sorted): points
// land about once each, and in scan order make a run per 43 to 52; at random, one per point and
// view.
constexpr int64_t kMaxSubChunk = int64_t{1} << 24;
constexpr int64_t kMaxEntriesPerSubChunk = int64_t{1} << 23;
constexpr int64_t kMaxRunsPerSubChunk = int64_t{1} << 21;

// Points per culling block.
constexpr int kBlock = 64;

constexpr uint32_t kNoTile = 0xFFFFFFFFu;
constexpr uint32_t kEmptyDepthBits = 0x7F800000u;  // +inf
constexpr float kInf = std::numeric_limits<float>::infinity();

// Tells the kernel to back [data, data + bytes) with transparent huge pages, where it can: first
// touching memory page by page is slow, on virtual machines above all.
void AdviseHugePages([[maybe_unused]] void* data, [[maybe_unused]] size_t bytes) {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  constexpr uintptr_t kPage = 4096;
  const uintptr_t begin = (reinterpret_cast<uintptr_t>(data) + kPage - 1) & ~(kPage - 1);
  const uintptr_t end = (reinterpret_cast<uintptr_t>(data) + bytes) & ~(kPage - 1);
  if (end > begin) madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
#endif
}

template <typename T>
void AllocateImage(Image<T>* image, int width, int height, const T& fill) {
  const size_t n = static_cast<size_t>(width) * height;
  if (image->width == width && image->height == height && image->pixels.size() == n) return;
  *image = Image<T>();
  image->pixels.reserve(n);
  AdviseHugePages(image->pixels.data(), n * sizeof(T));
  image->pixels.assign(n, fill);
  image->width = width;
  image->height = height;
}

// Copies n bytes with streaming stores when both ends are 16-byte aligned and n is a multiple of
// 16: the images are written once and read again only after the frame, so they need not go through
// the cache, nor be read before being written. StreamFence makes such stores visible to other
// threads.
void StreamCopy16(void* dst, const void* src, size_t n) {
#if defined(__SSE2__)
  if ((reinterpret_cast<uintptr_t>(dst) | reinterpret_cast<uintptr_t>(src) | n) % 16 == 0) {
    __m128i* d = static_cast<__m128i*>(dst);
    const __m128i* s = static_cast<const __m128i*>(src);
    for (size_t i = 0; i < n / 16; ++i) _mm_stream_si128(d + i, _mm_load_si128(s + i));
    return;
  }
#endif
  std::memcpy(dst, src, n);
}

// With AVX-512, whole cache lines at once where both ends are 64-byte aligned (a tile's rows are):
// the frame takes a twentieth less time on Zen 5 than with 16-byte stores. Chosen at load time.
#if defined(__x86_64__) && defined(__linux__)
__attribute__((target("avx512f"))) void StreamCopy(void* dst, const void* src, size_t n) {
  if ((reinterpret_cast<uintptr_t>(dst) | reinterpret_cast<uintptr_t>(src) | n) % 64 == 0) {
    __m512i* d = static_cast<__m512i*>(dst);
    const __m512i* s = static_cast<const __m512i*>(src);
    for (size_t i = 0; i < n / 64; ++i) _mm512_stream_si512(d + i, _mm512_load_si512(s + i));
    return;
  }
  StreamCopy16(dst, src, n);
}
__attribute__((target("default")))
#endif
void StreamCopy(void* dst, const void* src, size_t n) {
  StreamCopy16(dst, src, n);
}

void StreamFence() {
#if defined(__SSE2__)
  _mm_sfence();
#endif
}

// Prefetches the cache lines that [begin, end) touches, at most max_lines from the first.
void PrefetchLines(const void* begin, const void* end, uintptr_t max_lines) {
  const uintptr_t first = reinterpret_cast<uintptr_t>(begin) & ~uintptr_t{63};
  const uintptr_t last = std::min(reinterpret_cast<uintptr_t>(end), first + 64 * max_lines);
  for (uintptr_t line = first; line < last; line += 64) {
    __builtin_prefetch(reinterpret_cast<const void*>(line));
  }
}

// A growable array of trivially copyable values that leaves new storage uninitialized, so that the
// binning loop writes each entry and run once.
template <typename T>
class PodBuffer {
 public:
  size_t size() const { return size_; }
  T* data() { return data_.get(); }
  const T* data() const { return data_.get(); }
  void clear() { size_ = 0; }
  void resize(size_t n) {
    Reserve(n);
    size_ = n;
  }
  // Growth at least doubles, so that appends are amortized O(1).
  void Reserve(size_t n) {
    if (n <= capacity_) return;
    const size_t capacity = std::max(n, 2 * capacity_);
    std::unique_ptr<T[]> data(new T[capacity]);
    AdviseHugePages(data.get(), capacity * sizeof(T));
    if (size_ > 0) std::memcpy(data.get(), data_.get(), size_ * sizeof(T));
    data_ = std::move(data);
    capacity_ = capacity;
  }
  void ReserveExtra(size_t extra) { Reserve(size_ + extra); }

 private:
  std::unique_ptr<T[]> data_;
  size_t size_ = 0;
  size_t capacity_ = 0;
};

// A frustum plane in the scan frame: a point p is inside when dot(normal, p) + offset >= 0, which
// for the side planes is the rule's 0 <= u <= width, 0 <= v <= height multiplied by z > 0.
struct CullPlane {
  std::array<float, 3> normal;
  std::array<float, 3> abs_normal;
  float offset;
  float abs_offset;  // sum of |camera-frame normal| * |t| and |near|: the offset's magnitude
};

// A box (centre c, half extents h) is culled when even its best corner is outside a plane by more
// than kCullSlack times the magnitudes involved. Float rounding, in this test and in the rule's
// own arithmetic, is below 1e-6 of them, so no point that lands is ever culled.
constexpr float kCullSlack = 1e-4f;

struct ViewState {
  SplatProjection projection;
  std::array<CullPlane, 5> planes;
  int tiles_x = 0;
  int tiles_y = 0;
  uint32_t first_tile = 0;
};

ViewState MakeViewState(const SplatView& view, float near_z) {
  ViewState state;
  state.projection = SplatProjection::FromView(view, near_z);
  const SplatProjection& p = state.projection;
  const double w = p.width, h = p.height;
  // Camera-frame planes (normal, constant): z >= near, u >= 0, u <= w, v >= 0, v <= h.
  const std::array<std::array<double, 4>, 5> camera_planes = {{
      {0.0, 0.0, 1.0, -static_cast<double>(near_z)},
      {p.fx, 0.0, p.cx, 0.0},
      {-static_cast<double>(p.fx), 0.0, w - p.cx, 0.0},
      {0.0, p.fy, p.cy, 0.0},
      {0.0, -static_cast<double>(p.fy), h - p.cy, 0.0},
  }};
  for (int k = 0; k < 5; ++k) {
    const std::array<double, 4>& n = camera_planes[k];
    CullPlane& plane = state.planes[k];
    double offset = n[3], abs_offset = std::abs(n[3]);
    for (int j = 0; j < 3; ++j) {
      offset += n[j] * p.translation[j];
      abs_offset += std::abs(n[j]) * std::abs(p.translation[j]);
    }
    for (int i = 0; i < 3; ++i) {
      // Scan-frame normal: R^T n.
      const double value =
          n[0] * p.rotation[i] + n[1] * p.rotation[3 + i] + n[2] * p.rotation[6 + i];
      plane.normal[i] = static_cast<float>(value);
      plane.abs_normal[i] = static_cast<float>(std::abs(value));
    }
    plane.offset = static_cast<float>(offset);
    plane.abs_offset = static_cast<float>(abs_offset);
  }
  state.tiles_x = (p.width + kTileWidth - 1) >> kTileWidthBits;
  state.tiles_y = (p.height + kTileHeight - 1) >> kTileHeightBits;
  return state;
}

bool Culled(const ViewState& view, const std::array<float, 3>& centre,
            const std::array<float, 3>& half, const std::array<float, 3>& reach) {
  for (const CullPlane& plane : view.planes) {
    const float best = plane.normal[0] * centre[0] + plane.normal[1] * centre[1] +
                       plane.normal[2] * centre[2] + plane.offset + plane.abs_normal[0] * half[0] +
                       plane.abs_normal[1] * half[1] + plane.abs_normal[2] * half[2];
    const float magnitude = plane.abs_normal[0] * reach[0] + plane.abs_normal[1] * reach[1] +
                            plane.abs_normal[2] * reach[2] + plane.abs_offset;
    if (best < -kCullSlack * magnitude) return true;  // false for NaN: never cull on doubt
  }
  return false;
}

// Four floats in a vector register (a GCC and Clang extension; scalar code where no SIMD).
typedef float Float4 __attribute__((vector_size(16)));

Float4 Load4(const float* p) {
  Float4 v;
  std::memcpy(&v, p, sizeof(v));
  return v;
}

// The key of a lane that does not land: no tile has it, since sides are at most 2^20 pixels.
constexpr uint32_t kNoKey = 0xFFFFFFFFu;

// A block's points as projected into one view, lane by lane.
struct BlockLanes {
  alignas(64) uint32_t key[kBlock];    // (tile row << 16) | tile column where it lands, else kNoKey
  alignas(64) uint64_t entry[kBlock];  // z_bits | pixel << 32, as in Entry
  // 1 where the key differs from the lane before's; lane 0 is set by the caller.
  alignas(64) uint8_t change[kBlock];
};

// The rule's arithmetic for a block of packed points, op for op as SplatProjection::Project, in a
// loop the compiler vectorizes, deinterleaving x, y and z itself (shifts and masks only after the
// float part: SSE2 has no 32-bit multiply). Lanes that do not land get pixel (0, 0), so that every
// conversion is in range. x86-64 builds get AVX-512 (x86-64-v4: 16 lanes, a tenth less CPU per
// frame on Zen 5) and AVX2 clones besides the SSE2 one, chosen at load time; contraction is off, so
// no clone fuses a multiply-add and all round as the rule does.
#pragma GCC push_options
#pragma GCC optimize("fp-contract=off")
#if defined(__x86_64__) && defined(__linux__)
__attribute__((target_clones("arch=x86-64-v4", "avx2", "default")))
#endif
void ProjectBlock(const SplatProjection& p, const Eigen::Vector3f* points, BlockLanes* lanes) {
  const float* xyz = points->data();
  const float r0 = p.rotation[0], r1 = p.rotation[1], r2 = p.rotation[2];
  const float r3 = p.rotation[3], r4 = p.rotation[4], r5 = p.rotation[5];
  const float r6 = p.rotation[6], r7 = p.rotation[7], r8 = p.rotation[8];
  const float t0 = p.translation[0], t1 = p.translation[1], t2 = p.translation[2];
  const float fx = p.fx, fy = p.fy, cx = p.cx, cy = p.cy, near_z = p.near_z;
  const float width = static_cast<float>(p.width), height = static_cast<float>(p.height);
  const float last_column = static_cast<float>(p.width - 1);
  const float last_row = static_cast<float>(p.height - 1);
  for (int i = 0; i < kBlock; ++i) {
    const float sx = xyz[3 * i], sy = xyz[3 * i + 1], sz = xyz[3 * i + 2];
    const float x = ((r0 * sx + r1 * sy) + r2 * sz) + t0;
    const float y = ((r3 * sx + r4 * sy) + r5 * sz) + t1;
    const float z = ((r6 * sx + r7 * sy) + r8 * sz) + t2;
    const float u = fx * (x / z) + cx;
    const float v = fy * (y / z) + cy;
    const bool lands =
        (z > near_z) & (z < kInf) & (u >= 0.0f) & (u <= width) & (v >= 0.0f) & (v <= height);
    // For u in [0, width], min(floor(u), width - 1) = floor(min(u, width - 1)).
    const uint32_t px = static_cast<uint32_t>(
        static_cast<int32_t>(lands ? (u < last_column ? u : last_column) : 0.0f));
    const uint32_t py =
        static_cast<uint32_t>(static_cast<int32_t>(lands ? (v < last_row ? v : last_row) : 0.0f));
    lanes->key[i] = lands ? ((py >> kTileHeightBits) << 16) | (px >> kTileWidthBits) : kNoKey;
    const uint32_t pixel = ((py & (kTileHeight - 1)) << kTileWidthBits) | (px & (kTileWidth - 1));
    lanes->entry[i] = std::bit_cast<uint32_t>(z) | static_cast<uint64_t>(pixel) << 32;
  }
  for (int i = 1; i < kBlock; ++i) lanes->change[i] = lanes->key[i] != lanes->key[i - 1];
}
#pragma GCC pop_options

static_assert(sizeof(Eigen::Vector3f) == 3 * sizeof(float), "points are read as packed floats");

// The points [first, first + n) of a sub-chunk, n <= kBlock, where a block from `first` stays in
// it; else a copy in `padded`, the lanes past n repeating the first point.
const Eigen::Vector3f* LanePoints(std::span<const Eigen::Vector3f> sub_chunk, size_t first, int n,
                                  Eigen::Vector3f* padded) {
  if (first + kBlock <= sub_chunk.size()) return &sub_chunk[first];
  std::copy_n(&sub_chunk[first], n, padded);
  std::fill(padded + n, padded + kBlock, sub_chunk[first]);
  return padded;
}

// The lowest and highest x, y and z of kBlock points, four floats at a time over the packed
// coordinates (a scalar min does not vectorize: NaN semantics). Lane j of the k-th of three
// accumulators holds coordinate (4 k + j) % 3.
void BlockBounds(const Eigen::Vector3f* points, std::array<float, 3>* lo,
                 std::array<float, 3>* hi) {
  static_assert(kBlock % 4 == 0);
  const float* xyz = points->data();
  std::array<Float4, 3> low = {Load4(xyz), Load4(xyz + 4), Load4(xyz + 8)}, high = low;
  for (int i = 12; i < 3 * kBlock; i += 12) {
    for (int k = 0; k < 3; ++k) {
      const Float4 v = Load4(xyz + i + 4 * k);
      low[k] = v < low[k] ? v : low[k];
      high[k] = v > high[k] ? v : high[k];
    }
  }
  for (int c = 0; c < 3; ++c) {
    // Coordinate c sits in lanes j of accumulator k where (4 k + j) % 3 == c.
    float l = std::numeric_limits<float>::infinity(), h = -l;
    for (int k = 0; k < 3; ++k) {
      for (int j = 0; j < 4; ++j) {
        if ((4 * k + j) % 3 != c) continue;
        l = std::min(l, low[k][j]);
        h = std::max(h, high[k][j]);
      }
    }
    (*lo)[c] = l;
    (*hi)[c] = h;
  }
}

// What binning keeps of a landing point: the bits of its depth z in the low word (the bits of a
// positive float order as the float does, so the depth test compares them), its pixel in the tile,
// (row << kTileWidthBits) | column, in the high word.
using Entry = uint64_t;

// Consecutive points of a sub-chunk, [begin, end) as offsets from its start, that all land in one
// tile; their entries are consecutive too, from `entry` in the thread's list.
struct Run {
  uint32_t tile;
  uint32_t begin;
  uint32_t end;
  uint32_t entry;
};

// What one thread bins from its share of a sub-chunk. A cache line of its own: the binning loop
// writes the sizes, and threads sharing that line would take turns at it.
struct alignas(64) Bins {
  PodBuffer<Entry> entries;
  PodBuffer<Run> runs;
};

struct SortedRun {
  const Entry* entries;
  uint32_t begin;
  uint32_t end;
};

// A tile's buffers while its points are applied.
struct TileBuffer {
  alignas(64) std::array<uint32_t, kTilePixels> depth_bits;
  alignas(64) std::array<int32_t, kTilePixels> index;
  alignas(64) std::array<geom::Rgb8, kTilePixels> rgb;
  alignas(64) std::array<uint8_t, kTilePixels> mask;
};

}  // namespace

struct CpuSplatter::Impl {
  SplatOptions options;
  int threads = 1;

  bool in_frame = false;
  std::vector<ViewState> views;
  std::vector<SplatOutput>* outputs = nullptr;
  uint32_t num_tiles = 0;
  // Per tile: its real pixels once written, -1 while no point has reached it.
  std::vector<int32_t> tile_covered;
  SplatSummary summary;

  std::vector<Bins> bins;                // per thread
  std::vector<uint32_t> tile_run_begin;  // counting sort of runs by tile: num_tiles + 1
  PodBuffer<SortedRun> sorted_runs;      // by tile
  std::vector<uint32_t> work;            // tiles with runs, increasing
  std::vector<TileBuffer> tile_buffers;  // per thread

  size_t ViewOfTile(uint32_t tile) const {
    size_t lo = 0, hi = views.size();
    while (hi - lo > 1) {
      const size_t mid = (lo + hi) / 2;
      (views[mid].first_tile <= tile ? lo : hi) = mid;
    }
    return lo;
  }

  // Appends the entries and runs of points [begin, end) of the sub-chunk, a whole number of blocks
  // from its start.
  void Bin(std::span<const Eigen::Vector3f> sub_chunk, int64_t begin, int64_t end, Bins* out) const;
  void SortRuns(int num_bins);
  // Prefetching runs on into the runs of the tiles to come, up to prefetch_end.
  void Resolve(uint32_t tile, uint32_t prefetch_end, const geom::Rgb8* colors, int32_t index_base,
               TileBuffer* buffer);
  void WriteEmptyTile(uint32_t tile);
};

void CpuSplatter::Impl::Bin(std::span<const Eigen::Vector3f> sub_chunk, int64_t begin, int64_t end,
                            Bins* out) const {
  Eigen::Vector3f padded[kBlock];
  BlockLanes lanes;
  // Per view, the run still open at the end of the last block: key (kNoKey for none), first point
  // and first entry.
  struct OpenRun {
    uint32_t key = kNoKey;
    uint32_t begin = 0;
    uint32_t entry = 0;
  };
  constexpr size_t kMaxOpen = 8;
  std::array<OpenRun, kMaxOpen> small_open;
  std::vector<OpenRun> large_open;
  OpenRun* open = small_open.data();
  if (views.size() > kMaxOpen) {
    large_open.resize(views.size());
    open = large_open.data();
  }
  Run* run = nullptr;
  // Closes view v's open run at offset `at`.
  auto close = [&](size_t v, uint32_t at) {
    OpenRun& o = open[v];
    if (o.key == kNoKey) return;
    const ViewState& view = views[v];
    *run++ = {view.first_tile + (o.key >> 16) * view.tiles_x + (o.key & 0xFFFFu), o.begin, at,
              o.entry};
    o.key = kNoKey;
  };
  for (int64_t block = begin; block < end; block += kBlock) {
    const int n = static_cast<int>(std::min<int64_t>(kBlock, end - block));
    const Eigen::Vector3f* points = LanePoints(sub_chunk, static_cast<size_t>(block), n, padded);
    std::array<float, 3> lo, hi;
    BlockBounds(points, &lo, &hi);
    const std::array<float, 3> centre = {0.5f * (lo[0] + hi[0]), 0.5f * (lo[1] + hi[1]),
                                         0.5f * (lo[2] + hi[2])};
    const std::array<float, 3> half = {0.5f * (hi[0] - lo[0]), 0.5f * (hi[1] - lo[1]),
                                       0.5f * (hi[2] - lo[2])};
    const std::array<float, 3> reach = {std::abs(centre[0]) + half[0],
                                        std::abs(centre[1]) + half[1],
                                        std::abs(centre[2]) + half[2]};
    out->entries.ReserveExtra(static_cast<size_t>(n) * views.size());
    out->runs.ReserveExtra(static_cast<size_t>(n) * views.size());
    // Cursors in registers: appending through the buffers' own sizes makes every store wait for
    // the last one.
    Entry* const entries = out->entries.data();
    Entry* entry = entries + out->entries.size();
    run = out->runs.data() + out->runs.size();
    const uint32_t first_offset = static_cast<uint32_t>(block);
    for (size_t v = 0; v < views.size(); ++v) {
      const ViewState& view = views[v];
      OpenRun& o = open[v];
      if (Culled(view, centre, half, reach)) {
        close(v, first_offset);
        continue;
      }
      ProjectBlock(view.projection, points, &lanes);
      // A run goes on into this block only if no other view's entries came after its own.
      if (o.key != kNoKey && o.entry + (first_offset - o.begin) != entry - entries) {
        close(v, first_offset);
      }
      lanes.change[0] = lanes.key[0] != o.key;
      std::fill(lanes.change + n, lanes.change + kBlock, uint8_t{0});
      // Lanes [segment, next change) share a key: the entries of landing ones go on the list. Runs
      // change a few times a block: find them eight lanes at a time.
      int segment = 0;
      auto append = [&](int last) {
        if (o.key == kNoKey) return;
        std::memcpy(entry, lanes.entry + segment, (last - segment) * sizeof(Entry));
        entry += last - segment;
      };
      for (int w = 0; w < kBlock; w += 8) {
        uint64_t word;
        std::memcpy(&word, lanes.change + w, sizeof(word));
        if constexpr (std::endian::native == std::endian::big) word = __builtin_bswap64(word);
        for (; word != 0; word &= word - 1) {
          const int i = w + std::countr_zero(word) / 8;
          append(i);
          close(v, first_offset + i);
          o = {lanes.key[i], first_offset + i, static_cast<uint32_t>(entry - entries)};
          segment = i;
        }
      }
      append(n);
    }
    out->entries.resize(static_cast<size_t>(entry - entries));
    out->runs.resize(static_cast<size_t>(run - out->runs.data()));
  }
  run = out->runs.data() + out->runs.size();
  for (size_t v = 0; v < views.size(); ++v) close(v, static_cast<uint32_t>(end));
  out->runs.resize(static_cast<size_t>(run - out->runs.data()));
}

void CpuSplatter::Impl::SortRuns(int num_bins) {
  std::fill(tile_run_begin.begin(), tile_run_begin.end(), 0u);
  size_t num_runs = 0;
  for (int t = 0; t < num_bins; ++t) {
    for (const Run& run : std::span(bins[t].runs.data(), bins[t].runs.size())) {
      ++tile_run_begin[run.tile + 1];
    }
    num_runs += bins[t].runs.size();
  }
  work.clear();
  for (uint32_t tile = 0; tile < num_tiles; ++tile) {
    if (tile_run_begin[tile + 1] > 0) work.push_back(tile);
    tile_run_begin[tile + 1] += tile_run_begin[tile];
  }
  sorted_runs.resize(num_runs);
  SortedRun* sorted = sorted_runs.data();
  // tile_run_begin[tile] walks up to the next tile's begin while filling, and is restored below.
  for (int t = 0; t < num_bins; ++t) {
    const Entry* entries = bins[t].entries.data();
    for (const Run& run : std::span(bins[t].runs.data(), bins[t].runs.size())) {
      sorted[tile_run_begin[run.tile]++] = {entries + run.entry, run.begin, run.end};
    }
  }
  for (uint32_t tile = num_tiles; tile > 0; --tile) tile_run_begin[tile] = tile_run_begin[tile - 1];
  tile_run_begin[0] = 0;
}

void CpuSplatter::Impl::Resolve(uint32_t tile, uint32_t prefetch_end, const geom::Rgb8* colors,
                                int32_t index_base, TileBuffer* buffer) {
  const size_t v = ViewOfTile(tile);
  const ViewState& view = views[v];
  SplatOutput& output = (*outputs)[v];
  const uint32_t local = tile - view.first_tile;
  const int x0 = static_cast<int>(local % view.tiles_x) * kTileWidth;
  const int y0 = static_cast<int>(local / view.tiles_x) * kTileHeight;
  const int nx = std::min(kTileWidth, view.projection.width - x0);
  const int ny = std::min(kTileHeight, view.projection.height - y0);
  uint32_t* depth_bits = buffer->depth_bits.data();
  int32_t* index = buffer->index.data();
  geom::Rgb8* rgb = buffer->rgb.data();
  uint8_t* mask = buffer->mask.data();
  // Pixels outside a partial tile stay empty and are never written out.
  std::fill_n(depth_bits, kTilePixels, kEmptyDepthBits);
  std::memset(index, 0xFF, kTilePixels * sizeof(int32_t));  // -1
  std::memset(rgb, 0, kTilePixels * sizeof(geom::Rgb8));
  if (tile_covered[tile] >= 0) {
    for (int y = 0; y < ny; ++y) {
      const size_t row = static_cast<size_t>(y0 + y) * output.depth.width + x0;
      const int i = y * kTileWidth;
      std::memcpy(depth_bits + i, &output.depth.pixels[row], nx * sizeof(float));
      std::memcpy(index + i, &output.index.pixels[row], nx * sizeof(int32_t));
      std::memcpy(rgb + i, &output.rgb.pixels[row], nx * sizeof(geom::Rgb8));
    }
  }

  // The runs of a tile lie far apart in the threads' lists: fetch their entries and colours some
  // runs ahead, enough to cover the latency of main memory (2 and 4 runs did alike).
  constexpr uint32_t kPrefetchRuns = 4, kMaxLines = 8;
  const SortedRun* runs = sorted_runs.data();
  const uint32_t run_begin = tile_run_begin[tile], run_end = tile_run_begin[tile + 1];
  for (uint32_t q = run_begin; q < run_end; ++q) {
    if (q + kPrefetchRuns < prefetch_end) {
      const SortedRun& ahead = runs[q + kPrefetchRuns];
      PrefetchLines(ahead.entries, ahead.entries + (ahead.end - ahead.begin), kMaxLines);
      PrefetchLines(colors + ahead.begin, colors + ahead.end, kMaxLines);
    }
    const Entry* e = runs[q].entries;
    for (uint32_t offset = runs[q].begin; offset < runs[q].end; ++offset, ++e) {
      const uint32_t pixel = static_cast<uint32_t>(*e >> 32);
      const uint32_t z_bits = static_cast<uint32_t>(*e);
      const int32_t point = index_base + static_cast<int32_t>(offset);
      if (z_bits < depth_bits[pixel] || (z_bits == depth_bits[pixel] && point < index[pixel])) {
        depth_bits[pixel] = z_bits;
        index[pixel] = point;
        rgb[pixel] = colors[offset];
      }
    }
  }

  // The mask and the count of real pixels follow from the index, out of the loop above.
  int32_t covered = 0;
  for (int i = 0; i < kTilePixels; ++i) {
    mask[i] = index[i] >= 0;
    covered += mask[i];
  }
  for (int y = 0; y < ny; ++y) {
    const size_t row = static_cast<size_t>(y0 + y) * output.depth.width + x0;
    const int i = y * kTileWidth;
    StreamCopy(&output.depth.pixels[row], depth_bits + i, nx * sizeof(float));
    StreamCopy(&output.index.pixels[row], index + i, nx * sizeof(int32_t));
    StreamCopy(&output.rgb.pixels[row], rgb + i, nx * sizeof(geom::Rgb8));
    StreamCopy(&output.mask.pixels[row], mask + i, nx);
  }
  tile_covered[tile] = covered;
}

void CpuSplatter::Impl::WriteEmptyTile(uint32_t tile) {
  const size_t v = ViewOfTile(tile);
  const ViewState& view = views[v];
  SplatOutput& output = (*outputs)[v];
  const uint32_t local = tile - view.first_tile;
  const int x0 = static_cast<int>(local % view.tiles_x) * kTileWidth;
  const int y0 = static_cast<int>(local / view.tiles_x) * kTileHeight;
  const int nx = std::min(kTileWidth, view.projection.width - x0);
  const int ny = std::min(kTileHeight, view.projection.height - y0);
  for (int y = 0; y < ny; ++y) {
    const size_t row = static_cast<size_t>(y0 + y) * output.depth.width + x0;
    std::fill_n(&output.depth.pixels[row], nx, kInf);
    std::fill_n(&output.index.pixels[row], nx, -1);
    std::fill_n(&output.rgb.pixels[row], nx, geom::Rgb8{0, 0, 0});
    std::fill_n(&output.mask.pixels[row], nx, uint8_t{0});
  }
}

CpuSplatter::CpuSplatter(const SplatOptions& options) : impl_(std::make_unique<Impl>()) {
  options.Check();
  impl_->options = options;
  impl_->threads = ResolveThreads(options.threads);
  impl_->bins.resize(impl_->threads);
  impl_->tile_buffers.resize(impl_->threads);
}

CpuSplatter::~CpuSplatter() = default;

int CpuSplatter::threads() const { return impl_->threads; }

void CpuSplatter::Begin(std::span<const SplatView> views, std::vector<SplatOutput>* outputs) {
  Impl& impl = *impl_;
  if (outputs == nullptr) throw std::invalid_argument("CpuSplatter::Begin: outputs is null");
  std::vector<ViewState> states;
  states.reserve(views.size());
  uint64_t num_tiles = 0;
  for (const SplatView& view : views) {
    states.push_back(MakeViewState(view, impl.options.near_z));
    states.back().first_tile = static_cast<uint32_t>(num_tiles);
    num_tiles += static_cast<uint64_t>(states.back().tiles_x) * states.back().tiles_y;
    if (num_tiles >= kNoTile) {
      throw std::invalid_argument("CpuSplatter::Begin: the views hold more than 2^32 - 2 tiles");
    }
  }
  impl.views = std::move(states);
  impl.num_tiles = static_cast<uint32_t>(num_tiles);
  impl.tile_covered.assign(impl.num_tiles, -1);
  impl.tile_run_begin.assign(static_cast<size_t>(impl.num_tiles) + 1, 0u);
  impl.outputs = outputs;
  outputs->resize(views.size());
  for (size_t v = 0; v < views.size(); ++v) {
    const int w = impl.views[v].projection.width, h = impl.views[v].projection.height;
    SplatOutput& output = (*outputs)[v];
    AllocateImage(&output.rgb, w, h, geom::Rgb8{0, 0, 0});
    AllocateImage(&output.depth, w, h, kInf);
    AllocateImage(&output.index, w, h, int32_t{-1});
    AllocateImage(&output.mask, w, h, uint8_t{0});
  }
  impl.summary = SplatSummary();
  impl.in_frame = true;
}

void CpuSplatter::Add(std::span<const Eigen::Vector3f> points_in_scan,
                      std::span<const geom::Rgb8> colors, int64_t first_index) {
  Impl& impl = *impl_;
  if (!impl.in_frame) throw std::logic_error("CpuSplatter::Add outside Begin..Finish");
  if (colors.size() != points_in_scan.size()) {
    throw std::invalid_argument("CpuSplatter::Add: " + std::to_string(points_in_scan.size()) +
                                " points but " + std::to_string(colors.size()) + " colours");
  }
  const int64_t n = static_cast<int64_t>(points_in_scan.size());
  if (first_index < 0 || first_index + n - 1 > std::numeric_limits<int32_t>::max()) {
    throw std::invalid_argument("CpuSplatter::Add: point indices must lie in [0, 2^31 - 1]");
  }
  impl.summary.points += n;
  if (n == 0 || impl.views.empty()) return;

  for (int64_t sub_begin = 0; sub_begin < n;) {
    const int64_t most = std::min(n - sub_begin, kMaxSubChunk);
    const int64_t num_blocks = (most + kBlock - 1) / kBlock;
    const int num_bins = static_cast<int>(std::min<int64_t>(impl.threads, num_blocks));
    const std::span<const Eigen::Vector3f> sub_points = points_in_scan.subspan(sub_begin, most);
    const int32_t index_base = static_cast<int32_t>(first_index + sub_begin);
    // Threads take blocks as they come, whole blocks from sub_begin, so that blocks and their
    // culling do not depend on the threads; a thread held up elsewhere holds no one up. None takes
    // more once the entries or runs reach their budget: the sub-chunk is then the blocks taken.
    constexpr int64_t kBlocksPerGrab = 256;
    std::atomic<int64_t> next_block{0};
    std::atomic<int64_t> num_entries{0}, num_runs{0};
    RunThreads(num_bins, [&](int t) {
      Bins& bins = impl.bins[t];
      bins.entries.clear();
      bins.runs.clear();
      while (num_entries.load(std::memory_order_relaxed) < kMaxEntriesPerSubChunk &&
             num_runs.load(std::memory_order_relaxed) < kMaxRunsPerSubChunk) {
        const int64_t block = next_block.fetch_add(kBlocksPerGrab);
        if (block >= num_blocks) break;
        const size_t entries = bins.entries.size(), runs = bins.runs.size();
        const int64_t begin = block * kBlock;
        impl.Bin(sub_points, begin, std::min(most, begin + kBlocksPerGrab * kBlock), &bins);
        num_entries.fetch_add(static_cast<int64_t>(bins.entries.size() - entries),
                              std::memory_order_relaxed);
        num_runs.fetch_add(static_cast<int64_t>(bins.runs.size() - runs),
                           std::memory_order_relaxed);
      }
    });
    const int64_t sub_size = std::min(most, next_block.load() * kBlock);
    impl.summary.landed += num_entries.load();
    impl.SortRuns(num_bins);

    // Threads take runs of consecutive tiles, whose runs lie together in sorted_runs, so that
    // prefetching carries on from one tile into the next.
    constexpr size_t kTilesPerGrab = 16;
    std::atomic<size_t> next{0};
    const int resolvers = static_cast<int>(std::min<size_t>(impl.threads, impl.work.size()));
    RunThreads(resolvers, [&](int t) {
      for (size_t begin = next.fetch_add(kTilesPerGrab); begin < impl.work.size();
           begin = next.fetch_add(kTilesPerGrab)) {
        const size_t end = std::min(impl.work.size(), begin + kTilesPerGrab);
        const uint32_t prefetch_end = impl.tile_run_begin[impl.work[end - 1] + 1];
        for (size_t i = begin; i < end; ++i) {
          impl.Resolve(impl.work[i], prefetch_end, colors.data() + sub_begin, index_base,
                       &impl.tile_buffers[t]);
        }
      }
      StreamFence();
    });
    sub_begin += sub_size;
  }
}

SplatSummary CpuSplatter::Finish() {
  Impl& impl = *impl_;
  if (!impl.in_frame) throw std::logic_error("CpuSplatter::Finish without Begin");
  std::atomic<uint32_t> next{0};
  const int writers = static_cast<int>(std::min<uint64_t>(impl.threads, impl.num_tiles));
  RunThreads(writers, [&](int) {
    constexpr uint32_t kTilesPerGrab = 64;
    for (uint32_t begin = next.fetch_add(kTilesPerGrab); begin < impl.num_tiles;
         begin = next.fetch_add(kTilesPerGrab)) {
      const uint32_t end = std::min(impl.num_tiles, begin + kTilesPerGrab);
      for (uint32_t tile = begin; tile < end; ++tile) {
        if (impl.tile_covered[tile] < 0) impl.WriteEmptyTile(tile);
      }
    }
  });
  for (int32_t covered : impl.tile_covered) impl.summary.covered += std::max(covered, 0);
  impl.in_frame = false;
  impl.outputs = nullptr;
  return impl.summary;
}

}  // namespace scanmerge::render
