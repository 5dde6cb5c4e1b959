// `scanmerge mesh` (the surface mesh from the SfM points, or a user's) and `scanmerge plan` (laser
// scan stations from it, Sec. III-B).
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>

#include "app/commands.h"
#include "geom/error.h"
#include "pipeline/mesh_stage.h"
#include "pipeline/plan_stage.h"

namespace scanmerge::app {
namespace {

void RegisterPlanCommands(CLI::App& app, CommandRegistry* registry) {
  struct MeshArgs {
    std::string workspace, mesh;
    bool force = false;
  };
  auto mesh_args = std::make_shared<MeshArgs>();
  CLI::App* mesh = app.add_subcommand("mesh", "surface mesh from the SfM points (or a user's)");
  mesh->add_option("--workspace", mesh_args->workspace, "workspace folder")->required();
  mesh->add_option("--mesh", mesh_args->mesh, "use this mesh (.ply or .obj) instead");
  mesh->add_flag("--force", mesh_args->force, "run even when up to date");
  registry->Add(mesh, [mesh_args] {
    pipeline::MeshStageOptions options;
    options.user_mesh = mesh_args->mesh;
    options.force = mesh_args->force;
    const pipeline::MeshStageSummary summary =
        pipeline::RunMeshStage(pipeline::Workspace(mesh_args->workspace), options);
    std::printf("%s\n", summary.Summary().c_str());
    return 0;
  });

  struct PlanArgs {
    std::string workspace;
    pipeline::PlanStageOptions options;
  };
  auto plan_args = std::make_shared<PlanArgs>();
  pipeline::PlanStageOptions& options = plan_args->options;
  CLI::App* plan =
      app.add_subcommand("plan", "plan laser-scan stations from the SfM mesh (Sec. III-B)");
  plan->add_option("--workspace", plan_args->workspace, "workspace folder")->required();
  plan->add_option("--tc", options.coverage_threshold, "coverage threshold t_c (Eq. truncation)")
      ->capture_default_str();
  plan->add_option("--rays", options.rays, "rays per potential location, n_r")
      ->capture_default_str();
  plan->add_option("--rf", options.facet_radius, "neighbour radius r_f of Eq. aim, m")
      ->capture_default_str();
  plan->add_option("--station-radius", options.station_radius,
                   "camera centres this close (m) are one ground station")
      ->capture_default_str();
  plan->add_option("--min-station-images", options.min_station_images,
                   "images a ground station has at least")
      ->capture_default_str();
  plan->add_option("--threads", options.threads, "threads (0: all)")->capture_default_str();
  plan->add_flag("--force", options.force, "run even when up to date");
  registry->Add(plan, [plan_args] {
    try {
      plan_args->options.Check();
    } catch (const std::invalid_argument& e) {
      throw Error("", "plan", e.what());
    }
    const pipeline::PlanStageSummary summary =
        pipeline::RunPlanStage(pipeline::Workspace(plan_args->workspace), plan_args->options);
    std::printf("%s\n", summary.Summary().c_str());
    return 0;
  });
}

}  // namespace

const CommandGroup kPlanCommands("20-plan", RegisterPlanCommands);

}  // namespace scanmerge::app
