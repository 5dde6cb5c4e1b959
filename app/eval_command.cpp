// `scanmerge eval --workspace WS [--tau M] [--reference-radius M] [--near-scan-radius M]
// [--no-baselines] [--no-omega-sweep] [--no-completeness] [--gt-whole-surface] [--force]`:
// the paper's evaluation against truth/ (pipeline/eval_stage.h); prints the tables at the end.
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <memory>
#include <string>

#include "app/commands.h"
#include "geom/error.h"
#include "pipeline/eval_stage.h"

namespace scanmerge::app {
namespace {

struct EvalArgs {
  double tau = 0.0;
  double reference_radius = 0.0;
  double near_scan_radius = pipeline::EvalOptions().near_scan_radius;
  double near_scan_cell = pipeline::EvalOptions().near_scan_cell;
  std::string workspace;
  bool no_baselines = false;
  bool no_omega_sweep = false;
  bool no_completeness = false;
  bool gt_whole_surface = false;
  bool force = false;
};

void RegisterEvalCommand(CLI::App& app, CommandRegistry* registry) {
  auto args = std::make_shared<EvalArgs>();
  CLI::App* command = app.add_subcommand(
      "eval", "evaluate as the paper does: merging RMS, omega sweep, completeness, pose errors");
  command->add_option("--workspace", args->workspace, "workspace folder")->required();
  command
      ->add_option("--tau", args->tau,
                   "completeness threshold in metres (0: twice the ground truth's spacing)")
      ->capture_default_str();
  command
      ->add_option("--reference-radius", args->reference_radius,
                   "metres: a scan saw a reference pair when a laser point is this close "
                   "(0: twice the ground truth's spacing)")
      ->capture_default_str();
  command
      ->add_option("--near-scan-radius", args->near_scan_radius,
                   "metres: the SfM points this close to a scan are measured in it (near scans)")
      ->capture_default_str();
  command
      ->add_option("--near-scan-cell", args->near_scan_cell,
                   "metres: the edge of the cubes the near-scan intervals resample")
      ->capture_default_str();
  command->add_flag("--no-baselines", args->no_baselines, "skip the two ICP baselines");
  command->add_flag("--no-omega-sweep", args->no_omega_sweep, "skip the omega sweep");
  command->add_flag("--no-completeness", args->no_completeness,
                    "skip precision, recall and F-score (the dense ground truth)");
  command->add_flag("--gt-whole-surface", args->gt_whole_surface,
                    "score completeness against the whole true surface, not the part a laser "
                    "scanner sees from some ground station");
  command->add_flag("--force", args->force, "run even when eval/ is up to date");
  registry->Add(command, [args] {
    pipeline::EvalOptions options;
    if (!std::isfinite(args->tau) || args->tau < 0.0) {
      throw Error("", "--tau", "expected a number >= 0 (metres)");
    }
    if (!std::isfinite(args->reference_radius) || args->reference_radius < 0.0) {
      throw Error("", "--reference-radius", "expected a number >= 0 (metres)");
    }
    if (!std::isfinite(args->near_scan_radius) || args->near_scan_radius <= 0.0) {
      throw Error("", "--near-scan-radius", "expected a number > 0 (metres)");
    }
    if (!std::isfinite(args->near_scan_cell) || args->near_scan_cell <= 0.0) {
      throw Error("", "--near-scan-cell", "expected a number > 0 (metres)");
    }
    options.tau = args->tau;
    options.near_scan_radius = args->near_scan_radius;
    options.near_scan_cell = args->near_scan_cell;
    options.reference_radius = args->reference_radius;
    options.baselines = !args->no_baselines;
    options.omega_sweep = !args->no_omega_sweep;
    options.completeness = !args->no_completeness;
    options.gt_scanned_only = !args->gt_whole_surface;
    const pipeline::Workspace workspace(args->workspace);
    pipeline::EvalSummary summary;
    const pipeline::StageOutcome outcome =
        pipeline::RunEvalStage(workspace, options, args->force, &summary);
    if (outcome == pipeline::StageOutcome::kSkipped) {
      // Up to date: the tables of the last run.
      const std::filesystem::path report = workspace.eval() / "report.md";
      std::ifstream in(report, std::ios::binary);
      if (!in) throw Error(report.string(), "", "cannot open");
      const std::string text((std::istreambuf_iterator<char>(in)),
                             std::istreambuf_iterator<char>());
      std::printf("%s\neval: up to date (%s)\n", text.c_str(), workspace.eval().c_str());
      return 0;
    }
    std::printf("%s\neval: wrote %s\n", summary.tables.c_str(), workspace.eval().c_str());
    return 0;
  });
}

}  // namespace

const CommandGroup kEvalCommand("60-eval", RegisterEvalCommand);

}  // namespace scanmerge::app
