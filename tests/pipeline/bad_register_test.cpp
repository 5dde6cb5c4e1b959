// A scan far from every image (its sidecar's prior 1 km off the site): match pairs it with nothing,
// register leaves it out with the reason in coarse/summary.json, and merge still runs on the rest.
// Known answer: the good scan's correspondences are exact, so it registers at the true similarity.
#include <cmath>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "geom/colmap_io.h"
#include "geom/ply.h"
#include "pipeline/correspondences.h"
#include "pipeline/json_io.h"
#include "pipeline/merge_stage.h"
#include "pipeline/register_stage.h"
#include "test_util.h"

namespace scanmerge::pipeline {
namespace {

namespace fs = std::filesystem;

const geom::Sim3 kSfmFromScan(1.02,
                              Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ())),
                              Eigen::Vector3d(1.0, -0.5, 0.2));

void WriteSidecar(const fs::path& path, const geom::Rigid3& prior) {
  WriteJsonFile(path, {{"format", "scanmerge-scan-1"},
                       {"name", path.stem().string()},
                       {"sfm_from_scan_prior", RigidToJson(prior)}});
}

// 12 cameras on a ring of radius 8 m looking at a 4 m cube of 200 track points, every point seen
// by every camera that has it in view; scan "good" holds the points (in its frame) with one exact
// track correspondence each, in turn from each of its images; scan "far" holds them too, but its
// prior is 1 km away and match gave it no pair.
void WriteWorkspace(const fs::path& root) {
  geom::Reconstruction model;
  model.cameras.Add(1, geom::Camera::Pinhole(1, 640, 480, 400, 400, 320, 240));
  const geom::Camera& camera = *model.cameras.Find(1);
  for (uint64_t id = 1; id <= 200; ++id) {
    geom::Point3D p;
    p.point3D_id = id;
    // A deterministic spread over the cube [-2, 2]^3 (golden-ratio sequences).
    p.xyz = Eigen::Vector3d(4.0 * std::fmod(0.618034 * id, 1.0) - 2.0,
                            4.0 * std::fmod(0.754878 * id, 1.0) - 2.0,
                            4.0 * std::fmod(0.569840 * id, 1.0) - 2.0);
    model.points3D.Add(id, p);
  }
  for (uint32_t j = 0; j < 12; ++j) {
    const double a = 2.0 * M_PI * j / 12.0;
    const Eigen::Vector3d centre(8.0 * std::cos(a), 8.0 * std::sin(a), 1.0);
    geom::Image image;
    image.image_id = j + 1;
    image.camera_id = 1;
    image.name = "ring" + std::to_string(j) + ".png";
    image.cam_from_world = geom::LookAt(centre, Eigen::Vector3d::Zero());
    for (geom::Point3D& p : model.points3D) {
      const Eigen::Vector3d in_cam = image.cam_from_world * p.xyz;
      const Eigen::Vector2d xy = camera.ImgFromCam(in_cam);
      if (in_cam.z() <= 0 || xy.x() < 0 || xy.y() < 0 || xy.x() > 640 || xy.y() > 480) continue;
      geom::Point2D observation;
      observation.xy = xy;
      observation.point3D_id = p.point3D_id;
      p.track.push_back({image.image_id, static_cast<uint32_t>(image.points2D.size())});
      image.points2D.push_back(observation);
    }
    model.images.Add(image.image_id, image);
  }
  fs::create_directories(root / "sparse");
  geom::WriteColmapBinary(model, (root / "sparse").string());

  const geom::Sim3 scan_from_sfm = kSfmFromScan.Inverse();
  ScanMatches good;
  good.scan = "good";
  geom::PointCloud cloud;
  ViewImagePair pair;
  pair.view = "face_px";
  for (const geom::Point3D& p : model.points3D) {
    if (p.track.empty()) continue;
    // Each in another image, so that the images fix the scale.
    const geom::TrackElement& seen = p.track[good.correspondences.size() % p.track.size()];
    Correspondence c;
    c.kind = CorrespondenceKind::kGround;
    c.view = "face_px";
    c.image_id = seen.image_id;
    c.xy_captured = model.images.Find(seen.image_id)->points2D[seen.point2D_idx].xy;
    c.laser_index = static_cast<int64_t>(cloud.size());
    c.point_in_scan = scan_from_sfm * p.xyz;
    c.point_in_sfm = p.xyz;
    c.source = SfmPointSource::kTrack;
    c.point3D_id = static_cast<int64_t>(p.point3D_id);
    c.range = c.point_in_scan.norm();
    cloud.xyz.push_back(c.point_in_scan.cast<float>());
    good.correspondences.push_back(c);
  }
  pair.image = "ring0.png";
  pair.image_id = 1;
  pair.raw = pair.verified = pair.kept = static_cast<int>(good.correspondences.size());
  good.pairs.push_back(pair);

  fs::create_directories(root / "scans");
  fs::create_directories(root / "matches");
  geom::WritePly((root / "scans" / "good.ply").string(), cloud);
  geom::WritePly((root / "scans" / "far.ply").string(), cloud);
  WriteSidecar(root / "scans" / "good.json",
               geom::Rigid3(kSfmFromScan.rotation, kSfmFromScan.translation));
  WriteSidecar(root / "scans" / "far.json",
               geom::Rigid3(kSfmFromScan.rotation,
                            kSfmFromScan.translation + Eigen::Vector3d(1000.0, 0.0, 0.0)));
  WriteScanMatches(root / "matches" / "good.json", good);
  ScanMatches far;
  far.scan = "far";
  WriteScanMatches(root / "matches" / "far.json", far);
}

