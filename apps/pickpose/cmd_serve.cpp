// pickpose serve: the perception server (src/pickpose/server; docs/server.md).
//   pickpose serve --models DIR [--port 8080] [--host 127.0.0.1] [--methods ppf,cppf] [--obj-ids 1,5]
//                  [--config FILE] [--cache-dir DIR] [--max-body-mb 64] [--max-queue 4]
//                  [--request-timeout 30] [--log -|FILE|none]
// Only flags, options structs and library calls here (apps/pickpose/command.h).
#include "command.h"

#if defined(PICKPOSE_HAS_SERVER)
#include <atomic>
#include <chrono>
#include <csignal>
#include <iostream>
#include <memory>
#include <thread>

#include "pickpose/core/error.h"
#include "pickpose/server/server.h"
#if defined(PICKPOSE_HAS_LEARN)
#include "pickpose/learn/autoencoder.h"  // SetTorchThreads: the keypoint network's threads
#endif

namespace pickpose::app {
namespace {

struct ServeArgs {
  ServiceOptions service;
  ServerOptions server;
  double max_body_mb = 64;
  std::string log = "-";
};

// Set by SIGINT / SIGTERM; a watcher thread stops the server (a signal handler may only touch
// lock-free atomics).
std::atomic<bool> g_stop{false};

void RunServe(ServeArgs a) {
  Require(a.max_body_mb > 0 && a.max_body_mb <= 4096, "--max-body-mb must be in (0, 4096], got ", a.max_body_mb);
  a.server.max_body = static_cast<std::size_t>(a.max_body_mb * 1024 * 1024);
  a.server.log = a.log == "none" ? "" : a.log;
  // Detection threads: --threads, else every core for the one detection at a time.
  a.service.threads = ThreadsGiven() ? RequestedThreads() : 0;
#if defined(PICKPOSE_HAS_LEARN)
  if (ThreadsGiven()) SetTorchThreads(RequestedThreads());
#endif
  std::cerr << "serve: loading " << a.service.models_dir << " (databases are built once and cached)" << std::endl;
  auto service = std::make_shared<DetectionService>(a.service);
  PerceptionServer server(service, a.server);
  const int port = server.Bind();
  // SIGINT / SIGTERM stop the server cleanly (systemd, Ctrl-C): in-flight detections finish.
  std::signal(SIGINT, [](int) { g_stop = true; });
  std::signal(SIGTERM, [](int) { g_stop = true; });
  std::atomic<bool> done{false};
  std::thread watcher([&] {
    while (!done && !g_stop) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    server.Stop();
  });
  std::cout << "{\"listening\": \"http://" << a.server.host << ":" << port << "/\", \"version\": \"" << ServerVersion()
            << "\"}" << std::endl;
  server.Run();
  done = true;
  watcher.join();
}

const RegisterCommand kServe{{
    "serve",
    "perception server: HTTP/JSON detection, camera streams, live viewer at /, metrics (docs/server.md)",
    [](CLI::App& sub) {
      auto a = std::make_shared<ServeArgs>();
      sub.add_option("--models", a->service.models_dir, "BOP models folder (models_info.json, obj_%06d.ply in mm)")->required();
      sub.add_option("--port", a->server.port, "TCP port (0: any free port, printed)")->capture_default_str();
      sub.add_option("--host", a->server.host, "address to listen on (0.0.0.0: every interface)")->capture_default_str();
      sub.add_option("--methods", a->service.methods, "served methods, built at start; the first is the default (ppf, cppf, lpppf, lpi; keypoints: colour only)")
          ->delimiter(',')->capture_default_str();
      sub.add_option("--obj-ids", a->service.obj_ids, "objects loaded at start (default: all; POST /v1/models/ID adds one)")->delimiter(',');
      sub.add_option("--keypoint-weights", a->service.keypoint_weights, "method keypoints: folder of keypoints_obj_%06d.pkw (default: data/weights/)");
      sub.add_option("--config", a->service.config, "JSON/YAML config (ppf_model, ppf, interpretation, judge_agreement, suction_gripper, suction_plan)");
      sub.add_option("--cache-dir", a->service.cache_dir, "where databases are cached (default: MODELS.pickpose_cache)");
      sub.add_option("--max-body-mb", a->max_body_mb, "largest request body; larger ones get 413 before they are read")->capture_default_str();
      sub.add_option("--max-queue", a->server.max_queue, "detection requests waiting or running; more get 503")->capture_default_str();
      sub.add_option("--request-timeout", a->server.request_timeout_s, "seconds a detection may take before 504")->capture_default_str();
      sub.add_option("--http-threads", a->server.http_threads, "connections served at once")->capture_default_str();
      sub.add_option("--log", a->log, "structured request log (JSON lines): - (stderr), a file, or none")->capture_default_str();
      sub.callback([a] { RunServe(*a); });
    },
    60}};

}  // namespace
}  // namespace pickpose::app
#endif  // PICKPOSE_HAS_SERVER
