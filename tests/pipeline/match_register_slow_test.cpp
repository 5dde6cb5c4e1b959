// Acceptance test of matching and coarse registration on the tiny synthetic world: the CLI runs
// sim, scan (stations 0 and 11), mesh, synth, match and register, and every scan must register
// within 0.5 degrees and 5 cm of the truth.
//
// The truth in the SfM frame. The simulated SfM is the world under a global similarity and a
// smooth drift that grows away from its anchor (sim/sfm_error.h), so near a scan the SfM frame is
// the world under sfm_from_world * DriftAt(scan), which truth/sfm_error.json does not spell out.
// It is measured instead: the SfM points near the scan (truth/points.csv gives each one's true
// world position) fix the local sfm_from_world by Umeyama, and the true sfm_from_scan is that times
// world_from_scan (truth/scans.json).
//
// Set SCANMERGE_TINY_WORKSPACE to a `sim --scale tiny` + `scan --stations 0,11` workspace to copy
// it instead of simulating one (saves about 3 minutes).
#include <cstdlib>
#include <filesystem>
#include <map>
#include <optional>

#include <gtest/gtest.h>

#include "geom/colmap_io.h"
#include "optimize/umeyama.h"
#include "pipeline/correspondences.h"
#include "pipeline/json_io.h"
#include "pipeline/truth_csv.h"
#include "test_util.h"

namespace scanmerge::pipeline {
namespace {

namespace fs = std::filesystem;

constexpr double kDeg = M_PI / 180.0;

std::string Exe() { return SCANMERGE_EXE; }

void RunCli(const std::string& args) {
  int code = 0;
  const std::string output = testing::RunCommand(Exe() + " " + args, &code);
  ASSERT_EQ(code, 0) << args << "\n" << output;
  std::printf("$ scanmerge %s\n%s", args.c_str(), output.c_str());
}

std::map<uint64_t, TruePoint> ReadPointTruth(const fs::path& path) {
  std::map<uint64_t, TruePoint> out;
  for (const TruePoint& point : ReadTruePoints(path)) out.emplace(point.point3D_id, point);
  return out;
}

// sfm_from_world near `centre` (world frame), from the consistent SfM points within `radius`.
geom::Sim3 LocalSfmFromWorld(const geom::Reconstruction& model,
                             const std::map<uint64_t, TruePoint>& truth,
                             const Eigen::Vector3d& centre, double radius, int* used) {
  std::vector<Eigen::Vector3d> world, sfm;
  for (const geom::Point3D& p : model.points3D) {
    const auto it = truth.find(p.point3D_id);
    if (it == truth.end() || !it->second.consistent) continue;
    if ((it->second.world - centre).norm() > radius) continue;
    world.push_back(it->second.world);
    sfm.push_back(p.xyz);
  }
  *used = static_cast<int>(world.size());
  const std::optional<geom::Sim3> fit = optimize::EstimateSim3(world, sfm);
  return fit.value_or(geom::Sim3());
}

TEST(MatchRegisterSlow, TinyWorldScansRegisterWithinHalfDegreeAndFiveCentimetres) {
  ASSERT_TRUE(fs::exists(Exe())) << "build the scanmerge target first: " << Exe();
  testing::ScopedTempDir dir;
  const fs::path ws = dir.path() / "tiny";
  if (const char* source = std::getenv("SCANMERGE_TINY_WORKSPACE")) {
    fs::copy(source, ws, fs::copy_options::recursive);
  } else {
    ASSERT_NO_FATAL_FAILURE(RunCli("sim --scale tiny --out " + ws.string()));
    ASSERT_NO_FATAL_FAILURE(RunCli("scan --workspace " + ws.string() + " --stations 0,11"));
  }
  const std::string at = " --workspace " + ws.string() + " --force";
  ASSERT_NO_FATAL_FAILURE(RunCli("mesh" + at));
  ASSERT_NO_FATAL_FAILURE(RunCli("synth" + at));
  ASSERT_NO_FATAL_FAILURE(RunCli("match" + at));
  ASSERT_NO_FATAL_FAILURE(RunCli("register" + at));

  const nlohmann::json scans = ReadJsonFile(ws / "truth" / "scans.json");
  const geom::Reconstruction model = geom::ReadColmapModel((ws / "sparse").string());
  const std::map<uint64_t, TruePoint> truth = ReadPointTruth(ws / "truth" / "points.csv");
  const geom::Sim3 global = Sim3FromJson(
      ReadJsonFile(ws / "truth" / "sfm_error.json")["sfm_from_world"], "sfm_error.json", "");
  ASSERT_EQ(scans.size(), 2u);
  for (const auto& [name, item] : scans.items()) {
    SCOPED_TRACE(name);
    const geom::Rigid3 world_from_scan =
        RigidFromJson(item["world_from_scan"], "scans.json", name + ".world_from_scan");
    const CoarseRegistration coarse = ReadCoarseRegistration(ws / "coarse" / (name + ".json"));
    ASSERT_EQ(coarse.status, CoarseStatus::kRegistered) << coarse.reason;
    int used = 0;
    const geom::Sim3 local =
        LocalSfmFromWorld(model, truth, world_from_scan.translation, 10.0, &used);
    ASSERT_GE(used, 30) << "too few SfM points near the scan to fix the local frame";
    const geom::Sim3 expected = local * geom::Sim3(world_from_scan);
    const geom::Sim3 without_drift = global * geom::Sim3(world_from_scan);
    const double angle = geom::AngleBetween(coarse.sfm_from_scan.rotation, expected.rotation);
    const double offset = (coarse.sfm_from_scan.translation - expected.translation).norm();
    std::printf(
        "%s: %zu ground + %zu aerial inliers of %d; error %.3f deg, %.2f cm, scale %.5f vs %.5f "
        "(local frame from %d SfM points); against the drift-free frame %.3f deg, %.2f cm\n",
        name.c_str(), coarse.inliers_ground.size(), coarse.inliers_aerial.size(),
        coarse.correspondences, angle / kDeg, 100.0 * offset, coarse.sfm_from_scan.scale,
        expected.scale, used,
        geom::AngleBetween(coarse.sfm_from_scan.rotation, without_drift.rotation) / kDeg,
        100.0 * (coarse.sfm_from_scan.translation - without_drift.translation).norm());
    EXPECT_LT(angle, 0.5 * kDeg);
    EXPECT_LT(offset, 0.05);
  }
  // The figures of both stages are there.
  EXPECT_FALSE(fs::is_empty(ws / "matches" / "figures"));
  EXPECT_FALSE(fs::is_empty(ws / "coarse" / "figures"));
}

}  // namespace
}  // namespace scanmerge::pipeline
