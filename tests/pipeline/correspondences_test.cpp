#include "pipeline/correspondences.h"

#include <gtest/gtest.h>

#include "geom/error.h"
#include "pipeline/json_io.h"
#include "test_util.h"

namespace scanmerge::pipeline {
namespace {

ScanMatches SampleMatches() {
  ScanMatches m;
  m.scan = "scan_0000";
  m.pairs.push_back({"face_px", "g0000_p0_y0.png", 7, 900, 1200, 80, 40, 35});
  m.pairs.push_back({"aerial_0", "a0_0001.png", 12, 500, 800, 30, 20, 18});
  Correspondence c;
  c.kind = CorrespondenceKind::kGround;
  c.view = "face_px";
  c.image_id = 7;
  c.xy_synthetic = {10.5, 20.25};
  c.xy_captured = {300.125, 40.5};
  c.laser_index = 1234;
  c.point_in_scan = {1.0, -2.0, 0.5};
  c.point_in_sfm = {5.0, 6.0, 7.0};
  c.source = SfmPointSource::kTrack;
  c.point3D_id = 99;
  c.range = 2.29128784747792;
  c.footprint = 0.0119;
  m.correspondences.push_back(c);
  c.kind = CorrespondenceKind::kAerial;
  c.view = "aerial_0";
  c.image_id = 12;
  c.source = SfmPointSource::kMesh;
  c.point3D_id = -1;
  m.correspondences.push_back(c);
  return m;
}

TEST(Correspondences, MatchesRoundTrip) {
  testing::ScopedTempDir dir;
  const ScanMatches m = SampleMatches();
  WriteScanMatches(dir.File("m.json"), m);
  const ScanMatches r = ReadScanMatches(dir.File("m.json"));
  EXPECT_EQ(r.scan, m.scan);
  ASSERT_EQ(r.pairs.size(), 2u);
  EXPECT_EQ(r.pairs[1].view, "aerial_0");
  EXPECT_EQ(r.pairs[1].image, "a0_0001.png");
  EXPECT_EQ(r.pairs[1].image_id, 12);
  EXPECT_EQ(r.pairs[0].keypoints_synthetic, 900);
  EXPECT_EQ(r.pairs[0].keypoints_captured, 1200);
  EXPECT_EQ(r.pairs[0].raw, 80);
  EXPECT_EQ(r.pairs[0].verified, 40);
  EXPECT_EQ(r.pairs[0].kept, 35);
  ASSERT_EQ(r.correspondences.size(), 2u);
  for (size_t i = 0; i < 2; ++i) {
    const Correspondence& a = m.correspondences[i];
    const Correspondence& b = r.correspondences[i];
    EXPECT_EQ(a.kind, b.kind);
    EXPECT_EQ(a.view, b.view);
    EXPECT_EQ(a.image_id, b.image_id);
    EXPECT_EQ(a.xy_synthetic, b.xy_synthetic);
    EXPECT_EQ(a.xy_captured, b.xy_captured);
    EXPECT_EQ(a.laser_index, b.laser_index);
    EXPECT_EQ(a.point_in_scan, b.point_in_scan);
    EXPECT_EQ(a.point_in_sfm, b.point_in_sfm);
    EXPECT_EQ(a.source, b.source);
    EXPECT_EQ(a.point3D_id, b.point3D_id);
    EXPECT_EQ(a.range, b.range);  // JSON keeps doubles exactly
    EXPECT_EQ(a.footprint, b.footprint);
  }
  // The file spells the enums as docs/workspace.md does.
  const nlohmann::json j = ReadJsonFile(dir.File("m.json"));
  EXPECT_EQ(j["format"], "scanmerge-matches-2");
  EXPECT_EQ(j["correspondences"][0]["kind"], "ground");
  EXPECT_EQ(j["correspondences"][1]["source"], "mesh");
}

// Writes `m` with one member changed by `edit`, and expects the reader to name `where`.
void ExpectMatchesError(const std::function<void(nlohmann::json&)>& edit,
                        const std::string& where) {
  testing::ScopedTempDir dir;
  WriteScanMatches(dir.File("m.json"), SampleMatches());
  nlohmann::json j = ReadJsonFile(dir.File("m.json"));
  edit(j);
  testing::WriteText(dir.File("m.json"), j.dump());
  try {
    ReadScanMatches(dir.File("m.json"));
    ADD_FAILURE() << "no error for " << where;
  } catch (const Error& e) {
    EXPECT_EQ(e.where(), where) << e.what();
    EXPECT_EQ(e.file(), dir.File("m.json"));
  }
}

TEST(Correspondences, MatchesReaderNamesTheKey) {
  ExpectMatchesError([](nlohmann::json& j) { j["format"] = "x"; }, "format");
  ExpectMatchesError([](nlohmann::json& j) { j.erase("scan"); }, "scan");
  ExpectMatchesError([](nlohmann::json& j) { j["pairs"][1]["raw"] = -1; }, "pairs[1].raw");
  ExpectMatchesError([](nlohmann::json& j) { j["pairs"][0]["kept"] = 41; }, "pairs[0]");
  ExpectMatchesError([](nlohmann::json& j) { j["correspondences"][1]["kind"] = "sky"; },
                     "correspondences[1].kind");
  ExpectMatchesError([](nlohmann::json& j) { j["correspondences"][0]["point_in_sfm"][2] = "a"; },
                     "correspondences[0].point_in_sfm[2]");
  ExpectMatchesError(
      [](nlohmann::json& j) { j["correspondences"][0]["xy_captured"] = nlohmann::json::array(); },
      "correspondences[0].xy_captured");
  ExpectMatchesError([](nlohmann::json& j) { j["correspondences"][0]["laser_index"] = -1; },
                     "correspondences[0].laser_index");
  ExpectMatchesError([](nlohmann::json& j) { j["correspondences"][0]["point3D_id"] = -1; },
                     "correspondences[0].point3D_id");
  ExpectMatchesError([](nlohmann::json& j) { j["correspondences"][1]["point3D_id"] = 4; },
                     "correspondences[1].point3D_id");
  ExpectMatchesError([](nlohmann::json& j) { j["correspondences"][1]["range"] = -0.5; },
                     "correspondences[1].range");
  ExpectMatchesError([](nlohmann::json& j) { j["correspondences"][0].erase("footprint"); },
                     "correspondences[0].footprint");
  ExpectMatchesError([](nlohmann::json& j) { j["correspondences"] = 3; }, "correspondences");
}

TEST(Correspondences, WriterRefusesNaN) {
  testing::ScopedTempDir dir;
  ScanMatches m = SampleMatches();
  m.correspondences[1].point_in_scan.y() = std::nan("");
  EXPECT_THROW(WriteScanMatches(dir.File("m.json"), m), Error);
  EXPECT_FALSE(std::filesystem::exists(dir.File("m.json")));
}

CoarseRegistration SampleCoarse() {
  CoarseRegistration c;
  c.scan = "scan_0011";
  c.status = CoarseStatus::kRegistered;
  c.sfm_from_scan = geom::Sim3(
      0.98, Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d(0, 0.6, 0.8))), {1, 2, 3});
  c.correspondences = 10;
  c.inliers_ground = {0, 2, 5};
  c.inliers_aerial = {7, 9};
  c.residuals = {0.02, 0.015, 0.06};
  return c;
}

