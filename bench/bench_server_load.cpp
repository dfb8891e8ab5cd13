// bench_server_load: a load client for `pickpose serve`, run from a second process on loopback
// (scripts/bench-server runs it; docs/server.md has the results). It measures, it does not assert.
//
//   bench_server_load --port P --rgb RGB --depth DEPTH --camera JSON_TEXT [--obj-ids 8,14]
//                     --mode detect|stream|soak [--requests N] [--fps 30] [--seconds 20]
//                     [--downscale 4] [--server-pid PID]
//
// detect: N sequential POST /v1/detect; the client's wall time per request and the server's own
//         timings (receive, decode, queue, detect, overhead), medians and p90.
// stream: POST /v1/stream/bench at --fps for --seconds; the posts' latency, the frames the
//         server processed and dropped, and whether anything waited beyond one frame.
// soak:   N sequential detections of a --downscale'd frame; errors, and the server's resident
//         memory (from /proc/PID/status) after the first 10 % and at the end.
// pickpose (Eigen) first: httplib.h pulls in <resolv.h>, whose _res macro breaks Eigen's headers.
#include "pickpose/io/image_io.h"

#include <httplib.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

namespace {

using Clock = std::chrono::steady_clock;
using json = nlohmann::json;

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * (v.size() - 1) + 0.5))];
}

long RssKb(int pid) {
  if (pid <= 0) return -1;
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::stol(line.substr(6));
  return -1;
}

struct Frame {
  std::string depth, color, camera;
};

// Every `factor`-th pixel (nearest), intrinsics scaled to match.
Frame Downscale(const Frame& f, int factor) {
  if (factor <= 1) return f;
  const pickpose::ImageU16 depth = pickpose::DecodeImageU16(f.depth, "depth");
  const pickpose::ImageU8 color = f.color.empty() ? pickpose::ImageU8() : pickpose::DecodeImageU8(f.color, "color");
  pickpose::ImageU16 d(depth.width / factor, depth.height / factor, 1);
  pickpose::ImageU8 c(d.width, d.height, 3, 0);
  for (int v = 0; v < d.height; ++v)
    for (int u = 0; u < d.width; ++u) {
      d.At(u, v) = depth.At(u * factor, v * factor);
      if (!color.Empty())
        for (int ch = 0; ch < 3; ++ch) c.At(u, v, ch) = color.At(u * factor, v * factor, ch);
    }
  json cam = json::parse(f.camera);
  for (const char* k : {"fx", "fy"}) cam[k] = cam[k].get<double>() / factor;
  for (const char* k : {"cx", "cy"}) cam[k] = (cam[k].get<double>() + 0.5) / factor - 0.5;
  cam.erase("width");
  cam.erase("height");
  return {pickpose::EncodePng(d), color.Empty() ? std::string() : pickpose::EncodePng(c), cam.dump()};
}

