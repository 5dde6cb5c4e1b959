// Small thread helpers shared by the CPU paths (splatter, hole filling, simulators): plain
// std::thread, the calling thread does its share, the first exception is rethrown once all have
// stopped.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <cstdlib>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace scanmerge::render {

namespace internal {
inline std::atomic<int>& DefaultThreadCount() {
  static std::atomic<int> count{0};  // 0: not set
  return count;
}
}  // namespace internal

// The thread count every `threads = 0` option means: what SetDefaultThreads set (the CLI's
// --threads), else $SCANMERGE_THREADS, else every hardware thread. Outputs never depend on it;
// the determinism tests run the pipeline at 1 and 2 threads to show that.
inline void SetDefaultThreads(int threads) {
  internal::DefaultThreadCount() = std::max(0, threads);
}
inline int ResolveThreads(int requested) {
  if (requested > 0) return requested;
  if (const int set = internal::DefaultThreadCount(); set > 0) return set;
  if (const char* env = std::getenv("SCANMERGE_THREADS")) {
    const int n = std::atoi(env);
    if (n > 0) return n;
  }
  return std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

// Runs body(t) for t in [0, n): t = 0 on the calling thread.
template <typename Body>
void RunThreads(int n, const Body& body) {
  if (n <= 1) {
    body(0);
    return;
  }
  std::exception_ptr error;
  std::mutex mutex;
  auto guarded = [&](int t) {
    try {
      body(t);
    } catch (...) {
      std::lock_guard<std::mutex> lock(mutex);
      if (!error) error = std::current_exception();
    }
  };
  std::vector<std::thread> workers;
  workers.reserve(n - 1);
  for (int t = 1; t < n; ++t) workers.emplace_back(guarded, t);
  guarded(0);
  for (std::thread& worker : workers) worker.join();
  if (error) std::rethrow_exception(error);
}

// Runs fn(i) for i in [0, count) on `threads` threads, items handed out one at a time. Results stay
// deterministic when fn(i) writes only to slot i.
template <typename Fn>
void ParallelFor(size_t count, int threads, const Fn& fn) {
  std::atomic<size_t> next{0};
  RunThreads(threads, [&](int) {
    for (size_t i = next++; i < count; i = next++) fn(i);
  });
}

}  // namespace scanmerge::render
