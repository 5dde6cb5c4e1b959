#include "geom/visibility_mesher.h"

#include <cmath>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

namespace scanmerge::geom {
namespace {

using Vec = Eigen::Vector3d;

// A scene of points with the cameras that see them; visibility by the points' outward normals and
// the occluding boxes given.
struct Scene {
  std::vector<Vec> points;
  std::vector<Vec> normals;
  std::vector<Vec> cameras;
  std::vector<std::pair<Vec, Vec>> boxes;  // occluders: min, max

  void Add(const Vec& p, const Vec& n) {
    points.push_back(p);
    normals.push_back(n);
  }

  // The segment a -> b passes through the inside of a box (slab test, ends trimmed by 1 mm).
  bool Occluded(const Vec& a, const Vec& b) const {
    const Vec d = b - a;
    const double length = d.norm();
    for (const auto& [lo, hi] : boxes) {
      double t0 = 1e-3 / length, t1 = 1.0 - 1e-3 / length;
      for (int k = 0; k < 3 && t0 <= t1; ++k) {
        if (std::abs(d[k]) < 1e-12) {
          if (a[k] <= lo[k] || a[k] >= hi[k]) t1 = -1.0;
          continue;
        }
        double ta = (lo[k] - a[k]) / d[k], tb = (hi[k] - a[k]) / d[k];
        if (ta > tb) std::swap(ta, tb);
        t0 = std::max(t0, ta);
        t1 = std::min(t1, tb);
      }
      if (t0 < t1) return true;
    }
    return false;
  }

