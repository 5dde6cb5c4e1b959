#include "pipeline/export_stage.h"

#include <cmath>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

// As render/gltf_writer.cpp compiles tinygltf: without its image codecs.
#define TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#define TINYGLTF_NO_EXTERNAL_IMAGE
#include <tiny_gltf.h>

#include "geom/colmap_io.h"
#include "geom/error.h"
#include "geom/ply.h"
#include "pipeline/compare.h"
#include "pipeline/json_io.h"
#include "pipeline/report_html.h"
#include "render/image_io.h"
#include "render/splat.h"
#include "test_util.h"

namespace scanmerge::pipeline {
namespace {

namespace fs = std::filesystem;

// The camera looks down +Y of the world from (0, -5, 1): cam x = world x, cam y = -world z,
// cam z = world y.
geom::Rigid3 CamFromWorld() {
  Eigen::Matrix3d r;
  r << 1, 0, 0, 0, 0, -1, 0, 1, 0;
  return geom::Rigid3(Eigen::Quaterniond(r), -(r * Eigen::Vector3d(0, -5, 1)));
}

const geom::Sim3 kMergedFromA(2.0,
                              Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ())),
                              Eigen::Vector3d(0.5, 0.0, 0.0));

// A hand-made workspace: a 2-image model with 3 points, scan_a (a coloured wall of 20 x 10
// points in front of the camera, with a prior) and scan_b (12 points, no sidecar), a 2-triangle
// mesh, one planned station.
void MakeWorkspace(const fs::path& root, bool merged) {
  geom::Reconstruction model;
  model.cameras.Add(1, geom::Camera::Pinhole(1, 64, 48, 40.0, 40.0, 32.0, 24.0));
  for (uint32_t id : {1u, 2u}) {
    geom::Image image;
    image.image_id = id;
    image.camera_id = 1;
    image.name = "img_" + std::to_string(id) + ".png";
    image.cam_from_world = CamFromWorld();
    image.cam_from_world.translation.x() += (id - 1) * 0.2;
    model.images.Add(id, image);
  }
  for (uint64_t id : {1u, 2u, 3u}) {
    geom::Point3D point;
    point.point3D_id = id;
    point.xyz = Eigen::Vector3d(0.1 * id, 1.0, 1.0);
    point.rgb = {static_cast<uint8_t>(50 * id), 0, 0};
    model.points3D.Add(id, point);
  }
  geom::WriteColmapBinary(model, (root / "sparse").string());
  for (int id : {1, 2}) {
    render::WriteImage((root / "images" / ("img_" + std::to_string(id) + ".png")).string(),
                       render::Image<geom::Rgb8>(64, 48, {90, 90, 90}));
  }
  // scan_a: in its own frame a wall at y = 3 (x -2..2, z 0..2).
  geom::PointCloud wall;
  for (int i = 0; i < 20; ++i) {
    for (int k = 0; k < 10; ++k) {
      wall.xyz.emplace_back(-2.0f + 0.2f * i, 3.0f, 0.2f * k);
      wall.rgb.push_back({200, static_cast<uint8_t>(10 * i), static_cast<uint8_t>(20 * k)});
    }
  }
  for (const char* folder : {"scans", "plan", "coarse", "eval"})
    fs::create_directories(root / folder);
  geom::WritePly((root / "scans" / "scan_a.ply").string(), wall);
  testing::WriteText((root / "scans" / "scan_a.json").string(),
                     R"({"format": "scanmerge-scan-1", "name": "scan_a", "indoor": false,
                         "sfm_from_scan_prior": {"rotation_wxyz": [1, 0, 0, 0],
                                                 "translation": [0, 0.5, 0]}})");
  geom::PointCloud small;
  for (int i = 0; i < 12; ++i) small.xyz.emplace_back(i, 0, 0);
  small.intensity.assign(12, 0.5f);
  geom::WritePly((root / "scans" / "scan_b.ply").string(), small);
  geom::Mesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}};
  mesh.triangles = {{0, 1, 2}, {2, 1, 3}};
  geom::WritePly((root / "mesh" / "mesh.ply").string(), mesh);
  testing::WriteText((root / "plan" / "stations.json").string(),
                     R"({"format": "scanmerge-plan-1", "potential": 4,
                         "selected": [{"order": 1, "potential_id": 3, "position": [1, 2, 0.5],
                                       "score": 12.5, "images": ["img_1.png"]}]})");
  if (merged) {
    geom::WriteColmapBinary(model, (root / "merged" / "sparse").string());
    WriteJsonFile(root / "merged" / "scans.json",
                  {{"format", "scanmerge-merged-1"},
                   {"scale", 2.0},
                   {"scans", {{{"name", "scan_a"}, {"sfm_from_scan", Sim3ToJson(kMergedFromA)}}}},
                   {"metric_from_sfm", Sim3ToJson(geom::Sim3())}});
  }
}

