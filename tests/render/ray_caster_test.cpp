#include "render/ray_caster.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <span>
#include <stdexcept>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "geom/camera.h"
#include "geom/mesh.h"
#include "geom/rigid3.h"
#include "render/camera_rays.h"

namespace scanmerge::render {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr double kPi = std::numbers::pi;

// A UV sphere: poles on the z axis, `stacks` bands of `slices` faces, counter-clockwise seen from
// outside. Every vertex lies on the sphere, so the mesh is inscribed in it.
geom::Mesh UvSphere(int slices, int stacks, float radius = 1.0f,
                    const Eigen::Vector3f& centre = Eigen::Vector3f::Zero()) {
  geom::Mesh mesh;
  mesh.vertices.push_back(centre + Eigen::Vector3f(0, 0, radius));
  for (int i = 1; i < stacks; ++i) {
    const double theta = kPi * i / stacks;
    for (int j = 0; j < slices; ++j) {
      const double phi = 2.0 * kPi * j / slices;
      mesh.vertices.push_back(centre + radius * Eigen::Vector3d(std::sin(theta) * std::cos(phi),
                                                                std::sin(theta) * std::sin(phi),
                                                                std::cos(theta))
                                                    .cast<float>());
    }
  }
  mesh.vertices.push_back(centre + Eigen::Vector3f(0, 0, -radius));
  const int south = static_cast<int>(mesh.vertices.size()) - 1;
  auto ring = [&](int i, int j) { return 1 + (i - 1) * slices + (j % slices); };
  for (int j = 0; j < slices; ++j) {
    mesh.triangles.emplace_back(0, ring(1, j), ring(1, j + 1));
    for (int i = 1; i + 1 < stacks; ++i) {
      mesh.triangles.emplace_back(ring(i, j), ring(i + 1, j), ring(i + 1, j + 1));
      mesh.triangles.emplace_back(ring(i, j), ring(i + 1, j + 1), ring(i, j + 1));
    }
    mesh.triangles.emplace_back(ring(stacks - 1, j), south, ring(stacks - 1, j + 1));
  }
  return mesh;
}

// The tessellation error bound of a mesh inscribed in a sphere around `centre`: the smallest
// distance from the centre to a face's plane. The mesh is convex, so it holds the ball of this
// radius, and a ray from the centre hits it between this distance and the sphere's radius.
double InscribedRadius(const geom::Mesh& mesh, const Eigen::Vector3d& centre) {
  double radius = std::numeric_limits<double>::infinity();
  for (size_t f = 0; f < mesh.NumFaces(); ++f) {
    const Eigen::Vector3d a = mesh.vertices[mesh.triangles[f][0]].cast<double>();
    radius = std::min(radius, std::abs(mesh.FaceNormal(f).dot(a - centre)));
  }
  return radius;
}

// Two triangles spanning [x0, x1] x [y0, y1] at height z, normal +z.
geom::Mesh Quad(float x0, float x1, float y0, float y1, float z) {
  geom::Mesh mesh;
  mesh.vertices = {{x0, y0, z}, {x1, y0, z}, {x1, y1, z}, {x0, y1, z}};
  mesh.triangles = {{0, 1, 2}, {0, 2, 3}};
  return mesh;
}

// The ray parameter where the ray meets the plane of face f, in double precision.
double PlaneT(const geom::Mesh& mesh, uint32_t f, const Ray& ray) {
  const Eigen::Vector3d n = mesh.FaceNormal(f);
  const Eigen::Vector3d a = mesh.vertices[mesh.triangles[f][0]].cast<double>();
  return n.dot(a - ray.origin.cast<double>()) / n.dot(ray.direction.cast<double>());
}

std::vector<Ray> RandomRays(int n, const Eigen::Vector3f& lo, const Eigen::Vector3f& hi,
                            uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  std::normal_distribution<float> gauss;
  std::vector<Ray> rays(n);
  for (Ray& ray : rays) {
    for (int k = 0; k < 3; ++k) ray.origin[k] = lo[k] + (hi[k] - lo[k]) * unit(rng);
    ray.direction = Eigen::Vector3f(gauss(rng), gauss(rng), gauss(rng)).normalized();
  }
  return rays;
}

// Three spheres of different sizes, one geometry each.
std::vector<geom::Mesh> SphereField() {
  return {UvSphere(48, 24, 1.0f, {0, 0, 0}), UvSphere(32, 16, 0.5f, {2.5f, 0, 0}),
          UvSphere(40, 20, 1.5f, {0, 3.5f, 0.5f})};
}

TEST(RayCaster, PlaneGivesExactDepthEverywhere) {
  const geom::Camera camera = geom::Camera::Pinhole(1, 64, 48, 50.0, 52.0, 31.0, 25.0);
  const geom::Rigid3 cam_from_world(
      Eigen::Quaterniond(Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 3).normalized())),
      Eigen::Vector3d(0.3, -1.2, 2.0));
  // The plane z = 3.7 of the camera frame, moved into the world.
  constexpr double kDepth = 3.7;
  geom::Mesh plane = Quad(-10, 10, -10, 10, static_cast<float>(kDepth));
  const geom::Rigid3 world_from_cam = cam_from_world.Inverse();
  for (Eigen::Vector3f& v : plane.vertices) v = (world_from_cam * v.cast<double>()).cast<float>();
  const RayCaster caster(std::span(&plane, 1));

  const CameraImages images = CastCamera(caster, camera, cam_from_world);
  ASSERT_EQ(images.depth.width, 64);
  ASSERT_EQ(images.depth.height, 48);
  const Image<Eigen::Vector3f> directions = CameraRayDirections(camera);
  for (int y = 0; y < 48; ++y) {
    for (int x = 0; x < 64; ++x) {
      ASSERT_NEAR(images.depth(x, y), kDepth, 2e-6 * kDepth) << x << " " << y;
      ASSERT_NEAR(images.distance(x, y), kDepth / directions(x, y).z(), 2e-6 * kDepth);
      ASSERT_EQ(images.geometry_id(x, y), 0);
      ASSERT_TRUE(images.face_id(x, y) == 0 || images.face_id(x, y) == 1);
    }
  }
}

