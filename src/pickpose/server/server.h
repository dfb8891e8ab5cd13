// pickpose/server/server.h: `pickpose serve`, the perception server of a cell (PVNet picking
// paper Sec. 3.4: the robot streams frames to a pose-estimation server over Ethernet).
//
// HTTP/JSON on cpp-httplib; routes and fields in docs/server.md and GET /v1/openapi.json:
//   GET  /                           the live viewer (latest frame with overlays, detections, timings)
//   GET  /v1/health                  {"status":"ok","version":...}
//   GET  /v1/models                  served objects and methods;  POST /v1/models/{id} loads one
//   POST /v1/detect                  one frame (multipart/form-data, server/request.h) -> detections
//   POST /v1/stream/{client}         a camera's frames: a frame waiting for the detector is replaced
//   GET  /v1/stream/{client}/latest  by the newer one of the same client (counted), so no queue grows
//   GET  /v1/events                  server-sent events: every detection result, live
//   GET  /v1/events/latest           the latest result;  GET /v1/view/latest.jpg its overlay picture
//   GET  /v1/metrics                 Prometheus counters and latency quantiles
//
// Limits: bodies over max_body get 413 before they are read; at most max_queue detections wait
// or run, more get 503; a detection not done in request_timeout_s gets 504 (it finishes in the
// background, holding its slot). Detections run on detect_workers threads, each detection with
// the service's own threads, so the cores are never oversubscribed by HTTP threads.
#pragma once

#include <cstddef>
#include <memory>
#include <string>

#include "pickpose/server/request.h"
#include "pickpose/server/service.h"

namespace pickpose {

struct ServerOptions {
  std::string host = "127.0.0.1";  // 0.0.0.0 to serve the cell's network
  int port = 8080;                 // 0: any free port (PerceptionServer::port())
  int http_threads = 12;           // connections served at once (event streams hold one each)
  std::size_t max_body = 64u << 20;  // bytes
  int max_queue = 4;               // detection requests waiting or running
  double request_timeout_s = 30;   // a detection's wall-time limit (504 after)
  int detect_workers = 1;          // detections at once
  int max_stream_clients = 16;
  int max_event_subscribers = 6;   // open /v1/events connections
  double read_timeout_s = 10;      // a client that stops sending mid-request is dropped
  std::string log = "-";           // structured request log: "-" stderr, "" none, else a file (appended)
  RequestLimits limits;
};

class PerceptionServer {
 public:
  PerceptionServer(std::shared_ptr<DetectionService> service, const ServerOptions& options);
  ~PerceptionServer();
  PerceptionServer(const PerceptionServer&) = delete;
  PerceptionServer& operator=(const PerceptionServer&) = delete;

  // Binds the socket (throws Error naming host and port when it cannot) and returns the port.
  int Bind();
  // Serves until Stop (Bind first, or Run binds). Returns when stopped.
  void Run();
  // Thread-safe and idempotent; wakes the event streams and waits for nothing else.
  void Stop();
  int port() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The server's version string (the project's version and the methods it was built with).
std::string ServerVersion();

}  // namespace pickpose