tinygltf::Model LoadGlb(const fs::path& path) {
  tinygltf::TinyGLTF loader;
  tinygltf::Model model;
  std::string err, warn;
  EXPECT_TRUE(loader.LoadBinaryFromFile(&model, &err, &warn, path.string())) << err;
  return model;
}

const tinygltf::Node* FindNode(const tinygltf::Model& model, const std::string& name) {
  for (const tinygltf::Node& node : model.nodes) {
    if (node.name == name) return &node;
  }
  return nullptr;
}

const geom::PlyScalarField* Scalar(const geom::PlyData& data, const std::string& name) {
  for (const geom::PlyScalarField& field : data.scalars) {
    if (field.name == name) return &field;
  }
  return nullptr;
}

TEST(ExportStageTest, WritesEveryFileWithTheMergedTransforms) {
  testing::ScopedTempDir dir;
  MakeWorkspace(dir.path(), /*merged=*/true);
  const Workspace workspace(dir.path());
  const ExportSummary summary = RunExportStage(workspace, ExportOptions());
  EXPECT_EQ(summary.outcome, StageOutcome::kRan);
  EXPECT_EQ(summary.sfm_points, 3);
  EXPECT_EQ(summary.cameras, 2);
  EXPECT_EQ(summary.mesh_triangles, 2);
  EXPECT_EQ(summary.planned_stations, 1);
  EXPECT_TRUE(summary.refined_model);
  ASSERT_EQ(summary.scans.size(), 2u);
  EXPECT_EQ(summary.scans[0].source, PlacementSource::kMerged);
  EXPECT_EQ(summary.scans[1].source, PlacementSource::kNone);  // scan_b: nothing at all
  EXPECT_EQ(summary.scans[0].points_in_scene, 200);

  const fs::path out = dir.path() / "export";
  // scene.glb: names, counts and the scan's transform.
  const tinygltf::Model scene = LoadGlb(out / "scene.glb");
  for (const char* name :
       {"world", "sfm_points", "laser_scans", "scan_a", "scan_b", "sfm_mesh", "cameras",
        "img_1.png", "img_2.png", "camera_frusta", "planned_stations", "planned_03"}) {
    EXPECT_NE(FindNode(scene, name), nullptr) << name;
  }
  EXPECT_EQ(scene.cameras.size(), 2u);
  const tinygltf::Node* scan_a = FindNode(scene, "scan_a");
  ASSERT_NE(scan_a, nullptr);
  EXPECT_EQ(scan_a->scale, (std::vector<double>{2, 2, 2}));
  EXPECT_NEAR(scan_a->rotation[3], kMergedFromA.rotation.w(), 1e-12);
  EXPECT_EQ(scan_a->extras.Get("transform_source").Get<std::string>(), "merged");
  const tinygltf::Primitive& points = scene.meshes[scan_a->mesh].primitives[0];
  EXPECT_EQ(points.mode, TINYGLTF_MODE_POINTS);
  EXPECT_EQ(scene.accessors[points.attributes.at("POSITION")].count, 200u);
  EXPECT_EQ(points.attributes.count("COLOR_0"), 1u);
  EXPECT_DOUBLE_EQ(FindNode(scene, "planned_03")->extras.Get("score").Get<double>(), 12.5);

  // merged.ply: SfM then laser points, told apart by `source`, scans by `scan_id`.
  const geom::PlyData merged = geom::ReadPly((out / "merged.ply").string());
  EXPECT_EQ(geom::ReadPlyHeader((out / "merged.ply").string()).format,
            geom::PlyFormat::kBinaryLittleEndian);
  ASSERT_EQ(merged.points.size(), 3u + 200u + 12u);
  EXPECT_TRUE(merged.points.HasColors());
  const geom::PlyScalarField* source = Scalar(merged, "source");
  const geom::PlyScalarField* scan_id = Scalar(merged, "scan_id");
  ASSERT_NE(source, nullptr);
  ASSERT_NE(scan_id, nullptr);
  EXPECT_EQ(source->values[0], 0.0f);
  EXPECT_EQ(scan_id->values[2], -1.0f);
  EXPECT_EQ(source->values[3], 1.0f);
  EXPECT_EQ(scan_id->values[3], 0.0f);
  EXPECT_EQ(scan_id->values[3 + 200], 1.0f);
  const Eigen::Vector3d expected = kMergedFromA * Eigen::Vector3d(-2, 3, 0);
  EXPECT_TRUE(merged.points.xyz[3].cast<double>().isApprox(expected, 1e-6));
  EXPECT_EQ(merged.points.rgb[3 + 200], (geom::Rgb8{128, 128, 128}));  // scan_b: flat intensity

  // Each scan alone in the SfM frame.
  const geom::PointCloud alone = geom::ReadPlyPoints((out / "scans" / "scan_a.ply").string());
  ASSERT_EQ(alone.size(), 200u);
  EXPECT_TRUE(alone.xyz[0].cast<double>().isApprox(expected, 1e-6));

  // MeshLab: the workspace's own PLY with its 4x4.
  const std::string mlp = testing::ReadBytes((out / "scans.mlp").string());
  EXPECT_NE(mlp.find("filename=\"../scans/scan_a.ply\""), std::string::npos) << mlp;
  EXPECT_NE(mlp.find("<MLMatrix44>"), std::string::npos);
  const Eigen::Matrix4d m = kMergedFromA.ToMatrix4();
  char first_row[128];
  std::snprintf(first_row, sizeof(first_row), "%.17g %.17g", m(0, 0), m(0, 1));
  EXPECT_NE(mlp.find(first_row), std::string::npos) << mlp;

  // The refined model, readable.
  const geom::Reconstruction refined = geom::ReadColmapModel((out / "sparse").string());
  EXPECT_EQ(refined.images.size(), 2u);
  EXPECT_EQ(refined.points3D.size(), 3u);

  const nlohmann::json json = ReadJsonFile(out / "summary.json");
  EXPECT_EQ(json["format"], "scanmerge-export-1");
  EXPECT_EQ(json["scans"][0]["transform_source"], "merged");
  const std::string html = testing::ReadBytes((out / "report.html").string());
  EXPECT_NE(html.find("scanmerge-export-1"), std::string::npos);
  EXPECT_NE(html.find("<li>no plan/potential.json"), std::string::npos);  // notes, one a line

  // Unchanged inputs: skipped.
  EXPECT_EQ(RunExportStage(workspace, ExportOptions()).outcome, StageOutcome::kSkipped);
}