TEST(CameraRays, PinholeFastPathAgreesWithRayFromImg) {
  const geom::Camera pinhole = geom::Camera::Pinhole(1, 40, 30, 35.0, 33.0, 19.0, 16.0);
  const Image<Eigen::Vector3f> fast = CameraRayDirections(pinhole);
  ASSERT_EQ(fast.width, 40);
  ASSERT_EQ(fast.height, 30);
  // The same square camera as SIMPLE_PINHOLE (closed form) and as RADIAL with k1 = k2 = 0
  // (iterative).
  geom::Camera simple = pinhole;
  simple.model = geom::CameraModel::kSimplePinhole;
  simple.params = {35.0, 19.0, 16.0};
  geom::Camera radial = pinhole;
  radial.model = geom::CameraModel::kRadial;
  radial.params = {35.0, 19.0, 16.0, 0.0, 0.0};
  const Image<Eigen::Vector3f> closed = CameraRayDirections(simple);
  const Image<Eigen::Vector3f> iterated = CameraRayDirections(radial);
  for (int y = 0; y < 30; ++y) {
    for (int x = 0; x < 40; ++x) {
      const Eigen::Vector3d expected = pinhole.RayFromImg(Eigen::Vector2d(x + 0.5, y + 0.5));
      ASSERT_LT((fast(x, y).cast<double>() - expected).norm(), 1e-7);
      ASSERT_LT((closed(x, y) - iterated(x, y)).norm(), 1e-7);
      ASSERT_NEAR(fast(x, y).norm(), 1.0f, 1e-6f);
    }
  }
  // The top-left pixel's centre is (0.5, 0.5).
  const Eigen::Vector3d corner((0.5 - 19.0) / 35.0, (0.5 - 16.0) / 33.0, 1.0);
  EXPECT_LT((fast(0, 0).cast<double>() - corner.normalized()).norm(), 1e-7);
}

