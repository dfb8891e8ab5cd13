// pickpose: the command-line tool. See `pickpose --help`.
#include <algorithm>
#include <iostream>

#include "command.h"
#include "pickpose/core/error.h"

#ifdef _OPENMP
#include <omp.h>
#endif
#ifdef __GLIBC__
#include <malloc.h>
#endif

namespace pickpose::app {

std::vector<CommandSpec>& CommandRegistry() {
  static std::vector<CommandSpec> registry;
  return registry;
}

namespace {
int g_threads = 0;
bool g_threads_given = false;
}
int RequestedThreads() { return g_threads; }
bool ThreadsGiven() { return g_threads_given; }

// Allocator policy, like the thread policy, belongs to the app. Per frame the detectors allocate
// and free a few MB (voxel grids, accumulators, normals); glibc returns blocks above 128 kB to the
// kernel at once, and touching fresh pages again costs more than the work on them (a VGA frame's
// voxel grid: 70 ms with the defaults, 36 ms with memory kept; docs/ppf.md). Keep it: serve
// blocks up to 32 MB from the heap and trim the heap only beyond 1 GB of free memory.
void KeepFreedMemory() {
#ifdef __GLIBC__
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
#endif
}

}  // namespace pickpose::app

int main(int argc, char** argv) {
  using namespace pickpose::app;
  KeepFreedMemory();
  CLI::App app{"pickpose: 6D pose estimation and grasping for bin picking (PPF, LPPPF, PVNet-style)"};
  app.require_subcommand(1);
  CLI::Option* threads = app.add_option("--threads", g_threads, "worker threads (0 = all cores)")->check(CLI::NonNegativeNumber);
  auto& registry = CommandRegistry();
  std::stable_sort(registry.begin(), registry.end(),
                   [](const CommandSpec& a, const CommandSpec& b) { return a.order < b.order; });
  for (auto& spec : registry) {
    // Specs may share a name (`calibrate ppf` in cmd_detect.cpp, `calibrate handeye` in
    // cmd_calibrate.cpp): one subcommand, to which each setup adds its own; descriptions joined.
    const auto same = app.get_subcommands([&spec](CLI::App* s) { return s->get_name() == spec.name; });
    CLI::App* sub = same.empty() ? app.add_subcommand(spec.name, spec.description) : same.front();
    if (!same.empty()) sub->description(sub->get_description() + "; " + spec.description);
    spec.setup(*sub);
  }
  // The thread policy lives here, in the app, never in the library (CONVENTIONS.md): --threads
  // sets OpenMP's team size once, before any subcommand runs.
  app.parse_complete_callback([threads] {
    g_threads_given = threads->count() > 0;
#ifdef _OPENMP
    if (g_threads > 0) omp_set_num_threads(g_threads);
#endif
  });
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const pickpose::Error& e) {
    std::cerr << "pickpose: error: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "pickpose: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
