// The export's files opened by the tools people use: the Khronos glTF Validator, Blender's glTF
// importer, COLMAP's model_analyzer and headless Chromium on the report; and `scanmerge diff`'s
// exit codes. Each tool test skips, saying so, when its tool is not installed
// (scripts/packages-slow.txt lists the Debian packages; the validator is the npm package
// gltf-validator, installed globally).
#include <cstdlib>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "geom/colmap_io.h"
#include "geom/ply.h"
#include "test_util.h"

namespace scanmerge {
namespace {

namespace fs = std::filesystem;

bool HasTool(const std::string& name) {
  int code = 0;
  testing::RunCommand("command -v " + name + " > /dev/null", &code);
  return code == 0;
}

// A small workspace made with geom/ alone: 3 images of one camera, 40 SfM points, two scans (one
// placed by merged/scans.json, one by its prior), a mesh, 2 potential and 1 planned station, and
// merged/sparse, so that every export file exists.
void MakeWorkspace(const fs::path& root) {
  geom::Reconstruction model;
  model.cameras.Add(1, geom::Camera::Pinhole(1, 80, 60, 60.0, 60.0, 40.0, 30.0));
  Eigen::Matrix3d r;
  r << 1, 0, 0, 0, 0, -1, 0, 1, 0;  // looking down +Y, z up
  for (uint32_t id = 1; id <= 3; ++id) {
    geom::Image image;
    image.image_id = id;
    image.camera_id = 1;
    image.name = "img_" + std::to_string(id) + ".png";
    image.cam_from_world = geom::Rigid3(Eigen::Quaterniond(r), -(r * Eigen::Vector3d(id, -5, 1)));
    model.images.Add(id, image);
  }
  for (uint64_t id = 1; id <= 40; ++id) {
    geom::Point3D point;
    point.point3D_id = id;
    point.xyz = Eigen::Vector3d(0.1 * id, 2.0 + 0.01 * id, 1.0);
    point.rgb = {static_cast<uint8_t>(5 * id), 100, 50};
    model.points3D.Add(id, point);
  }
  geom::WriteColmapBinary(model, (root / "sparse").string());
  geom::WriteColmapBinary(model, (root / "merged" / "sparse").string());
  for (const char* folder : {"scans", "plan", "coarse"}) fs::create_directories(root / folder);
  for (const char* name : {"scan_a", "scan_b"}) {
    geom::PointCloud cloud;
    for (int i = 0; i < 30; ++i) {
      for (int k = 0; k < 20; ++k) {
        cloud.xyz.emplace_back(-3.0f + 0.2f * i, 3.0f, 0.1f * k);
        cloud.rgb.push_back({static_cast<uint8_t>(8 * i), static_cast<uint8_t>(12 * k), 90});
      }
    }
    geom::WritePly((root / "scans" / (std::string(name) + ".ply")).string(), cloud);
  }
  testing::WriteText((root / "scans" / "scan_b.json").string(),
                     R"({"format": "scanmerge-scan-1", "name": "scan_b", "sfm_from_scan_prior":
                         {"rotation_wxyz": [0.9238795325112867, 0, 0, 0.3826834323650898],
                          "translation": [1, 1, 0]}})");
  testing::WriteText((root / "merged" / "scans.json").string(),
                     R"({"format": "scanmerge-merged-1", "scale": 1.5, "scans": [{"name": "scan_a",
                         "sfm_from_scan": {"scale": 1.5, "rotation_wxyz": [1, 0, 0, 0],
                                           "translation": [0, 0.5, 0]}}],
                         "metric_from_sfm": {"scale": 1, "rotation_wxyz": [1, 0, 0, 0],
                                             "translation": [0, 0, 0]}})");
  geom::Mesh mesh;
  mesh.vertices = {{0, 0, 0}, {4, 0, 0}, {0, 4, 0}, {4, 4, 0}};
  mesh.triangles = {{0, 1, 2}, {2, 1, 3}};
  geom::WritePly((root / "mesh" / "mesh.ply").string(), mesh);
  testing::WriteText((root / "plan" / "potential.json").string(),
                     R"({"format": "scanmerge-potential-1", "stations": [
                         {"id": 0, "position": [0, 0, 1.5]}, {"id": 1, "position": [2, 1, 1.5]}]})");
  testing::WriteText((root / "plan" / "stations.json").string(),
                     R"({"format": "scanmerge-plan-1", "potential": 2, "selected":
                         [{"order": 1, "potential_id": 1, "position": [2, 1, 1.5], "score": 7.5}]})");
  testing::WriteText((root / "coarse" / "summary.json").string(),
                     R"({"format": "scanmerge-coarse-summary-1", "scans": [{"scan": "scan_a",
                         "status": "registered", "reason": "", "inliers": 17}]})");
}