TEST(CameraRays, DistortedCameraSeesPlaneAtItsDepthAndReprojects) {
  geom::Camera camera;
  camera.model = geom::CameraModel::kOpenCV;
  camera.width = 48;
  camera.height = 32;
  camera.params = {40.0, 41.0, 24.5, 15.5, -0.12, 0.02, 0.002, -0.001};
  constexpr double kDepth = 2.5;
  const geom::Mesh plane = Quad(-10, 10, -10, 10, static_cast<float>(kDepth));
  const RayCaster caster(std::span(&plane, 1));
  const geom::Rigid3 identity;
  const CameraImages images = CastCamera(caster, camera, identity);
  const Image<Eigen::Vector3f> directions = CameraRayDirections(camera);
  for (int y = 0; y < 32; ++y) {
    for (int x = 0; x < 48; ++x) {
      ASSERT_NEAR(images.depth(x, y), kDepth, 2e-6 * kDepth);
      const Eigen::Vector3d point = (images.distance(x, y) * directions(x, y)).cast<double>();
      const Eigen::Vector2d pixel = camera.ImgFromCam(point);
      ASSERT_LT((pixel - Eigen::Vector2d(x + 0.5, y + 0.5)).norm(), 1e-3) << x << " " << y;
    }
  }
  // Barrel distortion: the corner ray leans further out than the pinhole ray of the same pixel.
  const Eigen::Vector3d pinhole((0.5 - 24.5) / 40.0, (0.5 - 15.5) / 41.0, 1.0);
  EXPECT_GT(std::abs(directions(0, 0).x() / directions(0, 0).z()), std::abs(pinhole.x()));
}

TEST(RayCaster, UnitSphereFromInsideHitsWithinTessellationBound) {
  const geom::Mesh sphere = UvSphere(64, 32);
  const double inscribed = InscribedRadius(sphere, Eigen::Vector3d::Zero());
  ASSERT_GT(inscribed, 0.99);
  ASSERT_LT(inscribed, 0.999);  // the bound is not trivially 1
  const RayCaster caster(std::span(&sphere, 1));
  const SphereCast cast = CastSphere(caster, Eigen::Vector3f::Zero(), 1000);
  ASSERT_EQ(cast.hits.size(), cast.directions.size());
  for (size_t i = 0; i < cast.hits.size(); ++i) {
    const Hit& hit = cast.hits[i];
    ASSERT_TRUE(hit.valid()) << i;
    EXPECT_GE(hit.t, inscribed - 1e-6);
    EXPECT_LE(hit.t, 1.0 + 1e-6);
    Ray ray;
    ray.direction = cast.directions[i];
    EXPECT_NEAR(hit.t, PlaneT(sphere, hit.prim_id, ray), 2e-6);
    // From inside, the outward normal points along the ray.
    EXPECT_GT(hit.normal.dot(ray.direction), 0.0f);
  }
  // The same from a camera at the centre looking sideways.
  const geom::Camera camera = geom::Camera::Pinhole(1, 32, 32, 16.0, 16.0, 16.0, 16.0);
  const geom::Rigid3 cam_from_world(
      Eigen::Quaterniond(Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitX())),
      Eigen::Vector3d::Zero());
  const CameraImages images = CastCamera(caster, camera, cam_from_world);
  for (float distance : images.distance.pixels) {
    EXPECT_GE(distance, inscribed - 1e-6);
    EXPECT_LE(distance, 1.0 + 1e-6);
  }
}