TEST(Correspondences, CoarseRoundTrip) {
  testing::ScopedTempDir dir;
  const CoarseRegistration c = SampleCoarse();
  WriteCoarseRegistration(dir.File("c.json"), c);
  const CoarseRegistration r = ReadCoarseRegistration(dir.File("c.json"));
  EXPECT_EQ(r.scan, c.scan);
  EXPECT_EQ(r.status, CoarseStatus::kRegistered);
  EXPECT_TRUE(r.reason.empty());
  EXPECT_DOUBLE_EQ(r.sfm_from_scan.scale, 0.98);
  EXPECT_LT(geom::AngleBetween(r.sfm_from_scan.rotation, c.sfm_from_scan.rotation), 1e-12);
  EXPECT_EQ(r.sfm_from_scan.translation, c.sfm_from_scan.translation);
  EXPECT_EQ(r.correspondences, 10);
  EXPECT_EQ(r.inliers_ground, c.inliers_ground);
  EXPECT_EQ(r.inliers_aerial, c.inliers_aerial);
  EXPECT_EQ(r.residuals.rms, 0.02);
  EXPECT_EQ(r.residuals.median, 0.015);
  EXPECT_EQ(r.residuals.max, 0.06);

  EXPECT_FALSE(r.ransac);
  EXPECT_FALSE(r.reprojection);

  CoarseRegistration refined = c;
  refined.ransac =
      RansacRegistration{"success", geom::Sim3(1.1, c.sfm_from_scan.rotation, {1, 2, 4}), 4,
                         ResidualStats{0.05, 0.04, 0.09}};
  refined.reprojection =
      ReprojectionRegistration{"prior", "success", 5, 1.5, 1.2, 0.002, 0.98, 0.005, 0.012, 0.3};
  WriteCoarseRegistration(dir.File("r.json"), refined);
  const CoarseRegistration rr = ReadCoarseRegistration(dir.File("r.json"));
  ASSERT_TRUE(rr.ransac);
  EXPECT_EQ(rr.ransac->status, "success");
  EXPECT_DOUBLE_EQ(rr.ransac->sfm_from_scan.scale, 1.1);
  EXPECT_EQ(rr.ransac->inliers, 4);
  EXPECT_EQ(rr.ransac->residuals.max, 0.09);
  ASSERT_TRUE(rr.reprojection);
  EXPECT_EQ(rr.reprojection->start, "prior");
  EXPECT_EQ(rr.reprojection->inliers, 5);
  EXPECT_EQ(rr.reprojection->rms_px, 1.5);
  EXPECT_EQ(rr.reprojection->scale_stddev, 0.002);
  EXPECT_EQ(rr.reprojection->scale_prior_sigma, 0.005);
  EXPECT_EQ(rr.reprojection->position_stddev, 0.012);
  EXPECT_EQ(rr.reprojection->rotation_stddev_deg, 0.3);
  refined.reprojection->scale_stddev.reset();     // images that do not fix the scale: key absent
  refined.reprojection->position_stddev.reset();  // nor the pose
  refined.reprojection->rotation_stddev_deg.reset();
  WriteCoarseRegistration(dir.File("r.json"), refined);
  const CoarseRegistration unfixed = ReadCoarseRegistration(dir.File("r.json"));
  EXPECT_FALSE(unfixed.reprojection->scale_stddev);
  EXPECT_FALSE(unfixed.reprojection->position_stddev);
  EXPECT_FALSE(unfixed.reprojection->rotation_stddev_deg);

  CoarseRegistration left = c;
  left.status = CoarseStatus::kLeftOut;
  left.reason = "too few inliers: 3 < 6";
  WriteCoarseRegistration(dir.File("l.json"), left);
  EXPECT_EQ(ReadCoarseRegistration(dir.File("l.json")).reason, left.reason);
}

