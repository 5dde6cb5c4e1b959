#include "pipeline/stage.h"

#include <system_error>

#include <spdlog/spdlog.h>

#include "geom/error.h"
#include "pipeline/manifest.h"

namespace scanmerge::pipeline {
namespace {

namespace fs = std::filesystem;

void RemoveAll(const fs::path& path) {
  std::error_code error;
  fs::remove_all(path, error);
  if (error) throw Error(path.string(), "", "cannot remove: " + error.message());
}

void Rename(const fs::path& from, const fs::path& to) {
  std::error_code error;
  fs::rename(from, to, error);
  if (error)
    throw Error(to.string(), "", "cannot move " + from.string() + " here: " + error.message());
}

// Removes the staging folder unless released: the body threw.
class StagingGuard {
 public:
  explicit StagingGuard(fs::path path) : path_(std::move(path)) {}
  ~StagingGuard() {
    if (!path_.empty()) {
      std::error_code ignored;
      fs::remove_all(path_, ignored);
    }
  }
  void Release() { path_.clear(); }

 private:
  fs::path path_;
};

}  // namespace

StageOutcome RunStage(const Workspace& workspace, const StageSpec& spec, bool force,
                      const std::function<void(const fs::path& staging)>& body) {
  const fs::path& root = workspace.root();
  // A stage never makes the workspace: a mistyped path must not become a new, empty one.
  if (!fs::is_directory(root)) throw Error(root.string(), "", "no such workspace folder");
  Manifest manifest = Manifest::Load(workspace.manifest());
  if (!force && manifest.IsUpToDate(root, spec.name, spec.parameters, spec.inputs)) {
    spdlog::info("{}: up to date, skipped", spec.name);
    return StageOutcome::kSkipped;
  }
  const fs::path staging = root / ".staging" / spec.output;
  const fs::path retired = root / ".staging" / (spec.output + ".old");
  const fs::path output = root / spec.output;
  RemoveAll(staging);  // left by a run that was killed
  RemoveAll(retired);
  std::error_code error;
  fs::create_directories(staging, error);
  if (error) throw Error(staging.string(), "", "cannot create: " + error.message());

  StagingGuard guard(staging);
  body(staging);
  // The record goes first out of the manifest: between the renames below a kill must not leave a
  // record that vouches for a folder that is not there.
  manifest.Forget(spec.name);
  manifest.Save(workspace.manifest());
  if (fs::exists(output)) Rename(output, retired);
  Rename(staging, output);
  guard.Release();
  RemoveAll(retired);

  StageRecord record;
  record.parameters = spec.parameters;
  record.inputs = spec.inputs;
  record.outputs = {spec.output};
  manifest.Record(root, spec.name, std::move(record));
  manifest.Save(workspace.manifest());
  return StageOutcome::kRan;
}

}  // namespace scanmerge::pipeline
