#include "pipeline/completeness.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <map>
#include <optional>
#include <string>
#include <unordered_set>

#include "geom/error.h"
#include "geom/kdtree.h"
#include "geom/mix64.h"
#include "geom/progress.h"
#include "render/parallel.h"

namespace scanmerge::pipeline {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

// The cell of a coordinate, exactly as VoxelDownsample computes it.
int64_t Cell(float x, double inv) {
  return static_cast<int64_t>(std::floor(static_cast<double>(x) * inv));
}

int64_t FloorDiv(int64_t a, int64_t b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

// The voxels of one tile: an open-addressing table from a packed cell key to the voxel's sums,
// voxels in the order they were first touched.
class TileVoxels {
 public:
  struct Voxel {
    Eigen::Vector3d sum;
    uint32_t count;
    uint32_t face;  // of the first sample
    uint64_t key;
  };

  // Empties the table for the next tile, keeping its memory (faulting fresh pages in for every
  // tile cost more than the voxelization).
  void Clear(size_t capacity_hint) {
    size_t capacity = std::max<size_t>(1024, slots_.size());
    while (capacity < 2 * capacity_hint) capacity *= 2;
    slots_.assign(capacity, kEmpty);
    voxels_.clear();
  }

  void Add(uint64_t key, const Eigen::Vector3d& point, uint32_t face) {
    size_t mask = slots_.size() - 1;
    for (size_t i = geom::Mix64(key) & mask;; i = (i + 1) & mask) {
      const uint32_t slot = slots_[i];
      if (slot == kEmpty) {
        slots_[i] = static_cast<uint32_t>(voxels_.size());
        voxels_.push_back({point, 1, face, key});
        if (2 * voxels_.size() > slots_.size()) Grow();
        return;
      }
      if (voxels_[slot].key == key) {
        voxels_[slot].sum += point;
        ++voxels_[slot].count;
        return;
      }
    }
  }

  const std::vector<Voxel>& voxels() const { return voxels_; }

 private:
  static constexpr uint32_t kEmpty = std::numeric_limits<uint32_t>::max();

  void Grow() {
    slots_.assign(2 * slots_.size(), kEmpty);
    const size_t mask = slots_.size() - 1;
    for (size_t v = 0; v < voxels_.size(); ++v) {
      size_t i = geom::Mix64(voxels_[v].key) & mask;
      while (slots_[i] != kEmpty) i = (i + 1) & mask;
      slots_[i] = static_cast<uint32_t>(v);
    }
  }

  std::vector<uint32_t> slots_;
  std::vector<Voxel> voxels_;
};

// Packed keys: 21 bits each for the column's x and y (from the tile's expanded corner), 22 for z
// (from the tile's lowest cell).
constexpr int64_t kXyLimit = int64_t{1} << 21;
constexpr int64_t kZLimit = int64_t{1} << 22;

// Cells of size `cell` over a box, marked where a point lies within one cell (the 27-neighbourhood
// of an occupied cell): no point is within `cell` of a query whose cell is unmarked.
class NearMask {
 public:
  NearMask(const Eigen::Vector3d& origin, const Eigen::Vector3d& extent, double cell)
      : origin_(origin), inv_(1.0 / cell) {
    for (int a = 0; a < 3; ++a) {
      size_[a] = std::max<int64_t>(1, static_cast<int64_t>(std::ceil(extent[a] * inv_)) + 1);
    }
    marked_.assign(size_[0] * size_[1] * size_[2], 0);
  }

  void MarkAround(const Eigen::Vector3f& p) {
    int64_t c[3];
    for (int a = 0; a < 3; ++a) c[a] = CellOf(p, a);
    for (int64_t z = std::max<int64_t>(0, c[2] - 1); z <= std::min(size_[2] - 1, c[2] + 1); ++z) {
      for (int64_t y = std::max<int64_t>(0, c[1] - 1); y <= std::min(size_[1] - 1, c[1] + 1); ++y) {
        for (int64_t x = std::max<int64_t>(0, c[0] - 1); x <= std::min(size_[0] - 1, c[0] + 1);
             ++x) {
          marked_[(z * size_[1] + y) * size_[0] + x] = 1;
        }
      }
    }
  }

  bool Near(const Eigen::Vector3f& p) const {
    int64_t c[3];
    for (int a = 0; a < 3; ++a) {
      c[a] = CellOf(p, a);
      if (c[a] < 0 || c[a] >= size_[a]) return true;  // outside the box: let the tree decide
    }
    return marked_[(c[2] * size_[1] + c[1]) * size_[0] + c[0]] != 0;
  }

 private:
  int64_t CellOf(const Eigen::Vector3f& p, int a) const {
    return static_cast<int64_t>(std::floor((p[a] - origin_[a]) * inv_));
  }

  Eigen::Vector3d origin_;
  double inv_;
  int64_t size_[3];
  std::vector<uint8_t> marked_;
};

struct TileKey {
  int64_t x, y;
  auto operator<=>(const TileKey&) const = default;
};

struct TileResult {
  std::vector<std::array<std::vector<uint64_t>, kNumRegions>> histograms;  // per method
  std::array<uint64_t, kNumRegions> num_ground_truth = {0, 0};
  uint64_t num_samples = 0;
  std::vector<Eigen::Vector3f> preview;
  std::vector<float> preview_distance;
};

}  // namespace

std::vector<Eigen::Vector3f> VoxelDownsample(std::span<const Eigen::Vector3f> points,
                                             double voxel_size) {
  if (!(voxel_size > 0.0) || !std::isfinite(voxel_size)) {
    throw Error("", "voxel_size", "must be finite and > 0");
  }
  // Open addressing over the occupied cells (an unordered_map is several times slower on the ~1e7
  // laser points of a merge).
  size_t capacity = 1024;
  while (capacity < 2 * points.size()) capacity *= 2;
  constexpr uint32_t kEmpty = std::numeric_limits<uint32_t>::max();
  std::vector<uint32_t> slots(capacity, kEmpty);
  std::vector<VoxelKey> keys;
  std::vector<Eigen::Vector3d> sums;
  std::vector<uint32_t> counts;
  const double inv = 1.0 / voxel_size;
  const size_t mask = capacity - 1;
  for (const Eigen::Vector3f& p : points) {
    const Eigen::Vector3d q = p.cast<double>();
    const VoxelKey key{Cell(p.x(), inv), Cell(p.y(), inv), Cell(p.z(), inv)};
    for (size_t i = geom::Mix64(VoxelKeyHash()(key)) & mask;; i = (i + 1) & mask) {
      if (slots[i] == kEmpty) {
        slots[i] = static_cast<uint32_t>(sums.size());
        keys.push_back(key);
        sums.push_back(q);
        counts.push_back(1);
        break;
      }
      if (keys[slots[i]] == key) {
        sums[slots[i]] += q;
        ++counts[slots[i]];
        break;
      }
    }
  }
  std::vector<Eigen::Vector3f> result(sums.size());
  for (size_t i = 0; i < sums.size(); ++i) result[i] = (sums[i] / counts[i]).cast<float>();
  return result;
}

void CompletenessOptions::Check() const {
  if (!(voxel_size > 0.0) || !std::isfinite(voxel_size)) {
    throw Error("", "voxel_size", "must be finite and > 0");
  }
  if (thresholds.empty()) throw Error("", "thresholds", "must not be empty");
  for (size_t i = 0; i < thresholds.size(); ++i) {
    if (!(thresholds[i] > 0.0) || !std::isfinite(thresholds[i]) ||
        (i > 0 && thresholds[i] < thresholds[i - 1])) {
      throw Error("", "thresholds", "must be finite, > 0 and ascending");
    }
  }
  if (!(tile_size > 0.0) || !std::isfinite(tile_size)) {
    throw Error("", "tile_size", "must be finite and > 0");
  }
  if (tile_size / voxel_size > 1e6 || thresholds.back() / voxel_size > 1e5) {
    throw Error("", "voxel_size", "too small for the tile size or the largest threshold");
  }
  if (preview_factor < 0) throw Error("", "preview_factor", "must be >= 0");
  if (threads < 1) throw Error("", "threads", "must be >= 1");
}

Completeness ComputeCompleteness(std::span<const std::vector<Eigen::Vector3f>> reconstructions,
                                 const geom::SurfaceSampler& sampler,
                                 std::span<const uint8_t> face_region,
                                 const CompletenessOptions& options, const SurfaceMask* mask) {
  options.Check();
  const size_t num_faces = sampler.mesh().NumFaces();
  if (!face_region.empty() && face_region.size() != num_faces) {
    throw Error("", "face_region", "must hold one region per mesh face");
  }
  for (uint8_t r : face_region) {
    if (r >= kNumRegions) throw Error("", "face_region", "region out of range");
  }
  if (mask != nullptr && (mask->pieces == nullptr || mask->kept.size() != mask->pieces->size())) {
    throw Error("", "mask", "must hold one flag per piece");
  }
  const size_t num_methods = reconstructions.size();
  if (options.preview_factor > 0 && options.preview_method >= static_cast<int>(num_methods)) {
    throw Error("", "preview_method", "no such reconstruction");
  }
  auto region_of_face = [&](uint32_t f) -> uint8_t {
    return face_region.empty() ? 0 : face_region[f];
  };

  Completeness result;
  result.voxel_size = options.voxel_size;
  result.thresholds = options.thresholds;
  const size_t num_bins = options.thresholds.size() + 1;
  const double max_distance = options.thresholds.back();
  const double inv = 1.0 / options.voxel_size;
  // The margin in whole voxels, one more than the largest threshold needs against rounding.
  const int64_t halo = static_cast<int64_t>(std::ceil(max_distance * inv)) + 1;
  int64_t tile = std::max<int64_t>(halo, std::llround(options.tile_size * inv));
  if (options.preview_factor > 0) {
    // Preview cubes never straddle tiles.
    tile = (tile + options.preview_factor - 1) / options.preview_factor * options.preview_factor;
  }

  // Each patch goes to every tile whose expanded column its bounds touch.
  std::vector<std::pair<TileKey, uint32_t>> patch_tiles;
  for (size_t p = 0; p < sampler.NumPatches(); ++p) {
    if (sampler.PatchSamples(p) == 0) continue;
    const Eigen::AlignedBox3f& b = sampler.PatchBounds(p);
    const int64_t x0 = FloorDiv(Cell(b.min().x(), inv) - halo - 1, tile);
    const int64_t x1 = FloorDiv(Cell(b.max().x(), inv) + halo + 1, tile);
    const int64_t y0 = FloorDiv(Cell(b.min().y(), inv) - halo - 1, tile);
    const int64_t y1 = FloorDiv(Cell(b.max().y(), inv) + halo + 1, tile);
    for (int64_t y = y0; y <= y1; ++y) {
      for (int64_t x = x0; x <= x1; ++x) patch_tiles.push_back({{x, y}, static_cast<uint32_t>(p)});
    }
  }
  std::sort(patch_tiles.begin(), patch_tiles.end());
  struct Tile {
    TileKey key;
    size_t begin, end;  // into patch_tiles
  };
  std::vector<Tile> tiles;
  for (size_t i = 0; i < patch_tiles.size();) {
    size_t j = i;
    while (j < patch_tiles.size() && patch_tiles[j].first == patch_tiles[i].first) ++j;
    tiles.push_back({patch_tiles[i].first, i, j});
    i = j;
  }

  // The reconstructions, downsampled, and their points by tile.
  result.methods.resize(num_methods);
  std::vector<std::map<TileKey, std::vector<uint32_t>>> points_by_tile(num_methods);
  for (size_t m = 0; m < num_methods; ++m) {
    CompletenessDistances& method = result.methods[m];
    method.reconstruction_to_gt.assign(reconstructions[m].size(), kInf);
    method.reconstruction_region.assign(reconstructions[m].size(), 0);
    for (auto& h : method.gt_histogram) h.assign(num_bins, 0);
    for (size_t i = 0; i < reconstructions[m].size(); ++i) {
      const Eigen::Vector3f& p = reconstructions[m][i];
      points_by_tile[m][{FloorDiv(Cell(p.x(), inv), tile), FloorDiv(Cell(p.y(), inv), tile)}]
          .push_back(static_cast<uint32_t>(i));
    }
  }
  auto tile_points = [&](size_t m, const TileKey& key) -> const std::vector<uint32_t>* {
    auto it = points_by_tile[m].find(key);
    return it == points_by_tile[m].end() ? nullptr : &it->second;
  };

  // What a thread reuses from tile to tile.
  struct Scratch {
    TileVoxels grid;
    geom::SurfaceSamples samples;
    std::vector<Eigen::Vector3f> centroids;
    std::vector<uint32_t> core;
  };
  std::vector<TileResult> tile_results(tiles.size());
  auto score_tile = [&](size_t t, Scratch& scratch) {
    const Tile& tile_info = tiles[t];
    TileResult& out = tile_results[t];
    out.histograms.resize(num_methods);
    for (auto& method : out.histograms) {
      for (auto& h : method) h.assign(num_bins, 0);
    }
    const int64_t core_x0 = tile_info.key.x * tile, core_y0 = tile_info.key.y * tile;
    const int64_t x0 = core_x0 - halo, y0 = core_y0 - halo;
    const int64_t width = tile + 2 * halo;
    float z_min = std::numeric_limits<float>::max();
    uint64_t expected = 0;
    for (size_t i = tile_info.begin; i < tile_info.end; ++i) {
      z_min = std::min(z_min, sampler.PatchBounds(patch_tiles[i].second).min().z());
      expected += sampler.PatchSamples(patch_tiles[i].second);
    }
    const int64_t z0 = Cell(z_min, inv) - 1;

    // Voxelize the expanded column as the samples come.
    TileVoxels& grid = scratch.grid;
    grid.Clear(static_cast<size_t>(expected / 4));
    geom::SurfaceSamples& samples = scratch.samples;
    for (size_t i = tile_info.begin; i < tile_info.end; ++i) {
      samples.clear();
      sampler.SamplePatch(patch_tiles[i].second, &samples);
      out.num_samples += samples.size();
      for (size_t s = 0; s < samples.size(); ++s) {
        if (mask != nullptr && !mask->Keeps(samples.face[s], samples.barycentric[s])) continue;
        const Eigen::Vector3f& p = samples.xyz[s];
        const int64_t lx = Cell(p.x(), inv) - x0, ly = Cell(p.y(), inv) - y0;
        if (lx < 0 || lx >= width || ly < 0 || ly >= width) continue;
        const int64_t lz = Cell(p.z(), inv) - z0;
        if (lz < 0 || lz >= kZLimit) {
          throw Error("", "ground truth", "the surface is too tall for the voxel size");
        }
        grid.Add(static_cast<uint64_t>(lx) | static_cast<uint64_t>(ly) << 21 |
                     static_cast<uint64_t>(lz) << 42,
                 p.cast<double>(), samples.face[s]);
      }
    }
    const std::vector<TileVoxels::Voxel>& voxels = grid.voxels();
    std::vector<Eigen::Vector3f>& centroids = scratch.centroids;
    centroids.resize(voxels.size());
    std::vector<uint32_t>& core = scratch.core;  // voxels inside the tile proper
    core.clear();
    Eigen::AlignedBox3f all_box;
    for (size_t v = 0; v < voxels.size(); ++v) {
      centroids[v] = (voxels[v].sum / voxels[v].count).cast<float>();
      all_box.extend(centroids[v]);
      const int64_t lx = static_cast<int64_t>(voxels[v].key & (kXyLimit - 1)) - halo;
      const int64_t ly = static_cast<int64_t>(voxels[v].key >> 21 & (kXyLimit - 1)) - halo;
      if (lx >= 0 && lx < tile && ly >= 0 && ly < tile) {
        core.push_back(static_cast<uint32_t>(v));
        ++out.num_ground_truth[region_of_face(voxels[v].face)];
      }
    }
    if (voxels.empty()) return;

    // Each method's points near the expanded column (a point farther from all of its voxels than
    // the largest threshold does not matter to them), a mask of where they are and their tree.
    const Eigen::Vector3d lo(static_cast<double>(x0) / inv, static_cast<double>(y0) / inv,
                             all_box.min().z() - max_distance);
    const Eigen::Vector3d hi(static_cast<double>(x0 + width) / inv,
                             static_cast<double>(y0 + width) / inv,
                             all_box.max().z() + max_distance);
    // Cells no finer than the largest threshold, and not so fine that a tall column needs more
    // than ~1e7 of them.
    const double cell = std::max(max_distance, std::cbrt((hi - lo).prod() / 1e7));
    std::vector<std::vector<Eigen::Vector3f>> near(num_methods);
    std::vector<std::optional<NearMask>> masks(num_methods);
    std::vector<std::optional<geom::KdTree>> trees(num_methods);
    for (size_t m = 0; m < num_methods; ++m) {
      for (int64_t dy = -1; dy <= 1; ++dy) {
        for (int64_t dx = -1; dx <= 1; ++dx) {
          const std::vector<uint32_t>* list =
              tile_points(m, {tile_info.key.x + dx, tile_info.key.y + dy});
          if (list == nullptr) continue;
          for (uint32_t i : *list) {
            const Eigen::Vector3f& p = reconstructions[m][i];
            const int64_t lx = Cell(p.x(), inv) - x0, ly = Cell(p.y(), inv) - y0;
            if (lx < 0 || lx >= width || ly < 0 || ly >= width || p.z() < lo.z() ||
                p.z() > hi.z()) {
              continue;
            }
            near[m].push_back(p);
          }
        }
      }
      if (near[m].empty()) continue;
      masks[m].emplace(lo, hi - lo, cell);
      for (const Eigen::Vector3f& p : near[m]) masks[m]->MarkAround(p);
      trees[m].emplace(near[m]);
    }

    // Recall: each core voxel against each method's points.
    const bool preview = options.preview_factor > 0;
    std::vector<float> preview_distances(preview ? core.size() : 0, kInf);
    for (size_t m = 0; m < num_methods; ++m) {
      auto& histogram = out.histograms[m];
      for (size_t c = 0; c < core.size(); ++c) {
        const uint32_t v = core[c];
        float d = kInf;
        if (masks[m] && masks[m]->Near(centroids[v])) {
          geom::Neighbor n;
          trees[m]->Nearest(centroids[v], &n);
          d = std::sqrt(n.distance_squared);
          if (!(d < max_distance)) d = kInf;
        }
        const size_t bin = std::upper_bound(options.thresholds.begin(), options.thresholds.end(),
                                            static_cast<double>(d)) -
                           options.thresholds.begin();
        ++histogram[region_of_face(voxels[v].face)][bin];
        if (preview && static_cast<int>(m) == options.preview_method) preview_distances[c] = d;
      }
    }

    // Precision: each method's points of the tile proper against the voxels near some method's
    // points (any voxel within the largest threshold of a point is among them).
    bool any_own = false;
    for (size_t m = 0; m < num_methods; ++m) any_own |= tile_points(m, tile_info.key) != nullptr;
    if (any_own) {
      std::vector<Eigen::Vector3f> candidates;
      std::vector<uint32_t> candidate_voxel;
      for (size_t v = 0; v < voxels.size(); ++v) {
        for (size_t m = 0; m < num_methods; ++m) {
          if (masks[m] && masks[m]->Near(centroids[v])) {
            candidates.push_back(centroids[v]);
            candidate_voxel.push_back(static_cast<uint32_t>(v));
            break;
          }
        }
      }
      const geom::KdTree gt_tree(candidates);
      for (size_t m = 0; m < num_methods; ++m) {
        const std::vector<uint32_t>* own = tile_points(m, tile_info.key);
        if (own == nullptr || candidates.empty()) continue;
        CompletenessDistances& method = result.methods[m];
        for (uint32_t i : *own) {
          geom::Neighbor n;
          gt_tree.Nearest(reconstructions[m][i], &n);
          const float d = std::sqrt(n.distance_squared);
          if (d < max_distance) {
            method.reconstruction_to_gt[i] = d;
            method.reconstruction_region[i] = region_of_face(voxels[candidate_voxel[n.index]].face);
          }
        }
      }
    }
    if (preview) {
      const int64_t f = options.preview_factor;
      std::unordered_set<uint64_t> taken;
      for (size_t c = 0; c < core.size(); ++c) {
        // Cubes on the global grid, so that which voxel represents one does not depend on the
        // tiles.
        const uint64_t key = voxels[core[c]].key;
        const int64_t kx = static_cast<int64_t>(key & (kXyLimit - 1)) + x0;
        const int64_t ky = static_cast<int64_t>(key >> 21 & (kXyLimit - 1)) + y0;
        const int64_t kz = static_cast<int64_t>(key >> 42) + z0;
        const uint64_t cube = static_cast<uint64_t>(FloorDiv(kx, f) - FloorDiv(core_x0, f)) |
                              static_cast<uint64_t>(FloorDiv(ky, f) - FloorDiv(core_y0, f)) << 21 |
                              static_cast<uint64_t>(FloorDiv(kz, f) - FloorDiv(z0, f)) << 42;
        if (!taken.insert(cube).second) continue;
        out.preview.push_back(centroids[core[c]]);
        out.preview_distance.push_back(preview_distances[c]);
      }
    }
  };
  geom::Progress progress("completeness: ground-truth tiles", tiles.size());
  std::atomic<size_t> next_tile{0};
  render::RunThreads(options.threads, [&](int) {
    Scratch scratch;
    for (size_t t = next_tile++; t < tiles.size(); t = next_tile++) {
      score_tile(t, scratch);
      progress.Add();
    }
  });
  progress.Finish();

  for (TileResult& r : tile_results) {
    for (size_t m = 0; m < num_methods; ++m) {
      for (int g = 0; g < kNumRegions; ++g) {
        for (size_t b = 0; b < num_bins; ++b) {
          result.methods[m].gt_histogram[g][b] += r.histograms.empty() ? 0 : r.histograms[m][g][b];
        }
      }
    }
    for (int g = 0; g < kNumRegions; ++g) result.num_ground_truth[g] += r.num_ground_truth[g];
    result.num_samples_streamed += r.num_samples;
    result.preview.insert(result.preview.end(), r.preview.begin(), r.preview.end());
    result.preview_distance.insert(result.preview_distance.end(), r.preview_distance.begin(),
                                   r.preview_distance.end());
  }

  // Points with no ground truth within the margin: the region of the nearest patch.
  if (!face_region.empty() && sampler.NumPatches() > 0) {
    std::vector<Eigen::Vector3f> centers(sampler.NumPatches());
    for (size_t p = 0; p < centers.size(); ++p) centers[p] = sampler.PatchCenter(p);
    std::optional<geom::KdTree> tree;
    for (size_t m = 0; m < num_methods; ++m) {
      CompletenessDistances& method = result.methods[m];
      for (size_t i = 0; i < reconstructions[m].size(); ++i) {
        if (std::isfinite(method.reconstruction_to_gt[i])) continue;
        if (!tree) tree.emplace(centers);
        geom::Neighbor n;
        tree->Nearest(reconstructions[m][i], &n);
        method.reconstruction_region[i] = region_of_face(sampler.PatchFace(n.index));
      }
    }
  }
  return result;
}

PrecisionRecall ScoreAt(const Completeness& completeness, size_t method, size_t threshold,
                        int region) {
  if (method >= completeness.methods.size()) throw Error("", "method", "no such reconstruction");
  if (threshold >= completeness.thresholds.size()) throw Error("", "threshold", "no such index");
  if (region < -1 || region >= kNumRegions) throw Error("", "region", "out of range");
  const CompletenessDistances& m = completeness.methods[method];
  PrecisionRecall score;
  score.tau = completeness.thresholds[threshold];
  size_t close_rec = 0;
  for (size_t i = 0; i < m.reconstruction_to_gt.size(); ++i) {
    if (region >= 0 && m.reconstruction_region[i] != region) continue;
    ++score.num_reconstruction;
    if (m.reconstruction_to_gt[i] < score.tau) ++close_rec;
  }
  uint64_t close_gt = 0;
  for (int g = 0; g < kNumRegions; ++g) {
    if (region >= 0 && g != region) continue;
    score.num_ground_truth += completeness.num_ground_truth[g];
    for (size_t b = 0; b <= threshold; ++b) close_gt += m.gt_histogram[g][b];
  }
  if (score.num_reconstruction > 0) {
    score.precision = static_cast<double>(close_rec) / score.num_reconstruction;
  }
  if (score.num_ground_truth > 0) {
    score.recall = static_cast<double>(close_gt) / score.num_ground_truth;
  }
  const double sum = score.precision + score.recall;
  if (sum > 0.0) score.fscore = 2.0 * score.precision * score.recall / sum;
  return score;
}

std::vector<double> CurveThresholds(double max_tau, int count) {
  if (!(max_tau > 0.0) || !std::isfinite(max_tau)) {
    throw Error("", "max_tau", "must be finite and > 0");
  }
  if (count < 1) throw Error("", "count", "must be >= 1");
  std::vector<double> taus(count);
  for (int i = 0; i < count; ++i) taus[i] = max_tau * (i + 1) / count;
  return taus;
}

}  // namespace scanmerge::pipeline