TEST(RayCaster, UnitSphereFromOutside) {
  const geom::Mesh sphere = UvSphere(64, 32);
  const double inscribed = InscribedRadius(sphere, Eigen::Vector3d::Zero());
  const RayCaster caster(std::span(&sphere, 1));
  // The camera at (0, 0, -4) looks along +z at the south pole, a vertex: the centre pixel's ray
  // meets the sphere exactly there, where six faces meet, and must hit one of them.
  constexpr double kDistance = 4.0;
  const geom::Rigid3 cam_from_world(Eigen::Quaterniond::Identity(),
                                    Eigen::Vector3d(0, 0, kDistance));
  const geom::Camera camera = geom::Camera::Pinhole(1, 101, 101, 60.0, 60.0, 50.5, 50.5);
  const CameraImages images = CastCamera(caster, camera, cam_from_world);
  EXPECT_NEAR(images.depth(50, 50), kDistance - 1.0, 1e-6);
  const Image<Hit> hits = CastCameraHits(caster, CameraRayDirections(camera), cam_from_world);
  const std::vector<Ray> rays = CameraRays(CameraRayDirections(camera), cam_from_world);
  int num_hits = 0, num_misses = 0;
  for (int y = 0; y < 101; ++y) {
    for (int x = 0; x < 101; ++x) {
      const Ray& ray = rays[static_cast<size_t>(y) * 101 + x];
      const Hit& hit = hits(x, y);
      // Angle of the ray from the line to the centre: beyond the true silhouette nothing is hit,
      // inside the inscribed ball's silhouette everything is.
      const double sin_angle = std::sqrt(1.0 - std::pow(double(ray.direction.z()), 2));
      if (sin_angle > 1.0 / kDistance) {
        ASSERT_FALSE(hit.valid()) << x << " " << y;
        ASSERT_EQ(images.depth(x, y), kInf);
        ASSERT_EQ(images.face_id(x, y), -1);
        ASSERT_EQ(images.geometry_id(x, y), -1);
        ++num_misses;
      }
      if (sin_angle < inscribed / kDistance) {
        ASSERT_TRUE(hit.valid()) << x << " " << y;
      }
      if (!hit.valid()) continue;
      ++num_hits;
      ASSERT_GE(images.depth(x, y), kDistance - 1.0 - 1e-6);
      EXPECT_NEAR(hit.t, PlaneT(sphere, hit.prim_id, ray), 1e-5);
      // The normal is the face's right-hand-rule normal, here facing the camera.
      EXPECT_LT((hit.normal.cast<double>() - sphere.FaceNormal(hit.prim_id)).norm(), 1e-5);
      EXPECT_LT(hit.normal.dot(ray.direction), 0.0f);
      // The barycentrics rebuild the hit point: (1 - u - v) a + u b + v c.
      const Eigen::Vector3i& face = sphere.triangles[hit.prim_id];
      const Eigen::Vector3f on_face = (1 - hit.u - hit.v) * sphere.vertices[face[0]] +
                                      hit.u * sphere.vertices[face[1]] +
                                      hit.v * sphere.vertices[face[2]];
      EXPECT_LT((on_face - (ray.origin + hit.t * ray.direction)).norm(), 1e-5);
    }
  }
  EXPECT_GT(num_hits, 100);
  EXPECT_GT(num_misses, 100);
}

TEST(RayCaster, GeometryIdsOfSeveralMeshes) {
  RayCaster caster;
  EXPECT_EQ(caster.AddMesh(Quad(-10, 0, -10, 10, 2.0f)), 0u);  // left half, depth 2
  EXPECT_EQ(caster.AddMesh(geom::Mesh{}), 1u);                 // empty: an id, never hit
  EXPECT_EQ(caster.AddMesh(Quad(0, 10, -10, 10, 3.0f)), 2u);   // right half, depth 3
  EXPECT_EQ(caster.AddMesh(Quad(1, 10, 1, 10, 1.0f)), 3u);  // in front of the right half's corner
  caster.Commit();
  const RayCaster moved = std::move(caster);  // the scene moves with it
  EXPECT_EQ(moved.NumGeometries(), 4u);
  EXPECT_EQ(moved.NumTriangles(), 6u);
  const geom::Camera camera = geom::Camera::Pinhole(1, 40, 40, 10.0, 10.0, 20.0, 20.0);
  const CameraImages images = CastCamera(moved, camera, geom::Rigid3());
  for (int y = 0; y < 40; ++y) {
    for (int x = 0; x < 40; ++x) {
      // Pixel x's ray has slope (x + 0.5 - 20) / 10: right of x = 0 from pixel 20 on, and past x =
      // 1 at depth 1 from pixel 30 on; no centre lies on an edge.
      const bool right = x >= 20;
      const bool corner = x >= 30 && y >= 30;
      const int expected = corner ? 3 : (right ? 2 : 0);
      ASSERT_EQ(images.geometry_id(x, y), expected) << x << " " << y;
      ASSERT_NEAR(images.depth(x, y), corner ? 1.0f : (right ? 3.0f : 2.0f), 1e-6f);
    }
  }
}

