// Running a stage the crash-safe way. A stage writes its whole output folder into
// `.staging/<folder>` first; only when it returns is the folder swapped in (renames) and the
// manifest record written. A stage killed half-way leaves the previous output as it was (or none)
// and no record, so the next run simply does it again, and no reader ever sees half a folder.
#pragma once

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "pipeline/workspace.h"

namespace scanmerge::pipeline {

struct StageSpec {
  std::string name;                 // "synth"
  nlohmann::json parameters;        // everything that changes the output
  std::vector<std::string> inputs;  // paths relative to the workspace root, files or folders
  std::string output;               // the stage's folder, relative to the root: "synth"
};

enum class StageOutcome { kRan, kSkipped };

// Runs body(staging_folder) unless the manifest says the stage ran with these parameters and
// inputs and its output is as it left it (then kSkipped, unless `force`). The staging folder is
// empty and created when body starts. Exceptions from body propagate; the staging folder is
// removed and the old output and manifest stay as they were.
StageOutcome RunStage(const Workspace& workspace, const StageSpec& spec, bool force,
                      const std::function<void(const std::filesystem::path& staging)>& body);

}  // namespace scanmerge::pipeline
