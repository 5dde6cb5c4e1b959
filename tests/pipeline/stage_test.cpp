#include "pipeline/stage.h"

#include <fstream>
#include <stdexcept>

#include <gtest/gtest.h>

#include "tests/test_util.h"

namespace scanmerge::pipeline {
namespace {

namespace fs = std::filesystem;
using testing::ReadBytes;
using testing::ScopedTempDir;
using testing::WriteText;

StageSpec Spec(int parameter) { return {"copy", {{"p", parameter}}, {"input.txt"}, "out"}; }

TEST(RunStage, RunsThenSkipsUntilInputsOrParametersChange) {
  ScopedTempDir dir;
  const Workspace ws(dir.path());
  WriteText(dir.File("input.txt"), "one");
  int runs = 0;
  auto body = [&](const fs::path& staging) {
    ++runs;
    EXPECT_TRUE(fs::is_empty(staging));
    WriteText((staging / "a.txt").string(), ReadBytes(dir.File("input.txt")));
  };
  EXPECT_EQ(RunStage(ws, Spec(1), false, body), StageOutcome::kRan);
  EXPECT_EQ(ReadBytes(dir.File("out/a.txt")), "one");
  EXPECT_EQ(RunStage(ws, Spec(1), false, body), StageOutcome::kSkipped);
  EXPECT_EQ(RunStage(ws, Spec(2), false, body), StageOutcome::kRan);
  EXPECT_EQ(RunStage(ws, Spec(2), true, body), StageOutcome::kRan);
  EXPECT_EQ(runs, 3);

  WriteText(dir.File("input.txt"), "three");  // another size: another fingerprint
  EXPECT_EQ(RunStage(ws, Spec(2), false, body), StageOutcome::kRan);
  EXPECT_EQ(ReadBytes(dir.File("out/a.txt")), "three");

  WriteText(dir.File("out/a.txt"), "tampered");  // an output changed by hand is redone
  EXPECT_EQ(RunStage(ws, Spec(2), false, body), StageOutcome::kRan);
  EXPECT_EQ(ReadBytes(dir.File("out/a.txt")), "three");
}

TEST(RunStage, AFailedStageLeavesTheOldOutputAndNoStaging) {
  ScopedTempDir dir;
  const Workspace ws(dir.path());
  WriteText(dir.File("input.txt"), "one");
  RunStage(ws, Spec(1), false,
           [&](const fs::path& staging) { WriteText((staging / "a.txt").string(), "old"); });
  EXPECT_THROW(RunStage(ws, Spec(2), false,
                        [&](const fs::path& staging) {
                          WriteText((staging / "a.txt").string(), "half");
                          throw std::runtime_error("killed");
                        }),
               std::runtime_error);
  EXPECT_EQ(ReadBytes(dir.File("out/a.txt")), "old");
  EXPECT_FALSE(fs::exists(dir.path() / ".staging" / "out"));
  // The old record still describes the old output: asking for it again skips.
  int runs = 0;
  EXPECT_EQ(RunStage(ws, Spec(1), false, [&](const fs::path&) { ++runs; }), StageOutcome::kSkipped);
  EXPECT_EQ(runs, 0);
}

TEST(RunStage, LeftoversOfAKilledRunAreCleared) {
  ScopedTempDir dir;
  const Workspace ws(dir.path());
  WriteText(dir.File("input.txt"), "one");
  fs::create_directories(dir.path() / ".staging" / "out");
  WriteText((dir.path() / ".staging" / "out" / "stale.txt").string(), "x");
  RunStage(ws, Spec(1), false,
           [&](const fs::path& staging) { EXPECT_TRUE(fs::is_empty(staging)); });
  EXPECT_TRUE(fs::is_directory(dir.path() / "out"));
  EXPECT_FALSE(fs::exists(dir.path() / "out" / "stale.txt"));
}

}  // namespace
}  // namespace scanmerge::pipeline
