#include "optimize/generalized_ba.h"

#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

namespace scanmerge::optimize {
namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::Quaterniond SmallRotation(std::mt19937& rng, double sigma_deg) {
  std::normal_distribution<double> n(0.0, sigma_deg * kPi / 180.0);
  const Eigen::Vector3d w(n(rng), n(rng), n(rng));
  return Eigen::Quaterniond(
      Eigen::AngleAxisd(w.norm(), w.norm() > 0 ? w.normalized() : Eigen::Vector3d::UnitX()));
}

Eigen::Vector3d Noise3(std::mt19937& rng, double sigma) {
  std::normal_distribution<double> n(0.0, sigma);
  return Eigen::Vector3d(n(rng), n(rng), n(rng));
}

// A known scene in the SfM frame: points in a 10 x 10 x 4 block, 24 cameras on a circle looking at
// its centre, two scans (one shared scale s) with laser points at some of the SfM points, a few
// aerial ones and two mesh hits (points the SfM does not have, seen by one camera).
struct Scene {
  geom::Reconstruction truth;
  std::vector<geom::Sim3> sfm_from_scan;
  std::vector<SpaceCorrespondence> correspondences;
  std::vector<Eigen::Vector3d> mesh_truth;  // true X of the mesh hits, in correspondence order
  double scale = 1.03;                      // SfM units per metre
};

// 24 cameras on a circle looking at the points; with images_per_station k, the cameras come in
// groups of k sharing the centre of the group's first, turned 10 deg apart about the vertical.
Scene MakeScene(uint64_t seed, double pixel_noise, double laser_noise, int per_scan = 60,
                int images_per_station = 1) {
  std::mt19937 rng(static_cast<uint32_t>(seed));
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Scene scene;
  scene.truth.cameras.Add(1, geom::Camera::Pinhole(1, 800, 600, 500, 500, 400, 300));
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < 400; ++i) points.emplace_back(5 * u(rng), 5 * u(rng), 2 + 2 * u(rng));
  for (uint64_t id = 1; id <= points.size(); ++id) {
    geom::Point3D p;
    p.point3D_id = id;
    p.xyz = points[id - 1];
    scene.truth.points3D.Add(id, p);
  }
  std::normal_distribution<double> pixel(0.0, pixel_noise);
  for (uint32_t j = 0; j < 24; ++j) {
    const uint32_t first = j - j % images_per_station;
    const double a = 2 * kPi * first / 24;
    const Eigen::Vector3d centre(14 * std::cos(a), 14 * std::sin(a), 2.5 + 1.5 * std::sin(3 * a));
    const double turn = (kPi / 18) * (j % images_per_station - 0.5 * (images_per_station - 1));
    const Eigen::Vector3d z = Eigen::AngleAxisd(turn, Eigen::Vector3d::UnitZ()) *
                              (Eigen::Vector3d(0, 0, 2) - centre).normalized();
    const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();
    const Eigen::Vector3d y = z.cross(x);
    Eigen::Matrix3d world_from_cam;
    world_from_cam << x, y, z;
    geom::Image image;
    image.image_id = j + 1;
    image.camera_id = 1;
    image.name = "img" + std::to_string(j);
    const Eigen::Quaterniond r(world_from_cam.transpose());
    image.cam_from_world = geom::Rigid3(r, -(r * centre));
    const geom::Camera& camera = *scene.truth.cameras.Find(1);
    for (geom::Point3D& p : scene.truth.points3D) {
      const Eigen::Vector3d pc = image.cam_from_world * p.xyz;
      const Eigen::Vector2d xy = camera.ImgFromCam(pc);
      if (pc.z() <= 0 || xy.x() < 0 || xy.y() < 0 || xy.x() > 800 || xy.y() > 600) continue;
      geom::Point2D obs;
      obs.xy = xy + Eigen::Vector2d(pixel(rng), pixel(rng));
      obs.point3D_id = p.point3D_id;
      p.track.push_back({image.image_id, static_cast<uint32_t>(image.points2D.size())});
      image.points2D.push_back(obs);
    }
    scene.truth.images.Add(image.image_id, image);
  }
  scene.sfm_from_scan = {
      geom::Sim3(scene.scale, Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ())),
                 Eigen::Vector3d(-3, -1, 0.2)),
      geom::Sim3(scene.scale, Eigen::Quaterniond(Eigen::AngleAxisd(-1.2, Eigen::Vector3d::UnitZ())),
                 Eigen::Vector3d(3, 1, 0.1))};
  // Scan 0 sees points with x < 0, scan 1 those with x > 0.
  int count[2] = {0, 0};
  for (const geom::Point3D& p : scene.truth.points3D) {
    const int scan = p.xyz.x() < 0 ? 0 : 1;
    if (count[scan] >= per_scan || p.track.size() < 2) continue;
    ++count[scan];
    SpaceCorrespondence c;
    c.kind = count[scan] % 4 == 0 ? SpaceTermKind::kAerial : SpaceTermKind::kGround;
    c.scan = scan;
    c.point3D_id = p.point3D_id;
    c.point_in_scan = scene.sfm_from_scan[scan].Inverse() * p.xyz + Noise3(rng, laser_noise);
    c.range = c.point_in_scan.norm();
    scene.correspondences.push_back(c);
  }
  // Two mesh hits, one per scan, each seen by camera 1.
  const geom::Image& first = *scene.truth.images.Find(1);
  const geom::Camera& camera = *scene.truth.cameras.Find(1);
  for (int scan = 0; scan < 2; ++scan) {
    const Eigen::Vector3d x(scan == 0 ? -2.0 : 2.0, 0.5, 1.5);
    SpaceCorrespondence c;
    c.scan = scan;
    c.image_id = first.image_id;
    c.xy_captured = camera.ImgFromCam(first.cam_from_world * x);
    c.point_in_sfm = x;
    c.point_in_scan = scene.sfm_from_scan[scan].Inverse() * x;
    c.range = c.point_in_scan.norm();
    scene.correspondences.push_back(c);
    scene.mesh_truth.push_back(x);
  }
  return scene;
}

