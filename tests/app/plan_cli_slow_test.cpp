// The planning chain of the synthetic world from the command line: sim (tiny, 4 stations), mesh,
// plan (with the baseline table, as truth/ exists), then scan without --stations, which scans at
// the planned stations.
#include <filesystem>
#include <fstream>
#include <set>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "test_util.h"

namespace scanmerge {
namespace {

namespace fs = std::filesystem;

nlohmann::json ReadJson(const fs::path& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

TEST(PlanCliSlow, SimMeshPlanScan) {
  testing::ScopedTempDir dir;
  const std::string ws = dir.File("ws");
  int code = 0;
  std::string out = testing::RunScanmerge("sim --scale tiny --max-stations 4 --out " + ws, &code);
  ASSERT_EQ(code, 0) << out;
  out = testing::RunScanmerge("mesh --workspace " + ws, &code);
  ASSERT_EQ(code, 0) << out;
  EXPECT_NE(out.find("mesh (visibility)"), std::string::npos) << out;
  out = testing::RunScanmerge("plan --workspace " + ws, &code);
  ASSERT_EQ(code, 0) << out;
  EXPECT_NE(out.find("of 4 potential stations selected"), std::string::npos) << out;
  EXPECT_NE(out.find("max-coverage"), std::string::npos) << out;  // the baseline table

  const nlohmann::json plan = ReadJson(fs::path(ws) / "plan" / "stations.json");
  const nlohmann::json baselines = ReadJson(fs::path(ws) / "plan" / "baselines.json");
  ASSERT_FALSE(plan["selected"].empty());
  const std::vector<int> planned = baselines["rows"][0]["world_stations"];
  EXPECT_EQ(planned.size(), plan["selected"].size());
  // The potential stations are the world's 4 ground stations, indoor where the world says.
  const nlohmann::json potential = ReadJson(fs::path(ws) / "plan" / "potential.json");
  EXPECT_EQ(potential["stations"].size(), 4u);

  out = testing::RunScanmerge("scan --step 1.5 --workspace " + ws, &code);
  ASSERT_EQ(code, 0) << out;
  const nlohmann::json scans = ReadJson(fs::path(ws) / "truth" / "scans.json");
  std::set<int> scanned;
  for (const auto& [name, scan] : scans.items()) scanned.insert(scan["station"].get<int>());
  EXPECT_EQ(scanned, std::set<int>(planned.begin(), planned.end()));
}

}  // namespace
}  // namespace scanmerge
