// pickpose/server/metrics.h: request counters and latency percentiles in the Prometheus text
// exposition format (GET /v1/metrics), kept by the server and read by any scraper.
#pragma once

#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <vector>

namespace pickpose {

// A window of the latest latencies (seconds) with exact percentiles over it, plus totals.
class LatencyWindow {
 public:
  explicit LatencyWindow(std::size_t capacity = 2048) : capacity_(capacity) {}
  void Add(double seconds);
  // Quantile q in [0, 1] of the window (nearest rank); 0 when empty.
  double Quantile(double q) const;
  double sum() const { return sum_; }
  std::uint64_t count() const { return count_; }

 private:
  std::size_t capacity_;
  std::vector<double> values_;
  std::size_t next_ = 0;
  double sum_ = 0;
  std::uint64_t count_ = 0;
};

// Thread-safe counters of the server. Routes are the matched patterns ("/v1/detect",
// "/v1/stream/{client}"), never raw paths: a client cannot grow the label set.
class ServerMetrics {
 public:
  void CountRequest(const std::string& route, int status, double seconds);
  // One detection's stages (seconds): decode, queue, detect, total, ...
  void CountStages(const std::map<std::string, double>& stage_seconds);
  void CountStreamFrame(bool dropped_one);
  void SetGauge(const std::string& name, double value);
  // The Prometheus text format (version 0.0.4).
  std::string Render() const;
  // Latency quantiles of one route (seconds), for the page and the load test.
  double RouteQuantile(const std::string& route, double q) const;

 private:
  mutable std::mutex mutex_;
  std::map<std::pair<std::string, int>, std::uint64_t> requests_;  // (route, status) -> count
  std::map<std::string, LatencyWindow> latency_;                   // route -> latencies
  std::map<std::string, LatencyWindow> stages_;                    // stage -> seconds
  std::map<std::string, double> gauges_;
  std::uint64_t stream_frames_ = 0, stream_dropped_ = 0;
};

}  // namespace pickpose
