#include "pipeline/merge_stage.h"

#include <cmath>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "geom/colmap_io.h"
#include "geom/error.h"
#include "geom/ply.h"
#include "pipeline/correspondences.h"
#include "pipeline/json_io.h"
#include "test_util.h"

namespace scanmerge::pipeline {
namespace {

namespace fs = std::filesystem;
constexpr double kPi = 3.14159265358979323846;

Eigen::Vector3d Noise3(std::mt19937& rng, double sigma) {
  std::normal_distribution<double> n(0.0, sigma);
  return Eigen::Vector3d(n(rng), n(rng), n(rng));
}

// A workspace in the docs/workspace.md formats: a true scene (SfM frame = truth), the SfM model
// written with its points and cameras perturbed, two registered scans whose coarse similarities
// are off (each with its own scale), and a third scan that register left out.
struct TestWorkspace {
  geom::Reconstruction truth;
  std::vector<geom::Sim3> true_sfm_from_scan;
  std::vector<geom::Sim3> coarse;
  double scale = 1.03;
};

TestWorkspace WriteWorkspace(const fs::path& root) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  TestWorkspace ws;
  ws.truth.cameras.Add(1, geom::Camera::Pinhole(1, 800, 600, 500, 500, 400, 300));
  for (uint64_t id = 1; id <= 300; ++id) {
    geom::Point3D p;
    p.point3D_id = id;
    p.xyz = Eigen::Vector3d(5 * u(rng), 5 * u(rng), 2 + 2 * u(rng));
    ws.truth.points3D.Add(id, p);
  }
  std::normal_distribution<double> pixel(0.0, 0.3);
  for (uint32_t j = 0; j < 16; ++j) {
    const double a = 2 * kPi * j / 16;
    const Eigen::Vector3d centre(14 * std::cos(a), 14 * std::sin(a), 2.5 + std::sin(2 * a));
    geom::Image image;
    image.image_id = j + 1;
    image.camera_id = 1;
    image.name = "img" + std::to_string(j) + ".png";
    image.cam_from_world = geom::LookAt(centre, Eigen::Vector3d(0, 0, 2));
    for (geom::Point3D& p : ws.truth.points3D) {
      const Eigen::Vector3d pc = image.cam_from_world * p.xyz;
      const Eigen::Vector2d xy = ws.truth.cameras.Find(1)->ImgFromCam(pc);
      if (pc.z() <= 0 || xy.x() < 0 || xy.y() < 0 || xy.x() > 800 || xy.y() > 600) continue;
      geom::Point2D obs;
      obs.xy = xy + Eigen::Vector2d(pixel(rng), pixel(rng));
      obs.point3D_id = p.point3D_id;
      p.track.push_back({image.image_id, static_cast<uint32_t>(image.points2D.size())});
      image.points2D.push_back(obs);
    }
    ws.truth.images.Add(image.image_id, image);
  }
  // The SfM as written: points and camera centres off by a few centimetres.
  geom::Reconstruction sfm = ws.truth;
  for (geom::Point3D& p : sfm.points3D) p.xyz += Noise3(rng, 0.03);
  for (geom::Image& image : sfm.images) {
    const Eigen::Vector3d centre = image.cam_from_world.Origin() + Noise3(rng, 0.03);
    image.cam_from_world =
        geom::Rigid3(image.cam_from_world.rotation, -(image.cam_from_world.rotation * centre));
  }
  fs::create_directories(root / "sparse");
  geom::WriteColmapBinary(sfm, (root / "sparse").string());

  ws.true_sfm_from_scan = {
      geom::Sim3(ws.scale, Eigen::Quaterniond(Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ())),
                 Eigen::Vector3d(-3, -1, 0.2)),
      geom::Sim3(ws.scale, Eigen::Quaterniond(Eigen::AngleAxisd(-1.0, Eigen::Vector3d::UnitZ())),
                 Eigen::Vector3d(3, 1, 0.1))};
  const double coarse_scale[2] = {1.01, 0.99};
  for (int i = 0; i < 2; ++i) {
    const geom::Sim3& t = ws.true_sfm_from_scan[i];
    ws.coarse.push_back(geom::Sim3(
        t.scale * coarse_scale[i],
        Eigen::Quaterniond(Eigen::AngleAxisd(0.01, Eigen::Vector3d(1, 1, 0).normalized())) *
            t.rotation,
        t.translation + Eigen::Vector3d(0.05, -0.04, 0.03)));
  }

