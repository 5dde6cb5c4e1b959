#include "geom/progress.h"

#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

namespace scanmerge::geom {
namespace {

TEST(Progress, FormatSeconds) {
  EXPECT_EQ(Progress::FormatSeconds(0), "0:00");
  EXPECT_EQ(Progress::FormatSeconds(62.4), "1:02");
  EXPECT_EQ(Progress::FormatSeconds(3723), "1:02:03");
  EXPECT_EQ(Progress::FormatSeconds(-1), "--:--");
  EXPECT_EQ(Progress::FormatSeconds(std::numeric_limits<double>::infinity()), "--:--");
}

TEST(Progress, LogLinesCountEveryItemFromManyThreads) {
  // Not a terminal under CTest: plain log lines. The reporter must survive concurrent Add() calls
  // and print the final count exactly once.
  ::testing::internal::CaptureStdout();
  ::testing::internal::CaptureStderr();
  {
    Progress progress("items", 4000);
    std::vector<std::thread> threads;
    for (int t = 0; t < 4; ++t) {
      threads.emplace_back([&] {
        for (int i = 0; i < 1000; ++i) progress.Add();
      });
    }
    for (auto& thread : threads) thread.join();
    progress.Finish();
    progress.Finish();
  }
  const std::string out =
      ::testing::internal::GetCapturedStdout() + ::testing::internal::GetCapturedStderr();
  size_t finals = 0;
  for (size_t pos = out.find("4000/4000 done"); pos != std::string::npos;
       pos = out.find("4000/4000 done", pos + 1)) {
    ++finals;
  }
  EXPECT_EQ(finals, 1u) << out;
}

TEST(Progress, LoopLeftEarlySaysStoppedNotDone) {
  ::testing::internal::CaptureStderr();
  ::testing::internal::CaptureStdout();
  try {
    Progress progress("scans", 3);
    progress.Add();
    throw std::runtime_error("bad scan");
  } catch (const std::runtime_error&) {
  }
  const std::string out =
      ::testing::internal::GetCapturedStdout() + ::testing::internal::GetCapturedStderr();
  EXPECT_NE(out.find("scans: 1/3 stopped after"), std::string::npos) << out;
  EXPECT_EQ(out.find("done"), std::string::npos) << out;
}

TEST(Progress, FinishShortOfTheTotalIsDone) {
  // A solver's total is its iteration limit; converging early is finishing.
  ::testing::internal::CaptureStderr();
  ::testing::internal::CaptureStdout();
  {
    Progress progress("iterations", 100);
    progress.Add(6);
    progress.Finish();
  }
  const std::string out =
      ::testing::internal::GetCapturedStdout() + ::testing::internal::GetCapturedStderr();
  EXPECT_NE(out.find("iterations: 6/100 done in"), std::string::npos) << out;
  EXPECT_EQ(out.find("stopped"), std::string::npos) << out;
}

}  // namespace
}  // namespace scanmerge::geom