// The start of a solve: cameras, points, scans and the shared scale perturbed.
struct Start {
  geom::Reconstruction model;
  std::vector<geom::Sim3> sfm_from_scan;
  std::vector<SpaceCorrespondence> correspondences;
};

Start Perturb(const Scene& scene, uint64_t seed, double scale_factor = 1.0) {
  std::mt19937 rng(static_cast<uint32_t>(seed));
  Start start{scene.truth, scene.sfm_from_scan, scene.correspondences};
  for (geom::Image& image : start.model.images) {
    const Eigen::Vector3d centre = image.cam_from_world.Origin() + Noise3(rng, 0.05);
    const Eigen::Quaterniond r = SmallRotation(rng, 0.3) * image.cam_from_world.rotation;
    image.cam_from_world = geom::Rigid3(r, -(r * centre));
  }
  for (geom::Point3D& p : start.model.points3D) p.xyz += Noise3(rng, 0.05);
  for (geom::Sim3& s : start.sfm_from_scan) {
    s = geom::Sim3(s.scale * scale_factor, SmallRotation(rng, 0.5) * s.rotation,
                   s.translation + Noise3(rng, 0.1));
  }
  for (SpaceCorrespondence& c : start.correspondences) {
    if (c.point3D_id == geom::kInvalidPoint3DId) c.point_in_sfm += Noise3(rng, 0.05);
  }
  return start;
}

// Gauge-free errors against the truth, all in metres in scan 0's frame: camera centres, points,
// scan 1's origin, and the relative rotation of scan 1.
struct Errors {
  double camera_centre_rms = 0.0;
  double point_rms = 0.0;
  double scan1_origin = 0.0;
  double scan1_rotation_deg = 0.0;
};

Errors Compare(const Scene& scene, const geom::Reconstruction& model,
               const std::vector<geom::Sim3>& sfm_from_scan) {
  const geom::Sim3 true_scan0_from_sfm = scene.sfm_from_scan[0].Inverse();
  const geom::Sim3 scan0_from_sfm = sfm_from_scan[0].Inverse();
  Errors e;
  for (const geom::Image& image : model.images) {
    const geom::Image& truth = *scene.truth.images.Find(image.image_id);
    e.camera_centre_rms += (scan0_from_sfm * image.cam_from_world.Origin() -
                            true_scan0_from_sfm * truth.cam_from_world.Origin())
                               .squaredNorm();
  }
  e.camera_centre_rms = std::sqrt(e.camera_centre_rms / model.images.size());
  for (const geom::Point3D& p : model.points3D) {
    e.point_rms += (scan0_from_sfm * p.xyz -
                    true_scan0_from_sfm * scene.truth.points3D.Find(p.point3D_id)->xyz)
                       .squaredNorm();
  }
  e.point_rms = std::sqrt(e.point_rms / model.points3D.size());
  const geom::Sim3 scan0_from_scan1 = scan0_from_sfm * sfm_from_scan[1];
  const geom::Sim3 true_scan0_from_scan1 = true_scan0_from_sfm * scene.sfm_from_scan[1];
  e.scan1_origin = (scan0_from_scan1.translation - true_scan0_from_scan1.translation).norm();
  e.scan1_rotation_deg =
      geom::AngleBetween(scan0_from_scan1.rotation, true_scan0_from_scan1.rotation) * 180 / kPi;
  return e;
}

