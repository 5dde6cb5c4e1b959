// `scanmerge sim` (a synthetic workspace with ground truth) and `scanmerge scan` (laser scans
// simulated in it; `demo` is in run_command.cpp).
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "app/commands.h"
#include "geom/error.h"
#include "pipeline/plan_evaluation.h"
#include "sim/world.h"

namespace scanmerge::app {
namespace {

namespace fs = std::filesystem;

std::vector<int> ParseStationList(const std::string& text) {
  std::vector<int> ids;
  size_t start = 0;
  while (start < text.size()) {
    size_t end = text.find(',', start);
    if (end == std::string::npos) end = text.size();
    const std::string item = text.substr(start, end - start);
    try {
      size_t used = 0;
      const int id = std::stoi(item, &used);
      if (used != item.size() || id < 0) throw std::invalid_argument(item);
      ids.push_back(id);
    } catch (const std::exception&) {
      throw Error("", "--stations", "expected station ids like 3,7,12, got \"" + item + "\"");
    }
    start = end + 1;
  }
  return ids;
}

struct SimArgs {
  std::string scale = "tiny";
  std::string scene = "temple";
  uint64_t seed = 1;
  std::string out;
  int max_stations = 0;
  bool no_aerial = false;
  int texture_samples = 1;
  std::string assets;
};

void PrintSummary(const sim::WorldSummary& s, const fs::path& workspace) {
  std::printf(
      "workspace %s\n  %zu triangles, %d ground stations (%d indoor), %d images\n"
      "  SfM: %zu features, %zu pairs, %zu verified matches (%zu wrong), %zu points, track length "
      "%.2f, "
      "noise %.2f px\n  truth: %zu dense ground-truth points\n",
      workspace.c_str(), s.num_triangles, s.num_ground_stations, s.num_indoor_stations,
      s.num_images, s.sfm.num_features, s.sfm.num_pairs, s.sfm.num_verified,
      s.sfm.num_wrong_verified, s.sfm.num_points, s.sfm.mean_track_length, s.sfm.noise_estimate,
      s.num_gt_points);
}

void RegisterSimCommands(CLI::App& app, CommandRegistry* registry) {
  auto sim_args = std::make_shared<SimArgs>();
  CLI::App* sim =
      app.add_subcommand("sim", "write a synthetic workspace (images, SfM model, ground truth)");
  sim->add_option("--scene", sim_args->scene, "procedural scene")->capture_default_str();
  sim->add_option("--scale", sim_args->scale, "tiny, small (the demo) or paper")
      ->capture_default_str();
  sim->add_option("--seed", sim_args->seed, "seed: the same seed writes the same bytes")
      ->capture_default_str();
  sim->add_option("--out", sim_args->out, "new workspace folder")->required();
  sim->add_option("--max-stations", sim_args->max_stations, "keep only n ground stations (0: all)");
  sim->add_flag("--no-aerial", sim_args->no_aerial, "no aerial images");
  sim->add_option(
         "--texture-samples", sim_args->texture_samples,
         fmt::format("k: the camera averages k x k texture samples over each pixel (1..{}; "
                     "1: the pixel's centre)",
                     sim::ViewRenderOptions::kMaxTextureSamples))
      ->capture_default_str();
  sim->add_option("--assets", sim_args->assets, "assets folder (default: the source tree's)");
  registry->Add(sim, [sim_args] {
    sim::WorldOptions options;
    options.scene = sim_args->scene;
    options.scale = sim_args->scale;
    options.seed = sim_args->seed;
    options.max_stations = sim_args->max_stations;
    options.aerial = !sim_args->no_aerial;
    options.render.texture_samples = sim_args->texture_samples;
    options.assets_dir = AssetsDir(sim_args->assets);
    PrintSummary(sim::SimulateWorkspace(options, sim_args->out), sim_args->out);
    return 0;
  });

  struct ScanArgs {
    std::string workspace, stations, assets;
    double step = 0.0;
  };
  auto scan_args = std::make_shared<ScanArgs>();
  CLI::App* scan = app.add_subcommand(
      "scan", "simulate laser scans at ground stations of a synthetic workspace");
  scan->add_option("--workspace", scan_args->workspace, "workspace written by `scanmerge sim`")
      ->required();
  scan->add_option("--stations", scan_args->stations,
                   "station ids, e.g. 3,7,12 (default: the stations of plan/stations.json)");
  scan->add_option("--step", scan_args->step, "angular step in degrees (default: the scale's)");
  scan->add_option("--assets", scan_args->assets, "assets folder (default: the source tree's)");
  registry->Add(scan, [scan_args] {
    sim::ScanSimulationOptions options;
    options.stations =
        scan_args->stations.empty()
            ? pipeline::PlannedWorldStations(pipeline::Workspace(scan_args->workspace))
            : ParseStationList(scan_args->stations);
    std::printf("scan at stations");
    for (int id : options.stations) std::printf(" %d", id);
    std::printf("\n");
    options.angular_step_deg = scan_args->step;
    sim::SimulateScans(scan_args->workspace, AssetsDir(scan_args->assets), options);
    return 0;
  });
}

}  // namespace

const CommandGroup kSimCommands("10-sim", RegisterSimCommands);

}  // namespace scanmerge::app
