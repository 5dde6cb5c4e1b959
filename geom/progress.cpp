#include "geom/progress.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>

#include <spdlog/spdlog.h>

namespace scanmerge::geom {
namespace {

constexpr auto kTerminalInterval = std::chrono::milliseconds(100);
constexpr auto kLogInterval = std::chrono::seconds(10);

}  // namespace

Progress::Progress(std::string label, uint64_t total)
    : label_(std::move(label)),
      total_(total),
      start_(std::chrono::steady_clock::now()),
      last_report_(start_),
      terminal_(::isatty(STDERR_FILENO) != 0 && spdlog::should_log(spdlog::level::info)) {}

Progress::~Progress() { End(/*completed=*/false); }

void Progress::Add(uint64_t n) {
  const uint64_t done = done_.fetch_add(n, std::memory_order_relaxed) + n;
  const auto now = std::chrono::steady_clock::now();
  const uint64_t tenth = total_ == 0 ? 0 : done * 10 / total_;
  const bool due = terminal_ ? now - last_report_ >= kTerminalInterval
                             : (now - last_report_ >= kLogInterval || tenth > last_reported_tenth_);
  if (!due) return;
  std::unique_lock lock(mutex_, std::try_to_lock);
  if (!lock.owns_lock() || finished_) return;
  last_report_ = now;
  last_reported_tenth_ = tenth;
  Report(done, FinalState::kRunning);
}

void Progress::Finish() { End(/*completed=*/true); }

void Progress::End(bool completed) {
  std::lock_guard lock(mutex_);
  if (finished_) return;
  finished_ = true;
  const uint64_t done = done_.load();
  // Left short of the total without Finish(), the loop was cut off (an error unwinding through
  // it), and the line must not read as finished. Finish() itself means done: an iterative
  // solver's total is its iteration limit, which convergence never reaches.
  Report(done, completed || done >= total_ ? FinalState::kDone : FinalState::kStopped);
}

std::string Progress::FormatSeconds(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "--:--";
  const auto s = static_cast<int64_t>(std::llround(seconds));
  char text[32];
  if (s >= 3600) {
    std::snprintf(text, sizeof(text), "%lld:%02lld:%02lld", static_cast<long long>(s / 3600),
                  static_cast<long long>(s / 60 % 60), static_cast<long long>(s % 60));
  } else {
    std::snprintf(text, sizeof(text), "%lld:%02lld", static_cast<long long>(s / 60),
                  static_cast<long long>(s % 60));
  }
  return text;
}

void Progress::Report(uint64_t done, FinalState state) {
  const bool final_report = state != FinalState::kRunning;
  const bool stopped = state == FinalState::kStopped;
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double rate = elapsed > 0 ? static_cast<double>(done) / elapsed : 0.0;
  const double eta = rate > 0 && total_ > done ? static_cast<double>(total_ - done) / rate : 0.0;
  const double fraction = total_ == 0 ? 1.0 : std::min(1.0, static_cast<double>(done) / total_);
  if (terminal_) {
    constexpr int kWidth = 30;
    const int filled = static_cast<int>(fraction * kWidth);
    std::string bar(filled, '#');
    bar.resize(kWidth, '.');
    std::fprintf(stderr, "\r%s [%s] %llu/%llu %.1f/s %s %s\x1b[K%s", label_.c_str(), bar.c_str(),
                 static_cast<unsigned long long>(done), static_cast<unsigned long long>(total_),
                 rate, final_report ? (stopped ? "stopped after" : "in") : "ETA",
                 FormatSeconds(final_report ? elapsed : eta).c_str(), final_report ? "\n" : "");
    std::fflush(stderr);
  } else if (final_report) {
    spdlog::info("{}: {}/{} {} {}", label_, done, total_, stopped ? "stopped after" : "done in",
                 FormatSeconds(elapsed));
  } else {
    spdlog::info("{}: {}/{} ({:.0f} %), {:.1f}/s, ETA {}", label_, done, total_, 100.0 * fraction,
                 rate, FormatSeconds(eta));
  }
}

}  // namespace scanmerge::geom