  fs::create_directories(root / "scans");
  fs::create_directories(root / "matches");
  fs::create_directories(root / "coarse");
  CoarseSummary summary;
  const char* names[3] = {"scan_a", "scan_b", "scan_c"};
  for (int i = 0; i < 3; ++i) {
    const int frame = std::min(i, 1);
    ScanMatches matches;
    matches.scan = names[i];
    geom::PointCloud cloud;
    CoarseRegistration coarse;
    coarse.scan = names[i];
    for (const geom::Point3D& p : ws.truth.points3D) {
      const bool mine = i == 0 ? p.xyz.x() < 0 : p.xyz.x() >= 0;
      if (!mine || p.track.size() < 2) continue;
      Correspondence c;
      c.kind = matches.correspondences.size() % 3 == 0 ? CorrespondenceKind::kAerial
                                                       : CorrespondenceKind::kGround;
      c.view = "face_px";
      c.image_id = p.track.front().image_id;
      c.xy_captured = ws.truth.images.Find(c.image_id)->points2D[p.track.front().point2D_idx].xy;
      c.laser_index = static_cast<int64_t>(cloud.size());
      c.point_in_scan = ws.true_sfm_from_scan[frame].Inverse() * p.xyz + Noise3(rng, 0.003);
      c.point_in_sfm = sfm.points3D.Find(p.point3D_id)->xyz;
      c.source = SfmPointSource::kTrack;
      c.point3D_id = static_cast<int64_t>(p.point3D_id);
      c.range = c.point_in_scan.norm();
      cloud.xyz.push_back(c.point_in_scan.cast<float>());
      (c.kind == CorrespondenceKind::kGround ? coarse.inliers_ground : coarse.inliers_aerial)
          .push_back(static_cast<int>(matches.correspondences.size()));
      matches.correspondences.push_back(c);
    }
    // A mesh hit: a surface point the SfM lacks, seen in image 1.
    {
      const Eigen::Vector3d x(i == 0 ? -2.0 : 2.0, 0.3, 1.0);
      const geom::Image& image = *ws.truth.images.Find(1);
      Correspondence c;
      c.view = "face_nx";
      c.image_id = 1;
      c.xy_captured = ws.truth.cameras.Find(1)->ImgFromCam(image.cam_from_world * x);
      c.laser_index = static_cast<int64_t>(cloud.size());
      c.point_in_scan = ws.true_sfm_from_scan[frame].Inverse() * x;
      c.point_in_sfm = x + Eigen::Vector3d(0.02, 0.0, -0.02);
      c.source = SfmPointSource::kMesh;
      c.range = c.point_in_scan.norm();
      cloud.xyz.push_back(c.point_in_scan.cast<float>());
      coarse.inliers_ground.push_back(static_cast<int>(matches.correspondences.size()));
      matches.correspondences.push_back(c);
    }
    geom::WritePly((root / "scans" / (std::string(names[i]) + ".ply")).string(), cloud);
    coarse.correspondences = static_cast<int>(matches.correspondences.size());
    if (i < 2) {
      coarse.status = CoarseStatus::kRegistered;
      coarse.sfm_from_scan = ws.coarse[i];
    } else {
      coarse.status = CoarseStatus::kLeftOut;
      coarse.reason = "too few inliers";
      coarse.inliers_ground.clear();
      coarse.inliers_aerial.clear();
    }
    if (i < 2) WriteScanMatches(root / "matches" / (std::string(names[i]) + ".json"), matches);
    WriteCoarseRegistration(root / "coarse" / (std::string(names[i]) + ".json"), coarse);
    summary.scans.push_back(
        {names[i], coarse.status, coarse.reason,
         static_cast<int>(coarse.inliers_ground.size() + coarse.inliers_aerial.size())});
  }
  WriteCoarseSummary(root / "coarse" / "summary.json", summary);
  return ws;
}

