#include "pickpose/server/server.h"

// After the Eigen headers (server.h): httplib.h pulls in <resolv.h>, whose _res macro breaks Eigen.
#include <httplib.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <ctime>
#include <deque>
#include <functional>
#include <map>
#include <mutex>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "pickpose/core/error.h"
#include "pickpose/io/image_io.h"
#include "pickpose/server/metrics.h"
#include "pickpose/eval/overlay.h"
#include "pickpose/server/page.h"

#ifndef PICKPOSE_VERSION
#define PICKPOSE_VERSION "0"
#endif

namespace pickpose {
namespace {

using Clock = std::chrono::steady_clock;
using json = nlohmann::json;

double MsBetween(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

// When the current request's headers were read (set by the pre-routing handler; one request at a
// time per connection thread).
thread_local Clock::time_point t_request_start;

std::string UtcNow() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  const int ms = static_cast<int>(std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count() % 1000);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[96];
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday,
                tm.tm_hour, tm.tm_min, tm.tm_sec, ms);
  return buf;
}

json PoseToJson(const Pose& p) { return json::parse(PoseJson(p)); }

json DetectionToJson(const ServedDetection& s, const std::optional<Pose>& base_from_camera) {
  json j;
  j["obj_id"] = s.obj_id;
  j["score"] = s.score;
  j["camera_from_object"] = PoseToJson(s.camera_from_object);
  j["base_from_object"] = s.base_from_object ? PoseToJson(*s.base_from_object) : json(nullptr);
  if (s.photo) {
    const AgreementJudgment& a = *s.photo;
    j["photo"] = {{"verdict", ToString(a.verdict)}, {"agree_fraction", a.agree_fraction},
                  {"behind_fraction", a.behind_fraction}, {"judged_px", a.judged}, {"reason", a.reason}};
  } else {
    j["photo"] = nullptr;
  }
  if (s.mask_check) {  // the keypoint (RGB) method's check (Eq. 5); the depth methods have none
    const ServedMaskCheck& m = *s.mask_check;
    j["mask_check"] = {{"accepted", m.accepted}, {"overlap", m.overlap}, {"sigma", m.sigma}, {"iou", m.iou},
                       {"segmented_px", m.segmented}, {"projected_px", m.projected}};
  } else {
    j["mask_check"] = nullptr;
  }
  if (s.grasp) {
    const SuctionGrasp& g = *s.grasp;
    const std::string frame = base_from_camera ? "base" : "camera";
    j["grasp"] = {{"gripper", "suction"}, {"feasible", g.feasible}, {"reason", g.reason}, {"frame", frame},
                  {"tool", PoseToJson(g.base_from_tool)}, {"pregrasp", PoseToJson(g.base_from_pregrasp)},
                  {"approach", {g.base_from_tool.linear()(0, 2), g.base_from_tool.linear()(1, 2), g.base_from_tool.linear()(2, 2)}},
                  {"min_support", g.min_support}};
  } else if (s.jaw_grasp) {
    const JawGrasp& g = *s.jaw_grasp;
    const std::string frame = base_from_camera ? "base" : "camera";
    const Pose base_from_object = base_from_camera ? *base_from_camera * s.camera_from_object : s.camera_from_object;
    json contacts = json::array();
    for (const Vec3d& c : g.contacts_in_object) {
      const Vec3d p = base_from_object * c;
      contacts.push_back({p.x(), p.y(), p.z()});
    }
    j["grasp"] = {{"gripper", "jaw"}, {"feasible", g.feasible}, {"reason", g.reason}, {"frame", frame},
                  {"tool", PoseToJson(g.base_from_tool)}, {"pregrasp", PoseToJson(g.base_from_pregrasp)},
                  {"approach", {g.base_from_tool.linear()(0, 2), g.base_from_tool.linear()(1, 2), g.base_from_tool.linear()(2, 2)}},
                  {"closing", {g.base_from_tool.linear()(0, 0), g.base_from_tool.linear()(1, 0), g.base_from_tool.linear()(2, 0)}},
                  {"opening", g.opening}, {"contact_width", g.contact_width},
                  {"contacts", g.feasible ? contacts : json::array()}};
  } else {
    j["grasp"] = nullptr;
  }
  const Detection& d = s.detection;
  j["details"] = {{"votes", d.votes},   {"fitness", d.fitness},       {"outline", d.outline},
                  {"seen", d.seen},     {"vote_share", d.vote_share}, {"probability", d.probability},
                  {"raw_score", d.score}};
  return j;
}

// ------------------------------------------------------------------------------ detection queue

// Detections run here, on `workers` threads: requests (at most max_requests waiting or running,
// else refused) and stream clients (at most one entry per client: the stream table guarantees
// it). The lanes alternate, so neither starves the other.
class DetectionQueue {
 public:
  DetectionQueue(int workers, int max_requests) : max_requests_(max_requests) {
    for (int i = 0; i < workers; ++i) threads_.emplace_back([this] { Loop(); });
  }
  ~DetectionQueue() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    cv_.notify_all();
    for (auto& t : threads_) t.join();
  }
  bool TrySubmit(std::function<void()> job) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (stop_ || requests_in_flight_ >= max_requests_) return false;
      ++requests_in_flight_;
      requests_.push_back(std::move(job));
    }
    cv_.notify_one();
    return true;
  }
  void SubmitStream(std::function<void()> job) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (stop_) return;
      streams_.push_back(std::move(job));
    }
    cv_.notify_one();
  }
  int requests_in_flight() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return requests_in_flight_;
  }
  int streams_waiting() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return static_cast<int>(streams_.size());
  }

 private:
  void Loop() {
    for (;;) {
      std::function<void()> job;
      bool request = false;
      {
        std::unique_lock<std::mutex> lock(mutex_);
        cv_.wait(lock, [&] { return stop_ || !requests_.empty() || !streams_.empty(); });
        if (stop_) return;
        const bool take_stream = !streams_.empty() && (requests_.empty() || stream_turn_);
        stream_turn_ = !take_stream;
        auto& lane = take_stream ? streams_ : requests_;
        job = std::move(lane.front());
        lane.pop_front();
        request = !take_stream;
      }
      job();  // jobs catch their own exceptions
      if (request) {
        std::lock_guard<std::mutex> lock(mutex_);
        --requests_in_flight_;
      }
    }
  }

  const int max_requests_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<std::function<void()>> requests_, streams_;
  int requests_in_flight_ = 0;
  bool stream_turn_ = false;
  bool stop_ = false;
  std::vector<std::thread> threads_;
};