GeneralizedBaOptions TestOptions() {
  GeneralizedBaOptions options;
  options.reprojection_sigma_px = 0.5;
  options.space_sigma_base = 0.005;
  options.space_sigma_per_metre = 0.0;
  return options;
}

TEST(GeneralizedBa, RecoversPosesPointsAndScansFromNoisyStart) {
  const Scene scene = MakeScene(1, 0.5, 0.005);
  Start start = Perturb(scene, 2);
  const Errors before = Compare(scene, start.model, start.sfm_from_scan);
  const GeneralizedBaSummary summary = RunGeneralizedBundleAdjustment(
      TestOptions(), start.correspondences, &start.model, &start.sfm_from_scan);
  const Errors after = Compare(scene, start.model, start.sfm_from_scan);
  EXPECT_TRUE(summary.converged) << summary.BriefReport();
  EXPECT_EQ(summary.num_mesh_points, 2);
  EXPECT_EQ(summary.num_images, 24);
  EXPECT_EQ(summary.linear_solver, "dense_schur");
  EXPECT_GT(before.camera_centre_rms, 0.05);
  EXPECT_LT(after.camera_centre_rms, 0.01);
  EXPECT_LT(after.point_rms, 0.01);
  EXPECT_LT(after.scan1_origin, 0.01);
  EXPECT_LT(after.scan1_rotation_deg, 0.05);
  // The gauge held the input's SfM frame, so the scale is the true one in absolute terms.
  EXPECT_NEAR(summary.scale / scene.scale, 1.0, 2e-3);
  // At the optimum each observation costs about its 2 degrees of freedom (sigma = the noise).
  const double per_observation = summary.final.reprojection / summary.num_observations;
  EXPECT_GT(per_observation, 1.0);
  EXPECT_LT(per_observation, 3.0);
  EXPECT_LT(summary.final.space(), summary.initial.space());
}

// A mesh hit's SfM position is only the match's lift; the new point starts on the captured pixel's
// ray at the foot of the laser point under the scan's start, so a hit metres off (a coarse SfM
// mesh) changes nothing.
TEST(GeneralizedBa, MeshHitPositionDoesNotDragTheScan) {
  const Scene scene = MakeScene(1, 0.5, 0.005);
  Start start = Perturb(scene, 2);
  Start far = start;
  for (SpaceCorrespondence& c : far.correspondences) {
    if (c.point3D_id == geom::kInvalidPoint3DId) c.point_in_sfm += Eigen::Vector3d(10, -4, 2);
  }
  RunGeneralizedBundleAdjustment(TestOptions(), start.correspondences, &start.model,
                                 &start.sfm_from_scan);
  RunGeneralizedBundleAdjustment(TestOptions(), far.correspondences, &far.model,
                                 &far.sfm_from_scan);
  for (size_t i = 0; i < start.sfm_from_scan.size(); ++i) {
    EXPECT_LT((start.sfm_from_scan[i].translation - far.sfm_from_scan[i].translation).norm(), 1e-9);
  }
  EXPECT_LT(Compare(scene, far.model, far.sfm_from_scan).scan1_origin, 0.01);
}

// A mesh hit's disagreement of laser and image is space error: its new point starts on the
// captured pixel's ray, so its observation adds nothing to the initial reprojection cost (which
// Eq. cost reads as the SfM's own) and its space term carries the distance from the ray.
TEST(GeneralizedBa, MeshHitStartsOnItsRay) {
  const Scene scene = MakeScene(1, 0.5, 0.005);
  const Start start = Perturb(scene, 2);  // cameras and scans moved: the rays miss the laser points
  std::vector<SpaceCorrespondence> tracks;
  for (const SpaceCorrespondence& c : start.correspondences) {
    if (c.point3D_id != geom::kInvalidPoint3DId) tracks.push_back(c);
  }
  ASSERT_EQ(tracks.size() + 2, start.correspondences.size());
  GeneralizedBaOptions options = TestOptions();
  options.max_num_iterations = 0;
  auto initial = [&](const std::vector<SpaceCorrespondence>& correspondences) {
    Start s = start;
    return RunGeneralizedBundleAdjustment(options, correspondences, &s.model, &s.sfm_from_scan)
        .initial;
  };
  const GbaTermCosts with_hits = initial(start.correspondences);
  const GbaTermCosts without = initial(tracks);
  EXPECT_NEAR(with_hits.reprojection, without.reprojection, 1e-9 * without.reprojection);
  EXPECT_GT(with_hits.space(), without.space());
}

