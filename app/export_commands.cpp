// `scanmerge export` (files viewers open), `scanmerge compare` (laser points rendered into a
// captured camera), `scanmerge diff` (two images, the figures the golden tests use) and
// `scanmerge report` (the workspace's HTML page).
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "app/commands.h"
#include "geom/error.h"
#include "pipeline/compare.h"
#include "pipeline/export_stage.h"
#include "pipeline/json_io.h"
#include "pipeline/report_html.h"
#include "render/image_diff.h"
#include "render/image_io.h"

namespace scanmerge::app {
namespace {

namespace fs = std::filesystem;

pipeline::Workspace OpenWorkspace(const std::string& root) {
  if (!fs::is_directory(root)) throw Error(root, "", "no such workspace folder");
  return pipeline::Workspace(root);
}

void RegisterExport(CLI::App& app, CommandRegistry* registry) {
  struct Args {
    std::string workspace;
    std::string what = "sfm,scans,mesh,cameras,stations";
    int64_t max_points = 2'000'000;
    bool force = false;
  };
  auto args = std::make_shared<Args>();
  CLI::App* command = app.add_subcommand(
      "export", "export glTF (scene.glb), PLY (merged, per scan), MeshLab (.mlp), COLMAP and HTML");
  command->add_option("--workspace", args->workspace, "workspace folder")->required();
  command->add_option("--what", args->what,
                      "comma-separated subset of sfm,scans,mesh,cameras,stations");
  command->add_option("--max-points", args->max_points,
                      "laser points in scene.glb, all scans together");
  command->add_flag("--force", args->force, "run even when the output is up to date");
  registry->Add(command, [args] {
    const pipeline::Workspace workspace = OpenWorkspace(args->workspace);
    pipeline::ExportOptions options;
    options.SetWhat(args->what);
    options.max_points = args->max_points;
    options.force = args->force;
    const pipeline::ExportSummary summary = pipeline::RunExportStage(workspace, options);
    if (summary.outcome == pipeline::StageOutcome::kSkipped) {
      fmt::print("export: up to date ({})\n", workspace.exports().string());
      return 0;
    }
    fmt::print(
        "export: {} SfM points, {} cameras, {} mesh triangles, {} potential and {} planned "
        "stations{}\n",
        summary.sfm_points, summary.cameras, summary.mesh_triangles, summary.potential_stations,
        summary.planned_stations, summary.refined_model ? ", refined model in export/sparse" : "");
    for (const pipeline::ExportScanSummary& scan : summary.scans) {
      fmt::print("  scan {}: {} points ({} in scene.glb), placed by {}\n", scan.scan, scan.points,
                 scan.points_in_scene, pipeline::PlacementSourceName(scan.source));
    }
    for (const std::string& note : summary.notes) fmt::print("  note: {}\n", note);
    fmt::print("  wrote {}\n", workspace.exports().string());
    return 0;
  });
}

void RegisterCompare(CLI::App& app, CommandRegistry* registry) {
  struct Args {
    std::string workspace;
    std::string backend = "cpu";
    std::string out;
    pipeline::CompareOptions options;
  };
  auto args = std::make_shared<Args>();
  CLI::App* command = app.add_subcommand(
      "compare", "render the laser points from a captured camera next to its image");
  command->add_option("--workspace", args->workspace, "workspace folder")->required();
  command->add_option("--image", args->options.image, "image name in the SfM model")->required();
  command->add_option("--backend", args->backend, "splatter: cpu, osmesa, egl or auto");
  command->add_option("--out", args->out, "output folder (default: WS/export/compare)");
  command->add_option("--fill-radius", args->options.fill_radius, "hole filling radius, pixels");
  command->add_option("--max-residual", args->options.max_residual,
                      "colour difference at the top of the residual heat map");
  registry->Add(command, [args] {
    const pipeline::Workspace workspace = OpenWorkspace(args->workspace);
    pipeline::CompareOptions options = args->options;
    try {
      options.backend = render::ParseSplatBackend(args->backend);
    } catch (const std::invalid_argument& e) {
      throw Error("", "--backend", e.what());
    }
    options.out = args->out;
    const pipeline::CompareSummary summary = pipeline::RunCompare(workspace, options);
    fmt::print(
        "compare {}: {}x{}, {} laser points ({} backend), {} px covered, {} filled, MAE "
        "{:.2f} levels\n",
        summary.image, summary.width, summary.height, summary.laser_points, summary.backend,
        summary.covered, summary.filled, summary.mae);
    for (const pipeline::ScanPlacement& placement : summary.placements) {
      fmt::print("  scan {} placed by {}\n", placement.scan,
                 pipeline::PlacementSourceName(placement.source));
    }
    for (const std::string& file : summary.files) fmt::print("  wrote {}\n", file);
    return 0;
  });
}

render::DiffKind ParseKind(const std::string& kind, const std::string& a, const std::string& b) {
  if (kind == "color") return render::DiffKind::kColor;
  if (kind == "depth") return render::DiffKind::kDepth;
  if (kind != "auto") throw Error("", "--kind", "expected auto, color or depth");
  const bool exr = fs::path(a).extension() == ".exr" && fs::path(b).extension() == ".exr";
  return exr ? render::DiffKind::kDepth : render::DiffKind::kColor;
}

void RegisterDiff(CLI::App& app, CommandRegistry* registry) {
  struct Args {
    std::string a, b, out, tolerance, kind = "auto";
    double threshold = -1.0;
  };
  auto args = std::make_shared<Args>();
  CLI::App* command = app.add_subcommand(
      "diff",
      "compare two images (colour or depth): exit 0 within tolerance, 1 if not, 2 on bad input");
  command->add_option("a", args->a, "first image (reference)")->required();
  command->add_option("b", args->b, "second image")->required();
  command->add_option("--out", args->out, "folder for diff.png and diff.json");
  command->add_option("--tolerance", args->tolerance,
                      "tolerance file (JSON, render/image_diff.h); default: identical images");
  command->add_option(
      "--threshold", args->threshold,
      "per-pixel threshold (levels or metres); default: the tolerance file's, or 0");
  command->add_option("--kind", args->kind, "auto (both .exr: depth), color or depth");
  registry->Add(command, [args] {
    render::ImageTolerance tolerance;
    if (!args->tolerance.empty()) {
      tolerance = render::ReadTolerance(args->tolerance);
    } else {
      tolerance.kind = ParseKind(args->kind, args->a, args->b);
    }
    const render::DiffKind kind = args->kind == "auto" && !args->tolerance.empty()
                                      ? tolerance.kind
                                      : ParseKind(args->kind, args->a, args->b);
    if (args->threshold >= 0.0) {
      tolerance.pixel_threshold = args->threshold;
    } else if (args->threshold != -1.0) {
      throw Error("", "--threshold", "expected a number >= 0");
    }
    render::Image<geom::Rgb8> diff;
    const render::ImageDiffSummary summary =
        render::DiffImageFiles(args->a, args->b, kind, tolerance.pixel_threshold, &diff);
    std::string why;
    const bool within = render::WithinTolerance(summary, tolerance, &why);
    fmt::print("{}\n", summary.ToString());
    fmt::print("{}\n", within ? "within tolerance" : "NOT within tolerance: " + why);
    if (!args->out.empty()) {
      const fs::path out = args->out;
      render::WriteImage((out / "diff.png").string(), diff);
      nlohmann::json json = {{"format", "scanmerge-diff-1"},
                             {"a", args->a},
                             {"b", args->b},
                             {"kind", kind == render::DiffKind::kColor ? "color" : "depth"},
                             {"pixel_threshold", tolerance.pixel_threshold},
                             {"mae", summary.mae},
                             {"psnr", std::isinf(summary.psnr) ? nlohmann::json(nullptr)
                                                               : nlohmann::json(summary.psnr)},
                             {"max_abs", summary.max_abs},
                             {"failing_pixels", summary.failing_pixels},
                             {"failing_fraction", summary.failing_fraction},
                             {"pixels", summary.pixels},
                             {"within_tolerance", within}};
      if (kind == render::DiffKind::kDepth) {
        json["both_hit"] = summary.both_hit;
        json["hit_miss"] = summary.hit_miss;
        json["hit_miss_fraction"] = summary.hit_miss_fraction;
      }
      pipeline::WriteJsonFile(out / "diff.json", json);
      fmt::print("wrote {} and {}\n", (out / "diff.png").string(), (out / "diff.json").string());
    }
    return within ? 0 : 1;
  });
}

void RegisterReport(CLI::App& app, CommandRegistry* registry) {
  struct Args {
    std::string workspace, out;
  };
  auto args = std::make_shared<Args>();
  CLI::App* command = app.add_subcommand(
      "report", "write the workspace's self-contained HTML report (default WS/export/report.html)");
  command->add_option("--workspace", args->workspace, "workspace folder")->required();
  command->add_option("--out", args->out, "output file");
  registry->Add(command, [args] {
    const pipeline::Workspace workspace = OpenWorkspace(args->workspace);
    const fs::path out =
        args->out.empty() ? workspace.exports() / "report.html" : fs::path(args->out);
    const pipeline::HtmlReportSummary summary = pipeline::WriteHtmlReport(workspace, out);
    fmt::print("report: {} sections, {} tables, {} images, {} bytes: {}\n", summary.sections,
               summary.tables, summary.images, summary.bytes, out.string());
    return 0;
  });
}

void RegisterExportCommands(CLI::App& app, CommandRegistry* registry) {
  RegisterExport(app, registry);
  RegisterCompare(app, registry);
  RegisterDiff(app, registry);
  RegisterReport(app, registry);
}

}  // namespace

const CommandGroup kExportCommands("70-export", RegisterExportCommands);

}  // namespace scanmerge::app