// A detection's outcome, shared by the job and the request waiting for it (which may have given
// up at the time limit).
struct Outcome {
  std::mutex mutex;
  std::condition_variable cv;
  bool done = false;
  int status = 200;
  std::string error;
  DetectResult result;
  Clock::time_point started;
};

// What the page shows: the latest result, its frame and a picture drawn on demand.
struct Feed {
  std::mutex mutex;
  std::condition_variable cv;
  std::uint64_t seq = 0;
  std::string event;  // JSON of the latest result
  std::shared_ptr<const DetectRequest> request;
  std::vector<ServedDetection> detections;
  std::uint64_t picture_seq = 0;
  std::string picture;  // JPEG of picture_seq
};

struct Stream {
  // The waiting frame's fields, checked but not decoded: a frame that is replaced costs no decoding.
  std::shared_ptr<const std::map<std::string, std::string>> pending;
  bool scheduled = false;
  std::uint64_t received = 0, processed = 0, dropped = 0, failed = 0;
  std::string latest;  // JSON of the latest result ("" before the first)
  std::string last_error;
};

}  // namespace

std::string ServerVersion() {
  std::string v = std::string("pickpose ") + PICKPOSE_VERSION + " (cpp-httplib " + CPPHTTPLIB_VERSION + ")";
  return v;
}