// The match's footprint weighs a term: terms made on coarse pixels (large footprints) that
// disagree with the others by a few centimetres move the scan less than the same terms made on
// fine pixels.
TEST(GeneralizedBa, FootprintWeighsTheMatch) {
  const Scene scene = MakeScene(13, 0.5, 0.002);
  auto solve = [&](double footprint) {
    Start start = Perturb(scene, 14);
    for (SpaceCorrespondence& c : start.correspondences) {
      if (c.scan == 1 && c.kind == SpaceTermKind::kAerial) {
        c.point_in_scan += Eigen::Vector3d(0.04, 0.0, 0.0);  // aerial terms 4 cm off
        c.footprint = footprint;
      }
    }
    GeneralizedBaOptions options = TestOptions();
    options.huber_delta = 1e6;  // least squares: the weights alone decide
    RunGeneralizedBundleAdjustment(options, start.correspondences, &start.model,
                                   &start.sfm_from_scan);
    return Compare(scene, start.model, start.sfm_from_scan).scan1_origin;
  };
  const double fine_pixels = solve(0.0);
  const double coarse_pixels = solve(0.1);  // sigma 10 cm where the others have 5 mm
  EXPECT_GT(fine_pixels, 0.005);
  EXPECT_LT(coarse_pixels, 0.2 * fine_pixels);
}

// A mesh hit's match errs in its image: the footprint widens the sigma of its observation (a
// synthetic pixel spans footprint * f / z captured pixels), not that of its space term. Aerial
// mesh hits whose pixels are 3 px off, among good ground ones, move the scan less when made on
// coarse pixels, and the initial space cost does not change with the footprint.
TEST(GeneralizedBa, FootprintWidensAMeshHitsObservation) {
  const Scene scene = MakeScene(15, 0.5, 0.002);
  auto start_with = [&](double footprint) {
    Start start = Perturb(scene, 16);
    for (SpaceCorrespondence& c : start.correspondences) {
      if (c.scan != 1 || c.point3D_id == geom::kInvalidPoint3DId) continue;
      // The pixel of the point's first observation alone, 3 px off.
      const geom::Point3D& point = *scene.truth.points3D.Find(c.point3D_id);
      const geom::Image& image = *scene.truth.images.Find(point.track.front().image_id);
      c.image_id = image.image_id;
      const bool biased = c.kind == SpaceTermKind::kAerial;
      c.xy_captured = image.points2D[point.track.front().point2D_idx].xy +
                      Eigen::Vector2d(biased ? 3.0 : 0.0, 0.0);
      c.point_in_sfm = point.xyz;
      c.point3D_id = geom::kInvalidPoint3DId;
      c.footprint = biased ? footprint : 0.0;
    }
    return start;
  };
  GeneralizedBaOptions options = TestOptions();
  options.huber_delta = 1e6;  // least squares: the weights alone decide
  auto solve = [&](double footprint) {
    Start start = start_with(footprint);
    RunGeneralizedBundleAdjustment(options, start.correspondences, &start.model,
                                   &start.sfm_from_scan);
    return Compare(scene, start.model, start.sfm_from_scan).scan1_origin;
  };
  const double fine_pixels = solve(0.0);
  const double coarse_pixels = solve(0.1);  // 3.6 px at 14 m with f = 500, where sigma is 0.5
  EXPECT_GT(fine_pixels, 0.01);
  EXPECT_LT(coarse_pixels, 0.5 * fine_pixels);

  GeneralizedBaOptions initial_only = options;
  initial_only.max_num_iterations = 0;
  auto initial_space = [&](double footprint) {
    Start start = start_with(footprint);
    return RunGeneralizedBundleAdjustment(initial_only, start.correspondences, &start.model,
                                          &start.sfm_from_scan)
        .initial.space();
  };
  EXPECT_GT(initial_space(0.0), 0.0);
  EXPECT_EQ(initial_space(0.1), initial_space(0.0));
}

