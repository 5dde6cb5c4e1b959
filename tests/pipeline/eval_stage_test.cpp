#include "pipeline/eval_stage.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <optional>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "geom/colmap_io.h"
#include "geom/error.h"
#include "geom/kdtree.h"
#include "geom/ply.h"
#include "geom/surface_sampler.h"
#include "pipeline/completeness.h"
#include "pipeline/correspondences.h"
#include "pipeline/json_io.h"
#include "pipeline/plan_evaluation.h"
#include "pipeline/tc_experiment.h"
#include "render/image_io.h"
#include "test_util.h"

namespace scanmerge::pipeline {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::ScopedTempDir;
using testing::WriteText;

// A hand-made workspace with known answers. The true world holds a 4 m x 4 m ground plane
// (truth/mesh.ply, sampled at 1 cm for the dense ground truth: truth/world.json), split at x = 2 m
// into an outdoor half and an indoor half (faces.csv). The SfM frame is sfm_from_world =
// {s = 2, 0.5 rad about z, t}. Scan A (outdoor) sees the whole outdoor half; scan B (indoor) the
// quarter y < 1 m of the indoor half. Four reference points lie on the plane at grid points, two
// near each scan, and one aerial point (seen by the aerial image only) floats 30 m up.
//
// Fine (merged/): both scans exact, reference point 1 lifted 0.4 SfM units = 0.2 m off the plane.
// Coarse (coarse/): scan A's translation off by 0.6 SfM units = 0.3 m, scan B exact, the model
// exact; A's RANSAC model 0.6 m off, B without one. Matches (matches/): each scan tied to the two
// reference points on it, so that a t_c planning one scan can merge it alone.
class EvalStageTest : public ::testing::Test {
 protected:
  static constexpr double kScale = 2.0;
  static constexpr int kGrid = 80;  // 80 x 80 points, 5 cm apart