struct PerceptionServer::Impl {
  std::shared_ptr<DetectionService> service;
  ServerOptions options;
  httplib::Server http;
  ServerMetrics metrics;
  std::unique_ptr<DetectionQueue> queue;
  Feed feed;
  std::mutex streams_mutex;
  std::map<std::string, Stream> streams;
  std::atomic<int> subscribers{0};
  std::atomic<bool> stopping{false};
  std::atomic<int> bound_port{-1};
  std::mutex log_mutex;
  std::FILE* log = nullptr;
  bool own_log = false;

  Impl(std::shared_ptr<DetectionService> s, const ServerOptions& o) : service(std::move(s)), options(o) {
    Require(service != nullptr, "serve: no detection service");
    Require(options.port >= 0 && options.port <= 65535, "serve: port ", options.port, " is not in 0..65535");
    Require(options.max_queue >= 1 && options.detect_workers >= 1 && options.http_threads >= 2 &&
                options.max_event_subscribers >= 1 && options.max_stream_clients >= 1,
            "serve: max_queue, detect_workers, max_event_subscribers and max_stream_clients must be >= 1, http_threads >= 2");
    Require(options.request_timeout_s > 0 && options.max_body > 0, "serve: request_timeout_s and max_body must be positive");
    if (options.log == "-") {
      log = stderr;
    } else if (!options.log.empty()) {
      log = std::fopen(options.log.c_str(), "a");
      Require(log != nullptr, options.log, ": cannot open the request log for appending");
      own_log = true;
    }
    queue = std::make_unique<DetectionQueue>(options.detect_workers, options.max_queue);
    Routes();
  }
  ~Impl() {
    if (own_log && log) std::fclose(log);
  }

  void Log(const json& line) {
    if (!log) return;
    const std::string text = line.dump() + "\n";
    std::lock_guard<std::mutex> lock(log_mutex);
    std::fputs(text.c_str(), log);
    std::fflush(log);
  }

  static void SendError(httplib::Response& res, int status, const std::string& message) {
    res.status = status;
    res.set_content(json{{"error", {{"status", status}, {"message", message}}}}.dump(), "application/json");
  }

  // The route pattern of a path, for metrics labels (never the raw path).
  static std::string RouteOf(const std::string& path) {
    if (path.rfind("/v1/stream/", 0) == 0)
      return path.size() > 7 && path.compare(path.size() - 7, 7, "/latest") == 0 ? "/v1/stream/{client}/latest"
                                                                                   : "/v1/stream/{client}";
    if (path.rfind("/v1/models/", 0) == 0) return "/v1/models/{obj_id}";
    if (path.rfind("/v1/view/", 0) == 0) return "/v1/view/latest.jpg";
    static const char* known[] = {"/", "/v1/health", "/v1/models", "/v1/detect", "/v1/events", "/v1/events/latest",
                                  "/v1/metrics", "/v1/openapi.json"};
    for (const char* k : known)
      if (path == k) return k;
    return "other";
  }

  // The multipart fields as the request parser takes them; a field given twice is refused.
  static std::map<std::string, std::string> Fields(const httplib::Request& req) {
    std::map<std::string, std::string> fields;
    for (const auto& [name, part] : req.files) {
      Require(fields.emplace(name, part.content).second, "field '", name, "' given twice");
    }
    return fields;
  }

  static void RequireMultipart(const httplib::Request& req) {
    const std::string type = req.get_header_value("Content-Type");
    Require(type.rfind("multipart/form-data", 0) == 0, "the body must be multipart/form-data (got '", type,
            "'): fields depth, camera and optional color, obj_ids, method, roi, base_from_camera, judge, grasp");
  }

  std::shared_ptr<DetectRequest> Parse(const httplib::Request& req) {
    RequireMultipart(req);
    return std::make_shared<DetectRequest>(ParseDetectRequest(Fields(req), options.limits));
  }

