#include "pipeline/mesh_stage.h"

#include <filesystem>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "geom/colmap_io.h"
#include "geom/error.h"
#include "geom/ply.h"
#include "pipeline/json_io.h"
#include "tests/test_util.h"

namespace scanmerge::pipeline {
namespace {

namespace fs = std::filesystem;
using testing::ScopedTempDir;
using testing::WriteText;

// A model of a 5 x 5 grid of ground points (0.5 m apart, gently curved) seen from four cameras
// above it.
geom::Reconstruction GroundModel() {
  geom::Reconstruction model;
  geom::Camera camera;
  camera.camera_id = 1;
  camera.width = 640;
  camera.height = 480;
  camera.params = {500, 500, 320, 240};
  model.cameras.Add(1, camera);
  for (uint32_t id = 1; id <= 4; ++id) {
    geom::Image image;
    image.image_id = id;
    image.camera_id = 1;
    image.name = fmt::format("im{}.png", id);
    const Eigen::Vector3d center(0.5 * (id % 2), 0.5 * (id / 2), 3.0);
    // Looking down: camera z along world -z.
    const Eigen::Quaterniond cam_from_world(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()));
    image.cam_from_world = geom::Rigid3(cam_from_world, -(cam_from_world * center));
    model.images.Add(id, image);
  }
  uint64_t point_id = 1;
  for (int x = 0; x < 5; ++x) {
    for (int y = 0; y < 5; ++y, ++point_id) {
      geom::Point3D point;
      point.point3D_id = point_id;
      point.xyz = Eigen::Vector3d(0.5 * x + 0.01 * y, 0.5 * y, 0.02 * x * y);
      for (uint32_t id = 1; id <= 4; ++id) {
        geom::Image* image = model.images.Find(id);
        point.track.push_back({id, uint32_t(image->points2D.size())});
        geom::Point2D p2;
        p2.xy = Eigen::Vector2d(10.0 * x, 10.0 * y);
        p2.point3D_id = point_id;
        image->points2D.push_back(p2);
      }
      model.points3D.Add(point_id, point);
    }
  }
  return model;
}

TEST(MeshStage, MeshesTheModelThenSkips) {
  ScopedTempDir dir;
  const Workspace ws(dir.path());
  geom::WriteColmapBinary(GroundModel(), ws.sparse().string());
  const MeshStageSummary summary = RunMeshStage(ws, {});
  EXPECT_EQ(summary.outcome, StageOutcome::kRan);
  EXPECT_EQ(summary.source, "visibility");
  EXPECT_EQ(summary.mesher.num_rays, 100);
  const geom::Mesh mesh = geom::ReadPlyMesh((ws.mesh() / "mesh.ply").string());
  EXPECT_EQ(int64_t(mesh.NumFaces()), summary.num_faces);
  // The ground, 2 x 2 m, seen from above: its area, facing up.
  EXPECT_NEAR(summary.area, mesh.SurfaceArea(), 1e-6);
  EXPECT_NEAR(mesh.SurfaceArea(), 4.0, 0.2);
  double up = 0.0;
  for (size_t f = 0; f < mesh.NumFaces(); ++f) up += mesh.FaceArea(f) * mesh.FaceNormal(f).z();
  EXPECT_NEAR(up, 4.0, 0.2);
  const nlohmann::json json = ReadJsonFile(ws.mesh() / "summary.json");
  EXPECT_EQ(json["format"], "scanmerge-mesh-1");
  EXPECT_EQ(json["faces"], summary.num_faces);
  EXPECT_EQ(json["mesher"]["rays"], 100);

  const MeshStageSummary again = RunMeshStage(ws, {});
  EXPECT_EQ(again.outcome, StageOutcome::kSkipped);
  EXPECT_EQ(again.num_faces, summary.num_faces);
  EXPECT_NE(again.Summary().find("skipped"), std::string::npos);
}

TEST(MeshStage, UserMeshIsCheckedAndCopied) {
  ScopedTempDir dir;
  const Workspace ws(dir.path());
  WriteText(dir.File("user.obj"), "v 0 0 0\nv 2 0 0\nv 0 2 0\nv 2 2 0\nf 1 2 3\nf 2 4 3\n");
  MeshStageOptions options;
  options.user_mesh = dir.File("user.obj");
  const MeshStageSummary summary = RunMeshStage(ws, options);  // no sparse/ needed
  EXPECT_EQ(summary.source, "user");
  EXPECT_EQ(summary.num_faces, 2);
  EXPECT_DOUBLE_EQ(summary.area, 4.0);
  const geom::Mesh mesh = geom::ReadPlyMesh((ws.mesh() / "mesh.ply").string());
  EXPECT_EQ(mesh.NumFaces(), 2u);
  EXPECT_EQ(mesh.vertices[3], Eigen::Vector3f(2, 2, 0));
  EXPECT_EQ(ReadJsonFile(ws.mesh() / "summary.json")["source"], "user");
}

TEST(MeshStage, BadInputIsAnErrorAndLeavesNoOutput) {
  ScopedTempDir dir;
  const Workspace ws(dir.path());
  // No sparse/.
  EXPECT_THROW(RunMeshStage(ws, {}), Error);
  // An empty model.
  geom::Reconstruction empty;
  geom::WriteColmapText(empty, ws.sparse().string());
  try {
    RunMeshStage(ws, {});
    ADD_FAILURE() << "no error for an empty model";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no 3D points"), std::string::npos) << e.what();
  }
  // Malformed user meshes: garbage, a face out of range, no faces, an unknown format, absent.
  WriteText(dir.File("bad.ply"), "ply\nformat ascii 1.0\nelement vertex 3\nend_header\n0 0\n");
  WriteText(dir.File("range.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
  WriteText(dir.File("points.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\n");
  WriteText(dir.File("mesh.stl"), "solid\n");
  for (const char* name : {"bad.ply", "range.obj", "points.obj", "mesh.stl", "absent.ply"}) {
    MeshStageOptions options;
    options.user_mesh = dir.File(name);
    EXPECT_THROW(RunMeshStage(ws, options), Error) << name;
  }
  EXPECT_FALSE(fs::exists(ws.mesh()));
  EXPECT_THROW(ReadUserMesh(dir.File("points.obj")), Error);
}

}  // namespace
}  // namespace scanmerge::pipeline
