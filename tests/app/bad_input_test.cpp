// Bad input to the stages themselves (the readers' corpora are tested in tests/geom/), through the
// command line: each case is one exact line naming the file and the place, exit code 2, and the
// workspace unchanged; or, where the input is still usable, a warning and an entry in the stage's
// own output saying what was done with it. Workspaces are small and hand-made: a 64 x 48 camera,
// a wall of laser points 3 m in front of the scan, the captured images from assets/bad/match/.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include <gtest/gtest.h>

#include "geom/colmap_io.h"
#include "geom/ply.h"
#include "geom/reconstruction.h"
#include "test_util.h"

namespace scanmerge {
namespace {

namespace fs = std::filesystem;

const fs::path kBad = testing::AssetsDir() / "bad";

struct Result {
  int exit_code;
  std::string output;  // stdout and stderr together
};

Result RunCli(const std::string& args) {
  Result result;
  result.output = testing::RunCommand(
      "GLIBC_TUNABLES=glibc.malloc.hugetlb=1 " + std::string(SCANMERGE_EXE) + " " + args,
      &result.exit_code);
  return result;
}

// The last line of a command's output, without its newline.
std::string LastLine(const std::string& output) {
  std::string text = output;
  while (!text.empty() && text.back() == '\n') text.pop_back();
  const size_t newline = text.rfind('\n');
  return newline == std::string::npos ? text : text.substr(newline + 1);
}

// Every file under `root` with its bytes: what "the workspace is unchanged" compares.
std::map<std::string, std::string> Snapshot(const fs::path& root) {
  std::map<std::string, std::string> files;
  for (const fs::directory_entry& entry : fs::recursive_directory_iterator(root)) {
    if (entry.is_regular_file()) {
      files[fs::relative(entry.path(), root).string()] = testing::ReadBytes(entry.path().string());
    }
  }
  return files;
}

// A stage run that must fail: exit code 2, `error` as the output's last line and only error line
// (no line of a library's own either), and no file of the workspace written, changed or removed.
void ExpectRejected(const fs::path& ws, const std::string& args, const std::string& error) {
  const std::map<std::string, std::string> before = Snapshot(ws);
  const Result r = RunCli(args);
  EXPECT_EQ(r.exit_code, 2) << args << "\n" << r.output;
  EXPECT_EQ(LastLine(r.output), "scanmerge: error: " + error) << args << "\n" << r.output;
  EXPECT_EQ(r.output.find("scanmerge: error:"), r.output.rfind("scanmerge: error:")) << r.output;
  EXPECT_EQ(r.output.find("libpng"), std::string::npos) << r.output;  // no library's own line
  EXPECT_TRUE(Snapshot(ws) == before) << args << ": the workspace changed";
}

// A camera pose at `centre` looking along +x (COLMAP: x right, y down, z forward).
geom::Rigid3 LookingAlongX(const Eigen::Vector3d& centre) {
  Eigen::Matrix3d world_from_cam;
  world_from_cam << Eigen::Vector3d(0, -1, 0), Eigen::Vector3d(0, 0, -1), Eigen::Vector3d(1, 0, 0);
  const Eigen::Quaterniond cam_from_world(world_from_cam.transpose());
  return geom::Rigid3(cam_from_world, -(cam_from_world * centre));
}

// Two images g1.png, g2.png of a 64 x 48 camera near the origin, looking at the wall x = 3, and the
// first `num_points` of a 3 x 3 grid of wall points seen by both.
geom::Reconstruction Model(int num_points) {
  geom::Reconstruction model;
  model.cameras.Add(1, geom::Camera::Pinhole(1, 64, 48, 32, 32, 32, 24));
  const geom::Camera& camera = *model.cameras.Find(1);
  const Eigen::Vector3d centres[2] = {{0.3, 0.0, 0.0}, {0.0, 0.3, 0.0}};
  for (uint32_t id = 1; id <= 2; ++id) {
    geom::Image image;
    image.image_id = id;
    image.camera_id = 1;
    // Appended, not "g" + ...: GCC 12 warns (-Wrestrict) on `const char* + std::string&&`.
    image.name = "g";
    image.name += std::to_string(id) + ".png";
    image.cam_from_world = LookingAlongX(centres[id - 1]);
    model.images.Add(id, image);
  }
  for (int p = 0; p < num_points; ++p) {
    geom::Point3D point;
    point.point3D_id = static_cast<uint64_t>(p + 1);
    point.xyz = Eigen::Vector3d(3.0, 0.5 * (p % 3 - 1), 0.4 * (p / 3 - 1));
    for (uint32_t id = 1; id <= 2; ++id) {
      geom::Image& image = *model.images.Find(id);
      geom::Point2D observation;
      observation.xy = camera.ImgFromCam(image.cam_from_world * point.xyz);
      observation.point3D_id = point.point3D_id;
      point.track.push_back({id, static_cast<uint32_t>(image.points2D.size())});
      image.points2D.push_back(observation);
    }
    model.points3D.Add(point.point3D_id, point);
  }
  return model;
}

// The wall x = 3 m, 4 x 3 m at 5 cm spacing, in 40 cm blocks of colour (or none).
geom::PointCloud Wall(bool colour) {
  geom::PointCloud cloud;
  for (int j = 0; j <= 60; ++j) {
    for (int i = 0; i <= 80; ++i) {
      cloud.xyz.emplace_back(3.0f, -2.0f + 0.05f * i, -1.5f + 0.05f * j);
      if (colour) {
        const int block = (i / 8) * 7 + (j / 8) * 13;
        cloud.rgb.push_back({static_cast<uint8_t>(block * 37 % 256),
                             static_cast<uint8_t>(block * 91 % 256),
                             static_cast<uint8_t>(block * 53 % 256)});
      }
    }
  }
  return cloud;
}

void WriteSidecar(const fs::path& path, double x) {
  testing::WriteText(path.string(),
                     "{\"format\": \"scanmerge-scan-1\", \"name\": \"" + path.stem().string() +
                         "\", \"sfm_from_scan_prior\": {\"rotation_wxyz\": [1, 0, 0, 0], "
                         "\"translation\": [" +
                         std::to_string(x) + ", 0, 0]}}\n");
}

// sparse/ (text), scans/s.ply with its sidecar (the scan frame is the SfM frame), images/.
fs::path MakeWorkspace(const fs::path& dir) {
  const fs::path ws = dir / "ws";
  fs::create_directories(ws / "sparse");
  fs::create_directories(ws / "scans");
  fs::create_directories(ws / "images");
  geom::WriteColmapText(Model(9), (ws / "sparse").string());
  geom::WritePly((ws / "scans" / "s.ply").string(), Wall(true));
  WriteSidecar(ws / "scans" / "s.json", 0.0);
  for (const char* name : {"g1.png", "g2.png"}) {
    fs::copy_file(kBad / "match" / "blocks_64x48.png", ws / "images" / name);
  }
  return ws;
}

std::string Synth(const fs::path& ws) {
  return "synth --workspace " + ws.string() + " --backend cpu --face-size 32";
}
std::string Match(const fs::path& ws) { return "match --workspace " + ws.string(); }

// A workspace that synth has run on.
fs::path MakeSynthesizedWorkspace(const fs::path& dir) {
  const fs::path ws = MakeWorkspace(dir);
  const Result synth = RunCli(Synth(ws));
  EXPECT_EQ(synth.exit_code, 0) << synth.output;
  return ws;
}

nlohmann::json ReadJson(const fs::path& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

// --- match: the captured images ---

TEST(BadMatchInput, MissingWronglySizedAndUnreadableImages) {
  testing::ScopedTempDir dir;
  const fs::path ws = MakeSynthesizedWorkspace(dir.path());
  // The fixture itself is sound: what each case below breaks is all that is wrong. Its matches/
  // must then survive every failed run unchanged.
  const Result match = RunCli(Match(ws));
  ASSERT_EQ(match.exit_code, 0) << match.output;
  const nlohmann::json matches = ReadJson(ws / "matches" / "s.json");
  EXPECT_EQ(matches.at("scan"), "s");
  EXPECT_EQ(matches.at("pairs").size(), 2u);  // face_px with both images
  const std::string force = Match(ws) + " --force";

  const fs::path g1 = ws / "images" / "g1.png";
  fs::remove(g1);
  ExpectRejected(ws, force, g1.string() + ": missing: the SfM model lists it as image 1");

  fs::copy_file(kBad / "match" / "blocks_32x24.png", g1);
  ExpectRejected(
      ws, force,
      g1.string() + ": 32 x 24 pixels, but image 1 of the SfM model has camera 1 of 64 x 48");

  fs::copy_file(kBad / "match" / "truncated_64x48.png", g1, fs::copy_options::overwrite_existing);
  ExpectRejected(ws, force,
                 g1.string() +
                     ": byte 33: truncated PNG: its IDAT chunk needs 309 bytes, the file ends 179 "
                     "bytes on");

  fs::copy_file(kBad / "match" / "not_an_image.png", g1, fs::copy_options::overwrite_existing);
  ExpectRejected(ws, force, g1.string() + ": cannot read image: Not a PNG file");
}

// --- synth: the scans and their sidecars ---

TEST(BadScanInput, ScanWithoutColourIsSynthesisedGreyWithANote) {
  testing::ScopedTempDir dir;
  const fs::path ws = MakeWorkspace(dir.path());
  geom::WritePly((ws / "scans" / "s.ply").string(), Wall(false));
  const Result synth = RunCli(Synth(ws));
  ASSERT_EQ(synth.exit_code, 0) << synth.output;
  const std::string note =
      "no laser colour or intensity: the views are uniform grey 128, with little for SIFT to match";
  EXPECT_NE(synth.output.find("[warning] synth s: " + note), std::string::npos) << synth.output;
  const nlohmann::json meta = ReadJson(ws / "synth" / "s" / "meta.json");
  const nlohmann::json& notes = meta.at("notes");
  EXPECT_NE(std::find(notes.begin(), notes.end(), note), notes.end()) << meta.dump(2);
}

TEST(BadScanInput, EmptyScanIsAnError) {
  testing::ScopedTempDir dir;
  const fs::path ws = MakeWorkspace(dir.path());
  const fs::path scan = ws / "scans" / "s.ply";
  fs::copy_file(kBad / "scans" / "empty.ply", scan, fs::copy_options::overwrite_existing);
  ExpectRejected(ws, Synth(ws), scan.string() + ": the scan holds no point");
}

TEST(BadScanInput, NonFinitePointsAreRejectedNamingThePoint) {
  testing::ScopedTempDir dir;
  const fs::path ws = MakeWorkspace(dir.path());
  const fs::path ply = ws / "scans" / "s.ply";
  fs::copy_file(kBad / "ply" / "nan_coordinate.ply", ply, fs::copy_options::overwrite_existing);
  ExpectRejected(
      ws, Synth(ws),
      ply.string() + ": line 9: vertex 1 has a non-finite coordinate (1.000000, nan, 0.000000)");
  fs::remove(ply);
  const fs::path ptx = ws / "scans" / "s.ptx";
  fs::copy_file(kBad / "ptx" / "point_nan.ptx", ptx);
  ExpectRejected(ws, Synth(ws),
                 ptx.string() + ": line 12: expected a finite number (x), got 'nan'");
}

TEST(BadScanInput, MissingSidecarMeansNoPriorAndSaysSo) {
  testing::ScopedTempDir dir;
  const fs::path ws = MakeWorkspace(dir.path());
  fs::remove(ws / "scans" / "s.json");
  const Result synth = RunCli(Synth(ws));
  ASSERT_EQ(synth.exit_code, 0) << synth.output;
  const nlohmann::json meta = ReadJson(ws / "synth" / "s" / "meta.json");
  ASSERT_EQ(meta.at("notes").size(), 1u) << meta.dump(2);
  EXPECT_EQ(meta.at("notes")[0], "no sfm_from_scan_prior (scans/s.json): aerial views skipped");
  // match then pairs no ground image with it, and warns.
  const Result match = RunCli(Match(ws));
  ASSERT_EQ(match.exit_code, 0) << match.output;
  EXPECT_NE(match.output.find("match: scan s has no prior pose (scans/s.json): no ground-view "
                              "pairs"),
            std::string::npos)
      << match.output;
  EXPECT_EQ(ReadJson(ws / "matches" / "s.json").at("pairs").size(), 0u);
}

TEST(BadScanInput, MalformedSidecarsAreErrorsNamingTheKey) {
  const std::map<std::string, std::string> cases = {
      {"sidecar_truncated.json", "byte 100: malformed JSON"},
      {"sidecar_root_array.json", "(root): expected an object"},
      {"sidecar_zero_quaternion.json",
       "sfm_from_scan_prior.rotation_wxyz: expected a unit quaternion (w, x, y, z)"},
      {"sidecar_rotation_three_numbers.json",
       "sfm_from_scan_prior.rotation_wxyz: expected an array of 4 numbers"},
      {"sidecar_translation_overflow.json", "byte 124: a number beyond the range of a double"},
      {"sidecar_missing_translation.json", "sfm_from_scan_prior.translation: missing"},
      {"sidecar_indoor_string.json", "indoor: expected true or false"},
  };
  testing::ScopedTempDir dir;
  const fs::path ws = MakeWorkspace(dir.path());
  const fs::path sidecar = ws / "scans" / "s.json";
  for (const auto& [file, error] : cases) {
    SCOPED_TRACE(file);
    fs::copy_file(kBad / "scans" / file, sidecar, fs::copy_options::overwrite_existing);
    ExpectRejected(ws, Synth(ws), sidecar.string() + ": " + error);
  }
}

// --- register: a scan far from every image ---

TEST(BadRegisterInput, ScanFarFromEveryImageIsLeftOutWithTheReason) {
  testing::ScopedTempDir dir;
  const fs::path ws = MakeWorkspace(dir.path());
  geom::WritePly((ws / "scans" / "far.ply").string(), Wall(true));
  WriteSidecar(ws / "scans" / "far.json", 1000.0);
  ASSERT_EQ(RunCli(Synth(ws)).exit_code, 0);
  const Result match = RunCli(Match(ws));
  ASSERT_EQ(match.exit_code, 0) << match.output;
  EXPECT_NE(match.output.find("match: scan far: no captured ground image within 5 m of its prior "
                              "origin (nearest 999.7 m): no ground-view pairs"),
            std::string::npos)
      << match.output;
  const Result reg = RunCli("register --workspace " + ws.string());
  ASSERT_EQ(reg.exit_code, 0) << reg.output;
  const std::string reason =
      "no correspondences: match paired the scan with no captured image (none near its prior, no "
      "aerial view)";
  EXPECT_NE(reg.output.find("far: left out (" + reason + ")"), std::string::npos) << reg.output;
  const nlohmann::json summary = ReadJson(ws / "coarse" / "summary.json");
  ASSERT_EQ(summary.at("scans").size(), 2u);
  EXPECT_EQ(summary.at("scans")[0].at("scan"), "far");
  EXPECT_EQ(summary.at("scans")[0].at("status"), "left_out");
  EXPECT_EQ(summary.at("scans")[0].at("reason"), reason);
  EXPECT_EQ(summary.at("scans")[1].at("scan"), "s");
}

// --- mesh and plan: the SfM model and the user's mesh ---

TEST(BadMeshInput, SparseModelWithoutPointsOrWithOne) {
  testing::ScopedTempDir dir;
  const fs::path ws = MakeWorkspace(dir.path());
  const std::string sparse = (ws / "sparse").string();
  geom::WriteColmapText(Model(0), sparse);
  ExpectRejected(ws, "mesh --workspace " + ws.string(),
                 sparse + ": points3D: the model has no 3D points");
  geom::WriteColmapText(Model(1), sparse);
  ExpectRejected(
      ws, "mesh --workspace " + ws.string(),
      sparse + ": points3D: the points span no volume (fewer than 4 distinct, or coplanar)");
}

TEST(BadMeshInput, PlanWithoutMeshPointsOrStations) {
  testing::ScopedTempDir dir;
  const fs::path ws = MakeWorkspace(dir.path());
  const std::string plan = "plan --workspace " + ws.string();
  ExpectRejected(ws, plan,
                 (ws / "mesh" / "mesh.ply").string() + ": no mesh: run `scanmerge mesh` first");
  geom::Mesh wall;
  wall.vertices = {{3, -2, -2}, {3, 2, -2}, {3, 2, 2}, {3, -2, 2}};
  wall.triangles = {{0, 1, 2}, {0, 2, 3}};
  geom::WritePly(dir.File("wall.ply"), wall);
  const Result mesh = RunCli("mesh --workspace " + ws.string() + " --mesh " + dir.File("wall.ply"));
  ASSERT_EQ(mesh.exit_code, 0) << mesh.output;
  const std::string sparse = (ws / "sparse").string();
  // Two images 0.42 m apart make no potential station (5 within 0.3 m are needed).
  ExpectRejected(ws, plan,
                 sparse +
                     ": images: no ground image station: no 5 or more images share a centre "
                     "(within 0.3 m)");
  geom::WriteColmapText(Model(0), sparse);
  ExpectRejected(ws, plan, sparse + ": points3D: the model has no 3D points");
}

TEST(BadMeshInput, MalformedUserMeshes) {
  const std::map<std::string, std::string> cases = {
      {"obj/nan_vertex.obj", "line 3: expected a finite number (x), got 'nan'"},
      {"obj/empty.obj", "line 1: no vertices: expected 'v' lines in an OBJ mesh"},
      {"ply/face_index_out_of_range.ply",
       "line 14: face 1: vertex index 3 is out of range (the file has 3 vertices)"},
      {"ply/truncated_binary.ply", "byte 184: file ends inside vertex 1 of 2"},
      {"mesh/points_only.ply", "the mesh has no triangles"},
      {"mesh/triangle.stl", "unknown mesh format: expected .ply or .obj"},
  };
  testing::ScopedTempDir dir;
  const fs::path ws = MakeWorkspace(dir.path());
  for (const auto& [file, error] : cases) {
    SCOPED_TRACE(file);
    const fs::path mesh = kBad / file;
    ExpectRejected(ws, "mesh --workspace " + ws.string() + " --mesh " + mesh.string(),
                   mesh.string() + ": " + error);
  }
}

// --- the dangling ids of a COLMAP model, through the stages that read it ---

TEST(BadSparseInput, DanglingIdsAreRejectedByEveryStageThatReadsTheModel) {
  struct Case {
    const char* model;
    const char* file;
    const char* error;
    std::vector<const char*> stages;  // each reader error once through every stage, then one each
  };
  const Case cases[] = {
      {"text_track_missing_image",
       "points3D.txt",
       "line 6: point3D 2's track names image 4, which does not exist",
       {"mesh", "synth", "match", "register"}},
      {"text_dangling_point3D",
       "images.txt",
       "line 6: image 1's 2D point 1 names point3D 99, which does not exist",
       {"synth"}},
      {"bin_dangling_camera",
       "images.bin",
       "byte 412: image 7 names camera 9, which does not exist",
       {}},
  };
  testing::ScopedTempDir dir;
  const fs::path ws = MakeWorkspace(dir.path());
  // synth/ and matches/ of the good model: each stage then gets as far as reading the bad one.
  ASSERT_EQ(RunCli(Synth(ws)).exit_code, 0);
  ASSERT_EQ(RunCli(Match(ws)).exit_code, 0);
  for (const Case& bad : cases) {
    SCOPED_TRACE(bad.model);
    fs::remove_all(ws / "sparse");
    fs::copy(kBad / "colmap" / bad.model, ws / "sparse");
    const std::string error = (ws / "sparse" / bad.file).string() + ": " + bad.error;
    for (const char* stage : bad.stages) {
      ExpectRejected(ws, std::string(stage) + " --workspace " + ws.string(), error);
    }
  }
}

}  // namespace
}  // namespace scanmerge