// RMS distance, metres, of the true laser-side positions of the true points against the result's
// (both in scan_a's frame, so the SfM's gauge drops out).
double PointErrorInScanA(const TestWorkspace& ws, const geom::Reconstruction& model,
                         const geom::Sim3& sfm_from_scan_a) {
  const geom::Sim3 true_a_from_sfm = ws.true_sfm_from_scan[0].Inverse();
  const geom::Sim3 a_from_sfm = sfm_from_scan_a.Inverse();
  double sum = 0.0;
  for (const geom::Point3D& p : model.points3D) {
    sum += (a_from_sfm * p.xyz - true_a_from_sfm * ws.truth.points3D.Find(p.point3D_id)->xyz)
               .squaredNorm();
  }
  return std::sqrt(sum / model.points3D.size());
}

// RMS over scan_b's points of where it lands in scan_a's frame, against the truth: how well the two
// scans are merged.
double ScanBErrorInScanA(const TestWorkspace& ws, const std::vector<MergedScan>& scans) {
  const geom::Sim3 truth = ws.true_sfm_from_scan[0].Inverse() * ws.true_sfm_from_scan[1];
  const geom::Sim3 estimate = scans[0].sfm_from_scan.Inverse() * scans[1].sfm_from_scan;
  double sum = 0.0;
  int n = 0;
  for (const geom::Point3D& p : ws.truth.points3D) {
    if (p.xyz.x() < 0) continue;
    const Eigen::Vector3d in_b = ws.true_sfm_from_scan[1].Inverse() * p.xyz;
    sum += (estimate * in_b - truth * in_b).squaredNorm();
    ++n;
  }
  return std::sqrt(sum / n);
}

TEST(MergeStage, FineMergeImprovesOnCoarse) {
  testing::ScopedTempDir dir;
  const TestWorkspace ws = WriteWorkspace(dir.path());
  const Workspace workspace(dir.path());
  const MergeInputs inputs = LoadMergeInputs(workspace);
  const MergeOptions options;  // track points untied: every correspondence holds by its pixel
  const MergeResult coarse = ComputeBaseline(inputs, MergeBaseline::kCoarse, options);
  const MergeResult fine = ComputeMerge(inputs, options);

  ASSERT_EQ(fine.scans.size(), 2u);
  EXPECT_EQ(fine.scans[0].name, "scan_a");
  ASSERT_EQ(fine.left_out.size(), 1u);
  EXPECT_EQ(fine.left_out[0].name, "scan_c");
  EXPECT_EQ(fine.left_out[0].reason, "too few inliers");
  EXPECT_EQ(fine.summary.num_mesh_points, fine.summary.num_ground + fine.summary.num_aerial);
  EXPECT_NEAR(fine.summary.initial_cost_ratio, 1.0, 1e-9);
  // One shared scale, near the truth; the coarse one is each scan's own.
  EXPECT_EQ(fine.scans[0].sfm_from_scan.scale, fine.scans[1].sfm_from_scan.scale);
  EXPECT_NEAR(fine.scale / ws.scale, 1.0, 3e-3) << fine.summary.BriefReport();
  EXPECT_NEAR(fine.metric_from_sfm.scale * fine.scale, 1.0, 1e-12);
  EXPECT_EQ(coarse.scans[0].sfm_from_scan.scale, ws.coarse[0].scale);

  for (const MergedScan& scan : fine.scans)
    EXPECT_LT(scan.laser_rms_px_after, scan.laser_rms_px_before);
  const double coarse_points =
      PointErrorInScanA(ws, coarse.reconstruction, coarse.scans[0].sfm_from_scan);
  const double fine_points =
      PointErrorInScanA(ws, fine.reconstruction, fine.scans[0].sfm_from_scan);
  EXPECT_LT(fine_points, 0.5 * coarse_points);
  EXPECT_LT(ScanBErrorInScanA(ws, fine.scans), 0.5 * ScanBErrorInScanA(ws, coarse.scans));

  // Allowed to (the coarse poses here are decimetres off, so a distance of 10), the track points
  // are tied to their laser points, which here are truly theirs (as when matches are made on the
  // SfM's own keypoints): only the two mesh hits hold by their pixels, and the SfM points land
  // within 2 cm.
  MergeOptions tie;
  tie.max_track_distance = 10.0;
  const MergeResult tied = ComputeMerge(inputs, tie);
  EXPECT_EQ(tied.summary.num_mesh_points, 2);
  EXPECT_EQ(tied.summary.num_ground + tied.summary.num_aerial,
            fine.summary.num_ground + fine.summary.num_aerial);
  EXPECT_LT(PointErrorInScanA(ws, tied.reconstruction, tied.scans[0].sfm_from_scan), 0.02);
}