  void SetUp() override {
    root_ = temp_.path() / "ws";
    fs::create_directories(root_);
    for (const char* folder : {"truth", "scans", "coarse", "matches", "merged", "plan", "sparse"}) {
      fs::create_directories(root_ / folder);
    }
    sfm_from_world_ =
        geom::Sim3(kScale, Eigen::Quaterniond(Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ())),
                   Eigen::Vector3d(1, 2, 3));
    world_from_a_ =
        geom::Rigid3(Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ())),
                     Eigen::Vector3d(1, 2, 1.5));
    world_from_b_ =
        geom::Rigid3(Eigen::Quaterniond(Eigen::AngleAxisd(-1.1, Eigen::Vector3d::UnitZ())),
                     Eigen::Vector3d(3, 0.5, 1.5));
    references_ = {{1, GridPoint(10, 20), false},
                   {2, GridPoint(30, 60), false},
                   {3, GridPoint(50, 4), true},
                   {4, GridPoint(70, 14), true}};
    WriteTruth();
    WriteModels();
    WriteScans();
    WriteRegistrations();
  }

  static Eigen::Vector3d GridPoint(int i, int j) {
    return {0.025 + 0.05 * i, 0.025 + 0.05 * j, 0.0};
  }

  void WriteTruth() {
    const fs::path truth = root_ / "truth";
    json pairs = json::array();
    for (const ReferencePair& p : references_) {
      pairs.push_back({{"point3D_id", p.point3D_id},
                       {"world", {p.world.x(), p.world.y(), p.world.z()}},
                       {"indoor", p.indoor}});
    }
    WriteJsonFile(truth / "reference_pairs.json", pairs);
    WriteJsonFile(truth / "scans.json",
                  {{"A", {{"station", 1}, {"world_from_scan", RigidToJson(world_from_a_)}}},
                   {"B", {{"station", 0}, {"world_from_scan", RigidToJson(world_from_b_)}}}});
    WriteJsonFile(truth / "sfm_error.json", {{"sfm_from_world", Sim3ToJson(sfm_from_world_)}});
    json cameras = json::array();
    for (size_t i = 0; i < kCentres.size(); ++i) {
      cameras.push_back({{"name", ImageName(i)},
                         {"station", i == 3 ? -1 : static_cast<int>(i)},
                         {"aerial", i == 3},
                         {"indoor", false},
                         {"flight_path", -1},
                         {"cam_from_world", RigidToJson(TrueCamera(i))}});
    }
    WriteJsonFile(truth / "cameras.json", cameras);
    WriteJsonFile(truth / "world.json", {{"gt_spacing", Sampling().spacing},
                                         {"gt_seed", Sampling().seed},
                                         {"gt_patch_size", Sampling().patch_size},
                                         {"reference_radius", 0.06}});
    geom::WritePly((truth / "mesh.ply").string(), Plane());
    WriteText((truth / "faces.csv").string(),
              "face,material,low_texture,complex,indoor,area\n0,stone,0,0,0,4\n1,stone,0,0,0,4\n"
              "2,wood,1,1,1,4\n3,wood,1,1,1,4\n");
    // The reference points' true places; the aerial point 5 lies on no face.
    std::string points = "point3D_id,x,y,z,face,consistent\n";
    for (const ReferencePair& p : references_) {
      points += fmt::format("{},{},{},{},{},1\n", p.point3D_id, p.world.x(), p.world.y(),
                            p.world.z(), p.indoor ? 2 : 0);
    }
    WriteText((truth / "points.csv").string(), points + "5,2,2,30,-1,1\n");
  }

  static std::string ImageName(size_t i) { return "img" + std::to_string(i) + ".png"; }

  static geom::Mesh Plane() {
    geom::Mesh mesh;
    mesh.vertices = {{0, 0, 0}, {2, 0, 0}, {2, 4, 0}, {0, 4, 0}, {4, 0, 0}, {4, 4, 0}};
    mesh.triangles = {{0, 1, 2}, {0, 2, 3}, {1, 4, 5}, {1, 5, 2}};
    return mesh;
  }

  static geom::SurfaceSamplerOptions Sampling() {
    geom::SurfaceSamplerOptions options;
    options.spacing = 0.01;
    options.seed = 5;
    options.patch_size = 0.5;
    return options;
  }

  // The reference answer, the whole dense ground truth in memory: its voxels at τ/2 = 2 cm.
  static std::vector<Eigen::Vector3f> GroundTruthVoxels() {
    const geom::Mesh mesh = Plane();
    const geom::SurfaceSampler sampler(mesh, Sampling());
    std::vector<Eigen::Vector3f> samples;
    sampler.StreamAll(100000, 1, [&](const geom::SurfaceSamples& chunk) {
      samples.insert(samples.end(), chunk.xyz.begin(), chunk.xyz.end());
    });
    return VoxelDownsample(samples, 0.02);
  }

  // The share of the ground-truth voxels (all, x < 2 or x >= 2) within τ = 4 cm of `points`, and
  // how many there are.
  enum class Half { kAll, kOutdoor, kIndoor };
  static std::pair<double, size_t> Recall(const std::vector<Eigen::Vector3d>& points, Half half) {
    std::vector<Eigen::Vector3f> cloud;
    for (const Eigen::Vector3d& p : points) cloud.push_back(p.cast<float>());
    const geom::KdTree tree(cloud);
    size_t found = 0, total = 0;
    for (const Eigen::Vector3f& v : GroundTruthVoxels()) {
      if ((half == Half::kOutdoor && v.x() >= 2) || (half == Half::kIndoor && v.x() < 2)) continue;
      ++total;
      geom::Neighbor n;
      found += tree.Nearest(v, &n) && std::sqrt(n.distance_squared) < 0.04f;
    }
    return {static_cast<double>(found) / total, total};
  }

  // The laser points of scan A (the outdoor half) and B (a quarter of the indoor half), in the
  // world frame.
  static std::vector<Eigen::Vector3d> LaserPoints(bool a, bool b) {
    std::vector<Eigen::Vector3d> points;
    for (int j = 0; j < kGrid; ++j) {
      for (int i = 0; i < kGrid; ++i) {
        if ((a && i < kGrid / 2) || (b && i >= kGrid / 2 && j < kGrid / 4)) {
          points.push_back(GridPoint(i, j));
        }
      }
    }
    return points;
  }

  inline static const geom::Camera kCamera = geom::Camera::Pinhole(1, 640, 480, 500, 500, 320, 240);
  inline static const Eigen::Vector3d kAerialPoint{2, 2, 30};  // point 5, true place
  inline static const std::vector<Eigen::Vector3d> kCentres = {
      {0.5, -2, 1.6}, {3.5, -2, 1.7}, {2, 6, 1.5}, {2, 2, 30}};

  static geom::Rigid3 TrueCamera(size_t i) {
    const Eigen::Quaterniond q(Eigen::AngleAxisd(0.4 + 0.7 * i, Eigen::Vector3d(1, 0.2, 0.1)));
    return geom::Rigid3(q, -(q * kCentres[i]));
  }

  // Where image i observes point `id`: its true projection, a few tenths of a pixel off (so that
  // a merge has a reprojection cost to balance).
  Eigen::Vector2d PixelOf(size_t i, uint64_t id) const {
    const Eigen::Vector3d world = id == 5 ? kAerialPoint : references_[id - 1].world;
    return kCamera.ImgFromCam(TrueCamera(i) * world) +
           0.3 * Eigen::Vector2d(std::sin(7.0 * id + i), std::cos(5.0 * id + i));
  }

  // The SfM model: ground images 0..2 see the reference points, the aerial image 3 sees point 5.
  geom::Reconstruction Model(const Eigen::Vector3d& lift_point1) const {
    geom::Reconstruction model;
    model.cameras.Add(1, kCamera);
    for (size_t i = 0; i < kCentres.size(); ++i) {
      geom::Image image;
      image.image_id = static_cast<uint32_t>(i + 1);
      image.camera_id = 1;
      image.name = ImageName(i);
      image.cam_from_world = sfm_from_world_.TransformPose(TrueCamera(i));
      model.images.Add(image.image_id, image);
    }
    auto add = [&](uint64_t id, const Eigen::Vector3d& sfm, std::vector<uint32_t> image_ids) {
      geom::Point3D point;
      point.point3D_id = id;
      point.xyz = sfm;
      for (uint32_t image_id : image_ids) {
        geom::Image* image = model.images.Find(image_id);
        point.track.push_back({image_id, static_cast<uint32_t>(image->points2D.size())});
        geom::Point2D p2;
        p2.xy = PixelOf(image_id - 1, id);
        p2.point3D_id = id;
        image->points2D.push_back(p2);
      }
      model.points3D.Add(id, point);
    };
    for (const ReferencePair& p : references_) {
      const Eigen::Vector3d lift = p.point3D_id == 1 ? lift_point1 : Eigen::Vector3d::Zero();
      add(p.point3D_id, sfm_from_world_ * p.world + lift, {1, 2, 3});
    }
    add(5, sfm_from_world_ * kAerialPoint, {4});
    return model;
  }

  void WriteModels() {
    geom::WriteColmapBinary(Model(Eigen::Vector3d::Zero()), (root_ / "sparse").string());
    geom::WriteColmapBinary(Model(Eigen::Vector3d(0, 0, 0.4)),
                            (root_ / "merged" / "sparse").string());
  }

  void WriteScans() {
    geom::PointCloud a, b;
    const geom::Rigid3 a_from_world = world_from_a_.Inverse();
    const geom::Rigid3 b_from_world = world_from_b_.Inverse();
    for (int j = 0; j < kGrid; ++j) {
      for (int i = 0; i < kGrid; ++i) {
        if (i < kGrid / 2) a.xyz.push_back((a_from_world * GridPoint(i, j)).cast<float>());
        if (i >= kGrid / 2 && j < kGrid / 4) {
          b.xyz.push_back((b_from_world * GridPoint(i, j)).cast<float>());
        }
      }
    }
    geom::WritePly((root_ / "scans" / "A.ply").string(), a);
    geom::WritePly((root_ / "scans" / "B.ply").string(), b);
    WriteJsonFile(root_ / "scans" / "A.json", {{"format", "scanmerge-scan-1"}, {"station", 1}});
    WriteJsonFile(root_ / "scans" / "B.json", {{"format", "scanmerge-scan-1"}, {"station", 0}});
  }

  geom::Sim3 Exact(const geom::Rigid3& world_from_scan) const {
    return sfm_from_world_ * geom::Sim3(world_from_scan);
  }

  void WriteRegistrations() {
    json scans = json::array();
    for (const auto& [name, world_from_scan] :
         {std::pair{"A", world_from_a_}, std::pair{"B", world_from_b_}}) {
      scans.push_back({{"name", name}, {"sfm_from_scan", Sim3ToJson(Exact(world_from_scan))}});
      CoarseRegistration coarse;
      coarse.scan = name;
      // The scan's ties: the reference points on its laser points (A: pairs 1, 2; B: 3, 4), each
      // seen in the first ground image it lies in front of, the laser side within half a
      // millimetre.
      ScanMatches matches;
      matches.scan = name;
      const geom::Rigid3 scan_from_world =
          (std::string(name) == "A" ? world_from_a_ : world_from_b_).Inverse();
      for (const ReferencePair& p : references_) {
        const int i = static_cast<int>(std::lround((p.world.x() - 0.025) / 0.05));
        const int j = static_cast<int>(std::lround((p.world.y() - 0.025) / 0.05));
        const bool in_a = i < kGrid / 2;
        if (in_a != (std::string(name) == "A")) continue;
        Correspondence c;
        c.view = "face_px";
        for (size_t k = 0; k < 3 && c.image_id < 0; ++k) {
          if ((TrueCamera(k) * p.world).z() > 0) c.image_id = static_cast<int64_t>(k + 1);
        }
        ASSERT_GE(c.image_id, 1) << p.point3D_id;
        c.xy_captured = PixelOf(c.image_id - 1, p.point3D_id);
        c.laser_index = in_a ? j * (kGrid / 2) + i : j * (kGrid / 2) + (i - kGrid / 2);
        c.point_in_scan = scan_from_world * p.world + Eigen::Vector3d(0.0005, -0.0003, 0.0002);
        c.point_in_sfm = sfm_from_world_ * p.world;
        c.source = SfmPointSource::kTrack;
        c.point3D_id = static_cast<int64_t>(p.point3D_id);
        c.range = c.point_in_scan.norm();
        coarse.inliers_ground.push_back(static_cast<int>(matches.correspondences.size()));
        matches.correspondences.push_back(c);
      }
      coarse.correspondences = static_cast<int>(matches.correspondences.size());
      WriteScanMatches(root_ / "matches" / (std::string(name) + ".json"), matches);
      coarse.status = CoarseStatus::kRegistered;
      coarse.sfm_from_scan = Exact(world_from_scan);
      // RANSAC + Umeyama alone: A twice as far off as its refined pose, B without a model.
      coarse.ransac = RansacRegistration{"too few inliers", geom::Sim3(), 2, {}};
      if (std::string(name) == "A") {
        coarse.sfm_from_scan.translation += Eigen::Vector3d(0, 0.6, 0);
        coarse.ransac = RansacRegistration{"success", Exact(world_from_scan), 40, {}};
        coarse.ransac->sfm_from_scan.translation += Eigen::Vector3d(0, 1.2, 0);
      }
      WriteCoarseRegistration(root_ / "coarse" / (std::string(name) + ".json"), coarse);
    }
    WriteJsonFile(
        root_ / "merged" / "scans.json",
        {{"format", "scanmerge-merged-1"},
         {"scale", kScale},
         {"scans", scans},
         {"metric_from_sfm", Sim3ToJson(geom::Sim3(1 / kScale, Eigen::Quaterniond::Identity(),
                                                   Eigen::Vector3d::Zero()))}});
    WriteText((root_ / "plan" / "coverage.csv").string(),
              "coverage_threshold,scans\n0.0625,1\n0.125,2\n0.25,3\n0.5,3\n");
    // The plan: the station of image 0 (scan B) first, then image 1's (scan A), then image 2's,
    // which has no scan.
    json selected = json::array();
    for (int k = 0; k < 3; ++k) {
      selected.push_back({{"order", k + 1}, {"images", json::array({ImageName(k)})}});
    }
    WriteJsonFile(root_ / "plan" / "stations.json",
                  {{"format", "scanmerge-plan-1"}, {"selected", selected}});
  }

  // A third scan, taken at image 2's station, that registration left out.
  void WriteLeftOutScanC() {
    geom::PointCloud c;
    c.xyz.emplace_back(0.0f, 0.0f, 0.0f);
    geom::WritePly((root_ / "scans" / "C.ply").string(), c);
    WriteJsonFile(root_ / "scans" / "C.json", {{"format", "scanmerge-scan-1"}, {"station", 2}});
    CoarseRegistration coarse;
    coarse.scan = "C";
    coarse.status = CoarseStatus::kLeftOut;
    coarse.reason = "no correspondences";
    WriteCoarseRegistration(root_ / "coarse" / "C.json", coarse);
  }

  EvalOptions Options() const {
    EvalOptions options;
    // Under the 5 cm grid spacing: only exactly covered ground-truth points count.
    options.tau = 0.04;
    options.baselines = false;
    options.omega_sweep = false;
    options.near_scan_cell = 0.25;  // a cube per near-scan point
    options.threads = 2;
    return options;
  }

  ScopedTempDir temp_;
  fs::path root_;
  geom::Sim3 sfm_from_world_;
  geom::Rigid3 world_from_a_, world_from_b_;
  std::vector<ReferencePair> references_;
};

