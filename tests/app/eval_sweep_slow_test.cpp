// The eval report of `demo` on the tiny synthetic world, checked against itself and the
// merge stage: the ω sweep gets the cost ratios it asks for (r_c = C_S(ω) / C_R = 10^lg, ω in
// proportion), its lg(r_c) = 0 entry is the merge stage's own solve (the same ω, the same RMS),
// the adaptive ω's ranks count the entries that beat it, and the baselines are measured on the
// same reference pairs, and Table reconstruction's t_c = 1/4 comes from the demo's experiment
// workspace. None of the figures is asserted: they are the experiment's outcome.
#include <cmath>
#include <filesystem>
#include <string>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "geom/json.h"
#include "test_util.h"

namespace scanmerge {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

class EvalSweepSlow : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    ws_ = fs::path(SCANMERGE_BINARY_DIR) / "test_tmp" / "EvalSweepSlow";
    fs::remove_all(ws_);
    int code = 0;
    const std::string out =
        testing::RunScanmerge("--threads 2 demo --scale tiny --workspace " + ws_.string(), &code);
    ASSERT_EQ(code, 0) << out;
  }
  static void TearDownTestSuite() {
    if (!::testing::Test::HasFailure()) fs::remove_all(ws_);
  }
  static json Read(const std::string& rel) { return geom::ReadJsonFile(ws_ / rel); }
  static fs::path ws_;
};

fs::path EvalSweepSlow::ws_;

TEST_F(EvalSweepSlow, SweepAsksAndGetsTheCostRatios) {
  const json report = Read("eval/report.json");
  const json merge = Read("merged/report.json");
  ASSERT_TRUE(report.contains("omega_sweep"));
  const json& entries = report["omega_sweep"]["entries"];
  ASSERT_EQ(entries.size(), 7u);
  ASSERT_TRUE(merge["omega_automatic"].get<bool>());
  const double omega0 = merge["omega"].get<double>();
  ASSERT_GT(omega0, 0.0);
  for (size_t k = 0; k < entries.size(); ++k) {
    const json& e = entries[k];
    const int lg = e["lg_rc"].get<int>();
    EXPECT_EQ(lg, static_cast<int>(k) - 3);
    const double asked = std::pow(10.0, lg);
    EXPECT_NEAR(e["initial_cost_ratio"].get<double>(), asked, 1e-9 * asked) << "lg " << lg;
    // r_c is proportional to ω (the paper's note under Table omega).
    EXPECT_NEAR(e["omega"].get<double>(), asked * omega0, 1e-9 * asked * omega0) << "lg " << lg;
    EXPECT_TRUE(std::isfinite(e["rms"].get<double>()) && e["rms"].get<double>() > 0.0);
    EXPECT_GT(e["iterations"].get<int>(), 0);
  }
}

TEST_F(EvalSweepSlow, AdaptiveEntryIsTheMergeStagesSolveAndItsRanksCount) {
  const json report = Read("eval/report.json");
  const json& sweep = report["omega_sweep"];
  const json& entries = sweep["entries"];
  ASSERT_EQ(entries.size(), 7u);
  const json& zero = entries[3];
  ASSERT_EQ(zero["lg_rc"].get<int>(), 0);
  // The sweep's lg(r_c) = 0 solve is the merge stage's: the same problem, the same answer.
  const json& fine = report["merging"]["fine"];
  EXPECT_NEAR(zero["rms"].get<double>(), fine["rms"].get<double>(), 1e-9);
  ASSERT_TRUE(zero.contains("near_scan"));
  EXPECT_NEAR(zero["near_scan"]["median"].get<double>(), fine["near_scan"]["median"].get<double>(),
              1e-9);

  const json& adaptive = sweep["adaptive"];
  EXPECT_EQ(adaptive["omega"].get<double>(), zero["omega"].get<double>());
  EXPECT_EQ(adaptive["rms"].get<double>(), zero["rms"].get<double>());
  int rank = 1, near_scan_rank = 1;
  for (const json& e : entries) {
    rank += e["rms"].get<double>() < zero["rms"].get<double>();
    near_scan_rank +=
        e["near_scan"]["median"].get<double>() < zero["near_scan"]["median"].get<double>();
  }
  EXPECT_EQ(adaptive["rank"].get<int>(), rank);
  EXPECT_EQ(adaptive["within_best_two"].get<bool>(), rank <= 2);
  EXPECT_EQ(adaptive["near_scan_rank"].get<int>(), near_scan_rank);

  // Each entry's ratio to the adaptive one, with an interval around it; the adaptive's own is 1.
  for (const json& e : entries) {
    SCOPED_TRACE(e["lg_rc"].get<int>());
    const json& r = e["rms_over_adaptive"];
    ASSERT_EQ(r.size(), 3u);
    EXPECT_NEAR(r[0].get<double>(), e["rms"].get<double>() / zero["rms"].get<double>(), 1e-9);
    EXPECT_LE(r[1].get<double>(), r[0].get<double>());
    EXPECT_GE(r[2].get<double>(), r[0].get<double>());
    const json& n = e["near_scan_over_adaptive"];
    ASSERT_EQ(n.size(), 3u);
    EXPECT_NEAR(n[0].get<double>(),
                e["near_scan"]["median"].get<double>() / zero["near_scan"]["median"].get<double>(),
                1e-9);
    EXPECT_LE(n[1].get<double>(), n[0].get<double>());
    EXPECT_GE(n[2].get<double>(), n[0].get<double>());
  }
  EXPECT_EQ(zero["rms_over_adaptive"], json::array({1.0, 1.0, 1.0}));

  // report.md prints the same rank and the ratios under the sweep's table.
  const std::string md = testing::ReadBytes((ws_ / "eval" / "report.md").string());
  EXPECT_NE(md.find("| lg(r_c) | -3 | -2 | -1 | 0 | 1 | 2 | 3 |"), std::string::npos) << md;
  EXPECT_NE(md.find(fmt::format("rank {} of 7", rank)), std::string::npos) << md;
  EXPECT_NE(md.find("| RMS / adaptive | "), std::string::npos) << md;
  EXPECT_NE(md.find("| near scans / adaptive | "), std::string::npos) << md;
}