  std::vector<std::vector<int32_t>> Observations() const {
    std::vector<std::vector<int32_t>> seen(points.size());
    for (size_t i = 0; i < points.size(); ++i) {
      for (size_t j = 0; j < cameras.size(); ++j) {
        const Vec to_camera = cameras[j] - points[i];
        if (to_camera.dot(normals[i]) > 0.1 * to_camera.norm() &&
            !Occluded(points[i], cameras[j])) {
          seen[i].push_back(int32_t(j));
        }
      }
    }
    return seen;
  }
};

// Points on the five visible faces of an axis-aligned box (not its bottom), `step` apart.
void AddBox(Scene* scene, const Vec& lo, const Vec& hi, double step) {
  for (int axis = 0; axis < 3; ++axis) {
    for (int side = 0; side < 2; ++side) {
      if (axis == 2 && side == 0) continue;
      const int u = (axis + 1) % 3, v = (axis + 2) % 3;
      const int nu = int(std::round((hi[u] - lo[u]) / step)),
                nv = int(std::round((hi[v] - lo[v]) / step));
      for (int a = 0; a <= nu; ++a) {
        for (int b = 0; b <= nv; ++b) {
          Vec p;
          p[axis] = side ? hi[axis] : lo[axis];
          p[u] = lo[u] + (hi[u] - lo[u]) * a / nu;
          p[v] = lo[v] + (hi[v] - lo[v]) * b / nv;
          if (p.z() <= lo.z() + 1e-9) continue;  // the ground holds the foot
          Vec n = Vec::Zero();
          n[axis] = side ? 1.0 : -1.0;
          scene->Add(p, n);
        }
      }
    }
  }
  scene->boxes.emplace_back(lo, hi);
}

// A jittered grid on the ground z = height(x, y), normals up.
template <typename Height>
void AddGround(Scene* scene, double x0, double x1, double y0, double y1, double step,
               const Height& height) {
  int k = 0;
  for (double x = x0; x <= x1 + 1e-9; x += step) {
    for (double y = y0; y <= y1 + 1e-9; y += step, ++k) {
      // A fixed, irrational jitter keeps the grid out of degenerate (cospherical) positions.
      const double jx = 0.1 * step * std::sin(12.9898 * k), jy = 0.1 * step * std::cos(78.233 * k);
      scene->Add(Vec(x + jx, y + jy, height(x + jx, y + jy)), Vec::UnitZ());
    }
  }
}

double MeanFaceArea(const Mesh& mesh, double x0, double x1) {
  double sum = 0.0;
  int n = 0;
  for (size_t f = 0; f < mesh.NumFaces(); ++f) {
    const Eigen::Vector3d c = mesh.FaceCenter(f);
    if (c.x() >= x0 && c.x() < x1 && c.z() < 0.5) {
      sum += mesh.FaceArea(f);
      ++n;
    }
  }
  return n == 0 ? 0.0 : sum / n;
}

int CountFaces(const Mesh& mesh, double x0, double x1) {
  int n = 0;
  for (size_t f = 0; f < mesh.NumFaces(); ++f) {
    const Eigen::Vector3d c = mesh.FaceCenter(f);
    if (c.x() >= x0 && c.x() < x1 && c.z() < 0.5) ++n;
  }
  return n;
}

TEST(VisibilityMesher, TwoTowersOnGroundKeepTheGapOpen) {
  // Two 2 x 2 x 3 m towers 2 m apart on a 10 x 6 m ground, cameras all around and in the gap.
  // The convex hull spans the gap; the rays must carve it, leaving the towers' inner walls.
  Scene scene;
  AddGround(&scene, -5.0, 5.0, -3.0, 3.0, 0.25, [](double, double) { return 0.0; });
  AddBox(&scene, Vec(-3, -1, 0), Vec(-1, 1, 3), 0.25);
  AddBox(&scene, Vec(1, -1, 0), Vec(3, 1, 3), 0.25);
  for (double x = -4.5; x <= 4.5; x += 1.5) {
    for (double y : {-2.5, 2.5}) scene.cameras.emplace_back(x, y, 1.5);
  }
  for (double y : {-0.5, 0.5}) scene.cameras.emplace_back(0.0, y, 1.5);
  for (double x : {-4.5, 4.5}) scene.cameras.emplace_back(x, 0.0, 1.5);
  scene.cameras.emplace_back(0.0, 0.0, 8.0);  // one aerial view

  VisibilityMesherSummary summary;
  const Mesh mesh =
      MeshFromVisibility(scene.points, scene.cameras, scene.Observations(), {}, &summary);
  ASSERT_TRUE(mesh.IsConsistent());
  EXPECT_EQ(summary.num_faces, int64_t(mesh.NumFaces()));
  EXPECT_LT(summary.num_unique_points, int64_t(scene.points.size()));  // the boxes' edges
  // The true visible surface: the ground less the towers' feet, plus five faces of each tower.
  const double ground = 10.0 * 6.0 - 2 * 4.0;
  const double towers = 2 * (4 * 2.0 * 3.0 + 4.0);
  EXPECT_NEAR(mesh.SurfaceArea(), ground + towers, 0.1 * (ground + towers));
  // The gap's mid-height is free: no face there, and the inner walls at x = -1 and x = 1 exist.
  int inner_wall_faces = 0;
  for (size_t f = 0; f < mesh.NumFaces(); ++f) {
    const Eigen::Vector3d c = mesh.FaceCenter(f);
    EXPECT_FALSE(std::abs(c.x()) < 0.9 && std::abs(c.y()) < 0.9 && c.z() > 0.3 && c.z() < 2.9)
        << "face " << f << " in the gap at " << c.transpose();
    const Eigen::Vector3d n = mesh.FaceNormal(f);
    if (std::abs(std::abs(c.x()) - 1.0) < 1e-6 && std::abs(c.y()) < 1.0) {
      ++inner_wall_faces;
      // Outward: facing the gap.
      EXPECT_LT(n.x() * c.x(), 0.0) << "face " << f;
    }
    if (std::abs(c.z()) < 1e-6) {
      EXPECT_GT(n.z(), 0.99) << "ground face " << f;
    }
  }
  EXPECT_GT(inner_wall_faces, 100);
}

TEST(VisibilityMesher, SparseGivesLargeFacetsComplexGivesMany) {
  // Three 4 x 4 m ground patches side by side, seen from above: x in [0, 4) sparse points (low
  // texture, 0.8 m apart), [4, 8) dense and flat (rich texture, simple structure, 0.2 m), [8, 12)
  // dense and corrugated (rich texture, complex structure: ribs 0.2 m high every 0.4 m).
  Scene scene;
  AddGround(&scene, 0.0, 3.2, 0.0, 4.0, 0.8, [](double, double) { return 0.0; });
  AddGround(&scene, 4.0, 7.8, 0.0, 4.0, 0.2, [](double, double) { return 0.0; });
  AddGround(&scene, 8.0, 12.0, 0.0, 4.0, 0.1,
            [](double x, double) { return 0.1 + 0.1 * std::sin(2 * M_PI * x / 0.4); });
  for (double x = -1.0; x <= 13.0; x += 2.0) {
    for (double y = -1.0; y <= 5.0; y += 2.0) scene.cameras.emplace_back(x, y, 4.0);
  }
  const Mesh mesh = MeshFromVisibility(scene.points, scene.cameras, scene.Observations());
  const double sparse = MeanFaceArea(mesh, 0.5, 3.0);
  const double flat = MeanFaceArea(mesh, 4.5, 7.5);
  const double complex = MeanFaceArea(mesh, 8.5, 11.5);
  EXPECT_GT(sparse, 10 * flat);
  EXPECT_GT(flat, complex);
  // Per metre of ground: the complex patch has the most facets, the sparse one the fewest.
  EXPECT_GT(CountFaces(mesh, 8.5, 11.5), 2 * CountFaces(mesh, 4.5, 7.5));
  EXPECT_GT(CountFaces(mesh, 4.5, 7.5), 10 * CountFaces(mesh, 0.5, 3.0));
}

TEST(VisibilityMesher, OutlierInFreeSpaceIsCutAway) {
  // A ground grid seen from above, plus one wrong point hanging at 1 m that two cameras saw: the
  // many rays through its cells outweigh it.
  Scene scene;
  AddGround(&scene, 0.0, 4.0, 0.0, 4.0, 0.25, [](double, double) { return 0.0; });
  for (double x = 0.0; x <= 4.0; x += 1.0) {
    for (double y = 0.0; y <= 4.0; y += 1.0) scene.cameras.emplace_back(x, y, 3.0);
  }
  std::vector<std::vector<int32_t>> seen = scene.Observations();
  scene.points.emplace_back(2.03, 2.01, 1.0);
  seen.push_back({0, 24});
  VisibilityMesherSummary summary;
  const Mesh mesh = MeshFromVisibility(scene.points, scene.cameras, seen, {}, &summary);
  EXPECT_EQ(summary.num_weak + summary.num_outliers, 0);  // the cut, not a filter, removed it
  for (const Eigen::Vector3f& v : mesh.vertices) EXPECT_LT(v.z(), 0.5);
  EXPECT_NEAR(mesh.SurfaceArea(), 16.0, 1.6);
}

TEST(VisibilityMesher, WeakAndFarPointsAreLeftOut) {
  Scene scene;
  AddGround(&scene, 0.0, 4.0, 0.0, 4.0, 0.25, [](double x, double) { return 0.05 * std::sin(x); });
  for (double x = 0.0; x <= 4.0; x += 1.0) {
    for (double y = 0.0; y <= 4.0; y += 1.0) scene.cameras.emplace_back(x, y, 3.0);
  }
  std::vector<std::vector<int32_t>> seen = scene.Observations();
  // Seen along one line only (two images of one station): no triangulation angle.
  scene.cameras.emplace_back(0.0, 0.0, 3.001);
  scene.points.emplace_back(-1.0, -1.0, 1.5);
  seen.push_back({0, int32_t(scene.cameras.size()) - 1});
  // Far off the scene, where no ray passes: a statistical outlier.
  scene.points.emplace_back(40.0, 30.0, -20.0);
  seen.push_back({0, 24});
  VisibilityMesherSummary summary;
  const Mesh mesh = MeshFromVisibility(scene.points, scene.cameras, seen, {}, &summary);
  EXPECT_EQ(summary.num_weak, 1);
  EXPECT_EQ(summary.num_outliers, 1);
  EXPECT_EQ(mesh.NumVertices(), scene.points.size() - 2);
  EXPECT_NEAR(mesh.SurfaceArea(), 16.0, 1.6);
  // With both filters off, the far point spans huge triangles.
  VisibilityMesherOptions keep;
  keep.outlier_factor = 0.0;
  keep.min_triangulation_angle_deg = 0.0;
  const Mesh all = MeshFromVisibility(scene.points, scene.cameras, seen, keep, &summary);
  EXPECT_EQ(summary.num_weak + summary.num_outliers, 0);
  EXPECT_GT(all.SurfaceArea(), 100.0);
}

TEST(VisibilityMesher, DuplicatesAndOrder) {
  Scene scene;
  AddGround(&scene, 0.0, 2.0, 0.0, 2.0, 0.5, [](double x, double y) { return 0.1 * x * y; });
  scene.cameras = {Vec(1, 1, 3), Vec(0, 0, 2)};
  std::vector<std::vector<int32_t>> seen = scene.Observations();
  scene.points.push_back(scene.points[3]);  // an exact duplicate
  seen.push_back({1});
  VisibilityMesherSummary summary;
  const Mesh a = MeshFromVisibility(scene.points, scene.cameras, seen, {}, &summary);
  EXPECT_EQ(summary.num_points, int64_t(scene.points.size()));
  EXPECT_EQ(summary.num_unique_points, int64_t(scene.points.size()) - 1);
  // Deterministic: the same input, the same mesh.
  const Mesh b = MeshFromVisibility(scene.points, scene.cameras, seen);
  EXPECT_EQ(a.vertices, b.vertices);
  EXPECT_EQ(a.triangles, b.triangles);
  EXPECT_FALSE(summary.Summary().empty());
}

TEST(VisibilityMesher, RejectsBadInput) {
  const std::vector<Vec> cameras = {Vec(0, 0, 5), Vec(5, 0, 5)};
  const std::vector<Vec> tetra = {Vec(0, 0, 0), Vec(1, 0, 0), Vec(0, 1, 0), Vec(0, 0, 1)};
  const std::vector<std::vector<int32_t>> seen(4, std::vector<int32_t>{0, 1});
  EXPECT_NO_THROW(MeshFromVisibility(tetra, cameras, seen));
  // Too few, coplanar.
  EXPECT_THROW(MeshFromVisibility({tetra.begin(), tetra.begin() + 3}, cameras,
                                  {seen.begin(), seen.begin() + 3}),
               std::invalid_argument);
  std::vector<Vec> flat = tetra;
  flat[3] = Vec(1, 1, 0);
  EXPECT_THROW(MeshFromVisibility(flat, cameras, seen), std::invalid_argument);
  // Non-finite point or camera, camera out of range, unequal lengths.
  std::vector<Vec> bad = tetra;
  bad[2].x() = std::nan("");
  EXPECT_THROW(MeshFromVisibility(bad, cameras, seen), std::invalid_argument);
  EXPECT_THROW(MeshFromVisibility(tetra, {Vec(0, 0, INFINITY), Vec(1, 1, 1)}, seen),
               std::invalid_argument);
  EXPECT_THROW(MeshFromVisibility(tetra, cameras, {{0}, {0}, {2}, {0}}), std::invalid_argument);
  // Seen from one camera only, no point has a triangulation angle: nothing is left.
  EXPECT_THROW(MeshFromVisibility(tetra, cameras, {{0}, {0}, {0}, {0}}), std::invalid_argument);
  EXPECT_THROW(MeshFromVisibility(tetra, cameras, {{0}, {0}}), std::invalid_argument);
  VisibilityMesherOptions options;
  options.ray_weight = 0.0;
  EXPECT_THROW(MeshFromVisibility(tetra, cameras, seen, options), std::invalid_argument);
  options.ray_weight = 1.0;
  options.behind_weight = std::nan("");
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = {};
  options.outlier_neighbors = 0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = {};
  options.min_triangulation_angle_deg = 90.0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
}

TEST(VisibilityMesher, FromReconstructionUsesTrackImages) {
  Reconstruction model;
  Camera camera;
  camera.camera_id = 1;
  camera.model = CameraModel::kPinhole;
  camera.width = 100;
  camera.height = 100;
  camera.params = {50, 50, 50, 50};
  model.cameras.Add(1, camera);
  for (uint32_t id : {1u, 2u}) {
    Image image;
    image.image_id = id;
    image.camera_id = 1;
    image.name = "im" + std::to_string(id);
    // Cameras above the points (centre (0, 0, 5) and (1, 0, 5)), looking down.
    image.cam_from_world = Rigid3(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Vec::UnitX())),
                                  Vec(-(id - 1.0), 0.0, 5.0));
    model.images.Add(id, image);
  }
  const std::vector<Vec> xyz = {Vec(0, 0, 0), Vec(2, 0, 0), Vec(0, 2, 0), Vec(2, 2, 0.5),
                                Vec(1, 1, 0.2)};
  for (size_t i = 0; i < xyz.size(); ++i) {
    Point3D point;
    point.point3D_id = i + 1;
    point.xyz = xyz[i];
    point.track = {{1, 0}, {2, 0}, {1, 1}};
    model.points3D.Add(point.point3D_id, point);
  }
  VisibilityMesherSummary summary;
  const Mesh mesh = MeshFromVisibility(model, {}, &summary);
  EXPECT_EQ(summary.num_rays, 10);  // two images per point, the repeated one once
  EXPECT_GT(mesh.NumFaces(), 0u);
  Point3D dangling;
  dangling.point3D_id = 99;
  dangling.track = {{7, 0}};
  model.points3D.Add(99, dangling);
  EXPECT_THROW(MeshFromVisibility(model), std::invalid_argument);
}

}  // namespace
}  // namespace scanmerge::geom
