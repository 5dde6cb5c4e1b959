// One progress reporter for long loops: on a terminal a bar with count, rate and ETA on stderr; in
// a log (not a terminal) a plain line every 10 % or 10 s. Add() is thread-safe and cheap.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>

namespace scanmerge::geom {

class Progress {
 public:
  Progress(std::string label, uint64_t total);
  // Ends the line if Finish() was not called; short of the total it says "stopped after".
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  void Add(uint64_t n = 1);
  // The loop is complete, whatever the count: the final line says "done in".
  void Finish();

  // Formats "1:02:03" / "2:03" for an ETA; exposed for tests.
  static std::string FormatSeconds(double seconds);

 private:
  enum class FinalState { kRunning, kDone, kStopped };
  void End(bool completed);
  void Report(uint64_t done, FinalState state);

  std::string label_;
  uint64_t total_;
  std::atomic<uint64_t> done_{0};
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_report_;
  uint64_t last_reported_tenth_ = 0;
  bool terminal_;
  bool finished_ = false;
  std::mutex mutex_;
};

}  // namespace scanmerge::geom