TEST(MergeStage, BaselinesRunOnTheSameInputs) {
  testing::ScopedTempDir dir;
  const TestWorkspace ws = WriteWorkspace(dir.path());
  const MergeInputs inputs = LoadMergeInputs(Workspace(dir.path()));
  const MergeResult coarse = ComputeBaseline(inputs, MergeBaseline::kCoarse, MergeOptions());
  EXPECT_EQ(coarse.scans[1].sfm_from_scan.translation, ws.coarse[1].translation);
  EXPECT_EQ(coarse.summary.num_iterations, 0);
  const MergeResult knapitsch =
      ComputeBaseline(inputs, MergeBaseline::kSimilarityIcp, MergeOptions());
  ASSERT_EQ(knapitsch.scans.size(), 2u);
  // The scans hold exactly the laser points of the SfM points: ICP pulls each scan onto them.
  for (const MergedScan& scan : knapitsch.scans) {
    EXPECT_LT(scan.laser_rms_px_after, scan.laser_rms_px_before) << scan.name;
  }
  const MergeResult schoeps =
      ComputeBaseline(inputs, MergeBaseline::kPointToPlaneIcp, MergeOptions());
  ASSERT_EQ(schoeps.scans.size(), 2u);
  EXPECT_EQ(schoeps.scans[0].sfm_from_scan.scale, ws.coarse[0].scale);  // rigid ICP, scans held
  EXPECT_GT(schoeps.summary.num_iterations, 0);
  EXPECT_EQ(std::string(ToString(MergeBaseline::kPointToPlaneIcp)), "point_to_plane_icp");
}