TEST_F(EvalStageTest, MergingAccuracyKnownAnswers) {
  const Workspace workspace(root_);
  const EvalTruth truth = LoadEvalTruth(workspace);
  ASSERT_EQ(truth.reference_pairs.size(), 4u);
  ASSERT_TRUE(truth.sfm_scale.has_value());
  EXPECT_DOUBLE_EQ(*truth.sfm_scale, kScale);
  const geom::Reconstruction fine = geom::ReadColmapModel((root_ / "merged" / "sparse").string());
  const ScanPoses exact = {{"A", Exact(world_from_a_)}, {"B", Exact(world_from_b_)}};
  const MergingAccuracy a = ComputeMergingAccuracy(fine, exact, truth);
  ASSERT_EQ(a.pairs.size(), 4u);
  EXPECT_EQ(a.pairs[0].scan, "A");
  EXPECT_EQ(a.pairs[1].scan, "A");
  EXPECT_EQ(a.pairs[2].scan, "B");
  EXPECT_EQ(a.pairs[3].scan, "B");
  EXPECT_NEAR(a.pairs[0].error, 0.2, 1e-9);  // 0.4 SfM units at 2 units per metre
  EXPECT_NEAR(a.rms, 0.1, 1e-9);             // sqrt(0.2^2 / 4)
  EXPECT_NEAR(a.rms_outdoor, 0.2 / std::sqrt(2.0), 1e-9);
  EXPECT_NEAR(a.rms_indoor, 0.0, 1e-9);
  EXPECT_EQ(a.num_indoor, 2);
  EXPECT_EQ(a.num_outdoor, 2);

  // With only scan B, every pair is measured in B: the same points, the same answer (the scans
  // are exact), but all named B.
  const MergingAccuracy only_b = ComputeMergingAccuracy(fine, {{"B", Exact(world_from_b_)}}, truth);
  for (const PairError& p : only_b.pairs) EXPECT_EQ(p.scan, "B");
  EXPECT_NEAR(only_b.rms, 0.1, 1e-9);

  // A reference point the model lacks is counted, not measured.
  geom::Reconstruction partial = fine;
  geom::Reconstruction without;
  without.cameras = partial.cameras;
  for (const geom::Point3D& p : partial.points3D) {
    if (p.point3D_id != 1) without.points3D.Add(p.point3D_id, p);
  }
  const MergingAccuracy missing = ComputeMergingAccuracy(without, exact, truth);
  EXPECT_EQ(missing.num_missing, 1);
  EXPECT_NEAR(missing.rms, 0.0, 1e-9);

  // Measured only where a scan has a laser point: the scans' own points (A: the outdoor half,
  // B: a quarter of the indoor half) saw pairs 1, 2 (A) and 3, 4 (B).
  std::map<std::string, std::vector<Eigen::Vector3f>> points;
  for (const char* name : {"A", "B"}) {
    points[name] =
        geom::ReadPlyPoints((root_ / "scans" / (std::string(name) + ".ply")).string()).xyz;
  }
  const PairVisibility visibility = ComputePairVisibility(truth, points, 0.01);
  EXPECT_EQ(visibility.at("A"), (std::vector<uint8_t>{1, 1, 0, 0}));
  EXPECT_EQ(visibility.at("B"), (std::vector<uint8_t>{0, 0, 1, 1}));
  const MergingAccuracy seen_by_b =
      ComputeMergingAccuracy(fine, {{"B", Exact(world_from_b_)}}, truth, &visibility);
  EXPECT_EQ(seen_by_b.num_unseen, 2);
  ASSERT_EQ(seen_by_b.pairs.size(), 2u);
  EXPECT_NEAR(seen_by_b.rms, 0.0, 1e-9);
  const MergingAccuracy seen = ComputeMergingAccuracy(fine, exact, truth, &visibility);
  EXPECT_EQ(seen.num_unseen, 0);
  EXPECT_NEAR(seen.rms, 0.1, 1e-9);
  EXPECT_THROW(ComputePairVisibility(truth, {{"C", {}}}, 0.01), Error);

  EXPECT_THROW(ComputeMergingAccuracy(fine, {}, truth), Error);
  EXPECT_THROW(ComputeMergingAccuracy(fine, {{"C", Exact(world_from_a_)}}, truth), Error);
}

// Every SfM point with a true place, measured in its nearest scan when that lies within the
// radius: points 1 and 2 in A, 3 and 4 in B, the aerial point 5 never (no face).
TEST_F(EvalStageTest, NearScanAccuracyKnownAnswers) {
  const Workspace workspace(root_);
  const EvalTruth truth = LoadEvalTruth(workspace);
  ASSERT_EQ(truth.sfm_point_world.size(), 4u);
  const geom::Reconstruction fine = geom::ReadColmapModel((root_ / "merged" / "sparse").string());
  const ScanPoses exact = {{"A", Exact(world_from_a_)}, {"B", Exact(world_from_b_)}};
  // Fine: point 1 0.2 m off, the others exact.
  const NearScanAccuracy a = ComputeNearScanAccuracy(fine, exact, truth, 10.0);
  EXPECT_EQ(a.num_points, 4);
  EXPECT_NEAR(a.median, 0.0, 1e-9);
  EXPECT_NEAR(a.p90, 0.2, 1e-9);
  // Coarse: the model exact, scan A 0.3 m off, so points 1 and 2 are.
  const geom::Reconstruction sparse = geom::ReadColmapModel((root_ / "sparse").string());
  ScanPoses coarse = exact;
  coarse[0].second.translation += Eigen::Vector3d(0, 0.6, 0);
  const NearScanAccuracy c = ComputeNearScanAccuracy(sparse, coarse, truth, 10.0);
  EXPECT_EQ(c.num_points, 4);
  EXPECT_NEAR(c.median, 0.15, 1e-9);  // of 0, 0, 0.3, 0.3
  EXPECT_NEAR(c.p90, 0.3, 1e-9);
  // Within 1.7 m only points 3 and 4 (1.60 m from B; 1 and 2 lie 1.85 and 1.89 m from A).
  const NearScanAccuracy near = ComputeNearScanAccuracy(sparse, coarse, truth, 1.7);
  EXPECT_EQ(near.num_points, 2);
  EXPECT_NEAR(near.p90, 0.0, 1e-9);
  EXPECT_THROW(ComputeNearScanAccuracy(fine, {{"C", Exact(world_from_a_)}}, truth, 10.0), Error);

  // A malformed points.csv names its line.
  WriteText((root_ / "truth" / "points.csv").string(),
            "point3D_id,x,y,z,face,consistent\n1,0,0,0,0,1\n2,0,nan,0,0,1\n");
  try {
    LoadEvalTruth(workspace);
    ADD_FAILURE() << "no error for a NaN coordinate";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("points.csv: line 3"), std::string::npos) << e.what();
  }
}

