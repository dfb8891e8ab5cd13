// bench_io: read/write throughput of the io module on the shared real data.
//   build-io/bin/bench_io [--benchmark_filter=Pcd]
// Files absent from ../shared/data are reported as skipped.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <string>

#include "pickpose/core/error.h"
#include "pickpose/io/image_io.h"
#include "pickpose/io/mesh_io.h"

namespace {

const std::string kData = PICKPOSE_SHARED_DATA;

bool Exists(const std::string& p) { return std::ifstream(p).good(); }

std::string TempPath(const std::string& name) { return "/tmp/pickpose_bench_io_" + std::to_string(::getpid()) + "_" + name; }

void ReadPlyFile(benchmark::State& state, const std::string& path) {
  if (!Exists(path)) return state.SkipWithError(("absent: " + path).c_str());
  std::size_t n = 0;
  for (auto _ : state) n = pickpose::ReadPly(path, 0.001).vertices.size();
  state.counters["vertices"] = static_cast<double>(n);
  state.SetBytesProcessed(state.iterations() * static_cast<std::int64_t>(std::ifstream(path, std::ios::ate).tellg()));
}

void BM_ReadPlyAsciiLmo5(benchmark::State& state) { ReadPlyFile(state, kData + "/lmo/models/obj_000005.ply"); }
void BM_ReadPlyBinaryLmoEval5(benchmark::State& state) { ReadPlyFile(state, kData + "/lmo/models_eval/obj_000005.ply"); }

void BM_WriteReadPlyBinary(benchmark::State& state) {
  const std::string src = kData + "/lmo/models/obj_000005.ply";
  if (!Exists(src)) return state.SkipWithError("absent: lmo obj_000005.ply");
  const pickpose::Mesh mesh = pickpose::ReadPly(src, 0.001);
  const std::string out = TempPath("m.ply");
  for (auto _ : state) {
    pickpose::WritePly(out, mesh, true, 1000.0);
    benchmark::DoNotOptimize(pickpose::ReadPly(out, 0.001).vertices.data());
  }
  std::remove(out.c_str());
}

void BM_ReadPcdScene(benchmark::State& state) {
  const std::string path = kData + "/pcl/milk_cartoon_all_small_clorox.pcd";
  if (!Exists(path)) return state.SkipWithError("absent: pcl scene");
  for (auto _ : state) benchmark::DoNotOptimize(pickpose::ReadPcd(path).points.data());
  state.counters["points"] = 307200;
}

void BM_WritePcdScene(benchmark::State& state) {
  const std::string path = kData + "/pcl/milk_cartoon_all_small_clorox.pcd";
  if (!Exists(path)) return state.SkipWithError("absent: pcl scene");
  const pickpose::PointCloud cloud = pickpose::ReadPcd(path);
  const auto format = static_cast<pickpose::PcdFormat>(state.range(0));
  const std::string out = TempPath("c.pcd");
  for (auto _ : state) pickpose::WritePcd(out, cloud, format);
  std::remove(out.c_str());
}

void BM_ReadDepthPng(benchmark::State& state) {
  const std::string path = kData + "/palletizer/small_box/raw_depth.png";
  if (!Exists(path)) return state.SkipWithError("absent: palletizer depth");
  for (auto _ : state) benchmark::DoNotOptimize(pickpose::ReadImageU16(path).data.data());
}

void BM_ReadColorPng(benchmark::State& state) {
  const std::string path = kData + "/palletizer/small_box/color_image.png";
  if (!Exists(path)) return state.SkipWithError("absent: palletizer colour");
  for (auto _ : state) benchmark::DoNotOptimize(pickpose::ReadImageU8(path).data.data());
}

// A PCD header claiming 4e9 points must be refused at once, without allocating.
void BM_LyingHeaderRejected(benchmark::State& state) {
  const std::string path = TempPath("lie.pcd");
  std::ofstream(path) << "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 4000000000\n"
                         "HEIGHT 1\nPOINTS 4000000000\nDATA binary\n0123456789";
  for (auto _ : state) {
    try {
      pickpose::ReadPcd(path);
    } catch (const pickpose::Error&) {
    }
  }
  std::remove(path.c_str());
}

BENCHMARK(BM_ReadPlyAsciiLmo5)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ReadPlyBinaryLmoEval5)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_WriteReadPlyBinary)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ReadPcdScene)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_WritePcdScene)->Arg(0)->Arg(1)->Arg(2)->ArgName("format")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ReadDepthPng)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ReadColorPng)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_LyingHeaderRejected)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
