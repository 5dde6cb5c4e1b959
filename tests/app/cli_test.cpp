// The command line as a user meets it: exit codes, one-line errors, `info` on every format.
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "test_util.h"

namespace scanmerge {
namespace {

struct Result {
  int exit_code;
  std::string output;  // stdout and stderr together
};

Result RunCli(const std::string& args) {
  Result result;
  result.output = testing::RunCommand(std::string(SCANMERGE_EXE) + " " + args, &result.exit_code);
  return result;
}

TEST(Cli, VersionAndHelp) {
  EXPECT_EQ(RunCli("--version").exit_code, 0);
  const Result help = RunCli("--help");
  EXPECT_EQ(help.exit_code, 0);
  for (const char* stage : {"sim", "mesh", "plan", "synth", "match", "register", "merge", "eval",
                            "export", "run", "demo", "info"}) {
    EXPECT_NE(help.output.find(stage), std::string::npos) << stage;
  }
}

TEST(Cli, UnknownOptionsAndMissingSubcommandExitTwo) {
  EXPECT_EQ(RunCli("").exit_code, 2);
  EXPECT_EQ(RunCli("--no-such-flag").exit_code, 2);
}

TEST(Cli, InfoOnEachFormat) {
  const Result colmap = RunCli("info " + (testing::AssetsDir() / "colmap_tiny").string());
  EXPECT_EQ(colmap.exit_code, 0) << colmap.output;
  EXPECT_NE(colmap.output.find("images: 4"), std::string::npos) << colmap.output;

  testing::ScopedTempDir dir;
  const std::string ply = dir.File("two.ply");
  testing::WriteText(ply,
                     "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
                     "property float z\nend_header\n0 0 0\n1 2 3\n");
  const Result points = RunCli("info " + ply);
  EXPECT_EQ(points.exit_code, 0) << points.output;
  EXPECT_NE(points.output.find("element vertex x 2"), std::string::npos) << points.output;
  EXPECT_NE(points.output.find("[1.000, 2.000, 3.000]"), std::string::npos) << points.output;

  const std::string ptx = dir.File("one.ptx");
  testing::WriteText(ptx,
                     "1\n2\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n"
                     "1 2 3 0.5\n0 0 0 0.5\n");
  const Result scan = RunCli("info " + ptx);
  EXPECT_EQ(scan.exit_code, 0) << scan.output;
  EXPECT_NE(scan.output.find("1 columns x 2 rows, 1 points kept"), std::string::npos)
      << scan.output;

  const std::string obj = dir.File("tri.obj");
  testing::WriteText(obj, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  const Result mesh = RunCli("info " + obj);
  EXPECT_EQ(mesh.exit_code, 0) << mesh.output;
  EXPECT_NE(mesh.output.find("triangles: 1, area 0.500"), std::string::npos) << mesh.output;
}

TEST(Cli, BadInputIsOneLineAndExitTwo) {
  const std::string bad = (testing::AssetsDir() / "bad/ply/absurd_list_count.ply").string();
  const Result r = RunCli("info " + bad + " --log-level off");
  EXPECT_EQ(r.exit_code, 2);
  const size_t error = r.output.find("scanmerge: error: " + bad + ": byte ");
  ASSERT_NE(error, std::string::npos) << r.output;
  EXPECT_EQ(r.output.find('\n', error), r.output.size() - 1) << "the error is one line at the end";

  EXPECT_EQ(RunCli("info /no/such/file.ply").exit_code, 2);
  EXPECT_EQ(RunCli("info " + (testing::AssetsDir() / "scenes").string() + "/nothing.xyz").exit_code,
            2);
}

TEST(Cli, EveryStageOnAMissingWorkspaceIsOneLineAndExitTwo) {
  const std::string missing = "/nonexistent/scanmerge-workspace";
  for (const char* stage :
       {"mesh", "plan", "synth", "match", "register", "merge", "eval", "export", "run"}) {
    const Result r = RunCli(std::string(stage) + " --workspace " + missing);
    EXPECT_EQ(r.exit_code, 2) << stage << ": " << r.output;
    const size_t error = r.output.find("scanmerge: error: " + missing);
    ASSERT_NE(error, std::string::npos) << stage << ": " << r.output;
    EXPECT_EQ(r.output.find('\n', error), r.output.size() - 1) << stage << ": " << r.output;
    EXPECT_FALSE(std::filesystem::exists(missing)) << stage << " created the workspace";
  }
}

TEST(Cli, RunAndDemoRejectABadTcBeforeAnyStage) {
  testing::ScopedTempDir dir;
  for (const std::string command : {"run --tc 2", "demo --tc 0"}) {
    const std::string ws = dir.File("ws");
    const Result r = RunCli(command + " --workspace " + ws);
    EXPECT_EQ(r.exit_code, 2) << command << ": " << r.output;
    EXPECT_EQ(r.output,
              "scanmerge: error: --tc: ScanPlannerOptions: coverage_threshold (t_c) "
              "must be in (0, 1]\n")
        << command;
    EXPECT_FALSE(std::filesystem::exists(ws)) << command << " created the workspace";
  }
  const Result help = RunCli("run --help");
  EXPECT_NE(help.output.find("--tc FLOAT=0.125"), std::string::npos) << help.output;
}

TEST(Cli, EvalRejectsBadDistancesBeforeReadingTheWorkspace) {
  testing::ScopedTempDir dir;
  const std::string ws = dir.File("ws");
  for (const std::string option : {"--tau -1", "--reference-radius nan", "--near-scan-radius 0",
                                   "--near-scan-cell 0", "--near-scan-cell inf"}) {
    const Result r = RunCli("eval " + option + " --workspace " + ws);
    EXPECT_EQ(r.exit_code, 2) << option << ": " << r.output;
    const std::string flag = option.substr(0, option.find(' '));
    EXPECT_EQ(r.output.rfind("scanmerge: error: " + flag + ": expected a number", 0), 0u)
        << option << ": " << r.output;
    EXPECT_FALSE(std::filesystem::exists(ws)) << option;
  }
}

}  // namespace
}  // namespace scanmerge