TEST(RayCaster, EmptySceneMissesEverything) {
  RayCaster caster;
  caster.Commit();
  const std::vector<Ray> rays = RandomRays(100, {-1, -1, -1}, {1, 1, 1}, 7);
  std::vector<Hit> hits(rays.size());
  std::vector<uint8_t> occluded(rays.size(), 1);
  caster.Intersect(rays, hits);
  caster.Occluded(rays, occluded);
  for (size_t i = 0; i < rays.size(); ++i) {
    EXPECT_FALSE(hits[i].valid());
    EXPECT_EQ(hits[i].t, kInf);
    EXPECT_EQ(occluded[i], 0);
  }
}

TEST(RayCaster, OccludedAgreesWithIntersect) {
  const std::vector<geom::Mesh> field = SphereField();
  const RayCaster caster(field);
  std::vector<Ray> rays = RandomRays(4003, {-2, -2, -2}, {4, 5, 2.5f}, 11);
  // Segments of random length, many ending before the surface they point at.
  std::mt19937 rng(12);
  std::uniform_real_distribution<float> length(0.0f, 4.0f);
  for (size_t i = 0; i < rays.size(); i += 2) rays[i].t_far = length(rng);
  std::vector<Hit> hits(rays.size());
  std::vector<uint8_t> occluded(rays.size());
  caster.Intersect(rays, hits);
  caster.Occluded(rays, occluded);
  int num_hits = 0;
  for (size_t i = 0; i < rays.size(); ++i) {
    ASSERT_EQ(occluded[i] != 0, hits[i].valid()) << i;
    if (hits[i].valid()) {
      ++num_hits;
      ASSERT_LE(hits[i].t, rays[i].t_far);
      ASSERT_LT(hits[i].geom_id, 3u);
      ASSERT_LT(hits[i].prim_id, field[hits[i].geom_id].NumFaces());
    }
  }
  // Both outcomes are well represented.
  EXPECT_GT(num_hits, 500);
  EXPECT_LT(num_hits, 3500);
  // The coherent traversal gives the same answers.
  std::vector<uint8_t> coherent(rays.size());
  caster.Occluded(rays, coherent, RayCoherence::kCoherent);
  EXPECT_EQ(coherent, occluded);
}

void ExpectSameHits(const std::vector<Hit>& a, const std::vector<Hit>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(std::bit_cast<uint32_t>(a[i].t), std::bit_cast<uint32_t>(b[i].t)) << i;
    ASSERT_EQ(a[i].geom_id, b[i].geom_id) << i;
    ASSERT_EQ(a[i].prim_id, b[i].prim_id) << i;
    ASSERT_EQ(std::bit_cast<uint32_t>(a[i].u), std::bit_cast<uint32_t>(b[i].u)) << i;
    ASSERT_EQ(std::bit_cast<uint32_t>(a[i].v), std::bit_cast<uint32_t>(b[i].v)) << i;
    for (int k = 0; k < 3; ++k) {
      ASSERT_EQ(std::bit_cast<uint32_t>(a[i].normal[k]), std::bit_cast<uint32_t>(b[i].normal[k]))
          << i;
    }
  }
}

TEST(RayCaster, SameResultsAtOneTwoAndThreeThreads) {
  const std::vector<geom::Mesh> field = SphereField();
  // Random rays, and rays through the poles' vertices and along the meridians' edges, where the
  // face that wins depends on traversal order.
  std::vector<Ray> rays = RandomRays(5000, {-2, -2, -2}, {4, 5, 2.5f}, 21);
  for (int i = 0; i < 2007; ++i) {
    Ray ray;
    const double phi = 2.0 * kPi * (i % 48) / 48.0;
    ray.origin = Eigen::Vector3f(0, 0, -3.0f - 0.001f * i);
    ray.direction =
        Eigen::Vector3d(0.01 * (i / 48) * std::cos(phi), 0.01 * (i / 48) * std::sin(phi), 1.0)
            .cast<float>();
    rays.push_back(ray);
  }
  std::vector<std::vector<Hit>> results;
  std::vector<std::vector<uint8_t>> occlusions;
  for (int threads : {1, 2, 3}) {
    const RayCaster caster(field, RayCasterOptions{threads});
    ASSERT_EQ(caster.threads(), threads);
    results.emplace_back(rays.size());
    occlusions.emplace_back(rays.size());
    caster.Intersect(rays, results.back());
    caster.Occluded(rays, occlusions.back());
  }
  ExpectSameHits(results[0], results[1]);
  ExpectSameHits(results[0], results[2]);
  EXPECT_EQ(occlusions[0], occlusions[1]);
  EXPECT_EQ(occlusions[0], occlusions[2]);
  EXPECT_GT(
      std::count_if(results[0].begin(), results[0].end(), [](const Hit& h) { return h.valid(); }),
      2000);
  EXPECT_GE(RayCaster().threads(), 1);  // 0 means the hardware's threads
}