TEST(ExportStageTest, FallsBackToThePriorAndDecimatesToTheBudget) {
  testing::ScopedTempDir dir;
  MakeWorkspace(dir.path(), /*merged=*/false);
  ExportOptions options;
  options.max_points = 53;
  options.SetWhat("scans,cameras");
  const ExportSummary summary = RunExportStage(Workspace(dir.path()), options);
  EXPECT_EQ(summary.scans[0].source, PlacementSource::kPrior);
  EXPECT_FALSE(summary.refined_model);
  EXPECT_FALSE(fs::exists(dir.path() / "export" / "sparse"));
  // 53 * 200 / 212 = 50 and 53 * 12 / 212 = 3.
  EXPECT_EQ(summary.scans[0].points_in_scene, 50);
  EXPECT_EQ(summary.scans[1].points_in_scene, 3);
  bool noted = false;
  for (const std::string& note : summary.notes)
    noted |= note.find("placed by prior") != std::string::npos;
  EXPECT_TRUE(noted);
  const tinygltf::Model scene = LoadGlb(dir.path() / "export" / "scene.glb");
  EXPECT_EQ(FindNode(scene, "sfm_points"), nullptr);
  EXPECT_EQ(FindNode(scene, "sfm_mesh"), nullptr);
  EXPECT_EQ(FindNode(scene, "scan_a")->translation, (std::vector<double>{0, 0.5, 0}));
  const geom::PointCloud alone =
      geom::ReadPlyPoints((dir.path() / "export" / "scans" / "scan_a.ply").string());
  EXPECT_EQ(alone.xyz[0], Eigen::Vector3f(-2.0f, 3.5f, 0.0f));
}

