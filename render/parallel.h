// Small thread helpers shared by the CPU paths (splatter, hole filling, simulators): plain
// std::thread, the calling thread does its share, the first exception is rethrown once all have
// stopped.
#pragma once

#include <atomic>
#include <cstddef>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace scanmerge::render {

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