TEST(RayCaster, StreamGivesWhatIntersectGives) {
  const std::vector<geom::Mesh> field = SphereField();
  const RayCaster caster(field, RayCasterOptions{2});
  const std::vector<Ray> rays = RandomRays(3001, {-2, -2, -2}, {4, 5, 2.5f}, 31);
  std::vector<Hit> expected(rays.size());
  caster.Intersect(rays, expected);
  std::vector<Hit> streamed(rays.size());
  std::vector<int> taken(rays.size(), 0);
  caster.IntersectStream(
      rays.size(),
      [&](size_t first, std::span<Ray> block) {
        for (size_t i = 0; i < block.size(); ++i) block[i] = rays[first + i];
      },
      [&](size_t first, std::span<const Ray> block, std::span<const Hit> hits) {
        ASSERT_EQ(block.size(), hits.size());
        for (size_t i = 0; i < hits.size(); ++i) {
          ASSERT_EQ(block[i].origin, rays[first + i].origin);
          streamed[first + i] = hits[i];
          ++taken[first + i];
        }
      });
  ExpectSameHits(expected, streamed);
  EXPECT_TRUE(std::all_of(taken.begin(), taken.end(), [](int n) { return n == 1; }));
  // An exception in a callback comes back to the caller once the threads have stopped.
  EXPECT_THROW(caster.IntersectStream(
                   rays.size(),
                   [](size_t first, std::span<Ray>) {
                     if (first >= 1024) throw std::runtime_error("make failed");
                   },
                   [](size_t, std::span<const Ray>, std::span<const Hit>) {}),
               std::runtime_error);
}

TEST(CameraRays, TiledCastMatchesRowMajorRays) {
  // 37 x 23 is no multiple of the 4 x 4 tiles: the padded edge tiles must map back to the right
  // pixels.
  const std::vector<geom::Mesh> field = SphereField();
  const RayCaster caster(field);
  const geom::Camera camera = geom::Camera::Pinhole(1, 37, 23, 20.0, 20.0, 17.0, 12.0);
  const geom::Rigid3 cam_from_world(Eigen::Quaterniond::Identity(),
                                    Eigen::Vector3d(-0.5, -1.0, 6.0));
  const Image<Eigen::Vector3f> directions = CameraRayDirections(camera);
  const std::vector<Ray> rays = CameraRays(directions, cam_from_world);
  std::vector<Hit> expected(rays.size());
  caster.Intersect(rays, expected);
  const Image<Hit> hits = CastCameraHits(caster, directions, cam_from_world);
  ASSERT_EQ(hits.width, 37);
  ASSERT_EQ(hits.height, 23);
  int num_hits = 0;
  for (size_t i = 0; i < rays.size(); ++i) {
    ASSERT_EQ(hits.pixels[i].geom_id, expected[i].geom_id) << i;
    ASSERT_EQ(hits.pixels[i].prim_id, expected[i].prim_id) << i;
    ASSERT_EQ(hits.pixels[i].t, expected[i].t) << i;
    num_hits += expected[i].valid();
  }
  EXPECT_GT(num_hits, 100);
  EXPECT_LT(num_hits, static_cast<int>(rays.size()));
}