TEST(MergeStage, ScansStartFromTheirRefinedPoseAndOmegaComesFromTheRansacModel) {
  testing::ScopedTempDir dir;
  const TestWorkspace ws = WriteWorkspace(dir.path());
  // scan_a's RANSAC model lies 0.1 further off than its refined pose; scan_b has none.
  const fs::path path_a = dir.path() / "coarse" / "scan_a.json";
  CoarseRegistration a = ReadCoarseRegistration(path_a);
  geom::Sim3 ransac_a = ws.coarse[0];
  ransac_a.translation += Eigen::Vector3d(0.1, 0.0, -0.1);
  a.ransac = RansacRegistration{"success", ransac_a, a.correspondences, {}};
  WriteCoarseRegistration(path_a, a);
  const fs::path path_b = dir.path() / "coarse" / "scan_b.json";
  CoarseRegistration b = ReadCoarseRegistration(path_b);
  b.ransac = RansacRegistration{"too few inliers", geom::Sim3(), 2, {}};
  WriteCoarseRegistration(path_b, b);
  const MergeInputs inputs = LoadMergeInputs(Workspace(dir.path()));

  const MergeOptions defaults;
  EXPECT_EQ(defaults.ToJson()["start"], "refined");
  EXPECT_EQ(defaults.ToJson()["omega_from"], "ransac");
  const MergeResult refined = ComputeBaseline(inputs, MergeBaseline::kCoarse, defaults);
  EXPECT_EQ(refined.scans[0].sfm_from_scan.translation, ws.coarse[0].translation);
  EXPECT_EQ(refined.without_ransac, std::vector<std::string>{"scan_b"});
  MergeOptions from_ransac;
  from_ransac.start = CoarsePose::kRansac;
  const MergeResult coarse = ComputeBaseline(inputs, MergeBaseline::kCoarse, from_ransac);
  EXPECT_EQ(coarse.scans[0].sfm_from_scan.translation, ransac_a.translation);
  EXPECT_EQ(coarse.scans[1].sfm_from_scan.translation, ws.coarse[1].translation);

  // Eq. cost at the RANSAC poses, the solve from the refined ones: omega is the one a solve from
  // the RANSAC poses takes, smaller than the refined poses' (their space terms cost less), and the
  // merge reaches the same optimum from either start, far closer to the truth than the start.
  const MergeResult fine = ComputeMerge(inputs, defaults);
  const MergeResult fine_ransac = ComputeMerge(inputs, from_ransac);
  MergeOptions all_refined;
  all_refined.omega_from = CoarsePose::kRefined;
  const MergeResult fine_refined = ComputeMerge(inputs, all_refined);
  EXPECT_DOUBLE_EQ(fine.summary.omega, fine_ransac.summary.omega);
  EXPECT_EQ(fine.omega_costs.reprojection, fine_ransac.summary.initial.reprojection);
  EXPECT_EQ(fine.omega_costs.space(), fine_ransac.summary.initial.space());
  EXPECT_LT(fine.summary.omega, fine_refined.summary.omega);
  EXPECT_LT(fine.summary.initial_cost_ratio, 1.0);  // at the refined start
  EXPECT_EQ(fine_refined.omega_costs.space(), fine_refined.summary.initial.space());
  const double error = ScanBErrorInScanA(ws, fine.scans);
  EXPECT_LT(error, 0.5 * ScanBErrorInScanA(ws, refined.scans));
  EXPECT_NEAR(error, ScanBErrorInScanA(ws, fine_ransac.scans), 1e-3 + 0.1 * error);

  EXPECT_EQ(ParseCoarsePose("ransac", "--start"), CoarsePose::kRansac);
  try {
    ParseCoarsePose("prior", "--omega-from");
    FAIL() << "expected an Error";
  } catch (const Error& e) {
    EXPECT_EQ(e.where(), "--omega-from");
  }
}

TEST(MergeStage, StageWritesMergedFolderAndSkipsWhenUpToDate) {
  testing::ScopedTempDir dir;
  WriteWorkspace(dir.path());
  const Workspace workspace(dir.path());
  MergeResult result;
  EXPECT_EQ(RunMergeStage(workspace, MergeOptions(), false, &result), StageOutcome::kRan);
  for (const char* file :
       {"sparse/cameras.bin", "sparse/images.bin", "sparse/points3D.bin", "sparse_txt/cameras.txt",
        "sparse_txt/images.txt", "sparse_txt/points3D.txt", "scans.json", "report.json"}) {
    EXPECT_TRUE(fs::exists(workspace.merged() / file)) << file;
  }
  const geom::Reconstruction model =
      geom::ReadColmapModel((workspace.merged() / "sparse").string());
  EXPECT_EQ(model.points3D.size(), result.reconstruction.points3D.size());
  EXPECT_EQ(model.images.Find(3)->cam_from_world.translation,
            result.reconstruction.images.Find(3)->cam_from_world.translation);

  const std::string scans_path = (workspace.merged() / "scans.json").string();
  const nlohmann::json scans = ReadJsonFile(scans_path);
  EXPECT_EQ(scans.at("format"), "scanmerge-merged-1");
  EXPECT_EQ(scans.at("scale").get<double>(), result.scale);
  ASSERT_EQ(scans.at("scans").size(), 2u);
  EXPECT_EQ(scans.at("scans")[1].at("name"), "scan_b");
  const geom::Sim3 b = Sim3FromJson(scans.at("scans")[1].at("sfm_from_scan"), scans_path, "b");
  EXPECT_NEAR(b.scale, result.scale, 1e-12);
  const geom::Sim3 metric = Sim3FromJson(scans.at("metric_from_sfm"), scans_path, "metric");
  EXPECT_NEAR(metric.scale, 1.0 / result.scale, 1e-12);

  const nlohmann::json report = ReadJsonFile(workspace.merged() / "report.json");
  EXPECT_EQ(report.at("left_out")[0].at("name"), "scan_c");
  EXPECT_EQ(report.at("left_out")[0].at("reason"), "too few inliers");
  EXPECT_GT(report.at("initial").at("reprojection").get<double>(), 0.0);
  EXPECT_NEAR(report.at("initial").at("space_weighted").get<double>(),
              report.at("initial").at("reprojection").get<double>(),
              1e-9 * report.at("initial").at("reprojection").get<double>());
  EXPECT_GT(report.at("iterations").get<int>(), 0);

  EXPECT_EQ(RunMergeStage(workspace, MergeOptions(), false), StageOutcome::kSkipped);
  MergeOptions other;
  other.solver.omega = 0.5;
  EXPECT_EQ(RunMergeStage(workspace, other, false), StageOutcome::kRan);
}

