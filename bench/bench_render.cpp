// bench_render: frames per second of the EGL renderer (640x480 RGB-D + instance ids) and the
// cost of the sensor models. Scenes: 20 textured cuboids of 600 x 100 x 20 mm (planks) in a
// pile, and the 8 LM-O models (/work/shared/data/lmo/models, read with io's ReadPly when the io
// module is built). Run: build/bin/bench_render (see docs/rendering.md).
#include <benchmark/benchmark.h>

#include <cmath>
#include <memory>
#include <string>

#include "pickpose/core/random.h"
#include "pickpose/core/transform.h"
#include "pickpose/render/renderer.h"
#include "pickpose/render/sensor.h"
#ifdef PICKPOSE_BENCH_RENDER_HAS_IO
#include "pickpose/core/test_support.h"
#include "pickpose/io/test_support.h"
#endif

namespace {

using namespace pickpose;

// A box with half extents h (test_support::BoxMesh) with a wood-like texture.
Mesh TexturedBox(const Vec3f& h, Rng& rng) {
  Mesh m = test_support::BoxMesh(h);
  // Wood-like grain: 512 x 128 texels, stripes along u with random phase and knots.
  m.texture = ImageU8(512, 128, 3);
  const double phase = rng.Uniform(0, 6.28), freq = rng.Uniform(0.15, 0.3);
  for (int y = 0; y < 128; ++y) {
    for (int x = 0; x < 512; ++x) {
      const double grain = 0.5 + 0.5 * std::sin(freq * y + 0.6 * std::sin(0.02 * x + phase));
      const double shade = 0.75 + 0.25 * grain;
      m.texture.At(x, y, 0) = static_cast<std::uint8_t>(210 * shade);
      m.texture.At(x, y, 1) = static_cast<std::uint8_t>(170 * shade);
      m.texture.At(x, y, 2) = static_cast<std::uint8_t>(120 * shade);
    }
  }
  return m;
}

Intrinsics Vga() { return Intrinsics{640, 480, 570.3422, 570.3422, 319.5, 239.5}; }

struct Scene {
  std::unique_ptr<Renderer> renderer;
  std::vector<RenderInstance> instances;
  Pose camera_from_world = Pose::Identity();
};

RendererOptions Culling(bool cull) {
  RendererOptions o;
  o.cull_back_faces = cull;
  return o;
}

// 20 planks in a loose pile 1.2 to 1.5 m in front of the camera, each its own texture.
Scene PlankPile(bool cull = false) {
  Scene s;
  s.renderer = CreateRenderer(Culling(cull));
  Rng rng(2026);
  for (int i = 0; i < 20; ++i) {
    RenderInstance r;
    r.mesh = s.renderer->AddMesh(TexturedBox(Vec3f(0.3f, 0.05f, 0.01f), rng));
    r.instance_id = i + 1;
    const Mat3d rot = AxisAngle(Vec3d(0, 0, 1), rng.Uniform(0, 6.28)) *
                      AxisAngle(Vec3d(1, 0, 0), rng.Uniform(-0.3, 0.3));
    r.world_from_object = MakePose(rot, Vec3d(rng.Uniform(-0.3, 0.3), rng.Uniform(-0.2, 0.2), 1.5 - 0.015 * i));
    s.instances.push_back(r);
  }
  return s;
}

// First argument: back-face culling off (0) or on (1).
void BM_RenderPlankPile(benchmark::State& state) {
  Scene s = PlankPile(state.range(0) != 0);
  const Intrinsics k = Vga();
  s.renderer->Render(s.instances, s.camera_from_world, k);  // warm-up: shader variants are compiled lazily
  for (auto _ : state) {
    RenderOutput out = s.renderer->Render(s.instances, s.camera_from_world, k);
    benchmark::DoNotOptimize(out.depth.data.data());
  }
  state.counters["fps"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.SetLabel(s.renderer->Description());
}
BENCHMARK(BM_RenderPlankPile)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime()->UseRealTime();

// Fixed cost per frame: clear and read back colour, depth and ids of an empty 640x480 scene.
void BM_RenderEmpty(benchmark::State& state) {
  std::unique_ptr<Renderer> renderer = CreateRenderer();
  const Intrinsics k = Vga();
  renderer->Render({}, Pose::Identity(), k);
  for (auto _ : state) {
    RenderOutput out = renderer->Render({}, Pose::Identity(), k);
    benchmark::DoNotOptimize(out.depth.data.data());
  }
  state.counters["fps"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_RenderEmpty)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime()->UseRealTime();

// BOP's mask/ folder needs one RenderAlone per instance.
void BM_RenderAloneEachPlank(benchmark::State& state) {
  Scene s = PlankPile();
  const Intrinsics k = Vga();
  for (auto _ : state) {
    for (const RenderInstance& r : s.instances) {
      RenderOutput out = s.renderer->RenderAlone(r, s.camera_from_world, k);
      benchmark::DoNotOptimize(out.instance.data.data());
    }
  }
  state.counters["scenes_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_RenderAloneEachPlank)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime()->UseRealTime();

// First argument: back-face culling off (0) or on (1).
void BM_RenderLmoModels(benchmark::State& state) {
#ifndef PICKPOSE_BENCH_RENDER_HAS_IO
  state.SkipWithError("io module (ReadPly) not built: LM-O models cannot be read");
  return;
#else
  // Second argument: the full models (0) or BOP's reduced models_eval (1, about half the faces).
  const bool eval = state.range(1) != 0;
  const int ids[8] = {1, 5, 6, 8, 9, 10, 11, 12};
  Scene s;
  s.renderer = CreateRenderer(Culling(state.range(0) != 0));
  Rng rng(7);
  std::size_t faces = 0;
  for (int i = 0; i < 8; ++i) {
    if (!test_support::HasLmoModel(ids[i], eval)) {
      state.SkipWithError(("LM-O model absent: " + test_support::LmoModelPath(ids[i], eval)).c_str());
      return;
    }
    const Mesh mesh = test_support::ReadLmoModel(ids[i], eval);
    faces += mesh.faces.size();
    RenderInstance r;
    r.mesh = s.renderer->AddMesh(mesh);
    r.instance_id = ids[i];
    r.world_from_object = MakePose(AxisAngle(Vec3d(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1)).normalized(),
                                             rng.Uniform(0, 3)),
                                   Vec3d(-0.24 + 0.16 * (i % 4), -0.08 + 0.16 * (i / 4), 0.9));
    s.instances.push_back(r);
  }
  const Intrinsics k{640, 480, 572.4114, 573.57043, 325.2611, 242.04899};  // LM-O camera
  s.renderer->Render(s.instances, s.camera_from_world, k);  // warm-up
  for (auto _ : state) {
    RenderOutput out = s.renderer->Render(s.instances, s.camera_from_world, k);
    benchmark::DoNotOptimize(out.depth.data.data());
  }
  state.counters["fps"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["faces"] = static_cast<double>(faces);
#endif
}
BENCHMARK(BM_RenderLmoModels)->Args({0, 0})->Args({1, 0})->Args({1, 1})->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime()->UseRealTime();

// The input of the sensor-noise benchmarks: the plank pile rendered noise-free at VGA, and the
// Xtion's noise models.
struct XtionInput {
  Intrinsics k = Vga();
  CameraModel cam = CameraPreset("xtion");
  RenderOutput ideal;
};
XtionInput IdealXtionFrame() {
  XtionInput in;
  Scene s = PlankPile();
  in.ideal = s.renderer->Render(s.instances, s.camera_from_world, in.k);
  return in;
}

void BM_DepthNoiseXtion(benchmark::State& state) {
  const XtionInput in = IdealXtionFrame();
  Rng rng(1);
  for (auto _ : state) {
    ImageF depth = in.ideal.depth;
    ApplyDepthNoise(depth, in.k, in.cam.depth_noise, rng);
    benchmark::DoNotOptimize(depth.data.data());
  }
}
BENCHMARK(BM_DepthNoiseXtion)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime()->UseRealTime();

void BM_ColorNoiseXtion(benchmark::State& state) {
  const XtionInput in = IdealXtionFrame();
  Rng rng(1);
  for (auto _ : state) {
    ImageU8 color = in.ideal.color;
    ApplyColorNoise(color, in.cam.color_noise, rng);
    benchmark::DoNotOptimize(color.data.data());
  }
}
BENCHMARK(BM_ColorNoiseXtion)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime()->UseRealTime();

void BM_RegisterDepthKg3(benchmark::State& state) {
  const CameraModel cam = CameraPreset("kg3");
  Scene s = PlankPile();
  const RenderOutput ideal = s.renderer->Render(s.instances, s.camera_from_world, cam.depth);
  for (auto _ : state) {
    ImageF registered = RegisterDepth(ideal.depth, cam.depth, cam.color, cam.color_from_depth);
    benchmark::DoNotOptimize(registered.data.data());
  }
}
BENCHMARK(BM_RegisterDepthKg3)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime()->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