TEST(RayCaster, RaySegmentBoundsAreHonoured) {
  const std::vector<geom::Mesh> planes = {Quad(-1, 1, -1, 1, 5.0f), Quad(-1, 1, -1, 1, 7.0f)};
  const RayCaster caster(planes);
  std::vector<Ray> rays(4);
  rays[0].t_far = 4.99f;                        // ends before the first plane: a miss
  rays[1].t_far = 5.01f;                        // reaches it
  rays[2].t_near = 6.0f;                        // starts between the planes: the second one
  rays[3].t_near = 5.5f, rays[3].t_far = 6.5f;  // between them: a miss
  std::vector<Hit> hits(rays.size());
  std::vector<uint8_t> occluded(rays.size());
  caster.Intersect(rays, hits);
  caster.Occluded(rays, occluded);
  EXPECT_FALSE(hits[0].valid());
  EXPECT_EQ(hits[0].t, kInf);
  ASSERT_TRUE(hits[1].valid());
  EXPECT_FLOAT_EQ(hits[1].t, 5.0f);
  EXPECT_EQ(hits[1].geom_id, 0u);
  ASSERT_TRUE(hits[2].valid());
  EXPECT_FLOAT_EQ(hits[2].t, 7.0f);
  EXPECT_EQ(hits[2].geom_id, 1u);
  EXPECT_FALSE(hits[3].valid());
  EXPECT_EQ(occluded, (std::vector<uint8_t>{0, 1, 1, 0}));
  // A direction of length 2 halves t.
  rays = {Ray{Eigen::Vector3f::Zero(), Eigen::Vector3f(0, 0, 2)}};
  hits.resize(1);
  caster.Intersect(rays, hits);
  EXPECT_FLOAT_EQ(hits[0].t, 2.5f);
}

TEST(RayCaster, InvalidRaysMissWithoutDisturbingOthers) {
  const geom::Mesh plane = Quad(-10, 10, -10, 10, 1.0f);
  const RayCaster caster(std::span(&plane, 1));
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::vector<Ray> rays(8);  // all valid, looking at the plane, until spoilt below
  rays[1].origin.x() = nan;
  rays[2].direction = Eigen::Vector3f(0, kInf, 1);
  rays[3].direction = Eigen::Vector3f::Zero();
  rays[4].t_near = -1.0f;
  rays[5].t_near = 2.0f, rays[5].t_far = 1.0f;
  rays[6].t_far = nan;
  std::vector<Hit> hits(rays.size());
  std::vector<uint8_t> occluded(rays.size());
  caster.Intersect(rays, hits);
  caster.Occluded(rays, occluded);
  for (size_t i = 0; i < rays.size(); ++i) {
    const bool good = i == 0 || i == 7;
    EXPECT_EQ(hits[i].valid(), good) << i;
    EXPECT_EQ(occluded[i], good ? 1 : 0) << i;
  }
  EXPECT_FLOAT_EQ(hits[7].t, 1.0f);
}

TEST(RayCaster, RejectsBadMeshesAndMisuse) {
  RayCaster caster;
  geom::Mesh mesh = Quad(0, 1, 0, 1, 0);
  mesh.triangles[1][2] = 4;
  EXPECT_THROW(caster.AddMesh(mesh), std::invalid_argument);
  mesh.triangles[1][2] = -1;
  EXPECT_THROW(caster.AddMesh(mesh), std::invalid_argument);
  mesh = Quad(0, 1, 0, 1, 0);
  mesh.vertices[2].y() = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(caster.AddMesh(mesh), std::invalid_argument);
  EXPECT_EQ(caster.NumGeometries(), 0u);  // a rejected mesh takes no id

  std::vector<Ray> rays(3);
  std::vector<Hit> hits(3);
  EXPECT_THROW(caster.Intersect(rays, hits), std::logic_error);  // not committed
  caster.AddMesh(Quad(-1, 1, -1, 1, 1));
  caster.Commit();
  caster.Intersect(rays, hits);
  EXPECT_TRUE(hits[0].valid());
  std::vector<Hit> short_hits(2);
  EXPECT_THROW(caster.Intersect(rays, short_hits), std::invalid_argument);
  std::vector<uint8_t> occluded(4);
  EXPECT_THROW(caster.Occluded(rays, occluded), std::invalid_argument);
  caster.AddMesh(Quad(-1, 1, -1, 1, 2));  // a change needs a new commit
  EXPECT_THROW(caster.Intersect(rays, hits), std::logic_error);
  EXPECT_THROW(RayCaster(RayCasterOptions{-1}), std::invalid_argument);

  geom::Camera camera = geom::Camera::Pinhole(1, 4, 4, 2, 2, 2, 2);
  camera.params.pop_back();
  EXPECT_THROW(CameraRayDirections(camera), std::invalid_argument);
}

