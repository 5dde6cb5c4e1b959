// The fine merge's cost: the generalized bundle adjustment (omega by Eq. cost) against the same
// problem with omega = 0 (a plain BA with the space terms weighed by zero), in seconds per solve
// and Ceres seconds per iteration. On a synthetic scene by default; with SCANMERGE_BENCH_WORKSPACE
// set to a workspace that has sparse/, matches/ and coarse/, also ComputeMerge on it.
#include <cmath>
#include <cstdlib>
#include <random>
#include <vector>

#include <benchmark/benchmark.h>

#include "optimize/generalized_ba.h"
#include "pipeline/merge_stage.h"

namespace scanmerge {
namespace {

constexpr double kPi = 3.14159265358979323846;

struct Problem {
  geom::Reconstruction model;
  std::vector<geom::Sim3> sfm_from_scan;
  std::vector<optimize::SpaceCorrespondence> correspondences;
};

Eigen::Vector3d Noise3(std::mt19937& rng, double sigma) {
  std::normal_distribution<double> n(0.0, sigma);
  return Eigen::Vector3d(n(rng), n(rng), n(rng));
}

// `cameras` on two rings around a 20 x 20 x 6 block of `points`, two scans with `per_scan` laser
// correspondences each; the start is perturbed by centimetres.
Problem MakeProblem(int cameras, int points, int per_scan) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Problem problem;
  problem.model.cameras.Add(1, geom::Camera::Pinhole(1, 1600, 1200, 1000, 1000, 800, 600));
  for (uint64_t id = 1; id <= static_cast<uint64_t>(points); ++id) {
    geom::Point3D p;
    p.point3D_id = id;
    p.xyz = Eigen::Vector3d(10 * u(rng), 10 * u(rng), 3 + 3 * u(rng));
    problem.model.points3D.Add(id, p);
  }
  std::normal_distribution<double> pixel(0.0, 0.5);
  for (int j = 0; j < cameras; ++j) {
    const double a = 2 * kPi * j / cameras;
    const double radius = j % 2 == 0 ? 22.0 : 28.0;
    const Eigen::Vector3d centre(radius * std::cos(a), radius * std::sin(a), 2.0 + (j % 3));
    const Eigen::Vector3d z = (Eigen::Vector3d(0, 0, 3) - centre).normalized();
    const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();
    Eigen::Matrix3d world_from_cam;
    world_from_cam << x, z.cross(x), z;
    geom::Image image;
    image.image_id = static_cast<uint32_t>(j + 1);
    image.camera_id = 1;
    image.name = "img" + std::to_string(j);
    const Eigen::Quaterniond r(world_from_cam.transpose());
    image.cam_from_world = geom::Rigid3(r, -(r * centre));
    for (geom::Point3D& p : problem.model.points3D) {
      const Eigen::Vector3d pc = image.cam_from_world * p.xyz;
      const Eigen::Vector2d xy = problem.model.cameras.Find(1)->ImgFromCam(pc);
      if (pc.z() <= 0 || xy.x() < 0 || xy.y() < 0 || xy.x() > 1600 || xy.y() > 1200) continue;
      geom::Point2D obs;
      obs.xy = xy + Eigen::Vector2d(pixel(rng), pixel(rng));
      obs.point3D_id = p.point3D_id;
      p.track.push_back({image.image_id, static_cast<uint32_t>(image.points2D.size())});
      image.points2D.push_back(obs);
    }
    problem.model.images.Add(image.image_id, image);
  }
  problem.sfm_from_scan = {geom::Sim3(1.02, Eigen::Quaterniond::Identity(), {-5, 0, 0}),
                           geom::Sim3(1.02, Eigen::Quaterniond::Identity(), {5, 0, 0})};
  int count[2] = {0, 0};
  for (const geom::Point3D& p : problem.model.points3D) {
    const int scan = p.xyz.x() < 0 ? 0 : 1;
    if (count[scan]++ >= per_scan) continue;
    optimize::SpaceCorrespondence c;
    c.kind =
        count[scan] % 4 == 0 ? optimize::SpaceTermKind::kAerial : optimize::SpaceTermKind::kGround;
    c.scan = scan;
    c.point3D_id = p.point3D_id;
    c.point_in_scan = problem.sfm_from_scan[scan].Inverse() * p.xyz + Noise3(rng, 0.005);
    c.range = c.point_in_scan.norm();
    problem.correspondences.push_back(c);
  }
  for (geom::Point3D& p : problem.model.points3D) p.xyz += Noise3(rng, 0.03);
  for (geom::Image& image : problem.model.images) {
    image.cam_from_world.translation += Noise3(rng, 0.03);
  }
  for (geom::Sim3& s : problem.sfm_from_scan) s.translation += Noise3(rng, 0.05);
  return problem;
}

void RunSynthetic(benchmark::State& state, double omega) {
  const Problem start =
      MakeProblem(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)), 400);
  optimize::GeneralizedBaOptions options;
  options.omega = omega;
  optimize::GeneralizedBaSummary summary;
  for (auto _ : state) {
    state.PauseTiming();
    Problem problem = start;
    state.ResumeTiming();
    summary = optimize::RunGeneralizedBundleAdjustment(options, problem.correspondences,
                                                       &problem.model, &problem.sfm_from_scan);
    benchmark::DoNotOptimize(summary.final.reprojection);
  }
  state.counters["iterations"] = summary.num_iterations;
  state.counters["ceres_s_per_iteration"] = summary.seconds_per_iteration;
  state.counters["observations"] = summary.num_observations;
  state.SetLabel(summary.linear_solver);
}

void BM_GeneralizedBa(benchmark::State& state) { RunSynthetic(state, -1.0); }
void BM_PlainBa(benchmark::State& state) { RunSynthetic(state, 0.0); }

// 60 cameras (sparse Schur), 2000 points, nearly every point seen by every camera: the Schur
// complement is dense, the worst case per observation.
BENCHMARK(BM_GeneralizedBa)->Args({60, 2000})->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PlainBa)->Args({60, 2000})->Unit(benchmark::kMillisecond);

void RunWorkspace(benchmark::State& state, double omega) {
  const char* root = std::getenv("SCANMERGE_BENCH_WORKSPACE");
  if (root == nullptr) {
    state.SkipWithError("set SCANMERGE_BENCH_WORKSPACE to a workspace with matches/ and coarse/");
    return;
  }
  const pipeline::MergeInputs inputs = pipeline::LoadMergeInputs(pipeline::Workspace(root));
  pipeline::MergeOptions options;
  options.solver.omega = omega;
  pipeline::MergeResult result;
  for (auto _ : state) {
    result = pipeline::ComputeMerge(inputs, options);
    benchmark::DoNotOptimize(result.scale);
  }
  state.counters["iterations"] = result.summary.num_iterations;
  state.counters["ceres_s_per_iteration"] = result.summary.seconds_per_iteration;
  state.counters["observations"] = result.summary.num_observations;
  state.SetLabel(result.summary.linear_solver);
}

void BM_MergeWorkspace(benchmark::State& state) { RunWorkspace(state, -1.0); }
void BM_PlainBaWorkspace(benchmark::State& state) { RunWorkspace(state, 0.0); }
BENCHMARK(BM_MergeWorkspace)->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK(BM_PlainBaWorkspace)->Unit(benchmark::kSecond)->Iterations(1);

}  // namespace
}  // namespace scanmerge