  // Runs one detection (on a queue thread); errors become the status the request answers with.
  void RunDetection(const std::shared_ptr<DetectRequest>& request, Outcome& out) {
    try {
      out.result = service->Detect(*request);
    } catch (const Error& e) {
      const std::string message = e.what();
      out.status = message.rfind("unknown object: ", 0) == 0 ? 404 : message.rfind("unknown method: ", 0) == 0 ? 400 : 422;
      out.error = message;
    } catch (const std::exception& e) {
      out.status = 500;
      out.error = std::string("internal error: ") + e.what();
    }
  }

  // The detection's own stages (detect, judge, grasp) into a timings_ms object.
  static void AddStages(const DetectResult& result, json& timings) {
    for (const auto& [stage, ms] : result.stage_ms) timings[stage] = ms;
  }

  json ResultJson(const DetectRequest& request, const DetectResult& result) const {
    json j;
    j["method"] = result.method;
    j["detections"] = json::array();
    for (const ServedDetection& s : result.detections) j["detections"].push_back(DetectionToJson(s, request.base_from_camera));
    j["dropped_shared"] = result.dropped_shared;
    j["frame"] = {{"width", request.frame.intrinsics.width}, {"height", request.frame.intrinsics.height},
                  {"color", !request.frame.color.Empty()}};
    return j;
  }

  void Publish(const std::shared_ptr<const DetectRequest>& request, const DetectResult& result, json event) {
    {
      std::lock_guard<std::mutex> lock(feed.mutex);
      event["seq"] = ++feed.seq;
      feed.event = event.dump();
      feed.request = request;
      feed.detections = result.detections;
    }
    feed.cv.notify_all();
  }

