// The native CPU splatter: the rasterization rule of splat.h, multi-threaded, without locks or
// atomics per point, and streaming: the z-buffer lives in the output images themselves and the
// points of a chunk are needed only during its Add.
//
// How. Each Add works through its points in sub-chunks of up to 16M points, ended early once their
// entries or runs (below) pass a budget, in three steps:
//  1. Binning, blocks of points taken by the threads as they come: per block of 64 consecutive
//     points, views whose frustum misses the block's bounding box are skipped (points in scan order
//     are close together, so a block lands in one or two views, not all six faces); the others get
//     the block projected (vectorized, with AVX-512 and AVX2 clones on x86-64). Every landing point
//     appends an 8-byte entry (z, pixel in its tile) to the thread's list, and each maximal range
//     of consecutive points that land in the same 128 x 128 pixel tile a 16-byte run (tile, its
//     points [first, end), first entry): the run gives the entries their point indices and colours.
//  2. The runs of all threads are counting-sorted by tile.
//  3. Resolving, the tiles taken by the threads as they come: a thread owns whole tiles, so it
//     applies the depth test to a tile's entries in a buffer that stays in L2, taking colours from
//     the points' own array, then streams the tile's rows to the images (non-temporal stores: they
//     are not read again soon). A tile an earlier sub-chunk or Add already wrote is read back
//     first.
// Finish writes the sentinels into the tiles no point reached. The z test keeps the smallest
// (z, index) pair, which no order of arrival changes, so the images are the same at any thread
// count and for any chunking.
//
// Two other ways took longer (bench_splat, 20M points, 2 threads, paired runs): runs alone, with
// resolving projecting their points again, a sixth longer; the first version, 12-byte entries that
// carried point offset and colour, 64 x 16 tiles and 16-byte stores, a fifth to a third longer.
//
// Memory beyond the images: per sub-chunk 8 bytes per entry and 32 per run (binned and sorted),
// whatever the scan's size, so at most about 130 MB, and a tile's buffers per thread: points land
// about once each, and make a run per 43 to 52 points in scan order (bench_splat's columns and
// rings), at worst one per point and view it lands in. Sub-chunks of 4M points, as the first
// version had, took a twentieth longer than larger ones (more tiles are read back); a budget of 32M
// entries instead of 8M gained a few hundredths at most, for 200 MB more. The image buffers of the
// previous frame are reused when the sizes fit; new ones are allocated with transparent huge pages
// advised (Linux), since first touching a gigabyte page by page costs more than splatting into it.
#pragma once

#include <memory>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "geom/point_cloud.h"
#include "render/splat.h"

namespace scanmerge::render {

class CpuSplatter : public Splatter {
 public:
  // Throws std::invalid_argument for options that fail Check().
  explicit CpuSplatter(const SplatOptions& options = {});
  ~CpuSplatter() override;
  CpuSplatter(const CpuSplatter&) = delete;
  CpuSplatter& operator=(const CpuSplatter&) = delete;

  // Also throws std::invalid_argument when the views hold more than 2^32 - 2 tiles of 128 x 128.
  void Begin(std::span<const SplatView> views, std::vector<SplatOutput>* outputs) override;
  void Add(std::span<const Eigen::Vector3f> points_in_scan, std::span<const geom::Rgb8> colors,
           int64_t first_index) override;
  SplatSummary Finish() override;

  // The threads it runs on: options.threads, or every hardware thread for 0.
  int threads() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace scanmerge::render