// Nodes of the scene for that workspace: world, sfm_points, laser_scans, scan_a, scan_b,
// sfm_mesh, cameras, 3 cameras, camera_frusta, potential_stations + 2, planned_stations + 1.
constexpr int kNodes = 16;
constexpr int kCameras = 3;

class ExportToolsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    MakeWorkspace(dir_.path());
    int code = 0;
    const std::string output = testing::RunCommand(
        std::string(SCANMERGE_EXE) + " export --workspace " + dir_.path().string(), &code);
    ASSERT_EQ(code, 0) << output;
    glb_ = (dir_.path() / "export" / "scene.glb").string();
    ASSERT_TRUE(fs::exists(glb_)) << output;
  }
  testing::ScopedTempDir dir_;
  std::string glb_;
};

TEST_F(ExportToolsTest, KhronosValidatorFindsNoError) {
  if (!HasTool("node") || !HasTool("npm")) GTEST_SKIP() << "node/npm not installed";
  int code = 0;
  const std::string root = testing::RunCommand("npm root -g", &code);
  const std::string node_path = root.substr(0, root.find_last_not_of("\n") + 1);
  if (!fs::exists(fs::path(node_path) / "gltf-validator")) {
    GTEST_SKIP() << "npm package gltf-validator not installed (npm install -g gltf-validator)";
  }
  const std::string script = dir_.File("validate.js");
  testing::WriteText(script, R"(
const fs = require('fs');
const validator = require('gltf-validator');
validator.validateBytes(new Uint8Array(fs.readFileSync(process.argv[2])), {maxIssues: 100})
  .then((report) => {
    const issues = report.issues;
    console.log(`errors ${issues.numErrors} warnings ${issues.numWarnings}`);
    for (const m of issues.messages) console.log(`${m.severity} ${m.code} ${m.pointer} ${m.message}`);
    process.exit(issues.numErrors === 0 ? 0 : 1);
  }, (error) => { console.log('validator failed: ' + error); process.exit(2); });
)");
  const std::string output =
      testing::RunCommand("NODE_PATH=" + node_path + " node " + script + " " + glb_, &code);
  EXPECT_EQ(code, 0) << output;
  EXPECT_NE(output.find("errors 0"), std::string::npos) << output;
}

TEST_F(ExportToolsTest, BlenderImportsTheObjectsAndCameras) {
  if (!HasTool("blender")) GTEST_SKIP() << "blender not installed (Debian package blender)";
  const std::string python =
      "import numpy; numpy.bool = bool\n"
      "import bpy\n"
      "bpy.ops.wm.read_factory_settings(use_empty=True)\n"
      "bpy.ops.import_scene.gltf(filepath='" +
      glb_ +
      "')\n"
      "objects = bpy.data.objects\n"
      "print('OBJECTS', len(objects))\n"
      "print('CAMERAS', len([o for o in objects if o.type == 'CAMERA']))\n"
      "print('HAS', all(n in objects for n in ['scan_a', 'scan_b', 'sfm_mesh', 'img_1.png']))\n";
  testing::WriteText(dir_.File("import.py"), python);
  int code = 0;
  const std::string output = testing::RunCommand(
      "blender -b --factory-startup --python-exit-code 3 --python " + dir_.File("import.py"),
      &code);
  ASSERT_EQ(code, 0) << output;
  EXPECT_NE(output.find("OBJECTS " + std::to_string(kNodes)), std::string::npos) << output;
  EXPECT_NE(output.find("CAMERAS " + std::to_string(kCameras)), std::string::npos) << output;
  EXPECT_NE(output.find("HAS True"), std::string::npos) << output;
}

