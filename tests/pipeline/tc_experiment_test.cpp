#include "pipeline/tc_experiment.h"

#include <filesystem>

#include <gtest/gtest.h>

#include "pipeline/json_io.h"
#include "pipeline/workspace.h"
#include "test_util.h"

namespace scanmerge::pipeline {
namespace {

namespace fs = std::filesystem;
using testing::ReadBytes;
using testing::WriteText;

// A main workspace with inputs, stage outputs and a manifest.
Workspace MainWorkspace(const fs::path& root) {
  const Workspace ws(root);
  for (const fs::path& folder : {ws.images(), ws.sparse(), ws.truth(), ws.scans(), ws.plan(),
                                 ws.synth() / "scan_0001", ws.merged()}) {
    fs::create_directories(folder);
  }
  WriteText((ws.images() / "g0001.png").string(), "png");
  WriteText((ws.sparse() / "images.bin").string(), "bin");
  WriteText((ws.truth() / "scans.json").string(), "{\"scan_0001\": {}}\n");
  WriteText((ws.scans() / "scan_0001.ply").string(), "ply");
  WriteText((ws.plan() / "stations.json").string(), "{}");
  WriteText((ws.synth() / "scan_0001" / "face.png").string(), "png");
  WriteText((ws.merged() / "scans.json").string(), "{}");
  WriteText(ws.manifest().string(), "{}");
  return ws;
}

TEST(TcExperiment, LinksTheInputsAndNotTheStagesOutputs) {
  testing::ScopedTempDir dir;
  const Workspace ws = MainWorkspace(dir.path() / "ws");
  const Workspace experiment = PrepareTcExperiment(ws, 0.25);
  EXPECT_EQ(experiment.root(), ws.root() / "experiments" / "tc_0.25");
  EXPECT_EQ(TcExperimentRoot(ws, 1.0 / 16), ws.root() / "experiments" / "tc_0.0625");
  for (const fs::path& rel :
       {fs::path("images/g0001.png"), fs::path("sparse/images.bin"), fs::path("truth/scans.json"),
        fs::path("scans/scan_0001.ply"), fs::path("manifest.json")}) {
    ASSERT_TRUE(fs::exists(experiment.root() / rel)) << rel;
    EXPECT_TRUE(fs::equivalent(experiment.root() / rel, ws.root() / rel)) << rel;
    EXPECT_EQ(fs::hard_link_count(ws.root() / rel), 2u) << rel;
  }
  // The plan and every stage's output are the experiment's own to make; mesh/ is absent here.
  for (const fs::path& folder :
       {experiment.plan(), experiment.synth(), experiment.merged(), experiment.mesh()}) {
    EXPECT_FALSE(fs::exists(folder)) << folder;
  }
  EXPECT_FALSE(fs::exists(experiment.root().parent_path() / "tc_0.25.staging"));
}

TEST(TcExperiment, WritesThereLeaveTheMainWorkspaceAsItWas) {
  testing::ScopedTempDir dir;
  const Workspace ws = MainWorkspace(dir.path() / "ws");
  const Workspace experiment = PrepareTcExperiment(ws, 0.25);
  // The simulator records a new scan's truth as a whole new file (an atomic write).
  WriteJsonFile(experiment.truth() / "scans.json", {{"scan_0001", {}}, {"scan_0002", {}}});
  WriteText((experiment.scans() / "scan_0002.ply").string(), "ply");
  EXPECT_EQ(ReadBytes((ws.truth() / "scans.json").string()), "{\"scan_0001\": {}}\n");
  EXPECT_FALSE(fs::exists(ws.scans() / "scan_0002.ply"));
  EXPECT_EQ(fs::hard_link_count(ws.truth() / "scans.json"), 1u);
}

TEST(TcExperiment, AnExistingExperimentIsKept) {
  testing::ScopedTempDir dir;
  const Workspace ws = MainWorkspace(dir.path() / "ws");
  const Workspace experiment = PrepareTcExperiment(ws, 0.25);
  WriteText((experiment.scans() / "scan_0002.ply").string(), "ply");
  WriteText((ws.images() / "g0002.png").string(), "png");
  PrepareTcExperiment(ws, 0.25);
  EXPECT_TRUE(fs::exists(experiment.scans() / "scan_0002.ply"));
  EXPECT_FALSE(fs::exists(experiment.images() / "g0002.png"));
}

}  // namespace
}  // namespace scanmerge::pipeline