// The first pairs / 2 candidates of each side that a scan saw, in candidate order.
TEST(SelectReferencePairs, TakesTheFirstSeenOfEachSide) {
  EvalTruth truth;
  const bool indoor[] = {false, false, true, false, true, true, false};
  for (uint64_t i = 0; i < 7; ++i) {
    truth.reference_pairs.push_back({i, Eigen::Vector3d::Constant(i), indoor[i]});
  }
  PairVisibility visibility = {{"A", {1, 0, 0, 0, 1, 0, 1}}, {"B", {0, 0, 1, 1, 0, 1, 0}}};
  SelectReferencePairs(4, &truth, &visibility);
  // Outdoor: 0 (A), 1 unseen, 3 (B); indoor: 2 (B), 4 (A); 5 and 6 beyond the two per side.
  std::vector<uint64_t> ids;
  for (const ReferencePair& pair : truth.reference_pairs) ids.push_back(pair.point3D_id);
  EXPECT_EQ(ids, (std::vector<uint64_t>{0, 2, 3, 4}));
  EXPECT_EQ(visibility.at("A"), (std::vector<uint8_t>{1, 0, 0, 1}));
  EXPECT_EQ(visibility.at("B"), (std::vector<uint8_t>{0, 1, 1, 0}));
  // An odd count gives the extra pair to the outdoor side, as the paper's 20 + 20 would.
  EvalTruth again;
  for (uint64_t i = 0; i < 7; ++i) {
    again.reference_pairs.push_back({i, Eigen::Vector3d::Constant(i), indoor[i]});
  }
  PairVisibility all = {{"A", std::vector<uint8_t>(7, 1)}};
  SelectReferencePairs(3, &again, &all);
  ids.clear();
  for (const ReferencePair& pair : again.reference_pairs) ids.push_back(pair.point3D_id);
  EXPECT_EQ(ids, (std::vector<uint64_t>{0, 1, 2}));
}

std::vector<PairError> Pairs(const std::vector<double>& errors, uint64_t first_id = 1) {
  std::vector<PairError> pairs;
  for (size_t i = 0; i < errors.size(); ++i) pairs.push_back({first_id + i, false, "A", errors[i]});
  return pairs;
}

TEST(BootstrapRmsRatio, KnownAnswers) {
  // Equal, or every pair twice as far: every resample gives the same ratio.
  const std::vector<double> b = {0.01, 0.02, 0.03, 0.04, 0.05};
  std::optional<ErrorRatio> r = BootstrapRmsRatio(Pairs(b), Pairs(b));
  ASSERT_TRUE(r.has_value());
  EXPECT_DOUBLE_EQ(r->ratio, 1.0);
  EXPECT_DOUBLE_EQ(r->low, 1.0);
  EXPECT_DOUBLE_EQ(r->high, 1.0);
  std::vector<double> twice;
  for (double e : b) twice.push_back(2.0 * e);
  r = BootstrapRmsRatio(Pairs(twice), Pairs(b));
  ASSERT_TRUE(r.has_value());
  EXPECT_NEAR(r->low, 2.0, 1e-12);
  EXPECT_NEAR(r->high, 2.0, 1e-12);
  EXPECT_EQ(r->num_samples, 5);

  // Twenty pairs at 1 against 1, but one at 3: a resample with k copies of it gives
  // sqrt(1 + 0.4 k); 36 % have none (the 2.5th percentile is 1) and 1.6 % have more than 3
  // (k ~ Binomial(20, 0.05)), so the 97.5th percentile is k = 3.
  std::vector<double> ones(20, 1.0), one_off = ones;
  one_off.back() = 3.0;
  r = BootstrapRmsRatio(Pairs(one_off), Pairs(ones));
  ASSERT_TRUE(r.has_value());
  EXPECT_DOUBLE_EQ(r->ratio, std::sqrt(28.0 / 20.0));
  EXPECT_DOUBLE_EQ(r->low, 1.0);
  EXPECT_DOUBLE_EQ(r->high, std::sqrt(2.2));
  const std::optional<ErrorRatio> again = BootstrapRmsRatio(Pairs(one_off), Pairs(ones));
  ASSERT_TRUE(again.has_value());
  EXPECT_EQ(again->low, r->low);
  EXPECT_EQ(again->high, r->high);

  // Pairs are matched by id: the one that b lacks is left out, whatever the order.
  std::vector<PairError> a = Pairs({0.5, 0.02, 0.04}, 0);  // id 0 only in a
  std::swap(a[1], a[2]);
  r = BootstrapRmsRatio(a, Pairs({0.01, 0.02}));
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ(r->num_samples, 2);
  EXPECT_DOUBLE_EQ(r->ratio, 2.0);

  EXPECT_FALSE(BootstrapRmsRatio(Pairs({0.1}), Pairs({0.2})).has_value());  // one common pair
  EXPECT_FALSE(BootstrapRmsRatio(Pairs({0.1, 0.2}), Pairs({0.0, 0.0})).has_value());
  EXPECT_FALSE(BootstrapRmsRatio(Pairs({0.1, 0.2}), Pairs({0.1, 0.2}, 7)).has_value());
  EXPECT_THROW(BootstrapRmsRatio(Pairs(b), Pairs(b), 0), Error);
}

// Near-scan errors: point i at x = 10 * cube_of[i] + 0.1 i (one cube per 10 m with cell 5).
NearScanAccuracy NearScan(const std::vector<double>& errors, const std::vector<int>& cube_of,
                          uint64_t first_id = 1) {
  NearScanAccuracy a;
  for (size_t i = 0; i < errors.size(); ++i) {
    a.points.push_back({first_id + i,
                        Eigen::Vector3d(10.0 * cube_of[i] + 0.1 * static_cast<double>(i), 0, 0),
                        errors[i]});
  }
  a.num_points = static_cast<int>(errors.size());
  return a;
}

TEST(BootstrapMedianRatio, ResamplesCubesNotPoints) {
  // Equal, or every point twice as far: every resample gives the same ratio.
  const std::vector<int> two_cubes = {0, 0, 0, 1, 1, 1};
  const std::vector<double> b = {0.01, 0.02, 0.03, 0.04, 0.05, 0.06};
  std::optional<ErrorRatio> r =
      BootstrapMedianRatio(NearScan(b, two_cubes), NearScan(b, two_cubes), 5.0);
  ASSERT_TRUE(r.has_value());
  EXPECT_DOUBLE_EQ(r->ratio, 1.0);
  EXPECT_DOUBLE_EQ(r->low, 1.0);
  EXPECT_DOUBLE_EQ(r->high, 1.0);
  EXPECT_EQ(r->num_samples, 6);
  EXPECT_EQ(r->num_clusters, 2);
  std::vector<double> twice;
  for (double e : b) twice.push_back(2.0 * e);
  r = BootstrapMedianRatio(NearScan(twice, two_cubes), NearScan(b, two_cubes), 5.0);
  ASSERT_TRUE(r.has_value());
  EXPECT_NEAR(r->low, 2.0, 1e-12);
  EXPECT_NEAR(r->high, 2.0, 1e-12);

  // Cube 0 holds 15 points at 1, cube 1 five at 3, against 1 everywhere: the median ratio is 1.
  // A resample of two cubes is cube 1 twice a quarter of the time, ratio 3, so the 97.5th
  // percentile is 3. Resampled by point, the median would reach 3 only with 11 or more of the 5
  // (probability 0.4 %), and the interval would end at 1.
  std::vector<int> cube_of(20, 0);
  std::vector<double> a(20, 1.0), ones(20, 1.0);
  for (int i = 15; i < 20; ++i) {
    cube_of[i] = 1;
    a[i] = 3.0;
  }
  r = BootstrapMedianRatio(NearScan(a, cube_of), NearScan(ones, cube_of), 5.0);
  ASSERT_TRUE(r.has_value());
  EXPECT_DOUBLE_EQ(r->ratio, 1.0);
  EXPECT_DOUBLE_EQ(r->low, 1.0);
  EXPECT_DOUBLE_EQ(r->high, 3.0);
  // Cubes of 100 m hold all 20 points in one: nothing to resample.
  EXPECT_FALSE(
      BootstrapMedianRatio(NearScan(a, cube_of), NearScan(ones, cube_of), 100.0).has_value());

  // An odd count: the middle value (3 of 1..5 against 1).
  r = BootstrapMedianRatio(NearScan({5, 1, 4, 2, 3}, {0, 0, 0, 1, 1}),
                           NearScan({1, 1, 1, 1, 1}, {0, 0, 0, 1, 1}), 5.0);
  ASSERT_TRUE(r.has_value());
  EXPECT_DOUBLE_EQ(r->ratio, 3.0);

  // Points are matched by id: the one that b lacks is left out.
  r = BootstrapMedianRatio(NearScan({0.5, 0.02, 0.04}, {0, 0, 1}, 0),
                           NearScan({0.01, 0.02}, {0, 1}), 5.0);
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ(r->num_samples, 2);
  EXPECT_DOUBLE_EQ(r->ratio, 0.03 / 0.015);

  EXPECT_FALSE(
      BootstrapMedianRatio(NearScan(b, two_cubes), NearScan({0, 0, 0, 0, 0, 0}, two_cubes), 5.0)
          .has_value());
  EXPECT_THROW(BootstrapMedianRatio(NearScan(b, two_cubes), NearScan(b, two_cubes), 0.0), Error);
  EXPECT_THROW(BootstrapMedianRatio(NearScan(b, two_cubes), NearScan(b, two_cubes), 5.0, 0), Error);
}

