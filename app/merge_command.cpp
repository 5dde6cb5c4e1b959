// `scanmerge merge --workspace WS [--omega auto|VALUE] [--loss huber:DELTA]
// [--start refined|ransac] [--omega-from ransac|refined] [--force]`: the fine merging by
// generalized bundle adjustment (pipeline/merge_stage.h).
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>

#include "app/commands.h"
#include "geom/error.h"
#include "pipeline/merge_stage.h"

namespace scanmerge::app {
namespace {

struct MergeArgs {
  std::string workspace;
  std::string omega = "auto";
  std::string loss;
  std::string start = "refined";
  std::string omega_from = "ransac";
  bool force = false;
};

// A finite number >= 0 spelled whole, or an Error naming the flag.
double ParseNonNegative(const std::string& text, const char* flag, const std::string& expected) {
  try {
    size_t used = 0;
    const double value = std::stod(text, &used);
    if (used == text.size() && std::isfinite(value) && value >= 0.0) return value;
  } catch (const std::exception&) {
  }
  throw Error("", flag, "expected " + expected + ", got \"" + text + "\"");
}

void RegisterMergeCommand(CLI::App& app, CommandRegistry* registry) {
  auto args = std::make_shared<MergeArgs>();
  CLI::App* command = app.add_subcommand(
      "merge", "fine merge of images and scans by generalized bundle adjustment (Eq. ErEs)");
  command->add_option("--workspace", args->workspace, "workspace folder")->required();
  command
      ->add_option("--omega", args->omega,
                   "balance of space against reprojection terms: auto (Eq. cost) or a value")
      ->capture_default_str();
  command->add_option("--loss", args->loss, "robust loss, huber:DELTA (sigma units; default 2)");
  command
      ->add_option("--start", args->start,
                   "each scan's start: refined (the register stage's pose) or ransac (the paper's "
                   "coarse registration, RANSAC + Umeyama)")
      ->capture_default_str();
  command
      ->add_option("--omega-from", args->omega_from,
                   "the scan poses at which Eq. cost sets omega: ransac or refined")
      ->capture_default_str();
  command->add_flag("--force", args->force, "run even when merged/ is up to date");
  registry->Add(command, [args] {
    pipeline::MergeOptions options;
    options.solver.show_progress = true;
    options.start = pipeline::ParseCoarsePose(args->start, "--start");
    options.omega_from = pipeline::ParseCoarsePose(args->omega_from, "--omega-from");
    if (args->omega != "auto") {
      options.solver.omega = ParseNonNegative(args->omega, "--omega", "auto or a number >= 0");
    }
    if (!args->loss.empty()) {
      const std::string prefix = "huber:";
      if (args->loss.rfind(prefix, 0) != 0) {
        throw Error("", "--loss", "expected huber:DELTA, got \"" + args->loss + "\"");
      }
      options.solver.huber_delta =
          ParseNonNegative(args->loss.substr(prefix.size()), "--loss", "huber:DELTA, DELTA > 0");
      if (options.solver.huber_delta == 0.0) {
        throw Error("", "--loss",
                    "expected huber:DELTA with DELTA > 0, got \"" + args->loss + "\"");
      }
    }
    const pipeline::Workspace workspace(args->workspace);
    pipeline::MergeResult result;
    const pipeline::StageOutcome outcome =
        pipeline::RunMergeStage(workspace, options, args->force, &result);
    if (outcome == pipeline::StageOutcome::kSkipped) {
      std::printf("merge: up to date (%s)\n", workspace.merged().c_str());
      return 0;
    }
    std::printf("%s\n", result.summary.BriefReport().c_str());
    for (const pipeline::MergedScan& scan : result.scans) {
      std::printf("  %s: %d ground + %d aerial, laser points reproject at %.2f -> %.2f px rms\n",
                  scan.name.c_str(), scan.ground, scan.aerial, scan.laser_rms_px_before,
                  scan.laser_rms_px_after);
    }
    for (const pipeline::LeftOutScan& scan : result.left_out) {
      std::printf("  %s: left out (%s)\n", scan.name.c_str(), scan.reason.c_str());
    }
    std::printf("merge: scale %.6f SfM units per metre, wrote %s\n", result.scale,
                workspace.merged().c_str());
    return 0;
  });
}

}  // namespace

const CommandGroup kMergeCommand("50-merge", RegisterMergeCommand);

}  // namespace scanmerge::app
