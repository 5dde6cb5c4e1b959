// `scanmerge synth` on a copy of the tiny synthetic workspace (/work/ws/tiny, made by `scanmerge
// sim --scale tiny` and `scanmerge scan --stations 0,11`), with small faces to stay quick.
#include <filesystem>
#include <regex>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "test_util.h"

namespace scanmerge {
namespace {

namespace fs = std::filesystem;
using testing::RunCommand;
using testing::ScopedTempDir;

const fs::path kTiny = "/work/ws/tiny";

std::string Synth(const fs::path& workspace, const std::string& flags, int* code) {
  return RunCommand("GLIBC_TUNABLES=glibc.malloc.hugetlb=1 " + std::string(SCANMERGE_EXE) +
                        " synth --workspace " + workspace.string() + " " + flags,
                    code);
}

// A copy without images/ and truth/: synth reads neither.
fs::path CopyTiny(const fs::path& dir) {
  const fs::path ws = dir / "ws";
  fs::create_directories(ws);
  fs::copy(kTiny / "sparse", ws / "sparse");
  fs::create_directories(ws / "scans");
  for (const char* name : {"scan_0000.ply", "scan_0000.json", "scan_0011.ply", "scan_0011.json"}) {
    fs::copy_file(kTiny / "scans" / name, ws / "scans" / name);
  }
  return ws;
}

TEST(SynthCliTest, TinyWorkspace) {
  if (!fs::exists(kTiny / "scans" / "scan_0000.ply")) GTEST_SKIP() << kTiny << " is not there";
  ScopedTempDir dir;
  const fs::path ws = CopyTiny(dir.path());
  int code = 0;
  std::string output = Synth(ws, "--backend cpu --face-size 96", &code);
  ASSERT_EQ(code, 0) << output;
  EXPECT_NE(output.find("scan_0000"), std::string::npos) << output;

  // The outdoor scan: six faces and five aerial views of aerial images (named a* by the
  // simulator, found by height here); the indoor one: faces only, with a note. (App tests link
  // geom only, so meta.json is read as text here; tests/pipeline read it properly.)
  const fs::path outdoor = ws / "synth" / "scan_0000";
  const std::string meta = testing::ReadBytes((outdoor / "meta.json").string());
  EXPECT_NE(meta.find("\"format\": \"scanmerge-synth-1\""), std::string::npos) << meta;
  EXPECT_NE(meta.find("\"backend\": \"cpu\""), std::string::npos);
  std::vector<std::string> views = {"face_px", "face_nx", "face_py",
                                    "face_ny", "face_pz", "face_nz"};
  for (int k = 0; k < 5; ++k) views.push_back("aerial_" + std::to_string(k));
  for (const std::string& view : views) {
    for (const char* suffix : {".png", ".depth.exr", ".index.exr", ".mask.png"}) {
      EXPECT_TRUE(fs::exists(outdoor / (view + suffix))) << view << suffix;
    }
  }
  EXPECT_FALSE(fs::exists(outdoor / "aerial_5.png"));
  const std::regex image(R"re("image": "([^"]*)")re");
  int aerial = 0;
  for (auto it = std::sregex_iterator(meta.begin(), meta.end(), image);
       it != std::sregex_iterator(); ++it, ++aerial) {
    EXPECT_EQ((*it)[1].str().front(), 'a') << (*it)[1];
  }
  EXPECT_EQ(aerial, 5);
  const std::regex covered(R"re("covered": (\d+))re");
  int views_covered = 0;
  for (auto it = std::sregex_iterator(meta.begin(), meta.end(), covered);
       it != std::sregex_iterator(); ++it) {
    views_covered += std::stoll((*it)[1].str()) > 0;
  }
  EXPECT_GE(views_covered, 10);  // all but maybe the sky (+Z face) of an outdoor scan
  const std::string indoor =
      testing::ReadBytes((ws / "synth" / "scan_0011" / "meta.json").string());
  EXPECT_NE(indoor.find("indoor scan: aerial views skipped"), std::string::npos) << indoor;
  EXPECT_TRUE(fs::exists(ws / "synth" / "scan_0011" / "face_nz.index.exr"));
  EXPECT_FALSE(fs::exists(ws / "synth" / "scan_0011" / "aerial_0.png"));

  // Up to date the second time.
  output = Synth(ws, "--backend cpu --face-size 96", &code);
  EXPECT_EQ(code, 0);
  EXPECT_NE(output.find("up to date"), std::string::npos) << output;
}

TEST(SynthCliTest, BadInputExitsWithCode2) {
  ScopedTempDir dir;
  int code = 0;
  std::string output = Synth(dir.path() / "nowhere", "", &code);
  EXPECT_EQ(code, 2) << output;
  EXPECT_NE(output.find("nowhere"), std::string::npos) << output;

  if (!fs::exists(kTiny / "scans" / "scan_0000.ply")) return;
  const fs::path ws = CopyTiny(dir.path());
  fs::remove_all(ws / "sparse");
  output = Synth(ws, "--face-size 32", &code);
  EXPECT_EQ(code, 2) << output;
  EXPECT_NE(output.find("sparse"), std::string::npos) << output;
  EXPECT_FALSE(fs::exists(ws / "synth"));

  output = Synth(ws, "--face-size -4", &code);
  EXPECT_EQ(code, 2) << output;
}

}  // namespace
}  // namespace scanmerge
