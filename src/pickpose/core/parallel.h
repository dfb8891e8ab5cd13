// pickpose/core/parallel.h: a fixed number of worker threads over independent items.
//
// The library's parallel paths (PPF voting, verification and refinement; the CLI's objects per
// image) split their items by a fixed rule and write each item's result to its own slot, so the
// results never depend on the number of workers (CONVENTIONS.md: a serial reference and a test
// that they agree). Thread counts come from an options struct (0 = the hardware's); nothing here
// sets a process-wide count.
#pragma once

#include <algorithm>
#include <cstddef>
#include <exception>
#include <thread>
#include <vector>

namespace pickpose {

// Workers for `threads` (0: the hardware's concurrency), at most `items`, at least 1.
inline int WorkerCount(int threads, std::size_t items) {
  const int n = threads > 0 ? threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  return std::max(1, static_cast<int>(std::min<std::size_t>(static_cast<std::size_t>(n), std::max<std::size_t>(items, 1))));
}

// Runs work(t) for every t in [0, workers), t = 0 on the calling thread, and waits for all. An
// exception thrown by any worker is rethrown here once all have finished (the one of the lowest
// worker index), instead of terminating the process.
template <class Work>
void RunWorkers(int workers, const Work& work) {
  workers = std::max(1, workers);
  std::vector<std::exception_ptr> errors(static_cast<std::size_t>(workers));
  const auto guarded = [&](int t) {
    try {
      work(t);
    } catch (...) {
      errors[static_cast<std::size_t>(t)] = std::current_exception();
    }
  };
  std::vector<std::thread> pool;
  pool.reserve(static_cast<std::size_t>(workers - 1));
  for (int t = 1; t < workers; ++t) pool.emplace_back(guarded, t);
  guarded(0);
  for (auto& th : pool) th.join();
  for (const auto& e : errors)
    if (e) std::rethrow_exception(e);
}

}  // namespace pickpose