TEST(GeneralizedBa, SpaceResidualIsInvariantUnderShrinkingTheSfm) {
  const Scene scene = MakeScene(3, 0.5, 0.005);
  const Start start = Perturb(scene, 4);
  GeneralizedBaOptions options = TestOptions();
  options.max_num_iterations = 0;
  options.omega = 1.0;
  Start a = start;
  const GeneralizedBaSummary original =
      RunGeneralizedBundleAdjustment(options, a.correspondences, &a.model, &a.sfm_from_scan);
  // Shrink the whole SfM (points, camera centres, scan translations) and s together by c.
  const double c = 0.5;
  Start b = start;
  for (geom::Point3D& p : b.model.points3D) p.xyz *= c;
  for (geom::Image& image : b.model.images) image.cam_from_world.translation *= c;
  for (geom::Sim3& s : b.sfm_from_scan) {
    s.scale *= c;
    s.translation *= c;
  }
  for (SpaceCorrespondence& corr : b.correspondences) corr.point_in_sfm *= c;
  // Measured in the SfM frame, the space error would fall by c^2 ...
  auto sfm_frame_cost = [](const Start& s) {
    double sum = 0.0;
    for (const SpaceCorrespondence& corr : s.correspondences) {
      if (corr.point3D_id == geom::kInvalidPoint3DId) continue;
      sum += (s.sfm_from_scan[corr.scan] * corr.point_in_scan -
              s.model.points3D.Find(corr.point3D_id)->xyz)
                 .squaredNorm();
    }
    return sum;
  };
  EXPECT_NEAR(sfm_frame_cost(b), c * c * sfm_frame_cost(start), 1e-9 * sfm_frame_cost(start));
  // ... ours does not change, nor does the reprojection cost.
  const GeneralizedBaSummary shrunk =
      RunGeneralizedBundleAdjustment(options, b.correspondences, &b.model, &b.sfm_from_scan);
  EXPECT_GT(original.initial.space(), 0.0);
  EXPECT_NEAR(shrunk.initial.ground, original.initial.ground, 1e-9 * original.initial.ground);
  EXPECT_NEAR(shrunk.initial.aerial, original.initial.aerial, 1e-9 * original.initial.aerial);
  EXPECT_NEAR(shrunk.initial.reprojection, original.initial.reprojection,
              1e-9 * original.initial.reprojection);
}

TEST(GeneralizedBa, CannotWinByShrinkingFromAWrongScale) {
  // The scans start 20 % too large against the SfM: the SfM-frame residual would be cut by
  // shrinking everything, the solution instead keeps the true metric size.
  const Scene scene = MakeScene(5, 0.5, 0.005);
  Start start = Perturb(scene, 6, 1.2);
  const GeneralizedBaSummary summary = RunGeneralizedBundleAdjustment(
      TestOptions(), start.correspondences, &start.model, &start.sfm_from_scan);
  EXPECT_NEAR(summary.scale / scene.scale, 1.0, 2e-3) << summary.BriefReport();
  // Metric distances between far SfM points: the true ones.
  const Eigen::Vector3d a = start.model.points3D.Find(1)->xyz;
  const Eigen::Vector3d b = start.model.points3D.Find(2)->xyz;
  const double true_metric =
      (scene.truth.points3D.Find(1)->xyz - scene.truth.points3D.Find(2)->xyz).norm() / scene.scale;
  EXPECT_NEAR((a - b).norm() / summary.scale, true_metric, 0.01);
  const Errors after = Compare(scene, start.model, start.sfm_from_scan);
  EXPECT_LT(after.point_rms, 0.01);
}

TEST(GeneralizedBa, AutomaticOmegaEqualizesInitialCosts) {
  const Scene scene = MakeScene(7, 0.5, 0.005);
  for (double ratio : {1.0, 100.0, 0.01}) {
    Start start = Perturb(scene, 8);
    GeneralizedBaOptions options = TestOptions();
    options.cost_ratio = ratio;
    options.max_num_iterations = 0;
    const GeneralizedBaSummary summary = RunGeneralizedBundleAdjustment(
        options, start.correspondences, &start.model, &start.sfm_from_scan);
    ASSERT_GT(summary.initial.space(), 0.0);
    EXPECT_NEAR(summary.omega * summary.initial.space(), ratio * summary.initial.reprojection,
                1e-9 * ratio * summary.initial.reprojection);
    EXPECT_NEAR(summary.initial_cost_ratio, ratio, 1e-9 * ratio);
  }
  Start start = Perturb(scene, 8);
  GeneralizedBaOptions options = TestOptions();
  options.omega = 2.5;
  options.max_num_iterations = 0;
  const GeneralizedBaSummary fixed = RunGeneralizedBundleAdjustment(
      options, start.correspondences, &start.model, &start.sfm_from_scan);
  EXPECT_EQ(fixed.omega, 2.5);
}

