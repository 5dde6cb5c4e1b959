// The paper's t_c experiment (Table reconstruction): the scene planned, scanned and merged at
// another coverage threshold than the workspace's. In a synthetic world the scans of a larger t_c
// can be taken; they go to a workspace of their own, experiments/tc_<t_c>/ inside the main one, so
// that the main merge and its tables stay those of the main plan. eval reads the experiment's
// merge for that t_c's column.
#pragma once

#include <filesystem>

#include "pipeline/run_pipeline.h"
#include "pipeline/workspace.h"

namespace scanmerge::pipeline {

// experiments/tc_<t_c>/ (tc_0.25) inside the workspace.
std::filesystem::path TcExperimentRoot(const Workspace& workspace, double t_c);

// Makes the experiment's workspace, unless it exists: the main workspace's inputs (images/,
// sparse/, mesh/, truth/, scans/ and the manifest, so that the mesh is not made again) as hard
// links, which cost no space (copies on a file system without them); every write there replaces
// a file rather than writing into it, so the main workspace is never changed. Throws
// scanmerge::Error naming the file where neither can be made.
Workspace PrepareTcExperiment(const Workspace& workspace, double t_c);

// Prepares the experiment and runs the pipeline there at t_c, through the merge (options' own
// eval and export are not run). `options` are the main run's, after_plan included.
PipelineSummary RunTcExperiment(const Workspace& workspace, double t_c, PipelineOptions options);

}  // namespace scanmerge::pipeline