TEST(ExportStageTest, BadInputNamesTheFileAndWritesNothing) {
  testing::ScopedTempDir dir;
  MakeWorkspace(dir.path(), /*merged=*/true);
  testing::WriteText((dir.path() / "merged" / "scans.json").string(),
                     R"({"format": "scanmerge-merged-1", "scans": [{"name": "scan_a"}]})");
  try {
    RunExportStage(Workspace(dir.path()), ExportOptions());
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.file(), (dir.path() / "merged" / "scans.json").string());
    EXPECT_EQ(e.where(), "scans[0].sfm_from_scan");
  }
  EXPECT_FALSE(fs::exists(dir.path() / "export"));
  ExportOptions options;
  EXPECT_THROW(options.SetWhat("sfm,points"), Error);
  options.max_points = 0;
  EXPECT_THROW(options.Check(), Error);
  testing::WriteText((dir.path() / "plan" / "stations.json").string(), R"([{"id": 1}])");
  fs::remove_all(dir.path() / "merged");
  try {
    RunExportStage(Workspace(dir.path()), ExportOptions());
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.where(), "[0].position");
  }
  EXPECT_FALSE(fs::exists(dir.path() / "export"));
}

TEST(CompareTest, RendersTheLaserPointsIntoTheCamera) {
  testing::ScopedTempDir dir;
  MakeWorkspace(dir.path(), /*merged=*/false);
  fs::remove(dir.path() / "scans" / "scan_b.ply");
  CompareOptions options;
  options.image = "img_1.png";
  options.fill_radius = 0.0f;
  const CompareSummary summary = RunCompare(Workspace(dir.path()), options);
  EXPECT_EQ(summary.backend, "cpu");
  EXPECT_EQ(summary.laser_points, 200);
  EXPECT_GT(summary.covered, 50);
  EXPECT_EQ(summary.files.size(), 7u);
  const fs::path out = dir.path() / "export" / "compare";
  const render::Image<geom::Rgb8> rendered =
      render::ReadColorImage((out / "img_1.rendered.png").string());
  // The principal point's pixel shows the laser point the rasterization rule (render/splat.h)
  // gives it: of those landing there, all at the wall's depth, the lowest index.
  const render::SplatProjection projection = render::SplatProjection::FromView(
      {geom::Camera::Pinhole(1, 64, 48, 40.0, 40.0, 32.0, 24.0), CamFromWorld()}, 1e-3f);
  const geom::PointCloud wall = geom::ReadPlyPoints((dir.path() / "scans" / "scan_a.ply").string());
  geom::Rgb8 expected = {0, 0, 0};
  for (size_t i = wall.size(); i-- > 0;) {
    int px, py;
    float z;
    const Eigen::Vector3f in_sfm = wall.xyz[i] + Eigen::Vector3f(0, 0.5f, 0);
    if (projection.Project(in_sfm, &px, &py, &z) && px == 32 && py == 24) expected = wall.rgb[i];
  }
  ASSERT_EQ(expected[0], 200);
  EXPECT_EQ(rendered(32, 24), expected);
  const render::Image<geom::Rgb8> side =
      render::ReadColorImage((out / "img_1.side_by_side.png").string());
  EXPECT_EQ(side.width, 128);
  EXPECT_EQ(side(0, 0), (geom::Rgb8{90, 90, 90}));
  EXPECT_EQ(side(64 + 32, 24), expected);
  const render::Image<geom::Rgb8> overlay =
      render::ReadColorImage((out / "img_1.overlay.png").string());
  for (int c = 0; c < 3; ++c) EXPECT_EQ(overlay(32, 24)[c], (90 + expected[c] + 1) / 2);
  const nlohmann::json json = ReadJsonFile(out / "img_1.json");
  EXPECT_EQ(json["placements"][0]["transform_source"], "prior");

  options.image = "missing.png";
  EXPECT_THROW(RunCompare(Workspace(dir.path()), options), Error);
  options.image = "img_2.png";
  fs::remove(dir.path() / "images" / "img_2.png");
  EXPECT_THROW(RunCompare(Workspace(dir.path()), options), Error);
}