TEST(BadRegisterInput, FarScanIsLeftOutAndMergeRunsOnTheRest) {
  testing::ScopedTempDir dir;
  WriteWorkspace(dir.path());
  const Workspace ws(dir.path());
  RegisterStageOptions options;
  options.figures_per_scan = 0;  // no images/ here
  const RegisterStageSummary summary = RunRegisterStage(ws, options, false);
  ASSERT_EQ(summary.scans.size(), 2u);

  const std::string reason =
      "no correspondences: match paired the scan with no captured image (none near its prior, no "
      "aerial view)";
  const CoarseSummary coarse = ReadCoarseSummary(ws.coarse() / "summary.json");
  ASSERT_EQ(coarse.scans.size(), 2u);
  EXPECT_EQ(coarse.scans[0].scan, "far");
  EXPECT_EQ(coarse.scans[0].status, CoarseStatus::kLeftOut);
  EXPECT_EQ(coarse.scans[0].reason, reason);
  EXPECT_EQ(coarse.scans[0].inliers, 0);
  EXPECT_EQ(coarse.scans[1].scan, "good");
  ASSERT_EQ(coarse.scans[1].status, CoarseStatus::kRegistered) << coarse.scans[1].reason;
  const CoarseRegistration good = ReadCoarseRegistration(ws.coarse() / "good.json");
  EXPECT_NEAR(good.sfm_from_scan.scale, kSfmFromScan.scale, 1e-6);
  EXPECT_LT((good.sfm_from_scan.translation - kSfmFromScan.translation).norm(), 1e-5);
  const CoarseRegistration far = ReadCoarseRegistration(ws.coarse() / "far.json");
  EXPECT_EQ(far.status, CoarseStatus::kLeftOut);
  EXPECT_EQ(far.correspondences, 0);

  MergeResult result;
  ASSERT_EQ(RunMergeStage(ws, MergeOptions(), false, &result), StageOutcome::kRan);
  const nlohmann::json scans = ReadJsonFile(ws.merged() / "scans.json");
  ASSERT_EQ(scans.at("scans").size(), 1u);
  EXPECT_EQ(scans.at("scans")[0].at("name"), "good");
  const nlohmann::json report = ReadJsonFile(ws.merged() / "report.json");
  ASSERT_EQ(report.at("left_out").size(), 1u);
  EXPECT_EQ(report.at("left_out")[0].at("name"), "far");
  EXPECT_EQ(report.at("left_out")[0].at("reason"), reason);
}

// A matches file whose pairs all came to nothing says so (not the prior's fault then).
TEST(BadRegisterInput, PairsWithoutCorrespondencesGiveTheirOwnReason) {
  ScanMatches matches;
  matches.scan = "s";
  matches.pairs.resize(3);
  const CoarseRegistration c = RegisterScan(matches, RegisterStageOptions());
  EXPECT_EQ(c.status, CoarseStatus::kLeftOut);
  EXPECT_EQ(c.reason, "no correspondences: none of its 3 view-image pairs gave a lifted match");
}

}  // namespace
}  // namespace scanmerge::pipeline