httplib::MultipartFormDataItems Form(const Frame& f, const std::string& obj_ids) {
  httplib::MultipartFormDataItems items = {{"depth", f.depth, "depth.png", "image/png"}, {"camera", f.camera, "", ""}};
  if (!f.color.empty()) items.push_back({"color", f.color, "color.png", "image/png"});
  if (!obj_ids.empty()) items.push_back({"obj_ids", obj_ids, "", ""});
  return items;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"load client for pickpose serve"};
  int port = 8080, requests = 20, pid = 0, downscale = 1;
  double fps = 30, seconds = 20;
  std::string rgb, depth, camera, obj_ids, roi, mode = "detect";
  app.add_option("--port", port);
  app.add_option("--rgb", rgb);
  app.add_option("--depth", depth)->required();
  app.add_option("--camera", camera, "camera JSON text (fx, fy, cx, cy, depth_scale)")->required();
  app.add_option("--obj-ids", obj_ids);
  app.add_option("--roi", roi, "u0,v0,u1,v1 sent with each frame (after --downscale)");
  app.add_option("--mode", mode)->check(CLI::IsMember({"detect", "stream", "soak"}));
  app.add_option("--requests", requests);
  app.add_option("--fps", fps);
  app.add_option("--seconds", seconds);
  app.add_option("--downscale", downscale);
  app.add_option("--server-pid", pid);
  CLI11_PARSE(app, argc, argv);

  Frame frame{ReadFile(depth), rgb.empty() ? std::string() : ReadFile(rgb), camera};
  frame = Downscale(frame, downscale);
  httplib::Client client("127.0.0.1", port);
  client.set_read_timeout(120, 0);
  httplib::MultipartFormDataItems form = Form(frame, obj_ids);
  if (!roi.empty()) form.push_back({"roi", roi, "", ""});
  std::size_t body_bytes = 0;
  for (const auto& item : form) body_bytes += item.content.size();
  json report = {{"mode", mode}, {"body_bytes", body_bytes}};

  if (mode == "detect" || mode == "soak") {
    std::vector<double> wall, receive, decode, queue, detect, overhead, total;
    int errors = 0;
    long rss_early = -1;
    const long rss_start = RssKb(pid);
    for (int i = 0; i < requests; ++i) {
      const auto t0 = Clock::now();
      auto res = client.Post("/v1/detect", form);
      const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
      if (!res || res->status != 200) {
        ++errors;
        if (errors <= 3) std::cerr << "request " << i << ": " << (res ? res->body : httplib::to_string(res.error())) << "\n";
        continue;
      }
      const json t = json::parse(res->body)["timings_ms"];
      wall.push_back(ms);
      receive.push_back(t.value("receive", 0.0));
      decode.push_back(t.value("decode", 0.0));
      queue.push_back(t.value("queue", 0.0));
      detect.push_back(t.value("detect", 0.0));
      overhead.push_back(t.value("overhead", 0.0));
      total.push_back(t.value("total", 0.0));
      if (i + 1 == std::max(1, requests / 10)) rss_early = RssKb(pid);
    }
    const auto stats = [](const std::vector<double>& v) { return json{{"median", Quantile(v, 0.5)}, {"p90", Quantile(v, 0.9)}, {"max", Quantile(v, 1.0)}}; };
    std::vector<double> own(receive.size());  // the server's own cost: receive + overhead, decoding excluded
    for (std::size_t i = 0; i < own.size(); ++i) own[i] = receive[i] + queue[i] + overhead[i];
    std::vector<double> outside(wall.size());  // client wall time beyond the server's total
    for (std::size_t i = 0; i < outside.size(); ++i) outside[i] = wall[i] - total[i];
    report["requests"] = requests;
    report["errors"] = errors;
    report["client_wall_ms"] = stats(wall);
    report["server_ms"] = {{"receive", stats(receive)}, {"decode", stats(decode)}, {"queue", stats(queue)},
                           {"detect", stats(detect)},   {"overhead", stats(overhead)}, {"total", stats(total)},
                           {"own_excluding_decode", stats(own)}};
    report["client_beyond_server_total_ms"] = stats(outside);
    report["server_rss_kb"] = {{"start", rss_start}, {"after_10_percent", rss_early}, {"end", RssKb(pid)}};
  } else {
    const std::string path = "/v1/stream/bench";
    const auto period = std::chrono::duration<double>(1.0 / fps);
    const auto start = Clock::now();
    std::vector<double> post_ms;
    int posted = 0, errors = 0;
    long rss_start = RssKb(pid);
    int max_waiting_seen = 0;
    for (auto next = start; std::chrono::duration<double>(Clock::now() - start).count() < seconds; next += std::chrono::duration_cast<Clock::duration>(period)) {
      std::this_thread::sleep_until(next);
      const auto t0 = Clock::now();
      auto res = client.Post(path, form);
      post_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
      if (!res || res->status != 202) {
        ++errors;
        continue;
      }
      ++posted;
      max_waiting_seen = std::max(max_waiting_seen, json::parse(res->body)["waiting"].get<bool>() ? 1 : 0);
    }
    const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
    json latest;
    for (int i = 0; i < 600; ++i) {  // until the last frame is processed
      auto res = client.Get(path + "/latest");
      if (res && res->status == 200) {
        latest = json::parse(res->body);
        if (latest["processed"].get<int>() + latest["dropped"].get<int>() == latest["received"].get<int>()) break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    auto metrics = client.Get("/v1/metrics");
    report["fps_asked"] = fps;
    report["fps_posted"] = posted / elapsed;
    report["posted"] = posted;
    report["errors"] = errors;
    report["post_ms"] = {{"median", Quantile(post_ms, 0.5)}, {"p99", Quantile(post_ms, 0.99)}, {"max", Quantile(post_ms, 1.0)}};
    report["stream"] = latest.is_null() ? json(nullptr) : json{{"received", latest["received"]}, {"processed", latest["processed"]},
                                                                {"dropped", latest["dropped"]}, {"failed", latest["failed"]}};
    report["detections_per_s"] = latest.is_null() ? 0.0 : latest["processed"].get<double>() / elapsed;
    report["server_rss_kb"] = {{"start", rss_start}, {"end", RssKb(pid)}};
    report["metrics_ok"] = metrics && metrics->status == 200;
  }
  std::cout << report.dump() << std::endl;
  return 0;
}