TEST(UndistortTest, InvertsRadialDistortion) {
  geom::Camera camera;
  camera.model = geom::CameraModel::kSimpleRadial;
  camera.width = 40;
  camera.height = 30;
  camera.params = {30.0, 20.0, 15.0, -0.2};
  const geom::Camera pinhole = geom::Camera::Pinhole(1, 40, 30, 30, 30, 20, 15);
  // A distorted image whose colour encodes the distorted x coordinate.
  render::Image<geom::Rgb8> image(40, 30, {0, 0, 0});
  for (int y = 0; y < 30; ++y) {
    for (int x = 0; x < 40; ++x) image(x, y) = {static_cast<uint8_t>(5 * x), 0, 0};
  }
  const render::Image<geom::Rgb8> out = Undistort(image, camera, pinhole);
  // The undistorted pixel (x, 15) comes from the distorted column camera.ImgFromCam(ray).
  for (int x : {2, 10, 30}) {
    const Eigen::Vector2d xy = pinhole.CamFromImg(Eigen::Vector2d(x + 0.5, 15.5));
    const double source = camera.ImgFromCam(Eigen::Vector3d(xy.x(), xy.y(), 1)).x() - 0.5;
    EXPECT_NEAR(out(x, 15)[0], 5 * source, 0.51) << x;
  }
  EXPECT_EQ(out(20, 15)[0], image(20, 15)[0]);  // the principal point does not move
}

TEST(HtmlReportTest, Base64AndEscape) {
  EXPECT_EQ(Base64(""), "");
  EXPECT_EQ(Base64("f"), "Zg==");
  EXPECT_EQ(Base64("fo"), "Zm8=");
  EXPECT_EQ(Base64("foo"), "Zm9v");
  EXPECT_EQ(Base64("foobar"), "Zm9vYmFy");
  EXPECT_EQ(Base64(std::string("\xff\x00\x10", 3)), "/wAQ");
  EXPECT_EQ(HtmlEscape("<a href=\"x\">&'"), "&lt;a href=&quot;x&quot;&gt;&amp;&#39;");
}

TEST(HtmlReportTest, ShowsEverySummaryAsTablesWithImagesInline) {
  testing::ScopedTempDir dir;
  MakeWorkspace(dir.path(), /*merged=*/false);
  testing::WriteText((dir.path() / "coarse" / "summary.json").string(),
                     R"({"format": "scanmerge-coarse-summary-1", "scans": [
                         {"scan": "scan_a", "status": "registered", "reason": "", "inliers": 41},
                         {"scan": "scan_b", "status": "left_out", "reason": "<few>", "inliers": 2}]})");
  testing::WriteText((dir.path() / "plan" / "coverage.csv").string(),
                     "t_c,scans,coverage\n0.0625,2,0.4\n0.125,3,0.6\n0.25,5,0.8\n");
  render::WriteImage((dir.path() / "plan" / "plan.png").string(),
                     render::Image<geom::Rgb8>(8, 8, {1, 2, 3}));
  testing::WriteText((dir.path() / "eval" / "report.json").string(), "{not json");
  const fs::path out = dir.path() / "report.html";
  const HtmlReportSummary summary = WriteHtmlReport(Workspace(dir.path()), out);
  const std::string html = testing::ReadBytes(out.string());
  EXPECT_EQ(html.rfind("<!DOCTYPE html>", 0), 0u);
  EXPECT_NE(html.find("<th>status</th>"), std::string::npos);
  EXPECT_NE(html.find("<td>left_out</td>"), std::string::npos);
  EXPECT_NE(html.find("&lt;few&gt;"), std::string::npos);
  EXPECT_NE(html.find("<td class=\"num\">41</td>"), std::string::npos);
  EXPECT_NE(html.find("<polyline"), std::string::npos);  // the coverage plot
  EXPECT_NE(html.find("src=\"data:image/png;base64,"), std::string::npos);
  EXPECT_NE(html.find("could not be read or parsed"), std::string::npos);  // eval/report.json
  EXPECT_NE(html.find("<th>3D points</th>"), std::string::npos);
  EXPECT_EQ(html.find("src=\"http"), std::string::npos);
  EXPECT_EQ(html.find("<script"), std::string::npos);
  EXPECT_EQ(summary.images, 1);
  EXPECT_GE(summary.tables, 3);
  EXPECT_GE(summary.sections, 3);
}

}  // namespace
}  // namespace scanmerge::pipeline