// Angle between two unit vectors, accurate for small angles.
double Angle(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

TEST(DesernoSphere, CountsUnitLengthAndEvenSpread) {
  EXPECT_THROW(DesernoSphereDirections(0), std::invalid_argument);
  EXPECT_EQ(DesernoSphereDirections(1).size(), 2u);
  EXPECT_EQ(DesernoSphereDirections(10).size(), 11u);
  for (int n : {100, 1000, 10000}) {
    const size_t count = DesernoSphereDirections(n).size();
    EXPECT_LE(std::abs(static_cast<double>(count) - n), 0.01 * n) << n;
  }
  const std::vector<Eigen::Vector3f> points = DesernoSphereDirections(1000);
  ASSERT_EQ(points.size(), 998u);  // the documented N_count
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3f& p : points) {
    ASSERT_NEAR(p.norm(), 1.0f, 1e-6f);
    sum += p.cast<double>();
  }
  EXPECT_LT(sum.norm() / points.size(), 1e-3);  // balanced over the sphere
  EXPECT_GT(points.front().z(), 0.99f);         // the first ring is at the +z pole
  // Nearest-neighbour angles cluster at the patch side d = sqrt(4 pi / n), as on a square grid of
  // side d (Deserno's rings are spaced d apart, and their points about d).
  const double d = std::sqrt(4.0 * kPi / 1000);
  double nearest_min = kPi, nearest_max = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    double nearest = kPi;
    for (size_t j = 0; j < points.size(); ++j) {
      if (i != j)
        nearest = std::min(nearest, Angle(points[i].cast<double>(), points[j].cast<double>()));
    }
    nearest_min = std::min(nearest_min, nearest);
    nearest_max = std::max(nearest_max, nearest);
  }
  EXPECT_GT(nearest_min, 0.8 * d);
  EXPECT_LT(nearest_max, 1.1 * d);
  // No direction is far from a point: the covering radius is about that of the grid, d / sqrt(2).
  std::mt19937 rng(5);
  std::normal_distribution<double> gauss;
  double covering = 0;
  for (int i = 0; i < 20000; ++i) {
    const Eigen::Vector3d q = Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)).normalized();
    double nearest = kPi;
    for (const Eigen::Vector3f& p : points) nearest = std::min(nearest, Angle(q, p.cast<double>()));
    covering = std::max(covering, nearest);
  }
  EXPECT_LT(covering, 0.8 * d);
}

TEST(DesernoSphere, CastSphereHonoursMaxDistance) {
  const geom::Mesh sphere = UvSphere(32, 16, 2.0f, {0.5f, 0, 0});
  const RayCaster caster(std::span(&sphere, 1));
  // From 1 m off-centre, a ray meets the sphere after t = sqrt(d_x^2 + 3) - d_x: 1 m towards +x, 3
  // m towards -x, and t = 2 m at d_x = -1/4; the inscribed mesh is met a little earlier.
  const SphereCast cast = CastSphere(caster, {0.5f + 1.0f, 0, 0}, 200, 2.0f);
  ASSERT_EQ(cast.hits.size(), DesernoSphereDirections(200).size());
  int num_hits = 0;
  for (size_t i = 0; i < cast.hits.size(); ++i) {
    ASSERT_EQ(cast.directions[i], DesernoSphereDirections(200)[i]);
    if (cast.directions[i].x() > -0.1f) {
      EXPECT_TRUE(cast.hits[i].valid()) << i;
    }
    if (cast.directions[i].x() < -0.4f) {
      EXPECT_FALSE(cast.hits[i].valid()) << i;
    }
    if (cast.hits[i].valid()) {
      ++num_hits;
      EXPECT_LE(cast.hits[i].t, 2.0f);
    }
  }
  EXPECT_GT(num_hits, 100);
  EXPECT_LT(num_hits, 160);
}

}  // namespace
}  // namespace scanmerge::render
