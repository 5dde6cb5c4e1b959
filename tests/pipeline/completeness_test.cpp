#include "pipeline/completeness.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "geom/error.h"
#include "geom/mesh.h"
#include "geom/surface_sampler.h"

namespace scanmerge::pipeline {
namespace {

// Axis-aligned squares on z = corner.z, `size` wide, two triangles each (faces 2k and 2k + 1).
geom::Mesh Squares(const std::vector<Eigen::Vector3f>& corners, float size) {
  geom::Mesh mesh;
  for (const Eigen::Vector3f& c : corners) {
    const int v = static_cast<int>(mesh.vertices.size());
    mesh.vertices.push_back(c);
    mesh.vertices.push_back(c + Eigen::Vector3f(size, 0, 0));
    mesh.vertices.push_back(c + Eigen::Vector3f(size, size, 0));
    mesh.vertices.push_back(c + Eigen::Vector3f(0, size, 0));
    mesh.triangles.emplace_back(v, v + 1, v + 2);
    mesh.triangles.emplace_back(v, v + 2, v + 3);
  }
  return mesh;
}

// A small scene with walls and a slope as well as floors: the tiles cut through all of them.
geom::Mesh Scene() {
  geom::Mesh mesh = Squares({{0, 0, 0}, {1.2f, 0.3f, 0.5f}}, 1.0f);
  const int v = static_cast<int>(mesh.vertices.size());
  mesh.vertices.insert(mesh.vertices.end(),
                       {{0, 1, 0}, {1, 1, 0}, {1, 1, 1.5f}, {0, 1, 1.5f}, {2.5f, 0, 0}});
  mesh.triangles.emplace_back(v, v + 1, v + 2);  // a wall at y = 1
  mesh.triangles.emplace_back(v, v + 2, v + 3);
  mesh.triangles.emplace_back(v + 1, v + 4, v + 2);  // a slope
  return mesh;
}

geom::SurfaceSamplerOptions Sampling(double spacing) {
  geom::SurfaceSamplerOptions options;
  options.spacing = spacing;
  options.seed = 3;
  return options;
}

CompletenessOptions Options(std::vector<double> thresholds, double tile_size, int threads) {
  CompletenessOptions options;
  options.voxel_size = 0.02;
  options.thresholds = std::move(thresholds);
  options.tile_size = tile_size;
  options.threads = threads;
  return options;
}

std::vector<Eigen::Vector3f> Sorted(std::vector<Eigen::Vector3f> points) {
  std::sort(points.begin(), points.end(), [](const Eigen::Vector3f& a, const Eigen::Vector3f& b) {
    return std::lexicographical_compare(a.data(), a.data() + 3, b.data(), b.data() + 3);
  });
  return points;
}

TEST(VoxelDownsample, OnePointPerVoxelAtTheMean) {
  const std::vector<Eigen::Vector3f> points = {
      {0.1f, 0.1f, 0.1f}, {0.3f, 0.3f, 0.3f}, {1.5f, 0.2f, 0.2f}, {-0.5f, 0.5f, 0.5f}};
  const std::vector<Eigen::Vector3f> down = VoxelDownsample(points, 1.0);
  ASSERT_EQ(down.size(), 3u);
  EXPECT_TRUE(down[0].isApprox(Eigen::Vector3f(0.2f, 0.2f, 0.2f)));
  EXPECT_TRUE(down[1].isApprox(Eigen::Vector3f(1.5f, 0.2f, 0.2f)));
  // floor(-0.5) = -1: a voxel of its own, not shared with the cell at 0.
  EXPECT_TRUE(down[2].isApprox(Eigen::Vector3f(-0.5f, 0.5f, 0.5f)));
  EXPECT_THROW(VoxelDownsample(points, 0.0), Error);
  EXPECT_THROW(VoxelDownsample(points, std::nan("")), Error);
}

TEST(VoxelDownsample, DenseCloudThinnedToTheGrid) {
  // 1 cm spacing, 2.5 cm voxels: about (100 / 2.5)^2 cells.
  std::vector<Eigen::Vector3f> dense;
  for (int y = 0; y < 100; ++y) {
    for (int x = 0; x < 100; ++x) dense.emplace_back(x * 0.01f, y * 0.01f, 0.0f);
  }
  const std::vector<Eigen::Vector3f> down = VoxelDownsample(dense, 0.025);
  EXPECT_GE(down.size(), 40u * 40u);
  EXPECT_LE(down.size(), 41u * 41u);
}

TEST(Completeness, StreamedGroundTruthIsTheInMemoryVoxelDownsample) {
  const geom::Mesh mesh = Scene();
  const geom::SurfaceSampler sampler(mesh, Sampling(0.01));
  std::vector<Eigen::Vector3f> samples;
  sampler.StreamAll(5000, 1, [&](const geom::SurfaceSamples& chunk) {
    samples.insert(samples.end(), chunk.xyz.begin(), chunk.xyz.end());
  });
  const std::vector<Eigen::Vector3f> expected = Sorted(VoxelDownsample(samples, 0.02));
  const std::vector<std::vector<Eigen::Vector3f>> none(1);
  for (const auto& [tile_size, threads] :
       {std::pair{0.1, 1}, std::pair{0.3, 2}, std::pair{10.0, 2}}) {
    CompletenessOptions options = Options({0.04}, tile_size, threads);
    options.preview_factor = 1;  // every voxel
    const Completeness c = ComputeCompleteness(none, sampler, {}, options);
    EXPECT_EQ(Sorted(c.preview), expected) << "tile " << tile_size;
    EXPECT_EQ(c.num_ground_truth[0], expected.size());
    EXPECT_EQ(c.num_ground_truth[1], 0u);
    EXPECT_GE(c.num_samples_streamed, sampler.NumSamples());
    for (float d : c.preview_distance) EXPECT_TRUE(std::isinf(d));
  }
  // A coarser preview: one voxel per 3 x 3 x 3 cube, the same ones at any tiling.
  CompletenessOptions coarse = Options({0.04}, 0.1, 1);
  coarse.preview_factor = 3;
  const std::vector<Eigen::Vector3f> a =
      Sorted(ComputeCompleteness(none, sampler, {}, coarse).preview);
  coarse.tile_size = 2.0;
  EXPECT_EQ(Sorted(ComputeCompleteness(none, sampler, {}, coarse).preview), a);
  EXPECT_LT(a.size(), expected.size() / 4);
  EXPECT_GT(a.size(), expected.size() / 27);
}

TEST(Completeness, KnownPrecisionRecallAndFscore) {
  // Square A (outdoor) at the origin, square B (indoor) 2 m along x, both 1 m. The reconstruction
  // is one point at the centre of every 2 cm voxel of A (2500; every GT voxel of A lies within
  // 1.5 cm of one) and 500 outliers 1 m above B (beyond every threshold). So recall is A's share
  // of the GT voxels, precision 2500 / 3000; outdoor both 1, indoor both 0.
  const geom::Mesh mesh = Squares({{0, 0, 0}, {2, 0, 0}}, 1.0f);
  const geom::SurfaceSampler sampler(mesh, Sampling(0.01));
  const std::vector<uint8_t> region = {0, 0, 1, 1};
  std::vector<std::vector<Eigen::Vector3f>> rec(1);
  for (int j = 0; j < 50; ++j) {
    for (int i = 0; i < 50; ++i) rec[0].emplace_back(0.01f + 0.02f * i, 0.01f + 0.02f * j, 0.0f);
  }
  for (int j = 0; j < 20; ++j) {
    for (int i = 0; i < 25; ++i) rec[0].emplace_back(2.01f + 0.04f * i, 0.01f + 0.05f * j, 1.0f);
  }
  rec[0] = VoxelDownsample(rec[0], 0.02);
  ASSERT_EQ(rec[0].size(), 3000u);
  CompletenessOptions options = Options({0.04, 0.16}, 0.5, 2);
  options.preview_factor = 1;
  const Completeness c = ComputeCompleteness(rec, sampler, region, options);
  size_t in_a = 0;
  for (const Eigen::Vector3f& p : c.preview) in_a += p.x() < 1.5f;
  const size_t in_b = c.preview.size() - in_a;
  EXPECT_EQ(c.num_ground_truth[0], in_a);
  EXPECT_EQ(c.num_ground_truth[1], in_b);
  // ~4 samples per voxel: some 2% of the 2500 voxels of each square are empty.
  EXPECT_GT(in_a, 2400u);
  EXPECT_GT(in_b, 2400u);

  const PrecisionRecall all = ScoreAt(c, 0, 0);
  EXPECT_DOUBLE_EQ(all.tau, 0.04);
  EXPECT_DOUBLE_EQ(all.recall, static_cast<double>(in_a) / (in_a + in_b));
  EXPECT_DOUBLE_EQ(all.precision, 2500.0 / 3000.0);
  EXPECT_DOUBLE_EQ(all.fscore, 2 * all.precision * all.recall / (all.precision + all.recall));
  EXPECT_EQ(all.num_reconstruction, 3000u);
  const PrecisionRecall outdoor = ScoreAt(c, 0, 0, 0);
  EXPECT_DOUBLE_EQ(outdoor.precision, 1.0);
  EXPECT_DOUBLE_EQ(outdoor.recall, 1.0);
  EXPECT_EQ(outdoor.num_reconstruction, 2500u);
  const PrecisionRecall indoor = ScoreAt(c, 0, 0, 1);
  EXPECT_EQ(indoor.precision, 0.0);
  EXPECT_EQ(indoor.recall, 0.0);
  EXPECT_EQ(indoor.fscore, 0.0);
  EXPECT_EQ(indoor.num_reconstruction, 500u);  // by the nearest patch: B's
  EXPECT_EQ(indoor.num_ground_truth, in_b);
  // The outliers are 1 m off: not resolved even at the largest threshold.
  for (size_t i = 2500; i < 3000; ++i)
    EXPECT_TRUE(std::isinf(c.methods[0].reconstruction_to_gt[i]));
}

// With a mask the ground truth is the part kept: here square A alone (the pieces of its two
// faces), so the same reconstruction recalls all of it.
TEST(Completeness, MaskKeepsPartOfTheSurface) {
  const geom::Mesh mesh = Squares({{0, 0, 0}, {2, 0, 0}}, 1.0f);
  const geom::SurfaceSampler sampler(mesh, Sampling(0.01));
  std::vector<std::vector<Eigen::Vector3f>> rec(1);
  for (int j = 0; j < 50; ++j) {
    for (int i = 0; i < 50; ++i) rec[0].emplace_back(0.01f + 0.02f * i, 0.01f + 0.02f * j, 0.0f);
  }
  const CompletenessOptions options = Options({0.04}, 0.5, 2);
  const Completeness whole = ComputeCompleteness(rec, sampler, {}, options);
  const SurfacePieces pieces(mesh, 0.3);
  SurfaceMask mask{&pieces, std::vector<uint8_t>(pieces.size(), 0)};
  for (size_t k = 0; k < pieces.size(); ++k) mask.kept[k] = pieces.face(k) < 2;
  EXPECT_NEAR(mask.KeptArea(), 1.0, 1e-9);
  const Completeness kept = ComputeCompleteness(rec, sampler, {}, options, &mask);
  EXPECT_NEAR(double(kept.num_ground_truth[0]) / whole.num_ground_truth[0], 0.5, 0.01);
  EXPECT_DOUBLE_EQ(ScoreAt(kept, 0, 0).recall, 1.0);
  EXPECT_NEAR(ScoreAt(whole, 0, 0).recall, 0.5, 0.01);
  EXPECT_DOUBLE_EQ(ScoreAt(kept, 0, 0).precision, 1.0);
  mask.kept.pop_back();
  EXPECT_THROW(ComputeCompleteness(rec, sampler, {}, options, &mask), Error);
}

TEST(Completeness, ShiftedCopyIsFoundAtTheShift) {
  // The ground truth's own voxels lifted 8 cm: every distance is 8 cm both ways, so nothing is
  // found at τ = 4 cm and everything at 10 cm.
  const geom::Mesh mesh = Squares({{0, 0, 0}}, 0.8f);
  const geom::SurfaceSampler sampler(mesh, Sampling(0.01));
  CompletenessOptions options = Options({0.04, 0.1}, 0.3, 2);
  options.preview_factor = 1;
  std::vector<std::vector<Eigen::Vector3f>> rec(1);
  rec[0] = ComputeCompleteness(rec, sampler, {}, options).preview;
  for (Eigen::Vector3f& p : rec[0]) p.z() += 0.08f;
  rec[0] = VoxelDownsample(rec[0], 0.02);
  const Completeness c = ComputeCompleteness(rec, sampler, {}, options);
  const PrecisionRecall at4 = ScoreAt(c, 0, 0), at10 = ScoreAt(c, 0, 1);
  EXPECT_EQ(at4.precision, 0.0);
  EXPECT_EQ(at4.recall, 0.0);
  EXPECT_DOUBLE_EQ(at10.precision, 1.0);
  EXPECT_DOUBLE_EQ(at10.recall, 1.0);
  EXPECT_EQ(at10.num_reconstruction, at10.num_ground_truth);
  for (float d : c.methods[0].reconstruction_to_gt) EXPECT_NEAR(d, 0.08f, 1e-6f);
  for (float d : c.preview_distance) EXPECT_NEAR(d, 0.08f, 1e-6f);
}

TEST(Completeness, EmptyReconstructionScoresZero) {
  const geom::Mesh mesh = Squares({{0, 0, 0}}, 0.5f);
  const geom::SurfaceSampler sampler(mesh, Sampling(0.01));
  const std::vector<std::vector<Eigen::Vector3f>> rec(1);
  const Completeness c = ComputeCompleteness(rec, sampler, {}, Options({0.04}, 1.0, 1));
  const PrecisionRecall s = ScoreAt(c, 0, 0);
  EXPECT_EQ(s.precision, 0.0);
  EXPECT_EQ(s.recall, 0.0);
  EXPECT_EQ(s.fscore, 0.0);
  EXPECT_GT(s.num_ground_truth, 500u);
}

TEST(Completeness, SameResultAtAnyThreadCountAndTileSize) {
  // Two noisy reconstructions of parts of the scene, scored over a curve of thresholds.
  const geom::Mesh mesh = Scene();
  const geom::SurfaceSampler sampler(mesh, Sampling(0.01));
  std::vector<uint8_t> region(mesh.NumFaces());
  for (size_t f = 0; f < region.size(); ++f) region[f] = f % 3 == 0;
  std::vector<std::vector<Eigen::Vector3f>> rec(2);
  geom::SurfaceSamples samples;
  for (size_t p = 0; p < sampler.NumPatches(); p += 2) sampler.SamplePatch(p, &samples);
  for (size_t k = 0; k < samples.size(); ++k) {
    const float noise = 0.002f * static_cast<float>(k % 41);
    rec[k % 2].push_back(samples.xyz[k] + Eigen::Vector3f(0, 0, noise));
  }
  rec[1].emplace_back(5.0f, 5.0f, 5.0f);  // far from everything
  for (auto& r : rec) r = VoxelDownsample(r, 0.02);
  const std::vector<double> taus = CurveThresholds(0.16, 8);
  ASSERT_EQ(taus.size(), 8u);
  EXPECT_DOUBLE_EQ(taus.front(), 0.02);
  EXPECT_DOUBLE_EQ(taus.back(), 0.16);
  const Completeness a = ComputeCompleteness(rec, sampler, region, Options(taus, 0.2, 1));
  for (const auto& [tile_size, threads] : {std::pair{0.5, 2}, std::pair{10.0, 2}}) {
    const Completeness b =
        ComputeCompleteness(rec, sampler, region, Options(taus, tile_size, threads));
    EXPECT_EQ(a.num_ground_truth, b.num_ground_truth);
    for (size_t m = 0; m < rec.size(); ++m) {
      EXPECT_EQ(a.methods[m].reconstruction_to_gt, b.methods[m].reconstruction_to_gt);
      EXPECT_EQ(a.methods[m].reconstruction_region, b.methods[m].reconstruction_region);
      EXPECT_EQ(a.methods[m].gt_histogram, b.methods[m].gt_histogram);
    }
  }
  // The curve rises with τ and the scores are partial: half the patches, noise up to 8 cm.
  for (int region_index : {-1, 0, 1}) {
    for (size_t k = 1; k < taus.size(); ++k) {
      EXPECT_GE(ScoreAt(a, 0, k, region_index).precision,
                ScoreAt(a, 0, k - 1, region_index).precision);
      EXPECT_GE(ScoreAt(a, 0, k, region_index).recall, ScoreAt(a, 0, k - 1, region_index).recall);
    }
  }
  const PrecisionRecall s = ScoreAt(a, 0, 0);
  EXPECT_GT(s.precision, 0.1);
  EXPECT_LT(s.precision, 1.0);
  EXPECT_GT(s.recall, 0.1);
  EXPECT_LT(s.recall, 0.9);
  EXPECT_DOUBLE_EQ(ScoreAt(a, 0, 7).precision, 1.0);
  EXPECT_LT(ScoreAt(a, 1, 7).precision, 1.0);  // the far point
}

TEST(Completeness, BadInputsAreErrors) {
  const geom::Mesh mesh = Squares({{0, 0, 0}}, 0.5f);
  const geom::SurfaceSampler sampler(mesh, Sampling(0.01));
  const std::vector<std::vector<Eigen::Vector3f>> rec(1);
  EXPECT_THROW(ComputeCompleteness(rec, sampler, {}, Options({}, 1.0, 1)), Error);
  EXPECT_THROW(ComputeCompleteness(rec, sampler, {}, Options({0.04, 0.02}, 1.0, 1)), Error);
  EXPECT_THROW(ComputeCompleteness(rec, sampler, {}, Options({0.04}, 0.0, 1)), Error);
  EXPECT_THROW(ComputeCompleteness(rec, sampler, {}, Options({0.04}, 1.0, 0)), Error);
  const std::vector<uint8_t> short_regions = {0};
  EXPECT_THROW(ComputeCompleteness(rec, sampler, short_regions, Options({0.04}, 1.0, 1)), Error);
  const std::vector<uint8_t> bad_region = {0, 2};
  EXPECT_THROW(ComputeCompleteness(rec, sampler, bad_region, Options({0.04}, 1.0, 1)), Error);
  CompletenessOptions preview = Options({0.04}, 1.0, 1);
  preview.preview_factor = 1;
  preview.preview_method = 1;
  EXPECT_THROW(ComputeCompleteness(rec, sampler, {}, preview), Error);
  const Completeness c = ComputeCompleteness(rec, sampler, {}, Options({0.04}, 1.0, 1));
  EXPECT_THROW(ScoreAt(c, 1, 0), Error);
  EXPECT_THROW(ScoreAt(c, 0, 1), Error);
  EXPECT_THROW(ScoreAt(c, 0, 0, 2), Error);
  EXPECT_THROW(CurveThresholds(0.0, 4), Error);
  EXPECT_THROW(CurveThresholds(0.1, 0), Error);
}

}  // namespace
}  // namespace scanmerge::pipeline
