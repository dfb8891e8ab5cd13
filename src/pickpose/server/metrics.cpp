#include "pickpose/server/metrics.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

namespace pickpose {

void LatencyWindow::Add(double seconds) {
  if (values_.size() < capacity_) {
    values_.push_back(seconds);
  } else {
    values_[next_] = seconds;
    next_ = (next_ + 1) % capacity_;
  }
  sum_ += seconds;
  ++count_;
}

double LatencyWindow::Quantile(double q) const {
  if (values_.empty()) return 0;
  std::vector<double> v = values_;
  const std::size_t rank = std::min(v.size() - 1, static_cast<std::size_t>(std::ceil(q * v.size())) - (q > 0 ? 1 : 0));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(rank), v.end());
  return v[rank];
}

void ServerMetrics::CountRequest(const std::string& route, int status, double seconds) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++requests_[{route, status}];
  latency_[route].Add(seconds);
}

void ServerMetrics::CountStages(const std::map<std::string, double>& stage_seconds) {
  std::lock_guard<std::mutex> lock(mutex_);
  for (const auto& [stage, s] : stage_seconds) stages_[stage].Add(s);
}

void ServerMetrics::CountStreamFrame(bool dropped_one) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++stream_frames_;
  if (dropped_one) ++stream_dropped_;
}

void ServerMetrics::SetGauge(const std::string& name, double value) {
  std::lock_guard<std::mutex> lock(mutex_);
  gauges_[name] = value;
}

double ServerMetrics::RouteQuantile(const std::string& route, double q) const {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = latency_.find(route);
  return it == latency_.end() ? 0.0 : it->second.Quantile(q);
}

namespace {
std::string Number(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}
// Label values escaped as the exposition format wants (backslash, quote, newline).
std::string Label(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '\\' || c == '"') out += '\\';
    if (c == '\n') {
      out += "\\n";
      continue;
    }
    out += c;
  }
  return out;
}
// A summary metric: one series per label value, quantiles 0.5, 0.9, 0.99 plus _sum and _count.
void Summary(std::ostream& out, const std::string& name, const std::string& help, const std::string& label,
             const std::map<std::string, LatencyWindow>& windows) {
  out << "# HELP " << name << " " << help << "\n# TYPE " << name << " summary\n";
  for (const auto& [value, w] : windows) {
    const std::string l = label + "=\"" + Label(value) + "\"";
    for (double q : {0.5, 0.9, 0.99}) out << name << "{" << l << ",quantile=\"" << q << "\"} " << Number(w.Quantile(q)) << "\n";
    out << name << "_sum{" << l << "} " << Number(w.sum()) << "\n" << name << "_count{" << l << "} " << w.count() << "\n";
  }
}

}  // namespace

std::string ServerMetrics::Render() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::ostringstream out;
  out << "# HELP pickpose_requests_total HTTP requests by route and status.\n"
      << "# TYPE pickpose_requests_total counter\n";
  std::uint64_t errors = 0;
  for (const auto& [key, n] : requests_) {
    out << "pickpose_requests_total{route=\"" << Label(key.first) << "\",status=\"" << key.second << "\"} " << n << "\n";
    if (key.second >= 400) errors += n;
  }
  out << "# HELP pickpose_request_errors_total HTTP requests answered with a 4xx or 5xx status.\n"
      << "# TYPE pickpose_request_errors_total counter\n"
      << "pickpose_request_errors_total " << errors << "\n";
  Summary(out, "pickpose_request_duration_seconds", "Request latency by route (quantiles over the latest 2048).",
          "route", latency_);
  Summary(out, "pickpose_stage_duration_seconds", "Detection stages (receive, decode, queue, detect, ...).", "stage",
          stages_);
  out << "# HELP pickpose_stream_frames_total Frames posted to streams.\n"
      << "# TYPE pickpose_stream_frames_total counter\n"
      << "pickpose_stream_frames_total " << stream_frames_ << "\n"
      << "# HELP pickpose_stream_dropped_total Stream frames replaced by a newer one before detection.\n"
      << "# TYPE pickpose_stream_dropped_total counter\n"
      << "pickpose_stream_dropped_total " << stream_dropped_ << "\n";
  for (const auto& [name, v] : gauges_)
    out << "# TYPE pickpose_" << name << " gauge\npickpose_" << name << " " << Number(v) << "\n";
  return out.str();
}

}  // namespace pickpose
