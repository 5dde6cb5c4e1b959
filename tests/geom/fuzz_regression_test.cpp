// Inputs on which a fuzz target once failed (assets/bad/fuzz/<format>/) run through the targets'
// own entry points (fuzz/readers.h): each must parse or throw scanmerge::Error naming the file, and
// nothing else. The seed corpus (fuzz/corpus/<format>/, valid files) must parse, which pins the
// entry points and the COLMAP split scheme to inputs the readers accept.
#include "fuzz/readers.h"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <limits>
#include <ostream>
#include <stdexcept>
#include <string>
#include <typeinfo>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "geom/error.h"
#include "test_util.h"

namespace scanmerge::fuzz {
namespace {

namespace fs = std::filesystem;
using scanmerge::testing::AssetsDir;

TEST(FuzzSplitColmap, CutsAtTheFirstTwoSeparators) {
  const auto three = SplitColmap("a\n@@@\nb@@@\n@@@\nc");
  EXPECT_EQ(three[0], "a\n");
  EXPECT_EQ(three[1], "b");
  EXPECT_EQ(three[2], "@@@\nc");
  const auto one = SplitColmap("no separator");
  EXPECT_EQ(one[0], "no separator");
  EXPECT_EQ(one[1], "");
  EXPECT_EQ(one[2], "");
  const auto empty_first = SplitColmap("@@@\nx");
  EXPECT_EQ(empty_first[0], "");
  EXPECT_EQ(empty_first[1], "x");
  EXPECT_EQ(empty_first[2], "");
}

TEST(FuzzContract, AcceptsOnlyErrorsNamingTheInput) {
  const std::vector<std::string> files = {"/in/a.ply"};
  EXPECT_TRUE(ReturnsOrNames("read", files, [] {}));
  EXPECT_FALSE(ReturnsOrNames("read", files, [] { throw Error::AtLine("/in/a.ply", 3, "bad"); }));
  EXPECT_THROW(ReturnsOrNames("read", files, [] { throw Error::AtLine("/in/b.ply", 3, "bad"); }),
               ContractViolation);
  EXPECT_THROW(ReturnsOrNames("read", files, [] { throw Error("", "", "no file"); }),
               ContractViolation);
  EXPECT_THROW(ReturnsOrNames("read", files, [] { throw std::out_of_range("vector"); }),
               std::out_of_range);
}

TEST(FuzzContract, RejectsBrokenPromises) {
  geom::PointCloud cloud;
  cloud.xyz = {Eigen::Vector3f(0, 0, 0), Eigen::Vector3f(1, 2, 3)};
  EXPECT_NO_THROW(CheckPointCloud("read", cloud));
  cloud.intensity = {0.5f};
  EXPECT_THROW(CheckPointCloud("read", cloud), ContractViolation);
  cloud.intensity.clear();
  cloud.xyz[1].y() = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(CheckPointCloud("read", cloud), ContractViolation);
}

struct Case {
  Format format;
  fs::path file;
  bool seed;  // a valid file that must parse; otherwise a saved failure
};

void PrintTo(const Case& c, std::ostream* out) { *out << c.file.string(); }

std::vector<Case> ListCases() {
  std::vector<Case> cases;
  const fs::path seeds = AssetsDir().parent_path() / "fuzz" / "corpus";
  const fs::path bad = AssetsDir() / "bad" / "fuzz";
  for (const Format format : kFormats) {
    for (const auto& [root, seed] : {std::pair{seeds, true}, std::pair{bad, false}}) {
      const fs::path dir = root / FormatName(format);
      if (!fs::is_directory(dir)) continue;
      std::vector<fs::path> files;
      for (const auto& entry : fs::directory_iterator(dir)) {
        if (entry.is_regular_file()) files.push_back(entry.path());
      }
      std::sort(files.begin(), files.end());
      for (const fs::path& file : files) cases.push_back({format, file, seed});
    }
  }
  return cases;
}

std::string CaseName(const ::testing::TestParamInfo<Case>& info) {
  std::string name = std::string(info.param.seed ? "seed_" : "bad_") +
                     FormatName(info.param.format) + "_" + info.param.file.stem().string();
  for (char& c : name) {
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  }
  return name;
}

class FuzzInput : public ::testing::TestWithParam<Case> {};

TEST_P(FuzzInput, ParsesOrThrowsErrorNamingTheFile) {
  const Case& c = GetParam();
  const scanmerge::testing::ScopedTempDir dir;
  const std::string input =
      WriteInput(c.format, scanmerge::testing::ReadBytes(c.file.string()), dir.path());
  try {
    const bool parsed = ReadAll(c.format, input);
    if (c.seed) {
      EXPECT_TRUE(parsed) << "a seed input must be valid";
    }
  } catch (const ContractViolation& e) {
    ADD_FAILURE() << e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "threw " << typeid(e).name() << " instead of scanmerge::Error: " << e.what();
  }
}

INSTANTIATE_TEST_SUITE_P(Files, FuzzInput, ::testing::ValuesIn(ListCases()), CaseName);

// Every folder under assets/bad/fuzz/ must be a format this test runs, so that no saved failure is
// silently left out.
TEST(FuzzInputFolders, AreAllFormatsThisTestRuns) {
  const fs::path bad = AssetsDir() / "bad" / "fuzz";
  if (!fs::is_directory(bad)) return;
  for (const auto& entry : fs::directory_iterator(bad)) {
    const std::string name = entry.path().filename().string();
    const bool known = std::any_of(kFormats.begin(), kFormats.end(),
                                   [&](Format f) { return name == FormatName(f); });
    EXPECT_TRUE(known) << entry.path() << " is no format of fuzz/readers.h";
  }
}

}  // namespace
}  // namespace scanmerge::fuzz
