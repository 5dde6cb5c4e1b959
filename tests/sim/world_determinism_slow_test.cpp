// Same seed, same bytes: two runs of the simulator write identical files.
#include <filesystem>

#include <gtest/gtest.h>

#include "geom/colmap_io.h"
#include "sim/world.h"
#include "test_util.h"

namespace scanmerge::sim {
namespace {

namespace fs = std::filesystem;

TEST(WorldDeterminism, SameSeedSameBytes) {
  testing::ScopedTempDir dir;
  WorldOptions options;
  options.scale = "tiny";
  options.assets_dir = testing::AssetsDir();
  options.max_stations = 2;
  SimulateWorkspace(options, dir.path() / "a");
  SimulateWorkspace(options, dir.path() / "b");
  size_t compared = 0;
  for (const auto& entry : fs::recursive_directory_iterator(dir.path() / "a")) {
    if (!entry.is_regular_file()) continue;
    const fs::path rel = fs::relative(entry.path(), dir.path() / "a");
    ASSERT_TRUE(fs::exists(dir.path() / "b" / rel)) << rel;
    EXPECT_EQ(testing::ReadBytes(entry.path().string()),
              testing::ReadBytes((dir.path() / "b" / rel).string()))
        << rel;
    ++compared;
  }
  EXPECT_GT(compared, 90u);

  // COLMAP itself reads the simulated model (Debian's colmap, installed for the slower set).
  int code = 0;
  const std::string output = testing::RunCommand(
      "colmap model_analyzer --path " + (dir.path() / "a" / "sparse").string(), &code);
  ASSERT_EQ(code, 0) << output;
  const geom::Reconstruction model = geom::ReadColmapModel((dir.path() / "a" / "sparse").string());
  EXPECT_NE(output.find("Registered images: " + std::to_string(model.images.size())),
            std::string::npos)
      << output;
  EXPECT_NE(output.find("Points: " + std::to_string(model.points3D.size())), std::string::npos)
      << output;
}

}  // namespace
}  // namespace scanmerge::sim