  // ----------------------------------------------------------------------------------- routes
  void Routes() {
    http.set_payload_max_length(options.max_body);
    http.set_read_timeout(static_cast<time_t>(options.read_timeout_s),
                          static_cast<time_t>((options.read_timeout_s - static_cast<time_t>(options.read_timeout_s)) * 1e6));
    http.set_write_timeout(10, 0);
    const int threads = options.http_threads;
    http.new_task_queue = [threads] { return new httplib::ThreadPool(static_cast<std::size_t>(threads)); };
    // Before the body is read: an oversized declared body is refused at once (cpp-httplib itself
    // would read and discard it first, then answer 413), and the connection is closed.
    http.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
      t_request_start = Clock::now();
      const std::string length = req.get_header_value("Content-Length");
      if (!length.empty() && std::strtoull(length.c_str(), nullptr, 10) > options.max_body) {
        SendError(res, 413, "request body of " + length + " bytes is larger than the server's limit of " +
                                std::to_string(options.max_body) + " bytes");
        res.set_header("Connection", "close");
        return httplib::Server::HandlerResponse::Handled;
      }
      return httplib::Server::HandlerResponse::Unhandled;
    });
    // Errors without a body (413 from the body limit, 404 of unknown routes, ...) get the JSON one.
    http.set_error_handler(httplib::Server::HandlerWithResponse([this](const httplib::Request& req, httplib::Response& res) {
      if (!res.body.empty()) return httplib::Server::HandlerResponse::Unhandled;
      const std::string message =
          res.status == 413 ? "request body larger than the server's limit of " + std::to_string(options.max_body) + " bytes"
          : res.status == 404 ? "no route " + req.method + " " + req.path + " (GET /v1/openapi.json lists them)"
          : res.status == 400 ? "malformed HTTP request"
                              : "HTTP status " + std::to_string(res.status);
      SendError(res, res.status, message);
      return httplib::Server::HandlerResponse::Handled;
    }));
    http.set_exception_handler([](const httplib::Request&, httplib::Response& res, std::exception_ptr ep) {
      try {
        std::rethrow_exception(ep);
      } catch (const Error& e) {
        SendError(res, 400, e.what());
      } catch (const std::exception& e) {
        SendError(res, 500, std::string("internal error: ") + e.what());
      } catch (...) {
        SendError(res, 500, "internal error");
      }
    });
    http.set_logger([this](const httplib::Request& req, const httplib::Response& res) {
      const double ms = MsBetween(t_request_start, Clock::now());
      const std::string route = RouteOf(req.path);
      if (route != "/v1/events") metrics.CountRequest(route, res.status, ms / 1000.0);
      json line = {{"ts", UtcNow()}, {"level", res.status >= 500 ? "error" : res.status >= 400 ? "warn" : "info"},
                   {"remote", req.remote_addr}, {"method", req.method}, {"path", req.path}, {"status", res.status},
                   {"ms", ms}, {"bytes_in", req.get_header_value("Content-Length").empty() ? std::size_t{0} : static_cast<std::size_t>(std::strtoull(req.get_header_value("Content-Length").c_str(), nullptr, 10))}, {"bytes_out", res.body.size()}};
      if (res.status >= 400 && res.body.size() < 2000) {
        const json body = json::parse(res.body, nullptr, false);
        if (body.is_object() && body.contains("error")) line["error"] = body["error"]["message"];
      }
      Log(line);
    });

    http.Get("/", [this](const httplib::Request&, httplib::Response& res) {
      std::string latest;
      {
        std::lock_guard<std::mutex> lock(feed.mutex);
        latest = feed.event;
      }
      res.set_header("Cache-Control", "no-store");
      res.set_content(ViewerPage(latest.empty() ? "null" : latest), "text/html; charset=utf-8");
    });
    http.Get("/v1/health", [](const httplib::Request&, httplib::Response& res) {
      res.set_content(json{{"status", "ok"}, {"version", ServerVersion()}}.dump(), "application/json");
    });
    http.Get("/v1/openapi.json", [](const httplib::Request&, httplib::Response& res) {
      res.set_content(OpenApiJson(), "application/json");
    });
    http.Get("/v1/models", [this](const httplib::Request&, httplib::Response& res) {
      res.set_content(service->ModelsJson().dump(), "application/json");
    });
    http.Post(R"(/v1/models/(\d{1,7}))", [this](const httplib::Request& req, httplib::Response& res) {
      const int id = std::stoi(req.matches[1].str());
      if (!service->models().objects.count(id)) {
        SendError(res, 404, "object " + std::to_string(id) + " is not in " + service->models().dir + "/models_info.json");
        return;
      }
      const auto t0 = Clock::now();
      service->LoadObject(id);
      res.set_content(json{{"obj_id", id}, {"loaded", true}, {"seconds", MsBetween(t0, Clock::now()) / 1000}}.dump(),
                      "application/json");
    });
    http.Get("/v1/metrics", [this](const httplib::Request&, httplib::Response& res) {
      metrics.SetGauge("queue_requests", queue->requests_in_flight());
      metrics.SetGauge("queue_streams", queue->streams_waiting());
      metrics.SetGauge("event_subscribers", subscribers.load());
      res.set_content(metrics.Render(), "text/plain; version=0.0.4");
    });
    http.Post("/v1/detect", [this](const httplib::Request& req, httplib::Response& res) { HandleDetect(req, res); });
    http.Post(R"(/v1/stream/([A-Za-z0-9_-]{1,64}))", [this](const httplib::Request& req, httplib::Response& res) {
      HandleStreamPost(req.matches[1].str(), req, res);
    });
    http.Get(R"(/v1/stream/([A-Za-z0-9_-]{1,64})/latest)", [this](const httplib::Request& req, httplib::Response& res) {
      const std::string client = req.matches[1].str();
      std::lock_guard<std::mutex> lock(streams_mutex);
      auto it = streams.find(client);
      if (it == streams.end()) {
        SendError(res, 404, "no stream '" + client + "' (POST /v1/stream/" + client + " starts one)");
        return;
      }
      res.set_content(StreamJson(client, it->second, true).dump(), "application/json");
    });
    http.Get("/v1/events/latest", [this](const httplib::Request&, httplib::Response& res) {
      std::lock_guard<std::mutex> lock(feed.mutex);
      res.set_content(feed.event.empty() ? std::string("{\"seq\":0}") : feed.event, "application/json");
    });
    http.Get("/v1/view/latest.jpg", [this](const httplib::Request&, httplib::Response& res) { HandlePicture(res); });
    http.Get("/v1/events", [this](const httplib::Request&, httplib::Response& res) { HandleEvents(res); });
  }

  json StreamJson(const std::string& client, const Stream& s, bool with_result) const {
    json j = {{"client", client}, {"received", s.received}, {"processed", s.processed}, {"dropped", s.dropped},
              {"failed", s.failed}, {"waiting", s.pending != nullptr}};
    if (!s.last_error.empty()) j["last_error"] = s.last_error;
    if (with_result) j["result"] = s.latest.empty() ? json(nullptr) : json::parse(s.latest);
    return j;
  }

  void HandleDetect(const httplib::Request& req, httplib::Response& res) {
    const auto handler_start = Clock::now();
    std::shared_ptr<DetectRequest> request;
    try {
      request = Parse(req);
    } catch (const Error& e) {
      SendError(res, 400, e.what());
      return;
    }
    auto out = std::make_shared<Outcome>();
    const auto submitted = Clock::now();
    const bool queued = queue->TrySubmit([this, request, out] {
      out->started = Clock::now();
      RunDetection(request, *out);
      {
        std::lock_guard<std::mutex> lock(out->mutex);
        out->done = true;
      }
      out->cv.notify_all();
    });
    if (!queued) {
      res.set_header("Retry-After", "1");
      SendError(res, 503, "the detection queue is full (" + std::to_string(options.max_queue) + " requests waiting or running); retry later");
      return;
    }
    {
      std::unique_lock<std::mutex> lock(out->mutex);
      const auto limit = std::chrono::duration<double>(options.request_timeout_s);
      if (!out->cv.wait_for(lock, limit, [&] { return out->done; })) {
        SendError(res, 504, "the detection did not finish within " + std::to_string(options.request_timeout_s) +
                                " s (it completes in the background; raise --request-timeout or send smaller frames)");
        return;
      }
    }
    if (out->status != 200) {
      SendError(res, out->status, out->error);
      return;
    }
    json body = ResultJson(*request, out->result);
    // receive: from the end of the headers to the handler (the body read and split into parts).
    json timings = {{"receive", MsBetween(t_request_start, handler_start)}, {"decode", request->decode_ms},
                    {"queue", MsBetween(submitted, out->started)}};
    AddStages(out->result, timings);
    double stages = 0;
    for (auto it = timings.begin(); it != timings.end(); ++it) stages += it.value().get<double>();
    const double total = MsBetween(t_request_start, Clock::now());
    timings["total"] = total;
    timings["overhead"] = std::max(0.0, total - stages);
    body["timings_ms"] = timings;
    std::map<std::string, double> stage_seconds;
    for (auto it = timings.begin(); it != timings.end(); ++it) stage_seconds[it.key()] = it.value().get<double>() / 1000;
    metrics.CountStages(stage_seconds);
    json event = body;
    event["source"] = "detect";
    event["time"] = UtcNow();
    Publish(request, out->result, event);
    res.set_content(body.dump(), "application/json");
  }

  void HandleStreamPost(const std::string& client, const httplib::Request& req, httplib::Response& res) {
    std::shared_ptr<const std::map<std::string, std::string>> fields;
    try {
      RequireMultipart(req);
      auto f = std::make_shared<std::map<std::string, std::string>>(Fields(req));
      CheckDetectFields(*f, options.limits);
      fields = std::move(f);
    } catch (const Error& e) {
      SendError(res, 400, e.what());
      return;
    }
    std::lock_guard<std::mutex> lock(streams_mutex);
    auto it = streams.find(client);
    if (it == streams.end()) {
      if (static_cast<int>(streams.size()) >= options.max_stream_clients) {
        SendError(res, 503, "already " + std::to_string(streams.size()) + " stream clients (the server's limit)");
        return;
      }
      it = streams.emplace(client, Stream{}).first;
    }
    Stream& s = it->second;
    ++s.received;
    const bool replaced = s.pending != nullptr;
    if (replaced) ++s.dropped;  // the waiting frame is older than this one: it is never detected
    metrics.CountStreamFrame(replaced);
    s.pending = fields;
    if (!s.scheduled) {
      s.scheduled = true;
      queue->SubmitStream([this, client] { RunStream(client); });
    }
    res.status = 202;
    res.set_content(StreamJson(client, s, false).dump(), "application/json");
  }

  void RunStream(const std::string& client) {
    std::shared_ptr<const std::map<std::string, std::string>> fields;
    {
      std::lock_guard<std::mutex> lock(streams_mutex);
      Stream& s = streams.at(client);
      fields = std::move(s.pending);
      s.pending = nullptr;
    }
    if (!fields) return;
    Outcome out;
    const auto t0 = Clock::now();
    auto request = std::make_shared<DetectRequest>();
    try {
      *request = ParseDetectRequest(*fields, options.limits);
      RunDetection(request, out);
    } catch (const Error& e) {  // checked on arrival; only the pixels themselves can fail here
      out.status = 400;
      out.error = e.what();
    }
    json body = out.status == 200 ? ResultJson(*request, out.result) : json{{"error", {{"status", out.status}, {"message", out.error}}}};
    json timings = {{"decode", request->decode_ms}};
    AddStages(out.result, timings);
    timings["total"] = MsBetween(t0, Clock::now());
    body["timings_ms"] = timings;
    json event = body;
    {
      std::lock_guard<std::mutex> lock(streams_mutex);
      Stream& s = streams.at(client);
      ++s.processed;
      if (out.status != 200) {
        ++s.failed;
        s.last_error = out.error;
      }
      s.latest = body.dump();
      event["stream"] = StreamJson(client, s, false);
      if (s.pending) {
        queue->SubmitStream([this, client] { RunStream(client); });
      } else {
        s.scheduled = false;
      }
    }
    if (out.status == 200) {
      event["source"] = "stream:" + client;
      event["time"] = UtcNow();
      Publish(request, out.result, event);
    }
  }

  void HandlePicture(httplib::Response& res) {
    std::shared_ptr<const DetectRequest> request;
    std::vector<ServedDetection> detections;
    std::uint64_t seq = 0;
    {
      std::lock_guard<std::mutex> lock(feed.mutex);
      if (!feed.request) {
        SendError(res, 404, "no frame yet (POST /v1/detect or /v1/stream/CLIENT first)");
        return;
      }
      if (feed.picture_seq == feed.seq) {
        res.set_content(feed.picture, "image/jpeg");
        return;
      }
      request = feed.request;
      detections = feed.detections;
      seq = feed.seq;
    }
    ImageU8 image = OverlayBase(request->frame);
    std::vector<OverlayItem> items;
    const Pose camera_from_base = request->base_from_camera ? request->base_from_camera->inverse() : Pose::Identity();
    std::vector<std::shared_ptr<const PpfModel>> keep;  // the points drawn stay alive while drawing
    for (std::size_t i = 0; i < detections.size() && i < 10; ++i) {
      const ServedDetection& d = detections[i];
      OverlayItem item;
      keep.push_back(service->model(d.obj_id));
      if (keep.back()) {
        item.model_points = &keep.back()->cloud().points;
        item.axis_length = 0.5 * keep.back()->diameter();
        item.point_radius = 0.6 * keep.back()->options().tau_d * keep.back()->diameter();
      }
      item.camera_from_object = d.camera_from_object;
      if (d.grasp && d.grasp->feasible) {
        item.camera_from_tool = camera_from_base * d.grasp->base_from_tool;
        item.camera_from_pregrasp = camera_from_base * d.grasp->base_from_pregrasp;
      } else if (d.jaw_grasp && d.jaw_grasp->feasible) {
        item.camera_from_tool = camera_from_base * d.jaw_grasp->base_from_tool;
        item.camera_from_pregrasp = camera_from_base * d.jaw_grasp->base_from_pregrasp;
      }
      items.push_back(item);
    }
    DrawOverlay(image, request->frame.intrinsics, items);
    std::string jpeg = EncodeJpeg(image, 85);
    {
      std::lock_guard<std::mutex> lock(feed.mutex);
      if (feed.seq == seq) {
        feed.picture = jpeg;
        feed.picture_seq = seq;
      }
    }
    res.set_header("Cache-Control", "no-store");
    res.set_content(std::move(jpeg), "image/jpeg");
  }

  void HandleEvents(httplib::Response& res) {
    if (subscribers.fetch_add(1) >= options.max_event_subscribers) {
      subscribers.fetch_sub(1);
      SendError(res, 503, "too many open event streams (" + std::to_string(options.max_event_subscribers) + ")");
      return;
    }
    res.set_header("Cache-Control", "no-store");
    auto last = std::make_shared<std::uint64_t>(0);
    res.set_chunked_content_provider(
        "text/event-stream",
        [this, last](std::size_t, httplib::DataSink& sink) {
          std::string chunk;
          {
            std::unique_lock<std::mutex> lock(feed.mutex);
            if (*last == 0 && feed.seq == 0) chunk = ": connected\n\n";
            if (chunk.empty() && feed.seq == *last)
              feed.cv.wait_for(lock, std::chrono::seconds(5), [&] { return stopping.load() || feed.seq != *last; });
            if (stopping) return false;
            if (feed.seq != *last) {
              *last = feed.seq;
              chunk = "id: " + std::to_string(feed.seq) + "\nevent: detection\ndata: " + feed.event + "\n\n";
            } else if (chunk.empty()) {
              chunk = ": keep-alive\n\n";  // also finds a closed connection
            }
          }
          if (!sink.is_writable()) return false;
          return sink.write(chunk.data(), chunk.size());
        },
        [this](bool) { subscribers.fetch_sub(1); });
  }
};