TEST(GeneralizedBa, HuberDownweightsAnOutlier) {
  // Few laser terms per scan and one of them 0.5 m off.
  const Scene scene = MakeScene(9, 0.5, 0.005, 8);
  std::vector<SpaceCorrespondence> correspondences = scene.correspondences;
  for (SpaceCorrespondence& c : correspondences) {
    if (c.scan == 1 && c.point3D_id != geom::kInvalidPoint3DId) {
      c.point_in_scan += Eigen::Vector3d(0.5, 0.0, 0.0);
      break;
    }
  }
  auto solve = [&](double delta) {
    Start start = Perturb(scene, 10);
    start.correspondences = correspondences;
    GeneralizedBaOptions options = TestOptions();
    options.huber_delta = delta;
    RunGeneralizedBundleAdjustment(options, start.correspondences, &start.model,
                                   &start.sfm_from_scan);
    return Compare(scene, start.model, start.sfm_from_scan);
  };
  const Errors huber = solve(2.0);
  const Errors squared = solve(1e6);  // never reached: least squares
  EXPECT_GT(squared.scan1_origin, 0.02);
  EXPECT_LT(huber.scan1_origin, 0.5 * squared.scan1_origin);
}

// A mesh hit's observation comes from a synthetic-to-captured match, so it belongs to the space
// term: C_R holds the SfM's own observations alone, and omega weighs the observation with its
// space term. Mesh hits in one image whose pixels are all 2 px off, against scans held in place,
// then turn that camera towards them more as omega grows, without the limit that a fixed weight on
// the observations would set (the space terms stiffen, the observations would not).
TEST(GeneralizedBa, MeshHitObservationsAreSpaceTermsWeightedByOmega) {
  const Scene scene = MakeScene(21, 0.5, 0.002);
  const geom::Image& first = *scene.truth.images.Find(1);
  // The track points' own terms tie the SfM to the held scans; the mesh hits are added to them.
  std::vector<SpaceCorrespondence> hits = scene.correspondences;
  for (const SpaceCorrespondence& c : scene.correspondences) {
    if (c.point3D_id == geom::kInvalidPoint3DId) continue;
    for (const geom::TrackElement& element : scene.truth.points3D.Find(c.point3D_id)->track) {
      if (element.image_id != first.image_id) continue;
      SpaceCorrespondence hit = c;
      hit.point3D_id = geom::kInvalidPoint3DId;
      hit.image_id = first.image_id;
      hit.xy_captured = first.points2D[element.point2D_idx].xy + Eigen::Vector2d(2.0, 0.0);
      hit.point_in_sfm = scene.truth.points3D.Find(c.point3D_id)->xyz;
      hits.push_back(hit);
    }
  }
  ASSERT_GE(hits.size(), scene.correspondences.size() + 20);
  GeneralizedBaOptions options = TestOptions();
  options.huber_delta = 1e6;  // least squares: rho(E) = E
  options.refine_scans = false;
  options.camera_rotation_sigma_deg = 0.0;  // no prior to hold the camera either
  options.camera_center_sigma = 0.0;
  const geom::Camera& camera = *scene.truth.cameras.Find(1);
  auto solve = [&](double omega) {
    Start s{scene.truth, scene.sfm_from_scan, hits};
    options.omega = omega;
    const GeneralizedBaSummary summary =
        RunGeneralizedBundleAdjustment(options, s.correspondences, &s.model, &s.sfm_from_scan);
    double reprojection = 0.0;  // the SfM's own observations, by hand
    for (const geom::Point3D& point : s.model.points3D) {
      for (const geom::TrackElement& element : point.track) {
        const geom::Image& image = *s.model.images.Find(element.image_id);
        const Eigen::Vector2d r = camera.ImgFromCam(image.cam_from_world * point.xyz) -
                                  image.points2D[element.point2D_idx].xy;
        reprojection += r.squaredNorm() / std::pow(options.reprojection_sigma_px, 2);
      }
    }
    EXPECT_NEAR(summary.final.reprojection, reprojection, 1e-6 * reprojection) << omega;
    double disagreement = 0.0;  // mean pixel distance of a mesh hit's laser point from its pixel
    int num_hits = 0;
    for (const SpaceCorrespondence& c : s.correspondences) {
      if (c.point3D_id != geom::kInvalidPoint3DId) continue;
      ++num_hits;
      const geom::Image& image = *s.model.images.Find(c.image_id);
      disagreement +=
          (camera.ImgFromCam(image.cam_from_world * (s.sfm_from_scan[c.scan] * c.point_in_scan)) -
           c.xy_captured)
              .norm();
    }
    return disagreement / num_hits;
  };
  const double weak = solve(0.01), strong = solve(1.0), stronger = solve(100.0);
  EXPECT_GT(weak, 1.5);
  EXPECT_LT(strong, 0.9 * weak);  // 1.76, 1.42 and 0.64 px; held at 1.1 to 1.5 px when unweighted
  EXPECT_LT(stronger, 0.6 * strong);
}

