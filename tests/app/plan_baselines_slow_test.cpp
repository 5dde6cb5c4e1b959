// Issue 4's acceptance on the `small` world (the demo's, default seed): at t_c = 1/16, 1/8 and
// 1/4 the planned stations cover more hard faces (low texture or complex) per scan than random and
// uniform (farthest-point) picks of as many stations, and more of the photo-poor surface, where
// the images failed. The whole simulation runs (about 3.5 minutes on 2 cores), then mesh and plan.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "test_util.h"

namespace scanmerge {
namespace {

namespace fs = std::filesystem;

TEST(PlanBaselinesSlow, PlannerBeatsRandomAndUniformOnTheSmallWorld) {
  testing::ScopedTempDir dir;
  const std::string ws = dir.File("ws");
  int code = 0;
  std::string out = testing::RunScanmerge("sim --scale small --out " + ws, &code);
  ASSERT_EQ(code, 0) << out;
  out = testing::RunScanmerge("mesh --workspace " + ws, &code);
  ASSERT_EQ(code, 0) << out;
  for (const char* tc : {"0.0625", "0.125", "0.25"}) {
    SCOPED_TRACE(tc);
    out =
        testing::RunScanmerge(std::string("plan --force --tc ") + tc + " --workspace " + ws, &code);
    ASSERT_EQ(code, 0) << out;
    std::printf("t_c = %s\n%s", tc, out.substr(out.find("coverage of the true mesh")).c_str());
    std::ifstream in(fs::path(ws) / "plan" / "baselines.json");
    const nlohmann::json rows = nlohmann::json::parse(in)["rows"];
    ASSERT_EQ(rows.size(), 4u);
    const nlohmann::json& planned = rows[0];
    ASSERT_EQ(planned["method"], "planned");
    for (int k : {1, 2}) {
      const nlohmann::json& other = rows[k];
      SCOPED_TRACE(other["method"].get<std::string>());
      ASSERT_EQ(other["scans"], planned["scans"]);
      EXPECT_GT(planned["hard_share"].get<double>(), other["hard_share"].get<double>());
      EXPECT_GT(planned["photo_poor_area_share"].get<double>(),
                other["photo_poor_area_share"].get<double>());
    }
  }
}

}  // namespace
}  // namespace scanmerge
