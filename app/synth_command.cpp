// `scanmerge synth --workspace WS [--backend auto|cpu|osmesa|egl] [--face-size N]`: the cube faces
// and aerial views of every laser scan, synthesized from its points (pipeline/synth_stage.h).
#include <cstdio>
#include <memory>
#include <string>

#include "app/commands.h"
#include "pipeline/synth_stage.h"
#include "pipeline/workspace.h"
#include "render/splatter_factory.h"

namespace scanmerge::app {
namespace {

struct SynthArgs {
  std::string workspace;
  std::string backend = "auto";
  pipeline::SynthOptions options;
  bool force = false;
};

void RegisterSynthCommand(CLI::App& app, CommandRegistry* registry) {
  auto args = std::make_shared<SynthArgs>();
  pipeline::SynthOptions& options = args->options;
  CLI::App* command =
      app.add_subcommand("synth", "synthesize cube maps and aerial views from the laser points");
  command->add_option("--workspace", args->workspace, "workspace folder")->required();
  command->add_option("--backend", args->backend, "splatter")
      ->check(CLI::IsMember({"auto", "cpu", "osmesa", "egl"}))
      ->capture_default_str();
  command
      ->add_option("--face-size", options.face_size,
                   "cube face side in pixels (0: the captured ground images' height)")
      ->check(CLI::Range(0, 1 << 14))
      ->capture_default_str();
  command->add_option("--aerial", options.num_aerial, "aerial views per scan")
      ->check(CLI::Range(0, 64))
      ->capture_default_str();
  command->add_option("--aerial-prefix", options.aerial_prefix,
                      "aerial images are those whose name starts with this (default: those more "
                      "than --aerial-min-height above the scan stations)");
  command
      ->add_option("--aerial-min-height", options.aerial_min_height,
                   "metres above the scan stations from which an image counts as aerial")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  command
      ->add_option("--min-aerial-coverage", options.min_aerial_coverage,
                   "share of the scan an aerial image must see to be a candidate")
      ->check(CLI::Range(1e-6, 1.0))
      ->capture_default_str();
  command->add_flag("--aerial-for-indoor", options.aerial_for_indoor,
                    "aerial views for indoor scans too");
  command->add_option("--fill-radius", options.hole_fill_radius, "hole filling radius in pixels")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  command->add_option("--threads", options.threads, "threads (0: all)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  command->add_flag("--force", args->force, "run even when synth/ is up to date");
  registry->Add(command, [args] {
    args->options.backend = render::ParseSplatBackend(args->backend);
    const pipeline::SynthSummary summary =
        pipeline::RunSynth(pipeline::Workspace(args->workspace), args->options, args->force);
    if (summary.outcome == pipeline::StageOutcome::kSkipped) {
      std::printf("synth: up to date (--force to run again)\n");
      return 0;
    }
    std::printf("synth: %zu scan(s), backend %s, faces %d px\n", summary.scans.size(),
                summary.backend.c_str(), summary.face_size);
    for (const pipeline::SynthScanSummary& scan : summary.scans) {
      int aerial = 0;
      for (const pipeline::SynthView& view : scan.meta.views) {
        aerial += view.kind == pipeline::SynthViewKind::kAerial;
      }
      std::printf("  %s: %lld points, 6 faces + %d aerial views in %.2f s\n", scan.scan.c_str(),
                  static_cast<long long>(scan.points), aerial, scan.seconds);
      for (const std::string& note : scan.meta.notes) std::printf("    note: %s\n", note.c_str());
    }
    return 0;
  });
}

}  // namespace

const CommandGroup kSynthCommand("30-synth", RegisterSynthCommand);

}  // namespace scanmerge::app