TEST(GeneralizedBa, HeldScansStayAndCamerasMoveToThem) {
  const Scene scene = MakeScene(11, 0.5, 0.005);
  Start start = Perturb(scene, 12);
  start.sfm_from_scan = scene.sfm_from_scan;  // the scans are right; the SfM is not
  GeneralizedBaOptions options = TestOptions();
  options.refine_scans = false;
  const GeneralizedBaSummary summary = RunGeneralizedBundleAdjustment(
      options, start.correspondences, &start.model, &start.sfm_from_scan);
  for (size_t i = 0; i < scene.sfm_from_scan.size(); ++i) {
    EXPECT_EQ(start.sfm_from_scan[i].translation, scene.sfm_from_scan[i].translation);
    EXPECT_EQ(start.sfm_from_scan[i].scale, scene.sfm_from_scan[i].scale);
  }
  const Errors after = Compare(scene, start.model, start.sfm_from_scan);
  EXPECT_LT(after.camera_centre_rms, 0.01) << summary.BriefReport();
  EXPECT_LT(after.point_rms, 0.01);
}

TEST(GeneralizedBa, OmegaZeroIsAPlainBundleAdjustment) {
  const Scene scene = MakeScene(13, 0.5, 0.005);
  Start start = Perturb(scene, 14);
  const std::vector<geom::Sim3> scans_before = start.sfm_from_scan;
  GeneralizedBaOptions options = TestOptions();
  options.omega = 0.0;
  const GeneralizedBaSummary summary = RunGeneralizedBundleAdjustment(
      options, start.correspondences, &start.model, &start.sfm_from_scan);
  EXPECT_EQ(summary.num_mesh_points, 0);
  EXPECT_GT(summary.initial.space(), 0.0);  // reported, not weighed
  for (size_t i = 0; i < scans_before.size(); ++i) {
    EXPECT_EQ(start.sfm_from_scan[i].translation, scans_before[i].translation);
  }
  const double per_observation = summary.final.reprojection / summary.num_observations;
  EXPECT_LT(per_observation, 3.0);
}

// The spread of the centres of the images of each station (groups of 3 in image order).
double StationSpread(const geom::Reconstruction& model) {
  double spread = 0.0;
  for (uint32_t j = 1; j <= model.images.size(); ++j) {
    const uint32_t first = j - (j - 1) % 3;
    spread = std::max(spread, (model.images.Find(j)->cam_from_world.Origin() -
                               model.images.Find(first)->cam_from_world.Origin())
                                  .norm());
  }
  return spread;
}

TEST(GeneralizedBa, ImagesOfAStationKeepTheirSharedCentre) {
  const Scene scene = MakeScene(17, 0.5, 0.002, 60, 3);
  ASSERT_LT(StationSpread(scene.truth), 1e-12);
  // The start: each station moved as one (5 cm), each image turned on its own (0.3 deg).
  std::mt19937 rng(5);
  Start start{scene.truth, scene.sfm_from_scan, scene.correspondences};
  Eigen::Vector3d shift = Eigen::Vector3d::Zero();
  for (geom::Image& image : start.model.images) {
    if ((image.image_id - 1) % 3 == 0) shift = Noise3(rng, 0.05);
    const Eigen::Vector3d centre = image.cam_from_world.Origin() + shift;
    const Eigen::Quaterniond r = SmallRotation(rng, 0.3) * image.cam_from_world.rotation;
    image.cam_from_world = geom::Rigid3(r, -(r * centre));
  }
  GeneralizedBaOptions options = TestOptions();
  Start stations = start;
  const GeneralizedBaSummary summary = RunGeneralizedBundleAdjustment(
      options, stations.correspondences, &stations.model, &stations.sfm_from_scan);
  EXPECT_EQ(summary.num_stations, 8);
  EXPECT_LT(StationSpread(stations.model), 1e-9);
  const Errors e = Compare(scene, stations.model, stations.sfm_from_scan);
  EXPECT_LT(e.camera_centre_rms, 0.01);
  // Each image on its own: the centres drift apart, fitting the pixel noise.
  options.station_center_tolerance = 0.0;
  Start images = start;
  EXPECT_EQ(RunGeneralizedBundleAdjustment(options, images.correspondences, &images.model,
                                           &images.sfm_from_scan)
                .num_stations,
            0);
  EXPECT_GT(StationSpread(images.model), 1e-4);
}