PerceptionServer::PerceptionServer(std::shared_ptr<DetectionService> service, const ServerOptions& options)
    : impl_(std::make_unique<Impl>(std::move(service), options)) {}

PerceptionServer::~PerceptionServer() {
  Stop();
  impl_->queue.reset();  // finishes the running detections before the service goes
}

int PerceptionServer::Bind() {
  if (impl_->bound_port >= 0) return impl_->bound_port;
  int port = impl_->options.port;
  if (port == 0) {
    port = impl_->http.bind_to_any_port(impl_->options.host.c_str());
  } else if (!impl_->http.bind_to_port(impl_->options.host.c_str(), port)) {
    port = -1;
  }
  Require(port > 0, "serve: cannot listen on ", impl_->options.host, ":", impl_->options.port,
          " (in use, or not an address of this machine)");
  impl_->bound_port = port;
  return port;
}

void PerceptionServer::Run() {
  Bind();
  impl_->Log({{"ts", UtcNow()}, {"level", "info"}, {"event", "listening"}, {"host", impl_->options.host},
              {"port", impl_->bound_port.load()}, {"version", ServerVersion()}});
  impl_->http.listen_after_bind();
}

void PerceptionServer::Stop() {
  impl_->stopping = true;
  impl_->feed.cv.notify_all();
  impl_->http.stop();
}

int PerceptionServer::port() const { return impl_->bound_port; }

}  // namespace pickpose
