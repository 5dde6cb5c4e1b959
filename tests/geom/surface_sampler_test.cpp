#include "geom/surface_sampler.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "geom/error.h"

namespace scanmerge::geom {
namespace {

// The six faces of an axis-aligned box [0, sx] x [0, sy] x [0, sz], two triangles each, outward.
Mesh Box(float sx, float sy, float sz) {
  Mesh mesh;
  for (int i = 0; i < 8; ++i) {
    mesh.vertices.emplace_back((i & 1) ? sx : 0.0f, (i & 2) ? sy : 0.0f, (i & 4) ? sz : 0.0f);
  }
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                           {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : quads) {
    mesh.triangles.emplace_back(q[0], q[1], q[2]);
    mesh.triangles.emplace_back(q[0], q[2], q[3]);
  }
  return mesh;
}

SurfaceSamplerOptions Options(double spacing, uint64_t seed = 7) {
  SurfaceSamplerOptions options;
  options.spacing = spacing;
  options.seed = seed;
  return options;
}

SurfaceSamples All(const SurfaceSampler& sampler, size_t chunk, int threads,
                   std::vector<size_t>* chunk_sizes = nullptr) {
  SurfaceSamples all;
  sampler.StreamAll(chunk, threads, [&](const SurfaceSamples& c) {
    if (chunk_sizes != nullptr) chunk_sizes->push_back(c.size());
    all.xyz.insert(all.xyz.end(), c.xyz.begin(), c.xyz.end());
    all.face.insert(all.face.end(), c.face.begin(), c.face.end());
    all.barycentric.insert(all.barycentric.end(), c.barycentric.begin(), c.barycentric.end());
  });
  return all;
}

TEST(SurfaceSampler, DensityPerSquareMetre) {
  // A 2 x 1.5 x 1 box: 13 m^2 at 1 cm spacing, 10^4 samples per m^2, 130000 expected. Each patch
  // rounds its expected count up or down at random, so the total is within a few hundred.
  const Mesh mesh = Box(2.0f, 1.5f, 1.0f);
  const SurfaceSampler sampler(mesh, Options(0.01));
  EXPECT_NEAR(static_cast<double>(sampler.NumSamples()), 130000.0, 600.0);
  const SurfaceSamples all = All(sampler, 10000, 2);
  ASSERT_EQ(all.size(), sampler.NumSamples());
  // Per face and in the left half of the floor (x < 1: 1.5 m^2): binomial counts, 5 sigma.
  std::vector<double> per_face(6, 0.0);
  double floor_left = 0.0;
  for (size_t k = 0; k < all.size(); ++k) {
    per_face[all.face[k] / 2] += 1.0;
    if (all.face[k] / 2 == 0 && all.xyz[k].x() < 1.0f) floor_left += 1.0;
  }
  const double areas[6] = {3.0, 3.0, 2.0, 2.0, 1.5, 1.5};
  for (int f = 0; f < 6; ++f) {
    const double expected = areas[f] * 1e4;
    EXPECT_NEAR(per_face[f], expected, 5 * std::sqrt(expected)) << "face " << f;
  }
  EXPECT_NEAR(floor_left, 15000.0, 5 * std::sqrt(15000.0 * 0.5));
}

TEST(SurfaceSampler, SamplesLieOnTheirFaceUniformly) {
  // One right triangle of 1 m legs, 0.5 m^2, larger than a patch: the samples' mean is its
  // centroid (1/3, 1/3) within 5 standard errors (sigma of x on the triangle: 1/sqrt(18)).
  Mesh mesh;
  mesh.vertices = {{0, 0, 2}, {1, 0, 2}, {0, 1, 2}};
  mesh.triangles = {{0, 1, 2}};
  const SurfaceSampler sampler(mesh, Options(0.005));
  EXPECT_GT(sampler.NumPatches(), 1u);
  const SurfaceSamples all = All(sampler, 5000, 1);
  ASSERT_NEAR(static_cast<double>(all.size()), 20000.0, 200.0);
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (size_t k = 0; k < all.size(); ++k) {
    const Eigen::Vector3f& p = all.xyz[k];
    EXPECT_EQ(p.z(), 2.0f);
    EXPECT_GE(p.x(), 0.0f);
    EXPECT_GE(p.y(), 0.0f);
    EXPECT_LE(p.x() + p.y(), 1.0f + 1e-6f);
    // The barycentric coordinates give the point back.
    EXPECT_NEAR(all.barycentric[k].x(), p.x(), 1e-6);
    EXPECT_NEAR(all.barycentric[k].y(), p.y(), 1e-6);
    mean += p.cast<double>();
  }
  mean /= static_cast<double>(all.size());
  const double error = 5.0 / std::sqrt(18.0 * all.size());
  EXPECT_NEAR(mean.x(), 1.0 / 3.0, error);
  EXPECT_NEAR(mean.y(), 1.0 / 3.0, error);
}

TEST(SurfaceSampler, StreamIsTheSameAtAnyThreadCountAndChunkSize) {
  const Mesh mesh = Box(1.0f, 0.7f, 0.4f);
  const SurfaceSampler sampler(mesh, Options(0.01));
  std::vector<size_t> chunks1, chunks2;
  const SurfaceSamples one = All(sampler, 3000, 1, &chunks1);
  const SurfaceSamples two = All(sampler, 3000, 2, &chunks2);
  EXPECT_EQ(chunks1, chunks2);
  EXPECT_GT(chunks1.size(), 3u);
  EXPECT_EQ(one.xyz, two.xyz);
  EXPECT_EQ(one.face, two.face);
  const SurfaceSamples other = All(sampler, 777, 2);
  EXPECT_EQ(one.xyz, other.xyz);
  EXPECT_EQ(one.barycentric, other.barycentric);
  // A patch alone gives its slice of the stream.
  size_t offset = 0;
  for (size_t p = 0; p < 5; ++p) offset += sampler.PatchSamples(p);
  SurfaceSamples patch;
  sampler.SamplePatch(5, &patch);
  ASSERT_EQ(patch.size(), sampler.PatchSamples(5));
  for (size_t k = 0; k < patch.size(); ++k) EXPECT_EQ(patch.xyz[k], one.xyz[offset + k]);
  // Another seed, other samples.
  const SurfaceSampler reseeded(mesh, Options(0.01, 8));
  const SurfaceSamples moved = All(reseeded, 3000, 1);
  EXPECT_NE(moved.xyz, one.xyz);
}

TEST(SurfaceSampler, PatchesCoverTheFaceAndBoundTheirSamples) {
  Mesh mesh;
  mesh.vertices = {{0, 0, 0}, {3, 0, 0}, {0, 2, 1}};
  mesh.triangles = {{0, 1, 2}};
  const SurfaceSampler sampler(mesh, Options(0.02));
  // Longest edge sqrt(9 + 5) = 3.74 m: n = 15 per edge, 225 patches.
  EXPECT_EQ(sampler.NumPatches(), 225u);
  for (size_t p = 0; p < sampler.NumPatches(); ++p) {
    SurfaceSamples s;
    sampler.SamplePatch(p, &s);
    Eigen::AlignedBox3f box = sampler.PatchBounds(p);
    box.extend(box.min() - Eigen::Vector3f::Constant(1e-5f));
    box.extend(box.max() + Eigen::Vector3f::Constant(1e-5f));
    for (const Eigen::Vector3f& x : s.xyz) ASSERT_TRUE(box.contains(x)) << "patch " << p;
    EXPECT_TRUE(box.contains(sampler.PatchCenter(p)));
  }
}

TEST(SurfaceSampler, BadOptionsAndDegenerateFaces) {
  const Mesh mesh = Box(1, 1, 1);
  EXPECT_THROW(SurfaceSampler(mesh, Options(0.0)), Error);
  EXPECT_THROW(SurfaceSampler(mesh, Options(std::nan(""))), Error);
  SurfaceSamplerOptions bad = Options(0.01);
  bad.patch_size = -1;
  EXPECT_THROW(SurfaceSampler(mesh, bad), Error);
  Mesh broken = mesh;
  broken.triangles.emplace_back(0, 1, 99);
  EXPECT_THROW(SurfaceSampler(broken, Options(0.01)), Error);
  const SurfaceSampler sampler(mesh, Options(0.01));
  const uint32_t out_of_range[] = {static_cast<uint32_t>(sampler.NumPatches())};
  EXPECT_THROW(sampler.Stream(out_of_range, 100, 1, [](const SurfaceSamples&) {}), Error);
  // A zero-area face has nothing to sample.
  Mesh flat;
  flat.vertices = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}};
  flat.triangles = {{0, 1, 2}};
  EXPECT_EQ(SurfaceSampler(flat, Options(0.01)).NumSamples(), 0u);
}

}  // namespace
}  // namespace scanmerge::geom