TEST(GeneralizedBa, ResultDoesNotDependOnWhereTheInputIsAllocated) {
  const Scene scene = MakeScene(3, 0.5, 0.002);
  const Start start = Perturb(scene, 4);
  Start a = start;
  RunGeneralizedBundleAdjustment(TestOptions(), a.correspondences, &a.model, &a.sfm_from_scan);
  // The same input copied after other allocations, so its blocks lie elsewhere and in another
  // order relative to the solver's own.
  std::vector<std::unique_ptr<double[]>> padding;
  for (int k = 0; k < 64; ++k) padding.emplace_back(new double[1000 + 97 * k]);
  auto b = std::make_unique<Start>(start);
  RunGeneralizedBundleAdjustment(TestOptions(), b->correspondences, &b->model, &b->sfm_from_scan);
  for (const geom::Image& image : a.model.images) {
    const geom::Image& other = *b->model.images.Find(image.image_id);
    EXPECT_EQ(image.cam_from_world.rotation.coeffs(), other.cam_from_world.rotation.coeffs());
    EXPECT_EQ(image.cam_from_world.translation, other.cam_from_world.translation);
  }
  for (const geom::Point3D& p : a.model.points3D)
    EXPECT_EQ(p.xyz, b->model.points3D.Find(p.point3D_id)->xyz);
  EXPECT_EQ(a.sfm_from_scan[1].translation, b->sfm_from_scan[1].translation);
  EXPECT_EQ(a.sfm_from_scan[1].scale, b->sfm_from_scan[1].scale);
}

TEST(GeneralizedBa, RejectsBadInput) {
  const Scene scene = MakeScene(15, 0.5, 0.005);
  Start start = Perturb(scene, 16);
  std::vector<SpaceCorrespondence> bad = start.correspondences;
  bad[0].scan = 5;
  EXPECT_THROW(
      RunGeneralizedBundleAdjustment(TestOptions(), bad, &start.model, &start.sfm_from_scan),
      std::invalid_argument);
  bad = start.correspondences;
  bad[0].point3D_id = 99999;
  EXPECT_THROW(
      RunGeneralizedBundleAdjustment(TestOptions(), bad, &start.model, &start.sfm_from_scan),
      std::invalid_argument);
  bad = start.correspondences;
  bad[0].point_in_scan.x() = std::nan("");
  EXPECT_THROW(
      RunGeneralizedBundleAdjustment(TestOptions(), bad, &start.model, &start.sfm_from_scan),
      std::invalid_argument);
  std::vector<geom::Sim3> scans = start.sfm_from_scan;
  scans[1].scale *= 1.01;
  EXPECT_THROW(
      RunGeneralizedBundleAdjustment(TestOptions(), start.correspondences, &start.model, &scans),
      std::invalid_argument);
  GeneralizedBaOptions options;
  options.huber_delta = 0.0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = GeneralizedBaOptions();
  options.space_sigma_base = std::nan("");
  EXPECT_THROW(options.Check(), std::invalid_argument);
}

TEST(GeneralizedBa, LinearSolverBySize) {
  GeneralizedBaOptions options;
  EXPECT_EQ(ChooseLinearSolver(options, 10), LinearSolver::kDenseSchur);
  EXPECT_EQ(ChooseLinearSolver(options, 500), LinearSolver::kSparseSchur);  // Debian: SuiteSparse
  EXPECT_EQ(ChooseLinearSolver(options, 5000), LinearSolver::kIterativeSchur);
  options.linear_solver = LinearSolver::kIterativeSchur;
  EXPECT_EQ(ChooseLinearSolver(options, 10), LinearSolver::kIterativeSchur);
}

TEST(GeneralizedBa, SpaceResidualKnownAnswer) {
  const geom::Sim3 sfm_from_scan(
      2.0, Eigen::Quaterniond(Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitZ())),
      Eigen::Vector3d(1, 0, 0));
  // x_scan (1, 0, 0) maps to 2 * (0, 1, 0) + (1, 0, 0) = (1, 2, 0).
  EXPECT_LT(SpaceResidual(sfm_from_scan, {1, 2, 0}, {1, 0, 0}).norm(), 1e-12);
  // 0.2 SfM units off along y is 0.1 m along the scan's x.
  EXPECT_LT(
      (SpaceResidual(sfm_from_scan, {1, 2.2, 0}, {1, 0, 0}) - Eigen::Vector3d(0.1, 0, 0)).norm(),
      1e-12);
}

}  // namespace
}  // namespace scanmerge::optimize
