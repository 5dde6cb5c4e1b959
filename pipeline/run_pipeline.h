// `scanmerge run`: every stage in order, mesh -> plan -> (scans) -> synth -> match -> register ->
// merge -> eval -> export, each skipped when the manifest says its inputs and parameters are
// unchanged (pipeline/stage.h).
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "pipeline/eval_stage.h"
#include "pipeline/export_stage.h"
#include "pipeline/match_stage.h"
#include "pipeline/merge_stage.h"
#include "pipeline/mesh_stage.h"
#include "pipeline/plan_stage.h"
#include "pipeline/register_stage.h"
#include "pipeline/synth_stage.h"
#include "pipeline/workspace.h"

namespace scanmerge::pipeline {

struct PipelineOptions {
  MeshStageOptions mesh;
  PlanStageOptions plan;
  SynthOptions synth;
  MatchStageOptions match;
  RegisterStageOptions registration;
  MergeOptions merge;
  EvalOptions eval;
  ExportOptions exports;
  bool force = false;  // run every stage even when up to date
  // Runs after `plan`, before `synth`: the field work. In the synthetic world the CLI simulates
  // the laser scans at the planned stations here; with real data scans/ is already there.
  std::function<void(const Workspace&)> after_plan;
  // Runs after `merge`, before `eval`: the demo's t_c experiment (pipeline/tc_experiment.h).
  std::function<void(const Workspace&)> before_eval;
  bool through_merge = false;  // stop after `merge`: no eval, no export
  // Called once per stage as it starts ("3/8 synth"), for the caller's progress lines.
  std::function<void(int index, int count, const std::string& stage)> on_stage;
};

struct StageTiming {
  std::string stage;
  StageOutcome outcome = StageOutcome::kRan;
  double seconds = 0.0;
};

struct PipelineSummary {
  std::vector<StageTiming> stages;
  std::vector<std::string> lines;  // each stage's one-paragraph summary, in order
  std::string eval_tables;         // the evaluation's tables (empty when eval was skipped)
};

// Throws what the stages throw (scanmerge::Error for bad input); the stages that finished keep
// their outputs and records, so a rerun starts where it failed.
PipelineSummary RunPipeline(const Workspace& workspace, const PipelineOptions& options);

}  // namespace scanmerge::pipeline
