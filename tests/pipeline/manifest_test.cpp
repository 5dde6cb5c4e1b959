#include "pipeline/manifest.h"

#include <thread>

#include <gtest/gtest.h>

#include "geom/error.h"
#include "pipeline/workspace.h"
#include "test_util.h"

namespace scanmerge::pipeline {
namespace {

namespace fs = std::filesystem;

TEST(Manifest, UpToDateUntilInputsParametersOrOutputsChange) {
  testing::ScopedTempDir dir;
  const Workspace ws(dir.path());
  fs::create_directories(ws.sparse());
  testing::WriteText((ws.sparse() / "cameras.txt").string(), "a");
  fs::create_directories(ws.plan());
  testing::WriteText((ws.plan() / "stations.json").string(), "{}");

  Manifest manifest;
  const nlohmann::json params = {{"tc", 0.125}};
  const std::vector<std::string> inputs = {"sparse"};
  EXPECT_FALSE(manifest.IsUpToDate(ws.root(), "plan", params, inputs));
  manifest.Record(ws.root(), "plan", {params, inputs, {"plan"}, "", "", "test"});
  EXPECT_TRUE(manifest.IsUpToDate(ws.root(), "plan", params, inputs));
  EXPECT_FALSE(manifest.IsUpToDate(ws.root(), "plan", {{"tc", 0.25}}, inputs));

  // Save and load keep the record.
  manifest.Save(ws.manifest());
  const Manifest loaded = Manifest::Load(ws.manifest());
  EXPECT_TRUE(loaded.IsUpToDate(ws.root(), "plan", params, inputs));

  // A changed input (size differs) invalidates the stage.
  testing::WriteText((ws.sparse() / "cameras.txt").string(), "ab");
  EXPECT_FALSE(loaded.IsUpToDate(ws.root(), "plan", params, inputs));
  manifest.Record(ws.root(), "plan", {params, inputs, {"plan"}, "", "", "test"});
  EXPECT_TRUE(manifest.IsUpToDate(ws.root(), "plan", params, inputs));

  // A deleted output invalidates it too.
  fs::remove(ws.plan() / "stations.json");
  EXPECT_FALSE(manifest.IsUpToDate(ws.root(), "plan", params, inputs));
}

TEST(Manifest, AbsentIsEmptyMalformedIsAnError) {
  testing::ScopedTempDir dir;
  EXPECT_EQ(Manifest::Load(dir.path() / "none.json").Find("plan"), nullptr);
  const std::string bad = dir.File("manifest.json");
  testing::WriteText(bad, "{\"stages\": {\"plan\": ");
  try {
    Manifest::Load(bad);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(bad + ": byte "), std::string::npos) << e.what();
  }
  testing::WriteText(bad, "{\"stages\": {\"plan\": {\"parameters\": 1}}}");
  EXPECT_THROW(Manifest::Load(bad), Error);
}

TEST(Fingerprint, MissingAndPresentDiffer) {
  testing::ScopedTempDir dir;
  const std::string before = FingerprintPaths(dir.path(), {"x"});
  testing::WriteText(dir.File("x"), "1");
  EXPECT_NE(before, FingerprintPaths(dir.path(), {"x"}));
  EXPECT_EQ(FingerprintPaths(dir.path(), {"x"}), FingerprintPaths(dir.path(), {"x"}));
}

}  // namespace
}  // namespace scanmerge::pipeline