void ExpectCoarseError(const std::function<void(nlohmann::json&)>& edit, const std::string& where) {
  testing::ScopedTempDir dir;
  WriteCoarseRegistration(dir.File("c.json"), SampleCoarse());
  nlohmann::json j = ReadJsonFile(dir.File("c.json"));
  edit(j);
  testing::WriteText(dir.File("c.json"), j.dump());
  try {
    ReadCoarseRegistration(dir.File("c.json"));
    ADD_FAILURE() << "no error for " << where;
  } catch (const Error& e) {
    EXPECT_EQ(e.where(), where) << e.what();
  }
}

TEST(Correspondences, CoarseReaderNamesTheKey) {
  ExpectCoarseError([](nlohmann::json& j) { j["status"] = "maybe"; }, "status");
  ExpectCoarseError([](nlohmann::json& j) { j["status"] = "left_out"; }, "reason");
  ExpectCoarseError([](nlohmann::json& j) { j["reason"] = "why"; }, "reason");
  ExpectCoarseError([](nlohmann::json& j) { j["sfm_from_scan"]["scale"] = 0; },
                    "sfm_from_scan.scale");
  ExpectCoarseError([](nlohmann::json& j) { j["inliers"]["ground"][1] = 10; }, "inliers.ground[1]");
  ExpectCoarseError([](nlohmann::json& j) { j["inliers"]["aerial"][0] = 2; },
                    "inliers.aerial[0]");  // listed twice
  ExpectCoarseError([](nlohmann::json& j) { j["residuals"].erase("median"); }, "residuals.median");
  ExpectCoarseError([](nlohmann::json& j) { j["correspondences"] = 1.5; }, "correspondences");
}

TEST(Correspondences, SummaryRoundTrip) {
  testing::ScopedTempDir dir;
  CoarseSummary summary;
  summary.scans = {{"scan_0000", CoarseStatus::kRegistered, "", 120},
                   {"scan_0011", CoarseStatus::kLeftOut, "too few correspondences: 2", 0}};
  WriteCoarseSummary(dir.File("s.json"), summary);
  const CoarseSummary read = ReadCoarseSummary(dir.File("s.json"));
  EXPECT_FALSE(read.shared_scale);
  const std::vector<CoarseSummaryEntry>& r = read.scans;
  ASSERT_EQ(r.size(), 2u);
  EXPECT_EQ(r[0].scan, "scan_0000");
  EXPECT_EQ(r[0].status, CoarseStatus::kRegistered);
  EXPECT_EQ(r[0].inliers, 120);
  EXPECT_EQ(r[1].status, CoarseStatus::kLeftOut);
  EXPECT_EQ(r[1].reason, "too few correspondences: 2");

  summary.shared_scale = SharedScale{0.978, 0.0009, {"scan_0000"}};
  WriteCoarseSummary(dir.File("s.json"), summary);
  const CoarseSummary with_scale = ReadCoarseSummary(dir.File("s.json"));
  ASSERT_TRUE(with_scale.shared_scale);
  EXPECT_EQ(with_scale.shared_scale->value, 0.978);
  EXPECT_EQ(with_scale.shared_scale->stddev, 0.0009);
  EXPECT_EQ(with_scale.shared_scale->scans, std::vector<std::string>{"scan_0000"});

  nlohmann::json j = ReadJsonFile(dir.File("s.json"));
  j["shared_scale"]["value"] = -1.0;
  testing::WriteText(dir.File("s.json"), j.dump());
  try {
    ReadCoarseSummary(dir.File("s.json"));
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_EQ(e.where(), "shared_scale.value");
  }
  j.erase("shared_scale");
  j["scans"][1].erase("reason");
  testing::WriteText(dir.File("s.json"), j.dump());
  try {
    ReadCoarseSummary(dir.File("s.json"));
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_EQ(e.where(), "scans[1].reason");
  }
}

}  // namespace
}  // namespace scanmerge::pipeline
