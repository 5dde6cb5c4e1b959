#include "pipeline/tc_experiment.h"

#include <fmt/format.h>

#include "geom/error.h"

namespace scanmerge::pipeline {

namespace fs = std::filesystem;

namespace {

// Hard-links `from` (a file, or every file under a folder) to `to`.
void LinkTree(const fs::path& from, const fs::path& to) {
  std::error_code ec;
  if (!fs::exists(from)) return;
  if (fs::is_regular_file(from)) {
    // A file system without hard links gets copies.
    fs::create_hard_link(from, to, ec);
    if (ec) fs::copy_file(from, to, ec);
    if (ec)
      throw Error(to.string(), "", "cannot link or copy " + from.string() + ": " + ec.message());
    return;
  }
  fs::create_directories(to);
  for (const fs::directory_entry& entry : fs::recursive_directory_iterator(from)) {
    const fs::path target = to / fs::relative(entry.path(), from);
    if (entry.is_directory()) {
      fs::create_directories(target);
    } else if (entry.is_regular_file()) {
      LinkTree(entry.path(), target);
    }
  }
}

}  // namespace

fs::path TcExperimentRoot(const Workspace& workspace, double t_c) {
  return workspace.root() / "experiments" / fmt::format("tc_{:g}", t_c);
}

Workspace PrepareTcExperiment(const Workspace& workspace, double t_c) {
  const fs::path root = TcExperimentRoot(workspace, t_c);
  const Workspace experiment(root);
  if (fs::exists(root)) return experiment;
  // Made in a temporary folder, renamed when complete: a killed run leaves no half-made one.
  const fs::path staging = root.parent_path() / (root.filename().string() + ".staging");
  fs::remove_all(staging);
  fs::create_directories(staging);
  const Workspace staged(staging);
  LinkTree(workspace.images(), staged.images());
  LinkTree(workspace.sparse(), staged.sparse());
  LinkTree(workspace.mesh(), staged.mesh());
  LinkTree(workspace.truth(), staged.truth());
  LinkTree(workspace.scans(), staged.scans());
  LinkTree(workspace.manifest(), staged.manifest());
  fs::rename(staging, root);
  return experiment;
}

PipelineSummary RunTcExperiment(const Workspace& workspace, double t_c, PipelineOptions options) {
  const Workspace experiment = PrepareTcExperiment(workspace, t_c);
  options.plan.coverage_threshold = t_c;
  options.through_merge = true;
  return RunPipeline(experiment, options);
}

}  // namespace scanmerge::pipeline
