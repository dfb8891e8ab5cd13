// Patch encoder throughput (learn/autoencoder.h): codes per second at Table 1's width (128) and
// narrower ones, batches of 256 patches; the shipped weights' width is 16 (docs/planks.md).
//   build/bin/bench_learn --benchmark_repetitions=3   (threads: PICKPOSE_BENCH_THREADS, default 1)
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <vector>

#include "pickpose/core/random.h"
#include "pickpose/learn/autoencoder.h"

namespace {

void BM_Encode(benchmark::State& state) {
  const char* env = std::getenv("PICKPOSE_BENCH_THREADS");
  pickpose::SetTorchThreads(env ? std::atoi(env) : 1);
  pickpose::AutoencoderOptions o;
  o.width = static_cast<int>(state.range(0));
  const pickpose::PatchAutoencoder ae(o, 1);
  const int n = 256;
  std::vector<float> patches(static_cast<std::size_t>(n) * 22 * 22);
  pickpose::Rng rng(3);
  for (float& v : patches) v = static_cast<float>(rng.Uniform());
  for (auto _ : state) benchmark::DoNotOptimize(ae.Encode(patches.data(), n));
  state.SetItemsProcessed(state.iterations() * n);
  state.counters["MMAC_per_patch"] = ae.EncoderMultiplyAdds() / 1e6;
}
BENCHMARK(BM_Encode)->Arg(16)->Arg(32)->Arg(64)->Arg(128)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
