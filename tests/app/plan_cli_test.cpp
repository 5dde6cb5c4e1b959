// `scanmerge mesh` and `scanmerge plan` from the command line, on a hand-made workspace: a model
// of two ground stations and a user's mesh; and bad input, which exits 2 with one line.
#include <algorithm>
#include <array>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "geom/colmap_io.h"
#include "geom/ply.h"
#include "test_util.h"

namespace scanmerge {
namespace {

namespace fs = std::filesystem;

struct Result {
  int exit_code;
  std::string output;  // stdout and stderr together
};

Result RunCli(const std::string& args) {
  Result result;
  result.output = testing::RunCommand(std::string(SCANMERGE_EXE) + " " + args, &result.exit_code);
  return result;
}

// Two stations of 6 images each, 8 m apart, and a few points.
geom::Reconstruction TwoStations() {
  geom::Reconstruction model;
  geom::Camera camera;
  camera.camera_id = 1;
  camera.width = 64;
  camera.height = 48;
  camera.params = {50, 50, 32, 24};
  model.cameras.Add(1, camera);
  for (uint32_t id = 1; id <= 12; ++id) {
    geom::Image image;
    image.image_id = id;
    image.camera_id = 1;
    image.name = (id <= 6 ? "s0_" : "s1_") + std::to_string(id) + ".png";
    const Eigen::Vector3d center(id <= 6 ? -4.0 : 4.0, 0.0, 1.5);
    const Eigen::Quaterniond rotation(Eigen::AngleAxisd(0.5 * id, Eigen::Vector3d::UnitZ()));
    image.cam_from_world = geom::Rigid3(rotation, -(rotation * center));
    model.images.Add(id, image);
  }
  for (uint64_t p = 1; p <= 3; ++p) {
    geom::Point3D point;
    point.point3D_id = p;
    point.xyz = Eigen::Vector3d(double(p), 1.0, 0.0);
    model.points3D.Add(p, point);
  }
  return model;
}

// A closed 4 x 4 x 3 m room around each station (12 triangles each): each sees only its own.
geom::Mesh Scene() {
  geom::Mesh mesh;
  for (float x0 : {-6.0f, 2.0f}) {
    const int base = int(mesh.vertices.size());
    for (int k = 0; k < 8; ++k)
      mesh.vertices.emplace_back(x0 + (k & 1 ? 4 : 0), k & 2 ? 2 : -2, k & 4 ? 3 : 0);
    for (const auto& q : {std::array{0, 2, 3, 1}, std::array{4, 5, 7, 6}, std::array{0, 1, 5, 4},
                          std::array{2, 6, 7, 3}, std::array{0, 4, 6, 2}, std::array{1, 3, 7, 5}}) {
      mesh.triangles.emplace_back(base + q[0], base + q[1], base + q[2]);
      mesh.triangles.emplace_back(base + q[0], base + q[2], base + q[3]);
    }
  }
  return mesh;
}

TEST(PlanCli, MeshAndPlanOnAHandMadeWorkspace) {
  testing::ScopedTempDir dir;
  const fs::path ws = dir.path() / "ws";
  geom::WriteColmapBinary(TwoStations(), (ws / "sparse").string());
  geom::WritePly(dir.File("scene.ply"), Scene());
  const Result mesh =
      RunCli("mesh --workspace " + ws.string() + " --mesh " + dir.File("scene.ply"));
  ASSERT_EQ(mesh.exit_code, 0) << mesh.output;
  EXPECT_NE(mesh.output.find("24 faces"), std::string::npos) << mesh.output;
  const Result plan = RunCli("plan --workspace " + ws.string() + " --tc 1 --rays 500 --rf 0.2");
  ASSERT_EQ(plan.exit_code, 0) << plan.output;
  // Both rooms are needed for full coverage, and both stations are indoor.
  EXPECT_NE(plan.output.find("2 of 2 potential stations selected (2 of 2 indoor)"),
            std::string::npos)
      << plan.output;
  for (const char* file : {"stations.json", "potential.json", "coverage.csv", "plan.png"})
    EXPECT_TRUE(fs::exists(ws / "plan" / file)) << file;
  EXPECT_FALSE(fs::exists(ws / "plan" / "baselines.json"));  // no truth/
  const Result again = RunCli("plan --workspace " + ws.string() + " --tc 1 --rays 500 --rf 0.2");
  EXPECT_NE(again.output.find("skipped"), std::string::npos) << again.output;
}

TEST(PlanCli, BadInputExitsTwoWithOneLine) {
  testing::ScopedTempDir dir;
  const std::string ws = dir.File("ws");
  for (const std::string& args :
       {"mesh --workspace " + ws, "plan --workspace " + ws,
        "mesh --workspace " + ws + " --mesh " + dir.File("none.ply"),
        "plan --workspace " + ws + " --tc 0", "plan --workspace " + ws + " --rays -3"}) {
    const Result r = RunCli(args);
    EXPECT_EQ(r.exit_code, 2) << args << "\n" << r.output;
    EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << args << "\n" << r.output;
  }
  std::filesystem::create_directories(ws);  // a workspace exists; its user mesh is bad
  testing::WriteText(dir.File("bad.ply"), "ply\nformat ascii 1.0\nelement vertex x\nend_header\n");
  const Result bad = RunCli("mesh --workspace " + ws + " --mesh " + dir.File("bad.ply"));
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.output.find("bad.ply"), std::string::npos) << bad.output;
}

}  // namespace
}  // namespace scanmerge
