#include "pipeline/manifest.h"

#include <algorithm>
#include <chrono>
#include <fstream>
#include <sstream>

#include "geom/atomic_file.h"
#include "geom/error.h"

namespace scanmerge::pipeline {
namespace fs = std::filesystem;
namespace {

constexpr uint64_t kFnvOffset = 1469598103934665603ull;
constexpr uint64_t kFnvPrime = 1099511628211ull;

void Mix(uint64_t* hash, const void* data, size_t n) {
  const auto* bytes = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < n; ++i) {
    *hash ^= bytes[i];
    *hash *= kFnvPrime;
  }
}

void MixString(uint64_t* hash, const std::string& s) {
  Mix(hash, s.data(), s.size());
  Mix(hash, "\0", 1);
}

void MixFile(uint64_t* hash, const fs::path& root, const fs::path& file) {
  std::error_code ec;
  const uint64_t size = fs::file_size(file, ec);
  const auto mtime = fs::last_write_time(file, ec).time_since_epoch().count();
  MixString(hash, fs::relative(file, root, ec).generic_string());
  Mix(hash, &size, sizeof(size));
  Mix(hash, &mtime, sizeof(mtime));
}

}  // namespace

std::string FingerprintPaths(const fs::path& root, const std::vector<std::string>& paths) {
  uint64_t hash = kFnvOffset;
  for (const std::string& rel : paths) {
    const fs::path path = root / rel;
    std::error_code ec;
    MixString(&hash, rel);
    if (fs::is_regular_file(path, ec)) {
      MixFile(&hash, root, path);
    } else if (fs::is_directory(path, ec)) {
      std::vector<fs::path> files;
      for (const auto& entry : fs::recursive_directory_iterator(path, ec)) {
        if (entry.is_regular_file()) files.push_back(entry.path());
      }
      std::sort(files.begin(), files.end());
      for (const fs::path& file : files) MixFile(&hash, root, file);
    } else {
      MixString(&hash, "<missing>");
    }
  }
  std::ostringstream text;
  text << std::hex << hash;
  return text.str();
}

Manifest Manifest::Load(const fs::path& path) {
  Manifest manifest;
  std::ifstream in(path);
  if (!in) return manifest;
  nlohmann::json json;
  try {
    in >> json;
    for (const auto& [stage, record] : json.at("stages").items()) {
      StageRecord r;
      r.parameters = record.at("parameters");
      r.inputs = record.at("inputs").get<std::vector<std::string>>();
      r.outputs = record.at("outputs").get<std::vector<std::string>>();
      r.input_fingerprint = record.at("input_fingerprint").get<std::string>();
      r.output_fingerprint = record.at("output_fingerprint").get<std::string>();
      r.version = record.value("version", "");
      manifest.stages_.emplace(stage, std::move(r));
    }
  } catch (const nlohmann::json::parse_error& e) {
    throw Error(path.string(), "byte " + std::to_string(e.byte), "malformed manifest JSON");
  } catch (const nlohmann::json::exception& e) {
    throw Error(path.string(), "", std::string("not a scanmerge manifest: ") + e.what());
  }
  return manifest;
}

void Manifest::Save(const fs::path& path) const {
  nlohmann::json json;
  json["format"] = "scanmerge-manifest-1";
  json["stages"] = nlohmann::json::object();
  for (const auto& [stage, r] : stages_) {
    json["stages"][stage] = {{"parameters", r.parameters},
                             {"inputs", r.inputs},
                             {"outputs", r.outputs},
                             {"input_fingerprint", r.input_fingerprint},
                             {"output_fingerprint", r.output_fingerprint},
                             {"version", r.version}};
  }
  geom::WriteFileAtomic(path.string(), json.dump(2) + "\n");
}

const StageRecord* Manifest::Find(const std::string& stage) const {
  auto it = stages_.find(stage);
  return it == stages_.end() ? nullptr : &it->second;
}

bool Manifest::IsUpToDate(const fs::path& root, const std::string& stage,
                          const nlohmann::json& parameters,
                          const std::vector<std::string>& inputs) const {
  const StageRecord* r = Find(stage);
  return r != nullptr && r->parameters == parameters && r->inputs == inputs &&
         r->input_fingerprint == FingerprintPaths(root, inputs) &&
         r->output_fingerprint == FingerprintPaths(root, r->outputs);
}

void Manifest::Record(const fs::path& root, const std::string& stage, StageRecord record) {
  record.input_fingerprint = FingerprintPaths(root, record.inputs);
  record.output_fingerprint = FingerprintPaths(root, record.outputs);
  stages_[stage] = std::move(record);
}

}  // namespace scanmerge::pipeline