TEST(MergeStage, MatchesWithNaNIsAnErrorNamingTheFile) {
  testing::ScopedTempDir dir;
  WriteWorkspace(dir.path());
  const fs::path matches = dir.path() / "matches" / "scan_b.json";
  std::string text = testing::ReadBytes(matches.string());
  const size_t at = text.find("\"range\": ");
  ASSERT_NE(at, std::string::npos);
  const size_t end = text.find_first_of(",}\n", at + 9);
  text.replace(at + 9, end - (at + 9), "NaN");
  testing::WriteText(matches.string(), text);
  try {
    LoadMergeInputs(Workspace(dir.path()));
    FAIL() << "expected an Error";
  } catch (const Error& e) {
    EXPECT_EQ(e.file(), matches.string());
  }
  EXPECT_THROW(RunMergeStage(Workspace(dir.path()), MergeOptions(), false), Error);
  EXPECT_FALSE(fs::exists(dir.path() / "merged"));
}

TEST(MergeStage, CoarseFileNamingAnUnknownScanIsAnError) {
  testing::ScopedTempDir dir;
  WriteWorkspace(dir.path());
  const fs::path path = dir.path() / "coarse" / "scan_b.json";
  CoarseRegistration coarse = ReadCoarseRegistration(path);
  coarse.scan = "scan_zzz";
  WriteCoarseRegistration(dir.path() / "coarse" / "scan_zzz.json", coarse);
  try {
    LoadMergeInputs(Workspace(dir.path()));
    FAIL() << "expected an Error";
  } catch (const Error& e) {
    EXPECT_EQ(e.file(), (dir.path() / "coarse" / "scan_zzz.json").string());
    EXPECT_EQ(e.where(), "scan");
  }
}

TEST(MergeStage, CorrespondenceNamingAMissingPointIsAnError) {
  testing::ScopedTempDir dir;
  WriteWorkspace(dir.path());
  const fs::path path = dir.path() / "matches" / "scan_a.json";
  ScanMatches matches = ReadScanMatches(path);
  matches.correspondences[1].point3D_id = 123456;
  WriteScanMatches(path, matches);
  try {
    LoadMergeInputs(Workspace(dir.path()));
    FAIL() << "expected an Error";
  } catch (const Error& e) {
    EXPECT_EQ(e.file(), path.string());
    EXPECT_EQ(e.where(), "correspondences[1].point3D_id");
  }
}

TEST(MergeStage, MissingCoarseFolderAndBadOptions) {
  testing::ScopedTempDir dir;
  WriteWorkspace(dir.path());
  fs::remove_all(dir.path() / "coarse");
  EXPECT_THROW(LoadMergeInputs(Workspace(dir.path())), Error);
  MergeOptions options;
  options.solver.huber_delta = -1.0;
  EXPECT_THROW(options.Check(), Error);
}

}  // namespace
}  // namespace scanmerge::pipeline
