#include "geom/atomic_file.h"

#include <unistd.h>

#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "test_util.h"

namespace scanmerge::geom {
namespace {

namespace fs = std::filesystem;

// A process killed while writing leaves "<name>.tmp.<pid>.<n>"; only those of processes that no
// longer run are removed, never a live writer's or any other file.
TEST(AtomicFile, RemoveStaleTemporariesTakesOnlyDeadWritersFiles) {
  testing::ScopedTempDir dir;
  const std::string own = std::to_string(::getpid());
  const std::string dead = "999999999";  // above any pid_max: no such process
  const std::vector<std::string> stale = {"scan_0004.ptx.tmp." + dead + ".15",
                                          "manifest.json.tmp." + dead + ".0"};
  const std::vector<std::string> kept = {"scan_0005.ply.tmp." + own + ".3",
                                         "notes.tmp.x.1",
                                         "scan.tmp.12",
                                         "data.tmp." + dead,
                                         "scan_0004.ptx",
                                         "tmp." + dead + ".2"};
  for (const std::vector<std::string>* names : {&stale, &kept}) {
    for (const std::string& name : *names) testing::WriteText(dir.File(name), "x");
  }
  fs::create_directories(dir.File("sub"));
  testing::WriteText(dir.File("sub/a.tmp." + dead + ".1"), "x");

  EXPECT_EQ(RemoveStaleTemporaries(dir.path().string()), 2);
  for (const std::string& name : stale) EXPECT_FALSE(fs::exists(dir.File(name))) << name;
  for (const std::string& name : kept) EXPECT_TRUE(fs::exists(dir.File(name))) << name;
  EXPECT_TRUE(fs::exists(dir.File("sub/a.tmp." + dead + ".1")));  // not below the folder
  EXPECT_EQ(RemoveStaleTemporaries(dir.File("missing")), 0);
}

// An uncommitted write that unwinds cleans up after itself: only a killed writer leaves a
// temporary.
TEST(AtomicFile, UncommittedWriteLeavesTheTargetAndNoTemporary) {
  testing::ScopedTempDir dir;
  {
    AtomicFile file(dir.File("out.txt"));
    file.Write("half");
  }
  EXPECT_FALSE(fs::exists(dir.File("out.txt")));
  EXPECT_EQ(RemoveStaleTemporaries(dir.path().string()), 0);
  EXPECT_TRUE(fs::is_empty(dir.path()));
}

}  // namespace
}  // namespace scanmerge::geom