TEST_F(ExportToolsTest, ColmapReadsTheRefinedModel) {
  if (!HasTool("colmap")) GTEST_SKIP() << "colmap not installed (Debian package colmap)";
  int code = 0;
  const std::string output =
      testing::RunCommand("QT_QPA_PLATFORM=offscreen colmap model_analyzer --path " +
                              (dir_.path() / "export" / "sparse").string(),
                          &code);
  ASSERT_EQ(code, 0) << output;
  EXPECT_NE(output.find("Registered images: 3"), std::string::npos) << output;
  EXPECT_NE(output.find("Points: 40"), std::string::npos) << output;
}

TEST_F(ExportToolsTest, ChromiumLoadsTheReportAndShowsTheTables) {
  if (!HasTool("chromium")) GTEST_SKIP() << "chromium not installed (Debian package chromium)";
  const std::string page = (dir_.path() / "export" / "report.html").string();
  int code = 0;
  // Root needs --no-sandbox; the log on stderr says whether anything was refused or failed.
  const std::string output = testing::RunCommand(
      "chromium --headless --no-sandbox --disable-gpu --enable-logging=stderr --v=0 "
      "--dump-dom file://" +
          page + " 2> " + dir_.File("chromium.log"),
      &code);
  const std::string log = testing::ReadBytes(dir_.File("chromium.log"));
  ASSERT_EQ(code, 0) << output << log;
  EXPECT_NE(output.find("<h1>scanmerge report</h1>"), std::string::npos) << output;
  EXPECT_NE(output.find("<th>inliers</th>"), std::string::npos);  // coarse/summary.json
  EXPECT_NE(output.find("<td>registered</td>"), std::string::npos);
  EXPECT_NE(output.find("<th>transform_source</th>"), std::string::npos);  // export summary
  EXPECT_EQ(log.find("Refused to load"), std::string::npos) << log;  // nothing outside the page
  EXPECT_EQ(log.find("Uncaught"), std::string::npos) << log;
}

TEST(DiffCliTest, ExitCodesFollowTheTolerance) {
  testing::ScopedTempDir dir;
  // Two 2x1 binary PPMs (OpenImageIO reads them): the second pixel differs by 5 in red.
  testing::WriteText(dir.File("a.ppm"),
                     std::string("P6\n2 1\n255\n") + std::string("\x0a\x0a\x0a\x14\x14\x14", 6));
  testing::WriteText(dir.File("b.ppm"),
                     std::string("P6\n2 1\n255\n") + std::string("\x0a\x0a\x0a\x19\x14\x14", 6));
  const std::string exe = SCANMERGE_EXE;
  int code = 0;
  std::string output =
      testing::RunCommand(exe + " diff " + dir.File("a.ppm") + " " + dir.File("a.ppm"), &code);
  EXPECT_EQ(code, 0) << output;
  output = testing::RunCommand(
      exe + " diff " + dir.File("a.ppm") + " " + dir.File("b.ppm") + " --out " + dir.File("d"),
      &code);
  EXPECT_EQ(code, 1) << output;
  EXPECT_NE(output.find("max 5"), std::string::npos) << output;
  EXPECT_TRUE(fs::exists(dir.File("d/diff.png")));
  EXPECT_TRUE(fs::exists(dir.File("d/diff.json")));
  testing::WriteText(
      dir.File("tol.json"),
      R"({"format": "scanmerge-tolerance-1", "kind": "color", "pixel_threshold": 5})");
  output = testing::RunCommand(exe + " diff " + dir.File("a.ppm") + " " + dir.File("b.ppm") +
                                   " --tolerance " + dir.File("tol.json"),
                               &code);
  EXPECT_EQ(code, 0) << output;
  output =
      testing::RunCommand(exe + " diff " + dir.File("a.ppm") + " " + dir.File("none.png"), &code);
  EXPECT_EQ(code, 2) << output;
  testing::WriteText(dir.File("bad.json"),
                     R"({"format": "scanmerge-tolerance-1", "kind": "color"})");
  output = testing::RunCommand(exe + " diff " + dir.File("a.ppm") + " " + dir.File("b.ppm") +
                                   " --tolerance " + dir.File("bad.json"),
                               &code);
  EXPECT_EQ(code, 2) << output;
  EXPECT_NE(output.find("pixel_threshold"), std::string::npos) << output;
}

}  // namespace
}  // namespace scanmerge
