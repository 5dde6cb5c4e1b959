// `scanmerge match --workspace WS`: SIFT matches of the synthetic views with the captured images,
// lifted to 3D-3D correspondences (pipeline/match_stage.h); `scanmerge register --workspace WS`:
// the coarse similarity of every scan by RANSAC + Umeyama, refined by reprojection
// (pipeline/register_stage.h).
#include <cstdio>
#include <memory>
#include <string>

#include "app/commands.h"
#include "pipeline/match_stage.h"
#include "pipeline/register_stage.h"
#include "pipeline/workspace.h"

namespace scanmerge::app {
namespace {

struct MatchArgs {
  std::string workspace;
  pipeline::MatchStageOptions options;
  bool no_mesh = false;
  bool full_resolution = false;
  bool force = false;
};

struct RegisterArgs {
  std::string workspace;
  pipeline::RegisterStageOptions options;
  bool ground_only = false;
  bool aerial_only = false;
  bool rigid = false;
  bool no_refine = false;
  bool force = false;
};

void RegisterMatchCommands(CLI::App& app, CommandRegistry* registry) {
  auto match_args = std::make_shared<MatchArgs>();
  pipeline::MatchStageOptions& match = match_args->options;
  CLI::App* match_command = app.add_subcommand(
      "match", "match synthetic with captured images, lift to 3D-3D correspondences");
  match_command->add_option("--workspace", match_args->workspace, "workspace folder")->required();
  match_command
      ->add_option("--max-distance", match.max_distance,
                   "metres from the scan's prior origin to a captured ground image")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  match_command
      ->add_option("--max-angle", match.max_angle_deg,
                   "degrees between a cube face's and a captured image's viewing direction")
      ->check(CLI::Range(1e-6, 180.0))
      ->capture_default_str();
  match_command
      ->add_option("--track-radius", match.track_radius,
                   "pixels from a captured keypoint to an SfM track observation")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  match_command->add_flag("--no-mesh", match_args->no_mesh,
                          "lift captured keypoints to track points only, never to mesh/mesh.ply");
  match_command->add_flag("--full-resolution", match_args->full_resolution,
                          "SIFT on captured images at full size, not at the synthetic views' focal "
                          "length");
  match_command->add_option("--max-features", match.sift.max_features, "SIFT keypoints per image")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  match_command->add_option("--ratio", match.matching.ratio, "Lowe's ratio test")
      ->check(CLI::Range(1e-6, 1.0))
      ->capture_default_str();
  match_command
      ->add_option("--max-epipolar-error", match.matching.max_epipolar_error,
                   "pixels, fundamental-matrix verification")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  match_command
      ->add_option("--edge-radius", match.depth_edges.dilation_radius,
                   "pixels around depth edges where synthetic keypoints are dropped")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  match_command->add_option("--figures", match.figures_per_scan, "match figures per scan")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  match_command->add_flag("--force", match_args->force, "run even when matches/ is up to date");
  registry->Add(match_command, [match_args] {
    match_args->options.use_mesh = !match_args->no_mesh;
    match_args->options.match_resolution = !match_args->full_resolution;
    const pipeline::MatchStageSummary summary = pipeline::RunMatchStage(
        pipeline::Workspace(match_args->workspace), match_args->options, match_args->force);
    if (summary.outcome == pipeline::StageOutcome::kSkipped) {
      std::printf("match: up to date (--force to run again)\n");
      return 0;
    }
    std::printf("match: %zu scan(s)\n%s", summary.scans.size(), summary.Summary().c_str());
    return 0;
  });

  auto register_args = std::make_shared<RegisterArgs>();
  optimize::Sim3RansacOptions& ransac = register_args->options.ransac;
  CLI::App* register_command =
      app.add_subcommand("register",
                         "coarse registration of each scan (RANSAC + Umeyama, refined by "
                         "reprojection into the captured images)");
  register_command->add_option("--workspace", register_args->workspace, "workspace folder")
      ->required();
  register_command->add_option("--samples", ransac.num_samples, "RANSAC minimal samples")
      ->check(CLI::Range(1, 1 << 24))
      ->capture_default_str();
  register_command
      ->add_option("--threshold", ransac.inlier_threshold, "inlier distance, SfM units (m)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  register_command
      ->add_option("--min-inliers", ransac.min_inliers, "fewer inliers leave the scan out")
      ->check(CLI::Range(3, 1 << 30))
      ->capture_default_str();
  register_command->add_option("--seed", ransac.seed, "RANSAC seed")->capture_default_str();
  register_command
      ->add_option("--max-prior-angle", register_args->options.max_prior_angle_deg,
                   "degrees from the scan's prior beyond which it is left out (0: no check)")
      ->capture_default_str();
  register_command
      ->add_option("--max-prior-distance", register_args->options.max_prior_distance,
                   "metres from the scan's prior beyond which it is left out (0: no check)")
      ->capture_default_str();
  register_command
      ->add_option("--max-position-stddev", register_args->options.max_position_stddev,
                   "metres: a scan its inliers place no better is left out (0: no check)")
      ->capture_default_str();
  register_command
      ->add_option("--max-rotation-stddev", register_args->options.max_rotation_stddev_deg,
                   "degrees: a scan its inliers turn no better is left out (0: no check)")
      ->capture_default_str();
  register_command->add_flag("--rigid", register_args->rigid,
                             "fix the scale at 1 (the SfM is metric, e.g. GPS-scaled)");
  register_command->add_flag(
      "--no-refine", register_args->no_refine,
      "RANSAC + Umeyama alone, as the paper (no refinement by reprojection)");
  register_command
      ->add_option("--min-pixel-inliers", register_args->options.reprojection.min_inliers,
                   "fewer correspondences within the last pixel threshold leave the scan out")
      ->check(CLI::Range(4, 1 << 30))
      ->capture_default_str();
  CLI::Option* ground_only = register_command->add_flag("--ground-only", register_args->ground_only,
                                                        "use the cube faces' correspondences only");
  register_command
      ->add_flag("--aerial-only", register_args->aerial_only,
                 "use the aerial views' correspondences only")
      ->excludes(ground_only);
  register_command
      ->add_option("--figures", register_args->options.figures_per_scan,
                   "overlay figures per registered scan")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  register_command->add_flag("--force", register_args->force,
                             "run even when coarse/ is up to date");
  registry->Add(register_command, [register_args] {
    pipeline::RegisterStageOptions& options = register_args->options;
    options.use_ground = !register_args->aerial_only;
    options.use_aerial = !register_args->ground_only;
    options.ransac.with_scale = !register_args->rigid;
    options.refine_by_reprojection = !register_args->no_refine;
    if (register_args->rigid) options.reprojection.scale_prior_sigma = 0.0;  // held at 1
    const pipeline::RegisterStageSummary summary = pipeline::RunRegisterStage(
        pipeline::Workspace(register_args->workspace), options, register_args->force);
    if (summary.outcome == pipeline::StageOutcome::kSkipped) {
      std::printf("register: up to date (--force to run again)\n");
      return 0;
    }
    std::printf("register: %zu scan(s)\n%s", summary.scans.size(), summary.Summary().c_str());
    return 0;
  });
}

}  // namespace

const CommandGroup kMatchCommands("40-match", RegisterMatchCommands);

}  // namespace scanmerge::app
