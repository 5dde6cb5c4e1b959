// The workspace manifest: for each stage, the parameters it ran with and a fingerprint of its
// inputs and outputs. `scanmerge run` skips a stage whose record still matches; a stage's record is
// written only after all its outputs are in place, so a stage killed half-way is simply run again.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace scanmerge::pipeline {

struct StageRecord {
  nlohmann::json parameters;
  // Paths relative to the workspace root (files or folders, walked recursively).
  std::vector<std::string> inputs;
  std::vector<std::string> outputs;
  std::string input_fingerprint;
  std::string output_fingerprint;
  std::string version;  // scanmerge version that wrote it
};

// FNV-1a over the sorted relative paths, sizes and modification times of every regular file under
// the given paths (a missing path counts as missing). Content hashing would read scans of many GB
// on every `run`; size + mtime is what make and ninja trust too.
std::string FingerprintPaths(const std::filesystem::path& root,
                             const std::vector<std::string>& paths);

class Manifest {
 public:
  // An absent file is an empty manifest; a malformed one is a scanmerge::Error naming it.
  static Manifest Load(const std::filesystem::path& path);
  void Save(const std::filesystem::path& path) const;  // atomic

  const StageRecord* Find(const std::string& stage) const;
  // True when the stage ran with these parameters, its inputs have the recorded fingerprint and its
  // outputs are as it left them.
  bool IsUpToDate(const std::filesystem::path& root, const std::string& stage,
                  const nlohmann::json& parameters, const std::vector<std::string>& inputs) const;
  // Fingerprints inputs and outputs now and stores the record.
  void Record(const std::filesystem::path& root, const std::string& stage, StageRecord record);
  void Forget(const std::string& stage) { stages_.erase(stage); }

 private:
  std::map<std::string, StageRecord> stages_;
};

}  // namespace scanmerge::pipeline
