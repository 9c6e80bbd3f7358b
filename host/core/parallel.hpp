// Host-side parallel loops over the machine's cores, shared by every stage that splits host
// work (start-up fits, phantom and implicit-surface sampling): plain std::thread, no pool.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <exception>
#include <thread>
#include <vector>

namespace voxfuse {

/// Runs f(0) ... f(count - 1) on up to `max_threads` threads (each takes the next index);
/// the first exception of the lowest index is rethrown once all have finished.
template <class F>
void parallel_for(int count, F&& f, int max_threads = 8) {
  const int threads = std::max(
      1, std::min({count, max_threads, static_cast<int>(std::thread::hardware_concurrency())}));
  std::vector<std::exception_ptr> failed(std::max(count, 0));
  std::atomic<int> next{0};
  auto work = [&] {
    for (int c = next++; c < count; c = next++) try {
        f(c);
      } catch (...) {
        failed[c] = std::current_exception();
      }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
  for (const auto& e : failed)
    if (e) std::rethrow_exception(e);
}

/// Runs body(z0, z1) over [0, n) split into contiguous slabs, one per thread (up to 8).
template <class F>
void parallel_slabs(int64_t n, F&& body) {
  const int threads = static_cast<int>(
      std::clamp<int64_t>(std::min<int64_t>(std::thread::hardware_concurrency(), n), 1, 8));
  parallel_for(
      threads, [&](int t) { body(n * t / threads, n * (t + 1) / threads); }, threads);
}

}  // namespace voxfuse
