// `scanmerge run` (every stage whose inputs changed) and `scanmerge demo` (the built-in synthetic
// scene, then run, then the tables: the README's main job).
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>

#include <spdlog/spdlog.h>

#include "app/commands.h"
#include "geom/error.h"
#include "pipeline/plan_evaluation.h"
#include "pipeline/plan_stage.h"
#include "pipeline/run_pipeline.h"
#include "pipeline/tc_experiment.h"
#include "sim/world.h"

namespace scanmerge::app {
namespace {

namespace fs = std::filesystem;

// In a synthetic workspace (truth/world.json), the field work after `plan`: laser scans simulated
// at the planned stations that have none yet. Scans already there are kept: they are the user's
// data as far as the pipeline knows.
std::function<void(const pipeline::Workspace&)> SimulatedFieldWork(const fs::path& assets) {
  return [assets](const pipeline::Workspace& workspace) {
    if (!fs::exists(workspace.truth() / "world.json")) return;
    sim::ScanSimulationOptions options;
    for (int id : pipeline::PlannedWorldStations(workspace)) {
      char name[32];
      std::snprintf(name, sizeof(name), "scan_%04d.json", id);  // written last: complete
      if (!fs::exists(workspace.scans() / name)) options.stations.push_back(id);
    }
    if (options.stations.empty()) return;
    std::string list;
    for (int id : options.stations) list += (list.empty() ? "" : ",") + std::to_string(id);
    std::printf("scan: simulating the laser scans at planned stations %s\n", list.c_str());
    std::fflush(stdout);
    sim::SimulateScans(workspace.root(), assets, options);
  };
}

void PrintPipeline(const pipeline::PipelineSummary& summary) {
  for (const std::string& line : summary.lines) std::printf("%s\n", line.c_str());
  std::printf("\nstage       seconds  outcome\n");
  double total = 0.0;
  for (const pipeline::StageTiming& stage : summary.stages) {
    std::printf("%-10s %8.1f  %s\n", stage.stage.c_str(), stage.seconds,
                stage.outcome == pipeline::StageOutcome::kRan ? "ran" : "up to date");
    total += stage.seconds;
  }
  std::printf("%-10s %8.1f\n", "total", total);
  if (!summary.eval_tables.empty()) std::printf("\n%s\n", summary.eval_tables.c_str());
}

// The pipeline's options: each stage's defaults, with the planner's t_c given (checked before any
// stage runs, so that a bad value fails before the mesh is made).
pipeline::PipelineOptions DefaultOptions(const fs::path& assets, bool force,
                                         double coverage_threshold) {
  pipeline::PipelineOptions options;
  options.force = force;
  options.plan.coverage_threshold = coverage_threshold;
  try {
    options.plan.Check();
  } catch (const std::invalid_argument& e) {
    throw Error("", "--tc", e.what());
  }
  options.after_plan = SimulatedFieldWork(assets);
  options.on_stage = [](int index, int count, const std::string& stage) {
    std::printf("run %d/%d: %s\n", index, count, stage.c_str());
    std::fflush(stdout);
  };
  return options;
}

void RegisterRunCommands(CLI::App& app, CommandRegistry* registry) {
  // Both plan at t_c = --tc; `run` without it replans a workspace planned by hand at another t_c.
  const char* tc_help = "coverage threshold t_c of the plan (Eq. truncation)";
  struct RunArgs {
    std::string workspace, assets;
    bool force = false;
    double tc = pipeline::PlanStageOptions().coverage_threshold;
  };
  auto run_args = std::make_shared<RunArgs>();
  CLI::App* run = app.add_subcommand(
      "run",
      "run mesh, plan, synth, match, register, merge, eval and export, skipping stages "
      "whose inputs and parameters are unchanged");
  run->add_option("--workspace", run_args->workspace, "workspace folder")->required();
  run->add_flag("--force", run_args->force, "run every stage, even those up to date");
  run->add_option("--tc", run_args->tc, tc_help)->capture_default_str();
  run->add_option("--assets", run_args->assets,
                  "assets folder, for the synthetic world's scans (default: the source tree's)");
  registry->Add(run, [run_args] {
    const pipeline::Workspace workspace(run_args->workspace);
    PrintPipeline(pipeline::RunPipeline(
        workspace, DefaultOptions(AssetsDir(run_args->assets), run_args->force, run_args->tc)));
    return 0;
  });

  struct DemoArgs {
    std::string workspace, scale = "small", assets;
    double tc = pipeline::PlanStageOptions().coverage_threshold;
  };
  auto demo_args = std::make_shared<DemoArgs>();
  CLI::App* demo = app.add_subcommand(
      "demo", "the whole pipeline on the built-in synthetic scene: sim, then run, then the tables");
  demo->add_option("--workspace", demo_args->workspace, "new workspace folder")->required();
  demo->add_option("--scale", demo_args->scale, "tiny, small or paper")->capture_default_str();
  demo->add_option("--assets", demo_args->assets, "assets folder (default: the source tree's)");
  demo->add_option("--tc", demo_args->tc, tc_help)->capture_default_str();
  registry->Add(demo, [demo_args] {
    const fs::path assets = AssetsDir(demo_args->assets);
    pipeline::PipelineOptions options = DefaultOptions(assets, false, demo_args->tc);
    // Table reconstruction's larger t_c, each planned, scanned and merged in an experiment
    // workspace of its own before eval reads them.
    options.before_eval = [base = options](const pipeline::Workspace& workspace) {
      for (double t_c : pipeline::kReconstructionTableTcs) {
        if (t_c <= base.plan.coverage_threshold * (1 + 1e-9)) continue;
        const fs::path root = pipeline::TcExperimentRoot(workspace, t_c);
        std::printf("demo: Table reconstruction's t_c = %g, planned, scanned and merged in %s\n",
                    t_c, root.string().c_str());
        pipeline::PipelineOptions experiment = base;
        experiment.on_stage = [t_c](int index, int count, const std::string& stage) {
          std::printf("t_c = %g: run %d/%d: %s\n", t_c, index, count, stage.c_str());
          std::fflush(stdout);
        };
        PrintPipeline(pipeline::RunTcExperiment(workspace, t_c, experiment));
      }
    };
    const auto start = std::chrono::steady_clock::now();
    std::printf("demo: sim --scale %s\n", demo_args->scale.c_str());
    std::fflush(stdout);
    sim::WorldOptions world;
    world.scale = demo_args->scale;
    world.assets_dir = assets;
    const sim::WorldSummary summary = sim::SimulateWorkspace(world, demo_args->workspace);
    std::printf("sim: %d images, %d ground stations (%d indoor), %zu SfM points\n",
                summary.num_images, summary.num_ground_stations, summary.num_indoor_stations,
                summary.sfm.num_points);
    const double sim_seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const pipeline::Workspace workspace(demo_args->workspace);
    PrintPipeline(pipeline::RunPipeline(workspace, options));
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::printf(
        "demo: took %.1f s, sim %.1f s; the workspace is %s (report: eval/report.md, "
        "export/scene.glb, export/report.html)\n",
        seconds, sim_seconds, demo_args->workspace.c_str());
    return 0;
  });
}

}  // namespace

const CommandGroup kRunCommands("90-run", RegisterRunCommands);

}  // namespace scanmerge::app