// The interval is the plain cluster bootstrap's, resampling by copying: the same draws (the top
// 53 bits of mt19937_64(1)), each drawn cube's points copied, the medians taken.
TEST(BootstrapMedianRatio, MatchesResamplingByCopying) {
  std::mt19937_64 data(7);
  std::vector<double> a, b;
  std::vector<int> cube_of;
  for (int i = 0; i < 301; ++i) {
    cube_of.push_back(static_cast<int>(data() % 13));
    a.push_back(static_cast<double>(data() % 1000) * 1e-4 * (1 + cube_of.back() % 3));
    b.push_back(static_cast<double>(data() % 1000) * 1e-4);
  }
  // NearScan spreads the points along x by 0.1 m each, which would carry 301 of them across
  // cubes: place each at its cube's corner instead.
  NearScanAccuracy near_a = NearScan(a, cube_of), near_b = NearScan(b, cube_of);
  for (size_t i = 0; i < cube_of.size(); ++i) near_a.points[i].world.x() = 10.0 * cube_of[i];
  const std::optional<ErrorRatio> r = BootstrapMedianRatio(near_a, near_b, 5.0);
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ(r->num_clusters, 13);

  std::vector<std::vector<size_t>> members(13);
  for (size_t i = 0; i < cube_of.size(); ++i) members[cube_of[i]].push_back(i);
  // Clusters in the order their first point appears, as BootstrapMedianRatio numbers them.
  std::vector<int> order;
  for (int c : cube_of) {
    if (std::find(order.begin(), order.end(), c) == order.end()) order.push_back(c);
  }
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    const size_t n = v.size();
    return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
  };
  EXPECT_DOUBLE_EQ(r->ratio, median(a) / median(b));
  std::mt19937_64 rng(1);
  std::vector<double> ratios;
  for (int k = 0; k < 2000; ++k) {
    std::vector<double> ra, rb;
    for (int d = 0; d < 13; ++d) {
      const int c = order[static_cast<size_t>(static_cast<double>(rng() >> 11) * 0x1p-53 * 13)];
      for (size_t i : members[c]) {
        ra.push_back(a[i]);
        rb.push_back(b[i]);
      }
    }
    ratios.push_back(median(ra) / median(rb));
  }
  std::sort(ratios.begin(), ratios.end());
  EXPECT_DOUBLE_EQ(r->low, ratios[static_cast<size_t>(std::floor(0.025 * 1999))]);
  EXPECT_DOUBLE_EQ(r->high, ratios[static_cast<size_t>(std::ceil(0.975 * 1999))]);
  EXPECT_LT(r->low, r->ratio);
  EXPECT_GT(r->high, r->ratio);
}

TEST_F(EvalStageTest, PoseErrorsAfterTheBestSimilarity) {
  const Workspace workspace(root_);
  const EvalTruth truth = LoadEvalTruth(workspace);
  const geom::Reconstruction sparse = geom::ReadColmapModel((root_ / "sparse").string());
  geom::Sim3 shifted = Exact(world_from_a_);
  shifted.translation += Eigen::Vector3d(0, 0.6, 0);
  const PoseErrors e =
      ComputePoseErrors(sparse, {{"A", shifted}, {"B", Exact(world_from_b_)}}, truth);
  EXPECT_EQ(e.num_cameras, 4);
  EXPECT_NEAR(e.world_from_sfm.scale, 1 / kScale, 1e-9);
  EXPECT_NEAR(e.position_max, 0.0, 1e-9);
  EXPECT_NEAR(e.rotation_max_deg, 0.0, 1e-6);
  ASSERT_EQ(e.scans.size(), 2u);
  EXPECT_NEAR(e.scans[0].position, 0.3, 1e-9);
  EXPECT_NEAR(e.scans[0].rotation_deg, 0.0, 1e-6);
  EXPECT_NEAR(e.scans[0].scale, 1.0, 1e-9);
  EXPECT_NEAR(e.scans[1].position, 0.0, 1e-9);

  // A camera 0.5 m off: the similarity spreads it, the RMS sees it.
  geom::Reconstruction moved = sparse;
  geom::Image* image = moved.images.Find(1);
  image->cam_from_world.translation += image->cam_from_world.rotation * Eigen::Vector3d(1, 0, 0);
  const PoseErrors m = ComputePoseErrors(moved, {{"B", Exact(world_from_b_)}}, truth);
  EXPECT_GT(m.position_rms, 0.05);

  geom::Reconstruction two;
  two.cameras = sparse.cameras;
  for (const geom::Image& im : sparse.images) {
    if (im.image_id <= 2) two.images.Add(im.image_id, im);
  }
  EXPECT_THROW(ComputePoseErrors(two, {}, truth), Error);
}