TEST_F(EvalSweepSlow, BaselinesAreMeasuredOnTheSamePairs) {
  const json report = Read("eval/report.json");
  const json& merging = report["merging"];
  const int pairs =
      merging["coarse"]["num_outdoor"].get<int>() + merging["coarse"]["num_indoor"].get<int>();
  ASSERT_GT(pairs, 0);
  for (const char* method :
       {"coarse", "coarse_refined", "fine", "similarity_icp", "point_to_plane_icp"}) {
    ASSERT_TRUE(merging.contains(method)) << method;
    const json& m = merging[method];
    EXPECT_EQ(m["num_outdoor"].get<int>() + m["num_indoor"].get<int>(), pairs) << method;
    EXPECT_EQ(m["pairs"].size(), static_cast<size_t>(pairs)) << method;
    EXPECT_TRUE(std::isfinite(m["rms"].get<double>()) && m["rms"].get<double>() > 0.0) << method;
    // The pairs are the coarse result's, in its order.
    for (size_t i = 0; i < m["pairs"].size(); ++i) {
      EXPECT_EQ(m["pairs"][i]["point3D_id"], merging["coarse"]["pairs"][i]["point3D_id"]) << method;
    }
  }
  EXPECT_NEAR(report["fine_over_coarse"].get<double>(),
              merging["fine"]["rms"].get<double>() / merging["coarse"]["rms"].get<double>(), 1e-12);
  EXPECT_NEAR(report["fine_over_coarse_refined"].get<double>(),
              merging["fine"]["rms"].get<double>() / merging["coarse_refined"]["rms"].get<double>(),
              1e-12);
}

TEST_F(EvalSweepSlow, LargerTcIsPlannedScannedAndMergedInItsExperiment) {
  // The demo plans at t_c = 1/8; the 1/4 plan's extra scans are taken in experiments/tc_0.25 only.
  const json report = Read("eval/report.json");
  const json& planning = report["planning"];
  ASSERT_EQ(planning.size(), 3u);
  const json& quarter = planning[2];
  ASSERT_EQ(quarter["label"], "1/4");
  EXPECT_TRUE(quarter["measured"].get<bool>()) << quarter["note"];
  EXPECT_NE(quarter["note"].get<std::string>().find("merged by themselves in experiments/tc_0.25"),
            std::string::npos)
      << quarter["note"];
  const json experiment = Read("experiments/tc_0.25/merged/scans.json");
  const json main = Read("merged/scans.json");
  const json main_truth = Read("truth/scans.json");
  const json experiment_truth = Read("experiments/tc_0.25/truth/scans.json");
  EXPECT_GT(experiment_truth.size(), main_truth.size());
  for (const json& scan : quarter["scans"]) {
    bool merged_there = false;
    for (const json& s : experiment["scans"]) merged_there |= s["name"] == scan;
    EXPECT_TRUE(merged_there) << scan;
    EXPECT_TRUE(experiment_truth.contains(scan.get<std::string>())) << scan;
  }
  // A scan only the experiment took is in neither the main merge nor the main truth.
  int only_there = 0;
  for (const auto& [name, value] : experiment_truth.items()) {
    if (main_truth.contains(name)) continue;
    ++only_there;
    for (const json& s : main["scans"]) EXPECT_NE(s["name"], name);
    EXPECT_FALSE(fs::exists(ws_ / "scans" / (name + ".ply"))) << name;
  }
  EXPECT_GT(only_there, 0);
  const json& methods = report["completeness"]["methods"];
  bool found = false;
  for (const json& m : methods) {
    if (m["key"] != "ours_tc_1/4") continue;
    found = true;
    EXPECT_TRUE(m["measured"].get<bool>());
    EXPECT_GT(m["all"]["num_reconstruction"].get<int>(), 0);
  }
  EXPECT_TRUE(found);
}

}  // namespace
}  // namespace scanmerge
