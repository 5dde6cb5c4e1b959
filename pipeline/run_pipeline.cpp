#include "pipeline/run_pipeline.h"

#include <chrono>

#include <fmt/format.h>

#include "geom/atomic_file.h"

namespace scanmerge::pipeline {
namespace {

std::string SynthLine(const SynthSummary& summary) {
  if (summary.outcome == StageOutcome::kSkipped) return "synth: up to date";
  std::string line = fmt::format("synth: {} scans, faces {}x{}, backend {}", summary.scans.size(),
                                 summary.face_size, summary.face_size, summary.backend);
  for (const SynthScanSummary& scan : summary.scans) {
    line += fmt::format("\n  {}: {} points, {} views, {:.1f} s", scan.scan, scan.points,
                        scan.meta.views.size(), scan.seconds);
  }
  return line;
}

std::string MergeLine(StageOutcome outcome, const MergeResult& result) {
  if (outcome == StageOutcome::kSkipped) return "merge: up to date";
  std::string line = fmt::format("merge: {} scans merged, {} left out, shared scale {:.6f}",
                                 result.scans.size(), result.left_out.size(), result.scale);
  for (const LeftOutScan& scan : result.left_out) {
    line += fmt::format("\n  {} left out: {}", scan.name, scan.reason);
  }
  return line;
}

std::string ExportLine(const ExportSummary& summary) {
  if (summary.outcome == StageOutcome::kSkipped) return "export: up to date";
  std::string line = fmt::format("export: {} SfM points, {} cameras, {} scans, {} mesh triangles",
                                 summary.sfm_points, summary.cameras, summary.scans.size(),
                                 summary.mesh_triangles);
  for (const std::string& note : summary.notes) line += "\n  " + note;
  return line;
}

}  // namespace

PipelineSummary RunPipeline(const Workspace& workspace, const PipelineOptions& options) {
  // A run killed part way leaves the temp files of the writes it was in (the manifest, a simulated
  // scan); the stages' own outputs are staged and cleaned by the stages.
  geom::RemoveStaleTemporaries(workspace.root().string());
  geom::RemoveStaleTemporaries(workspace.scans().string());
  PipelineSummary summary;
  const int num_stages = options.through_merge ? 6 : 8;
  int index = 0;
  // Runs one stage, timing it; `body` returns the outcome and its summary line.
  auto stage = [&](const char* name, const auto& body) {
    ++index;
    if (options.on_stage) options.on_stage(index, num_stages, name);
    const auto start = std::chrono::steady_clock::now();
    auto [outcome, line] = body();
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    summary.stages.push_back({name, outcome, seconds});
    summary.lines.push_back(std::move(line));
  };

  stage("mesh", [&] {
    MeshStageOptions mesh = options.mesh;
    mesh.force = mesh.force || options.force;
    const MeshStageSummary result = RunMeshStage(workspace, mesh);
    return std::pair(result.outcome, result.Summary());
  });
  stage("plan", [&] {
    PlanStageOptions plan = options.plan;
    plan.force = plan.force || options.force;
    const PlanStageSummary result = RunPlanStage(workspace, plan);
    return std::pair(result.outcome, result.Summary());
  });
  if (options.after_plan) options.after_plan(workspace);
  stage("synth", [&] {
    const SynthSummary result = RunSynth(workspace, options.synth, options.force);
    return std::pair(result.outcome, SynthLine(result));
  });
  stage("match", [&] {
    const MatchStageSummary result = RunMatchStage(workspace, options.match, options.force);
    return std::pair(result.outcome, result.Summary());
  });
  stage("register", [&] {
    const RegisterStageSummary result =
        RunRegisterStage(workspace, options.registration, options.force);
    return std::pair(result.outcome, result.Summary());
  });
  stage("merge", [&] {
    MergeResult result;
    const StageOutcome outcome = RunMergeStage(workspace, options.merge, options.force, &result);
    return std::pair(outcome, MergeLine(outcome, result));
  });
  if (options.through_merge) return summary;
  if (options.before_eval) options.before_eval(workspace);
  stage("eval", [&] {
    EvalSummary result;
    const StageOutcome outcome = RunEvalStage(workspace, options.eval, options.force, &result);
    summary.eval_tables = result.tables;
    return std::pair(outcome, std::string(outcome == StageOutcome::kSkipped ? "eval: up to date"
                                                                            : "eval: done"));
  });
  stage("export", [&] {
    ExportOptions exports = options.exports;
    exports.force = exports.force || options.force;
    const ExportSummary result = RunExportStage(workspace, exports);
    return std::pair(result.outcome, ExportLine(result));
  });
  return summary;
}

}  // namespace scanmerge::pipeline
