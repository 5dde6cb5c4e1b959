// Issue 9's two promises about the whole pipeline, from the command line on a small synthetic
// world: `run` gives the same outputs at 1 and at 2 threads, and a `run` killed with SIGKILL part
// way, then run again, gives the same outputs as one that was never interrupted.
#include <filesystem>
#include <fstream>
#include <map>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "test_util.h"

namespace scanmerge {
namespace {

namespace fs = std::filesystem;

// Timings are the only thing allowed to differ between runs: every key that names one is dropped.
void DropTimings(nlohmann::json* value) {
  if (value->is_object()) {
    for (auto it = value->begin(); it != value->end();) {
      const std::string& key = it.key();
      if (key.find("second") != std::string::npos || key == "time" || key == "elapsed") {
        it = value->erase(it);
      } else {
        DropTimings(&it.value());
        ++it;
      }
    }
  } else if (value->is_array()) {
    for (nlohmann::json& item : *value) DropTimings(&item);
  }
}

// Every output file of the stages, relative to the workspace, with its comparable contents.
std::map<std::string, std::string> Outputs(const fs::path& ws) {
  std::map<std::string, std::string> files;
  for (const char* folder :
       {"mesh", "plan", "scans", "synth", "matches", "coarse", "merged", "eval", "export"}) {
    if (!fs::exists(ws / folder)) continue;
    for (const fs::directory_entry& entry : fs::recursive_directory_iterator(ws / folder)) {
      if (!entry.is_regular_file()) continue;
      const std::string rel = fs::relative(entry.path(), ws).string();
      const std::string ext = entry.path().extension().string();
      // The HTML report and the eval's markdown quote the stage summaries, timings included.
      if (ext == ".html" || ext == ".md") continue;
      std::string contents = testing::ReadBytes(entry.path().string());
      if (ext == ".json") {
        nlohmann::json json = nlohmann::json::parse(contents);
        DropTimings(&json);
        contents = json.dump();
      }
      files[rel] = std::move(contents);
    }
  }
  return files;
}

void ExpectSameOutputs(const fs::path& a, const fs::path& b) {
  const auto files_a = Outputs(a);
  const auto files_b = Outputs(b);
  ASSERT_GT(files_a.size(), 50u) << "too few outputs: did the run finish?";
  for (const auto& [name, contents] : files_a) {
    const auto it = files_b.find(name);
    if (it == files_b.end()) {
      ADD_FAILURE() << name << " only in " << a;
      continue;
    }
    EXPECT_TRUE(it->second == contents) << name << " differs between " << a << " and " << b;
  }
  for (const auto& [name, contents] : files_b) {
    EXPECT_TRUE(files_a.count(name)) << name << " only in " << b;
  }
}

class PipelineRunSlow : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    base_ = fs::path(SCANMERGE_BINARY_DIR) / "test_tmp" / "PipelineRunSlow";
    fs::remove_all(base_);
    fs::create_directories(base_);
    int code = 0;
    const std::string out =
        testing::RunScanmerge("sim --scale tiny --out " + (base_ / "world").string(), &code);
    ASSERT_EQ(code, 0) << out;
  }
  static void TearDownTestSuite() {
    if (!::testing::Test::HasFailure()) fs::remove_all(base_);
  }
  // A fresh copy of the simulated world.
  static fs::path Copy(const std::string& name) {
    const fs::path to = base_ / name;
    fs::remove_all(to);
    fs::copy(base_ / "world", to, fs::copy_options::recursive);
    return to;
  }
  static void Run(const fs::path& ws, int threads) {
    int code = 0;
    const std::string out = testing::RunScanmerge(
        "--threads " + std::to_string(threads) + " run --workspace " + ws.string(), &code);
    ASSERT_EQ(code, 0) << out;
  }
  static fs::path base_;
};

fs::path PipelineRunSlow::base_;

TEST_F(PipelineRunSlow, SameOutputsAtOneAndTwoThreads) {
  const fs::path one = Copy("one");
  const fs::path two = Copy("two");
  Run(one, 1);
  Run(two, 2);
  ExpectSameOutputs(one, two);
}

TEST_F(PipelineRunSlow, KilledRunResumesToTheSameOutputs) {
  const fs::path whole = Copy("whole");
  Run(whole, 2);
  // Kills at several points, each a rerun of what the previous kill left, then lets it finish.
  const fs::path killed = Copy("killed");
  for (int seconds : {3, 6, 12}) {
    int code = 0;
    testing::RunCommand("timeout -s KILL " + std::to_string(seconds) + " " + SCANMERGE_EXE +
                            " --threads 2 run --workspace " + killed.string(),
                        &code);
  }
  Run(killed, 2);
  EXPECT_FALSE(fs::exists(killed / ".staging" / "synth"));
  ExpectSameOutputs(whole, killed);
  // Once finished, a rerun finds every stage up to date.
  int code = 0;
  const std::string out =
      testing::RunScanmerge("--threads 2 run --workspace " + killed.string(), &code);
  ASSERT_EQ(code, 0) << out;
  EXPECT_EQ(out.find(" ran\n"), std::string::npos) << out;
}

}  // namespace
}  // namespace scanmerge
