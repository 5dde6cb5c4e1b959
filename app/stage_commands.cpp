// The pipeline stages of DESIGN.md that no command group registers yet: each says so and exits 2,
// it never fakes a result.
#include <cstdio>
#include <string>

#include "app/commands.h"

namespace scanmerge::app {
namespace {

struct PendingStage {
  const char* name;
  const char* description;
};

constexpr PendingStage kPendingStages[] = {
    {"mesh", "surface mesh from the SfM points"},
    {"plan", "plan laser-scan stations from the SfM mesh"},
    {"synth", "synthesize cube maps and aerial views from the laser points"},
    {"match", "match synthetic with captured images, lift to 3D-3D"},
    {"register", "coarse registration of each scan (RANSAC + Umeyama)"},
    {"merge", "fine merge by generalized bundle adjustment"},
    {"eval", "evaluate as the paper does"},
    {"export", "export glTF, PLY, COLMAP and MeshLab files"},
    {"run", "run every stage whose inputs changed"},
};

}  // namespace

void RegisterPendingStages(CLI::App& app, CommandRegistry* registry) {
  for (const PendingStage& stage : kPendingStages) {
    const std::string name = stage.name;
    if (!app.get_subcommands([&](const CLI::App* c) { return c->get_name() == name; }).empty()) {
      continue;  // built
    }
    CLI::App* command =
        app.add_subcommand(stage.name, std::string(stage.description) + " (not implemented yet)");
    command->allow_extras();
    command->fallthrough(false);  // keep its arguments: it reports itself, whatever they are
    registry->Add(command, [name] {
      std::fprintf(stderr, "scanmerge %s: not implemented yet\n", name.c_str());
      return 2;
    });
  }
}

}  // namespace scanmerge::app