TEST_F(EvalStageTest, StageWritesTheReportWithKnownValues) {
  const Workspace workspace(root_);
  EvalSummary summary;
  ASSERT_EQ(RunEvalStage(workspace, Options(), false, &summary), StageOutcome::kRan);
  for (const char* file : {"report.json", "report.md", "precision.png", "recall.png",
                           "precision_fine.ply", "recall_fine.ply"}) {
    EXPECT_TRUE(fs::exists(root_ / "eval" / file)) << file;
  }
  const json report = ReadJsonFile(root_ / "eval" / "report.json");
  EXPECT_EQ(report, summary.report);
  EXPECT_NEAR(report["merging"]["fine"]["rms"].get<double>(), 0.1, 1e-9);
  EXPECT_EQ(report["merging"]["fine"]["num_unseen"].get<int>(), 0);
  EXPECT_DOUBLE_EQ(report["reference_radius"].get<double>(), 0.06);  // truth/world.json's
  // Coarse + reprojection: pairs 1 and 2 in scan A, 0.3 m off each: sqrt(2 * 0.09 / 4); the
  // paper's coarse (RANSAC): 0.6 m off each, B on its registered pose.
  EXPECT_NEAR(report["merging"]["coarse_refined"]["rms"].get<double>(), std::sqrt(0.045), 1e-9);
  EXPECT_NEAR(report["fine_over_coarse_refined"].get<double>(), 0.1 / std::sqrt(0.045), 1e-9);
  EXPECT_NEAR(report["merging"]["coarse"]["rms"].get<double>(), std::sqrt(0.18), 1e-9);
  EXPECT_NEAR(report["fine_over_coarse"].get<double>(), 0.1 / std::sqrt(0.18), 1e-9);
  // Each near-scan point in a cube of its own (Options): the intervals resample all four.
  EXPECT_EQ(report["near_scan_cubes"].get<int>(), 4);
  for (const char* key : {"fine_over_coarse", "fine_over_coarse_refined",
                          "fine_over_coarse_near_scan", "fine_over_coarse_refined_near_scan"}) {
    const json& interval = report[std::string(key) + "_interval"];
    ASSERT_EQ(interval.size(), 2u) << key;
    EXPECT_LT(interval[0].get<double>(), report[key].get<double>()) << key;
    EXPECT_GT(interval[1].get<double>(), report[key].get<double>()) << key;
  }
  EXPECT_NE(summary.markdown.find("the 95 % interval of a paired bootstrap"), std::string::npos)
      << summary.markdown;
  EXPECT_EQ(report["coarse_fallbacks"], json::array({"B"}));
  EXPECT_NE(summary.markdown.find("(B: no RANSAC model, the registered pose)"), std::string::npos)
      << summary.markdown;
  // Near scans (NearScanAccuracyKnownAnswers): medians 0 (fine), 0.15 m (coarse + reprojection)
  // and 0.3 m (coarse).
  EXPECT_EQ(report["merging"]["fine"]["near_scan"]["num_points"].get<int>(), 4);
  EXPECT_NEAR(report["merging"]["coarse_refined"]["near_scan"]["median"].get<double>(), 0.15, 1e-9);
  EXPECT_NEAR(report["merging"]["coarse"]["near_scan"]["median"].get<double>(), 0.3, 1e-9);
  EXPECT_NEAR(report["fine_over_coarse_near_scan"].get<double>(), 0.0, 1e-9);
  EXPECT_NEAR(report["fine_over_coarse_refined_near_scan"].get<double>(), 0.0, 1e-9);
  EXPECT_NE(summary.markdown.find("\nFine / coarse: 0.236 ("), std::string::npos)
      << summary.markdown;
  EXPECT_NE(summary.markdown.find("\nNear scans, fine / coarse: 0.000 ("), std::string::npos)
      << summary.markdown;
  EXPECT_NE(summary.markdown.find("bootstrap over the 4 cubes of 0.25 m"), std::string::npos)
      << summary.markdown;
  EXPECT_NE(summary.markdown.find("| near scans | 300.00 mm \\| 600.00 mm (4 points) | 150.00 mm "
                                  "\\| 300.00 mm (4 points) |"),
            std::string::npos)
      << summary.markdown;
  EXPECT_FALSE(report["merging"].contains("similarity_icp"));
  EXPECT_FALSE(report.contains("omega_sweep"));

  const json& methods = report["completeness"]["methods"];
  ASSERT_EQ(methods.size(), 5u);
  auto method = [&](const std::string& key) -> const json& {
    for (const json& m : methods) {
      if (m["key"] == key) return m;
    }
    ADD_FAILURE() << key;
    return methods[0];
  };
  // The reference: the same ground truth held whole, and brute-force nearest points.
  const json& completeness = report["completeness"];
  EXPECT_DOUBLE_EQ(completeness["tau"].get<double>(), 0.04);
  EXPECT_DOUBLE_EQ(completeness["gt_spacing"].get<double>(), 0.01);
  // The ground truth is what the 3 ground stations' scanners see: the whole plane, all 16 m2 of it
  // in front of them (the image sets match the whole-surface reference below).
  EXPECT_EQ(completeness["gt_surface"], "scanned");
  EXPECT_EQ(completeness["gt_stations"].get<int>(), 3);
  EXPECT_NEAR(completeness["gt_area"].get<double>(), 16.0, 1e-9);
  EXPECT_NEAR(completeness["surface_area"].get<double>(), 16.0, 1e-9);
  EXPECT_EQ(completeness["gt_points"].get<size_t>(), GroundTruthVoxels().size());
  EXPECT_NEAR(completeness["gt_samples"].get<double>(), 16 / 1e-4, 400);
  // The SfM points: the reference points, point 1 lifted 0.2 m in the fine model.
  std::vector<Eigen::Vector3d> references, fine_points;
  for (const ReferencePair& p : references_) {
    references.push_back(p.world);
    fine_points.push_back(p.world + Eigen::Vector3d(0, 0, p.point3D_id == 1 ? 0.2 : 0.0));
  }
  // Image based: the four reference points, exact; the aerial point is left out, or precision
  // would be 4/5.
  const json& image = method("image_only");
  EXPECT_DOUBLE_EQ(image["all"]["precision"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(image["all"]["recall"].get<double>(), Recall(references, Half::kAll).first);
  // Ours with both scans: A's half and B's quarter of the other half (the reference points lie
  // on laser points); the lifted point 1 is the one imprecise voxel.
  const json& ours = method("ours_present");
  const std::vector<Eigen::Vector3d> both = LaserPoints(true, true);
  EXPECT_DOUBLE_EQ(ours["all"]["recall"].get<double>(), Recall(both, Half::kAll).first);
  EXPECT_DOUBLE_EQ(ours["all"]["precision"].get<double>(), 4000.0 / 4001.0);
  EXPECT_DOUBLE_EQ(ours["outdoor"]["recall"].get<double>(), 1.0);
  const auto [indoor_recall, indoor_voxels] = Recall(both, Half::kIndoor);
  EXPECT_DOUBLE_EQ(ours["indoor"]["recall"].get<double>(), indoor_recall);
  EXPECT_NEAR(indoor_recall, 0.25, 0.02);  // B's quarter and a 4 cm rim
  EXPECT_EQ(ours["indoor"]["num_ground_truth"].get<size_t>(), indoor_voxels);
  // t_c = 1/16: scan B only (planned first), merged by itself from sparse/, where point 1 is on
  // the plane: 802 voxels (B's 800, which hold points 3 and 4, and points 1 and 2), every one
  // within τ (merged/'s lifted point 1 would make it 801 / 802). The merge moves them by a
  // millimetre or less.
  const json& tc16 = method("ours_tc_1/16");
  EXPECT_TRUE(tc16["measured"].get<bool>());
  EXPECT_EQ(tc16["scans"], json::array({"B"}));
  EXPECT_NE(tc16["note"].get<std::string>().find("merged by themselves"), std::string::npos)
      << tc16["note"];
  std::vector<Eigen::Vector3d> b_and_sfm = LaserPoints(false, true);
  b_and_sfm.insert(b_and_sfm.end(), references.begin(), references.end());
  EXPECT_NEAR(tc16["all"]["recall"].get<double>(), Recall(b_and_sfm, Half::kAll).first, 1e-3);
  EXPECT_DOUBLE_EQ(tc16["all"]["precision"].get<double>(), 1.0);
  EXPECT_EQ(tc16["all"]["num_reconstruction"].get<size_t>(), 802u);
  // t_c = 1/8 plans both scans: merged/ itself.
  const json& tc8 = method("ours_tc_1/8");
  EXPECT_TRUE(tc8["measured"].get<bool>());
  EXPECT_NE(tc8["note"].get<std::string>().find("the fine merge of merged/"), std::string::npos)
      << tc8["note"];
  EXPECT_DOUBLE_EQ(tc8["all"]["fscore"].get<double>(), ours["all"]["fscore"].get<double>());
  // t_c = 1/4 needs a third scan the workspace lacks.
  const json& tc4 = method("ours_tc_1/4");
  EXPECT_FALSE(tc4["measured"].get<bool>());
  EXPECT_EQ(tc4["num_scans"].get<int>(), 3);
  EXPECT_FALSE(tc4.contains("all"));
  ASSERT_EQ(report["planning"].size(), 3u);
  EXPECT_EQ(report["planning"][1]["num_scans"].get<int>(), 2);
  EXPECT_TRUE(report["planning"][0]["own_merge"].get<bool>());
  EXPECT_GT(report["planning"][0]["merge"]["omega"].get<double>(), 0.0);
  EXPECT_FALSE(report["planning"][1]["own_merge"].get<bool>());
  EXPECT_FALSE(report["planning"][1].contains("merge"));

  // Poses: the sparse model is exact, scan A's coarse pose 0.3 m off; the fine scans exact.
  EXPECT_NEAR(report["poses"]["coarse_refined"]["position_max"].get<double>(), 0.0, 1e-9);
  EXPECT_NEAR(report["poses"]["coarse_refined"]["scans"][0]["position"].get<double>(), 0.3, 1e-9);
  EXPECT_NE(summary.markdown.find("| coarse_refined | A | 300.00 mm |"), std::string::npos)
      << summary.markdown;
  EXPECT_NEAR(report["poses"]["fine"]["scans"][0]["position"].get<double>(), 0.0, 1e-9);

  // The tables, in the paper's layout, with the values above.
  EXPECT_NE(summary.markdown.find(
                "| Method | Baseline: Coarse | Coarse + reprojection | Knapitsch et al. |"),
            std::string::npos);
  EXPECT_NE(summary.tables.find("100.00 mm"), std::string::npos);  // fine RMS
  EXPECT_NE(summary.tables.find("not measured"), std::string::npos);

  // The error-coloured clouds: precision PLY holds the reconstruction's voxels with distances.
  const geom::PlyData precision = geom::ReadPly((root_ / "eval" / "precision_fine.ply").string());
  EXPECT_EQ(precision.points.size(), 4001u);
  EXPECT_TRUE(precision.points.HasColors());
  ASSERT_EQ(precision.scalars.size(), 1u);
  EXPECT_EQ(precision.scalars[0].name, "distance");
  int red = 0;
  for (size_t i = 0; i < precision.points.size(); ++i) {
    // -1: beyond 4 τ (the lifted point, 20 cm off).
    const bool far = precision.scalars[0].values[i] < 0 || precision.scalars[0].values[i] >= 0.04f;
    red += far;
    EXPECT_EQ(precision.points.rgb[i][0] == 220 && precision.points.rgb[i][1] == 30, far);
  }
  EXPECT_EQ(red, 1);

  // Unchanged inputs: skipped.
  EXPECT_EQ(RunEvalStage(workspace, Options(), false), StageOutcome::kSkipped);
}

// A scanner reaching 3 m sees only the parts of the plane that close to a ground station: the
// ground truth shrinks to them (the area counted here on a fine grid), and with the whole surface
// asked for it is all 16 m2 again.
TEST_F(EvalStageTest, GroundTruthIsWhatTheStationsScannersReach) {
  const Workspace workspace(root_);
  EvalOptions options = Options();
  options.gt_scanner.max_range = 3.0;
  EvalSummary summary;
  ASSERT_EQ(RunEvalStage(workspace, options, false, &summary), StageOutcome::kRan);
  // The scanners stand at the stations' true centres as truth/cameras.json has them.
  const std::map<int, Eigen::Vector3d> stations =
      TrueStationCenters(root_ / "truth" / "cameras.json");
  ASSERT_EQ(stations.size(), 3u);
  double reached = 0.0;
  for (int j = 0; j < 400; ++j) {
    for (int i = 0; i < 400; ++i) {
      const Eigen::Vector3d p(0.005 + 0.01 * i, 0.005 + 0.01 * j, 0.0);
      bool seen = false;
      for (const auto& [id, centre] : stations) seen = seen || (p - centre).norm() <= 3.0;
      reached += seen ? 1e-4 : 0.0;
    }
  }
  ASSERT_GT(reached, 1.0);  // a part of the plane, not all of it
  ASSERT_LT(reached, 4.0);
  const json scanned = summary.report["completeness"];
  EXPECT_EQ(scanned["gt_surface"], "scanned");
  EXPECT_NEAR(scanned["gt_area"].get<double>(), reached, 0.3);

  options.gt_scanned_only = false;
  ASSERT_EQ(RunEvalStage(workspace, options, false, &summary), StageOutcome::kRan);
  const json whole = summary.report["completeness"];
  EXPECT_EQ(whole["gt_surface"], "whole");
  EXPECT_NEAR(whole["gt_area"].get<double>(), 16.0, 1e-9);
  // The voxels of the ground truth follow its area.
  EXPECT_NEAR(scanned["gt_points"].get<double>() / whole["gt_points"].get<double>(),
              scanned["gt_area"].get<double>() / 16.0, 0.02);
  EXPECT_NE(summary.markdown.find("Ground truth: the whole true surface (16 m2)"),
            std::string::npos);
}

TEST_F(EvalStageTest, BadInputNamesTheFileAndWritesNothing) {
  const Workspace workspace(root_);
  const fs::path pairs = root_ / "truth" / "reference_pairs.json";
  WriteText(pairs.string(), R"([{"point3D_id": 1, "world": [0, "x", 0], "indoor": false}])");
  try {
    RunEvalStage(workspace, Options(), false);
    FAIL() << "expected an Error";
  } catch (const Error& e) {
    EXPECT_EQ(e.file(), pairs.string());
    EXPECT_EQ(e.where(), "[0].world[1]");
  }
  EXPECT_FALSE(fs::exists(root_ / "eval"));
  WriteText(pairs.string(), R"([{"point3D_id": -4, "world": [0, 0, 0], "indoor": false}])");
  EXPECT_THROW(RunEvalStage(workspace, Options(), false), Error);

  fs::remove(pairs);
  try {
    RunEvalStage(workspace, Options(), false);
    FAIL() << "expected an Error";
  } catch (const Error& e) {
    EXPECT_EQ(e.file(), pairs.string());
  }
  EXPECT_FALSE(fs::exists(root_ / "eval"));
}

TEST_F(EvalStageTest, PlannedScanLeftOutByRegistrationIsMeasuredWithout) {
  // The third planned station's scan was taken but is not in the merge: t_c = 1/4 is the method's
  // result without it, and says so.
  WriteLeftOutScanC();
  EvalSummary summary;
  ASSERT_EQ(RunEvalStage(Workspace(root_), Options(), false, &summary), StageOutcome::kRan);
  const json* tc4 = nullptr;
  for (const json& m : summary.report["completeness"]["methods"]) {
    if (m["key"] == "ours_tc_1/4") tc4 = &m;
  }
  ASSERT_NE(tc4, nullptr);
  EXPECT_TRUE((*tc4)["measured"].get<bool>());
  EXPECT_EQ((*tc4)["scans"], json::array({"B", "A"}));
  EXPECT_NE((*tc4)["note"].get<std::string>().find("C left out by registration"), std::string::npos)
      << (*tc4)["note"];
}

TEST_F(EvalStageTest, LargerPlanIsMeasuredInItsExperiment) {
  // t_c = 1/4 plans a third scan the workspace lacks; its experiment (experiments/tc_0.25) took it
  // (scan C: y in [2, 3) m of the indoor half) and merged all three exactly, from a model with
  // point 1 on the plane. The column is that merge's: A, B and C, every point within τ.
  const Workspace experiment = PrepareTcExperiment(Workspace(root_), 0.25);
  const geom::Rigid3 world_from_c(
      Eigen::Quaterniond(Eigen::AngleAxisd(2.0, Eigen::Vector3d::UnitZ())),
      Eigen::Vector3d(3, 2.5, 1.5));
  geom::PointCloud c;
  std::vector<Eigen::Vector3d> c_points;
  for (int j = kGrid / 2; j < 3 * kGrid / 4; ++j) {
    for (int i = kGrid / 2; i < kGrid; ++i) {
      c_points.push_back(GridPoint(i, j));
      c.xyz.push_back((world_from_c.Inverse() * c_points.back()).cast<float>());
    }
  }
  geom::WritePly((experiment.scans() / "C.ply").string(), c);
  WriteJsonFile(experiment.scans() / "C.json", {{"format", "scanmerge-scan-1"}, {"station", 2}});
  fs::create_directories(experiment.merged() / "sparse");
  geom::WriteColmapBinary(Model(Eigen::Vector3d::Zero()),
                          (experiment.merged() / "sparse").string());
  json scans = json::array();
  for (const auto& [name, world_from_scan] :
       {std::pair{"A", world_from_a_}, std::pair{"B", world_from_b_},
        std::pair{"C", world_from_c}}) {
    scans.push_back({{"name", name}, {"sfm_from_scan", Sim3ToJson(Exact(world_from_scan))}});
  }
  WriteJsonFile(experiment.merged() / "scans.json",
                {{"format", "scanmerge-merged-1"}, {"scale", kScale}, {"scans", scans}});
  fs::create_directories(experiment.plan());
  fs::copy(root_ / "plan", experiment.plan(), fs::copy_options::recursive);

  EvalSummary summary;
  ASSERT_EQ(RunEvalStage(Workspace(root_), Options(), false, &summary), StageOutcome::kRan);
  const json& planning = summary.report["planning"];
  ASSERT_EQ(planning.size(), 3u);
  EXPECT_TRUE(planning[2]["measured"].get<bool>());
  EXPECT_FALSE(planning[2]["own_merge"].get<bool>());
  EXPECT_EQ(planning[2]["experiment"], "experiments/tc_0.25");
  EXPECT_FALSE(planning[1].contains("experiment"));
  EXPECT_EQ(planning[2]["scans"], json::array({"B", "A", "C"}));
  EXPECT_EQ(planning[2]["note"],
            "the 3 planned scans, merged by themselves in experiments/tc_0.25");
  const json* tc4 = nullptr;
  for (const json& m : summary.report["completeness"]["methods"]) {
    if (m["key"] == "ours_tc_1/4") tc4 = &m;
  }
  ASSERT_NE(tc4, nullptr);
  std::vector<Eigen::Vector3d> points = LaserPoints(true, true);
  points.insert(points.end(), c_points.begin(), c_points.end());
  for (const ReferencePair& p : references_) points.push_back(p.world);
  EXPECT_DOUBLE_EQ((*tc4)["all"]["recall"].get<double>(), Recall(points, Half::kAll).first);
  EXPECT_DOUBLE_EQ((*tc4)["all"]["precision"].get<double>(), 1.0);
}

TEST_F(EvalStageTest, PlanWhoseScansAllFailedRegistrationIsNotMeasured) {
  // The plan puts scan C's station first; registration left C out, so t_c = 1/16 has no result
  // to measure, 1/8 is B merged by itself and 1/4 both merged scans: merged/.
  WriteLeftOutScanC();
  json selected = json::array();
  for (int k : {2, 0, 1}) selected.push_back({{"images", json::array({ImageName(k)})}});
  WriteJsonFile(root_ / "plan" / "stations.json",
                {{"format", "scanmerge-plan-1"}, {"selected", selected}});
  EvalSummary summary;
  ASSERT_EQ(RunEvalStage(Workspace(root_), Options(), false, &summary), StageOutcome::kRan);
  const json& planning = summary.report["planning"];
  ASSERT_EQ(planning.size(), 3u);
  EXPECT_FALSE(planning[0]["measured"].get<bool>());
  EXPECT_EQ(planning[0]["note"], "not measured: registration left out its planned scans (C)");
  EXPECT_TRUE(planning[1]["measured"].get<bool>());
  EXPECT_TRUE(planning[1]["own_merge"].get<bool>());
  EXPECT_EQ(planning[1]["scans"], json::array({"B"}));
  EXPECT_EQ(planning[1]["note"],
            "1 of the 2 planned scans, merged by themselves (C left out by registration)");
  EXPECT_FALSE(planning[2]["own_merge"].get<bool>());
  EXPECT_EQ(planning[2]["scans"], json::array({"B", "A"}));
}

TEST_F(EvalStageTest, MissingMergeAndMalformedPlanAreErrors) {
  const Workspace workspace(root_);
  const fs::path coverage = root_ / "plan" / "coverage.csv";
  WriteText(coverage.string(), "coverage_threshold,scans\n0.125,two\n");
  try {
    RunEvalStage(workspace, Options(), false);
    FAIL() << "expected an Error";
  } catch (const Error& e) {
    EXPECT_EQ(e.file(), coverage.string());
    EXPECT_EQ(e.where(), "line 2");
  }
  fs::remove(coverage);  // no plan: evaluated without the t_c columns
  fs::remove(root_ / "merged" / "scans.json");
  try {
    RunEvalStage(workspace, Options(), false);
    FAIL() << "expected an Error";
  } catch (const Error& e) {
    EXPECT_EQ(e.file(), (root_ / "merged" / "scans.json").string());
  }
  EXPECT_FALSE(fs::exists(root_ / "eval"));
}

TEST_F(EvalStageTest, FacesCsvMustLabelEveryFace) {
  const fs::path faces = root_ / "truth" / "faces.csv";
  WriteText(faces.string(), "face,indoor\n0,0\n1,0\n2,1\n");
  EXPECT_THROW(ReadFaceIndoor(faces, 4), Error);
  WriteText(faces.string(), "face,indoor\n0,0\n1,0\n2,1\n3,1\n");
  EXPECT_EQ(ReadFaceIndoor(faces, 4), (std::vector<uint8_t>{0, 0, 1, 1}));
  WriteText(faces.string(), "face,indoor\n0,0\n1,0\n2,1\n9,1\n");
  EXPECT_THROW(ReadFaceIndoor(faces, 4), Error);
  WriteText(faces.string(), "face,indoor\n0,0\n1,2\n2,1\n3,1\n");
  EXPECT_THROW(ReadFaceIndoor(faces, 4), Error);
}

TEST_F(EvalStageTest, WorldJsonNamesTheMissingSamplingKey) {
  const fs::path world = root_ / "truth" / "world.json";
  WriteJsonFile(world, {{"gt_spacing", 0.01}, {"gt_patch_size", 0.5}});
  try {
    LoadEvalTruth(Workspace(root_));
    FAIL() << "expected an Error";
  } catch (const Error& e) {
    EXPECT_EQ(e.file(), world.string());
    EXPECT_NE(std::string(e.what()).find("gt_seed"), std::string::npos) << e.what();
  }
  WriteJsonFile(world, {{"gt_spacing", -1}, {"gt_seed", 1}, {"gt_patch_size", 0.5}});
  EXPECT_THROW(LoadEvalTruth(Workspace(root_)), Error);
  // Without world.json: no ground truth to stream, no completeness, τ 5 cm.
  fs::remove(world);
  EXPECT_FALSE(LoadEvalTruth(Workspace(root_)).gt_sampling.has_value());
  EvalOptions options = Options();
  options.tau = 0.0;
  EvalSummary summary;
  ASSERT_EQ(RunEvalStage(Workspace(root_), options, false, &summary), StageOutcome::kRan);
  EXPECT_FALSE(summary.report.contains("completeness"));
}

TEST_F(EvalStageTest, DefaultTauFollowsThePaperWhereTheGroundTruthIsDenseEnough) {
  const fs::path world = root_ / "truth" / "world.json";
  EvalOptions options = Options();
  options.tau = 0.0;
  options.curve_points = 4;
  for (const auto& [spacing, tau] : {std::pair{0.0025, 0.01}, std::pair{0.004, 0.016}}) {
    WriteJsonFile(world, {{"gt_spacing", spacing}, {"gt_seed", 1}, {"gt_patch_size", 0.5}});
    // A 10 cm square keeps the 2.5 mm ground truth cheap.
    geom::Mesh small;
    small.vertices = {{1, 1, 0}, {1.1f, 1, 0}, {1.1f, 1.1f, 0}, {1, 1.1f, 0}};
    small.triangles = {{0, 1, 2}, {0, 2, 3}};
    geom::WritePly((root_ / "truth" / "mesh.ply").string(), small);
    WriteText((root_ / "truth" / "faces.csv").string(), "face,indoor\n0,0\n1,0\n");
    EvalSummary summary;
    ASSERT_EQ(RunEvalStage(Workspace(root_), options, true, &summary), StageOutcome::kRan);
    EXPECT_DOUBLE_EQ(summary.report["completeness"]["tau"].get<double>(), tau) << spacing;
    EXPECT_DOUBLE_EQ(summary.report["completeness"]["voxel_size"].get<double>(), tau / 2);
  }
}

TEST(LinePlot, DrawsAxesSeriesAndLegend) {
  LinePlot plot;
  plot.title = "Precision";
  plot.x_label = "tau (cm)";
  plot.y_label = "precision (%)";
  plot.x_max = 10;
  plot.y_max = 100;
  plot.series.push_back({"ours", {200, 40, 40}, {{0, 0}, {5, 80}, {10, 100}}});
  plot.series.push_back({"image based", {40, 110, 200}, {{0, 0}, {10, 50}}});
  const render::Image<geom::Rgb8> image = DrawLinePlot(plot);
  ASSERT_EQ(image.width, 640);
  ASSERT_EQ(image.height, 420);
  EXPECT_EQ(image(image.width - 1, 0), (geom::Rgb8{255, 255, 255}));
  int red = 0, blue = 0, black = 0;
  for (const geom::Rgb8& p : image.pixels) {
    red += p == geom::Rgb8{200, 40, 40};
    blue += p == geom::Rgb8{40, 110, 200};
    black += p == geom::Rgb8{0, 0, 0};
  }
  EXPECT_GT(red, 500);  // the polyline and its legend sample
  EXPECT_GT(blue, 500);
  EXPECT_GT(black, 800);  // axes, ticks, text
  // The x axis is drawn along the bottom of the plot area, the y axis along its left.
  EXPECT_EQ(image(300, image.height - 46), (geom::Rgb8{0, 0, 0}));
  EXPECT_EQ(image(70, 200), (geom::Rgb8{0, 0, 0}));
  // The red curve passes through (5, 80): x = 70 + 0.5 * 550, y = 374 - 0.8 * 338.
  const int x = 70 + 275, y = 374 - static_cast<int>(std::lround(0.8 * 338));
  bool near = false;
  for (int dy = -2; dy <= 2; ++dy) {
    for (int dx = -2; dx <= 2; ++dx) near |= image(x + dx, y + dy) == geom::Rgb8{200, 40, 40};
  }
  EXPECT_TRUE(near);

  LinePlot bad = plot;
  bad.x_max = bad.x_min;
  EXPECT_THROW(DrawLinePlot(bad), Error);
  bad = plot;
  bad.width = 100;
  EXPECT_THROW(DrawLinePlot(bad), Error);
}

}  // namespace
}  // namespace scanmerge::pipeline
