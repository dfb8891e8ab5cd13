// End-to-end tests of the perception server: a real server on loopback, a real HTTP client
// (cpp-httplib's), real frames rendered from the LM-O models; the page in headless Chromium.
#include "pickpose/server/server.h"

#include <arpa/inet.h>
#include <gtest/gtest.h>

#include <cmath>
#include <httplib.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <thread>

#include <nlohmann/json.hpp>

#include "pickpose/core/error.h"
#include "pickpose/eval/pose_error.h"
#include "pickpose/io/image_io.h"
#include "pickpose/io/test_util.h"
#include "pickpose/ppf/test_scene.h"

namespace pickpose {
namespace {

namespace ts = testing_scene;
using json = nlohmann::json;

const std::string kLmoModels = std::string(PICKPOSE_SHARED_DATA) + "/lmo/models";
bool HaveLmo() { return std::filesystem::exists(kLmoModels + "/models_info.json"); }
// The shipped keypoint network of the LM-O cat (data/weights/), in builds with the keypoint method.
bool HaveKeypointWeights() {
  return std::filesystem::exists(std::string(PICKPOSE_SOURCE_DIR) + "/data/weights/keypoints_obj_000006.pkw") &&
         DetectionServiceHasKeypoints();
}

struct Frame {
  std::string depth_png, color_png, camera;
  Pose cat;
};

// The LM-O cat (obj 6) on a tabletop, rendered at the LM-O Kinect's intrinsics.
const Frame& CatFrame() {
  static const Frame frame = [] {
    const BopModels models = ReadBopModels(kLmoModels);
    Rng rng(11);
    ts::SceneObject cat;
    cat.surface = ts::DenseSurface(models.Load(6), 0.0015, rng);
    cat.camera_from_object.linear() = Eigen::AngleAxisd(0.5, Vec3d(0.2, 1, 0.3).normalized()).toRotationMatrix();
    cat.camera_from_object.translation() = Vec3d(0.03, -0.02, 0.78);
    cat.id = 1;
    const ts::RenderedScene scene = ts::Render({cat}, ts::LmoIntrinsics(), 0.9, true, rng);
    Frame f;
    f.depth_png = EncodePng(DepthToRaw(scene.frame.depth, 1.0));
    ImageU8 color = scene.frame.color.Empty() ? ImageU8(640, 480, 3, 128) : scene.frame.color;
    f.color_png = EncodePng(color);
    const Intrinsics k = ts::LmoIntrinsics();
    f.camera = json{{"fx", k.fx}, {"fy", k.fy}, {"cx", k.cx}, {"cy", k.cy}, {"depth_scale", 1.0}}.dump();
    f.cat = cat.camera_from_object;
    return f;
  }();
  return frame;
}

httplib::MultipartFormDataItems Form(const Frame& f, std::vector<std::pair<std::string, std::string>> extra = {}) {
  httplib::MultipartFormDataItems items = {{"depth", f.depth_png, "depth.png", "image/png"},
                                           {"color", f.color_png, "color.png", "image/png"},
                                           {"camera", f.camera, "", ""}};
  for (auto& [name, value] : extra) items.push_back({name, value, "", ""});
  return items;
}

// One server for the suite (databases built once): the cat and the duck, PPF.
class Server : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!HaveLmo()) return;
    cache_ = std::make_unique<testing::TempDir>();
    ServiceOptions s;
    s.models_dir = kLmoModels;
    s.cache_dir = cache_->File("cache");
    s.obj_ids = {6, 9};
    s.threads = 2;
    if (HaveKeypointWeights()) s.methods = {"ppf", "keypoints"};
    service_ = std::make_shared<DetectionService>(s);
    ServerOptions o;
    o.port = 0;
    o.log = "";
    server_ = std::make_unique<PerceptionServer>(service_, o);
    port_ = server_->Bind();
    thread_ = std::thread([] { server_->Run(); });
  }
  static void TearDownTestSuite() {
    if (!server_) return;
    server_->Stop();
    thread_.join();
    server_.reset();
    service_.reset();
    cache_.reset();
  }
  void SetUp() override {
    if (!HaveLmo()) GTEST_SKIP() << "no LM-O models in ../shared/data";
  }
  static httplib::Client Client() {
    httplib::Client c("127.0.0.1", port_);
    c.set_read_timeout(60, 0);
    return c;
  }

  static std::unique_ptr<testing::TempDir> cache_;
  static std::shared_ptr<DetectionService> service_;
  static std::unique_ptr<PerceptionServer> server_;
  static std::thread thread_;
  static int port_;
};
std::unique_ptr<testing::TempDir> Server::cache_;
std::shared_ptr<DetectionService> Server::service_;
std::unique_ptr<PerceptionServer> Server::server_;
std::thread Server::thread_;
int Server::port_ = 0;

TEST_F(Server, HealthModelsAndOpenApi) {
  auto c = Client();
  auto health = c.Get("/v1/health");
  ASSERT_TRUE(health);
  EXPECT_EQ(health->status, 200);
  EXPECT_EQ(json::parse(health->body)["status"], "ok");
  auto models = c.Get("/v1/models");
  ASSERT_TRUE(models);
  const json m = json::parse(models->body);
  EXPECT_EQ(m["default_method"], "ppf");
  int loaded = 0;
  for (const auto& o : m["objects"]) loaded += o["loaded"].get<bool>();
  EXPECT_EQ(loaded, 2);
  auto api = c.Get("/v1/openapi.json");
  ASSERT_TRUE(api);
  const json doc = json::parse(api->body);
  EXPECT_EQ(doc["openapi"], "3.0.3");
  EXPECT_TRUE(doc["paths"].contains("/v1/detect"));
  EXPECT_TRUE(doc["paths"].contains("/v1/stream/{client}"));
}

TEST_F(Server, DetectRoundTripFindsTheCatInBothFrames) {
  auto c = Client();
  const Frame& f = CatFrame();
  auto res = c.Post("/v1/detect", Form(f, {{"obj_ids", "6,9"}}));
  ASSERT_TRUE(res);
  ASSERT_EQ(res->status, 200) << res->body;
  const json body = json::parse(res->body);
  ASSERT_FALSE(body["detections"].empty());
  double last = 1e9;
  for (const auto& d : body["detections"]) {  // sorted by descending score
    EXPECT_LE(d["score"].get<double>(), last);
    last = d["score"].get<double>();
    EXPECT_TRUE(d["base_from_object"].is_null());
  }
  const json best = body["detections"][0];
  EXPECT_EQ(best["obj_id"], 6);
  Pose p = Pose::Identity();
  for (int i = 0; i < 9; ++i) p.linear()(i / 3, i % 3) = best["camera_from_object"]["R"][i];
  for (int i = 0; i < 3; ++i) p.translation()(i) = best["camera_from_object"]["t"][i];
  const double d = service_->models().object(6).diameter;
  EXPECT_LT(Add(service_->model(6)->cloud().points, p, f.cat), 0.1 * d);
  for (const char* stage : {"decode", "queue", "detect", "total", "overhead"})
    EXPECT_TRUE(body["timings_ms"].contains(stage)) << stage;

  // With base_from_camera the base-frame pose is base_from_camera * camera_from_object (Eq. 10).
  auto res2 = c.Post("/v1/detect", Form(f, {{"obj_ids", "6"},
                                            {"base_from_camera", R"({"R": [0,-1,0, 1,0,0, 0,0,1], "t": [0.5, 0, 1.2]})"},
                                            {"judge", "1"}, {"max_detections", "1"}}));
  ASSERT_TRUE(res2);
  ASSERT_EQ(res2->status, 200) << res2->body;
  const json b2 = json::parse(res2->body);
  ASSERT_EQ(b2["detections"].size(), 1u);
  const json d2 = b2["detections"][0];
  const double tx = d2["camera_from_object"]["t"][0], ty = d2["camera_from_object"]["t"][1];
  EXPECT_NEAR(d2["base_from_object"]["t"][0].get<double>(), 0.5 - ty, 1e-9);
  EXPECT_NEAR(d2["base_from_object"]["t"][1].get<double>(), tx, 1e-9);
  EXPECT_EQ(d2["photo"]["verdict"], "real");
  EXPECT_TRUE(b2["timings_ms"].contains("judge"));

  // grasp=jaw with a camera looking straight down: a 2F-85 grasp from above in the base frame,
  // its contacts on the model at the pose, the opening within the stroke.
  auto res3 = c.Post("/v1/detect", Form(f, {{"obj_ids", "6"},
                                            {"base_from_camera", R"({"R": [1,0,0, 0,-1,0, 0,0,-1], "t": [0.5, 0, 1.2]})"},
                                            {"grasp", "jaw"}, {"max_detections", "1"}}));
  ASSERT_TRUE(res3);
  ASSERT_EQ(res3->status, 200) << res3->body;
  const json g = json::parse(res3->body)["detections"][0]["grasp"];
  ASSERT_TRUE(g.is_object()) << res3->body;
  EXPECT_EQ(g["gripper"], "jaw");
  EXPECT_EQ(g["frame"], "base");
  ASSERT_TRUE(g["feasible"].get<bool>()) << g.dump();
  EXPECT_NEAR(g["approach"][2].get<double>(), -1.0, 1e-9);
  EXPECT_GT(g["opening"].get<double>(), g["contact_width"].get<double>());
  EXPECT_LE(g["opening"].get<double>(), 0.085);
  ASSERT_EQ(g["contacts"].size(), 2u);
  const double gap = std::hypot(g["contacts"][0][0].get<double>() - g["contacts"][1][0].get<double>(),
                                g["contacts"][0][1].get<double>() - g["contacts"][1][1].get<double>());
  EXPECT_NEAR(gap, g["contact_width"].get<double>(), 0.01);
  EXPECT_NEAR(g["pregrasp"]["t"][2].get<double>() - g["tool"]["t"][2].get<double>(), 0.20, 1e-9);
  auto bad = c.Post("/v1/detect", Form(f, {{"grasp", "magnet"}}));
  ASSERT_TRUE(bad);
  EXPECT_EQ(bad->status, 400);
  EXPECT_NE(bad->body.find("jaw"), std::string::npos) << bad->body;
}

TEST_F(Server, MalformedRequestsGet4xxAndTheServerKeepsServing) {
  auto c = Client();
  const Frame& f = CatFrame();
  const auto expect = [&](const httplib::Result& res, int status, const std::string& text) {
    ASSERT_TRUE(res);
    EXPECT_EQ(res->status, status) << res->body;
    const json body = json::parse(res->body, nullptr, false);
    ASSERT_TRUE(body.is_object()) << res->body;
    EXPECT_NE(body["error"]["message"].get<std::string>().find(text), std::string::npos) << res->body;
  };
  httplib::MultipartFormDataItems bad_png = Form(f);
  bad_png[0].content = "\x89PNG\r\n\x1a\n not really";
  expect(c.Post("/v1/detect", bad_png), 400, "field 'depth'");
  httplib::MultipartFormDataItems small_color = Form(f);
  small_color[1].content = EncodePng(ImageU8(320, 240, 3, 0));
  expect(c.Post("/v1/detect", small_color), 400, "field 'color' is 320x240 but field 'depth' is 640x480");
  expect(c.Post("/v1/detect", Form(f, {{"obj_ids", "42"}})), 404, "42 is not loaded");
  expect(c.Post("/v1/detect", Form(f, {{"method", "sift"}})), 400, "'sift' is not served");
  httplib::MultipartFormDataItems no_camera = Form(f);
  no_camera.pop_back();
  expect(c.Post("/v1/detect", no_camera), 400, "field 'camera' is missing");
  httplib::MultipartFormDataItems bad_k = Form(f);
  bad_k[2].content = R"({"fx": 0, "fy": 572, "cx": 325, "cy": 242, "depth_scale": 1})";
  expect(c.Post("/v1/detect", bad_k), 400, "focal lengths");
  expect(c.Post("/v1/detect", "{}", "application/json"), 400, "multipart/form-data");
  expect(c.Post("/v1/models/77"), 404, "not in");
  expect(c.Get("/v1/nothing"), 404, "no route");
  expect(c.Get("/v1/stream/nobody/latest"), 404, "no stream 'nobody'");

  // An oversized body is refused from its Content-Length, before the body is sent or read.
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  ASSERT_GE(fd, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<std::uint16_t>(port_));
  inet_pton(AF_INET, "127.0.0.1", &addr.sin_addr);
  ASSERT_EQ(connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
  const std::string head = "POST /v1/detect HTTP/1.1\r\nHost: x\r\nContent-Type: multipart/form-data; boundary=b\r\n"
                           "Content-Length: 100000000\r\n\r\n";
  ASSERT_EQ(send(fd, head.data(), head.size(), 0), static_cast<ssize_t>(head.size()));
  char buf[512] = {0};
  const ssize_t n = recv(fd, buf, sizeof buf - 1, 0);
  close(fd);
  ASSERT_GT(n, 0);
  EXPECT_EQ(std::string(buf).rfind("HTTP/1.1 413", 0), 0u) << buf;

  auto health = c.Get("/v1/health");
  ASSERT_TRUE(health);
  EXPECT_EQ(health->status, 200);
  auto metrics = c.Get("/v1/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_NE(metrics->body.find("pickpose_requests_total{route=\"/v1/detect\",status=\"400\"}"), std::string::npos);
  EXPECT_NE(metrics->body.find("pickpose_request_duration_seconds{route=\"/v1/detect\",quantile=\"0.5\"}"), std::string::npos);
}

TEST_F(Server, StreamReplacesWaitingFramesInsteadOfQueueing) {
  auto c = Client();
  const Frame& f = CatFrame();
  const int posted = 12;
  for (int i = 0; i < posted; ++i) {
    auto res = c.Post("/v1/stream/cam0", Form(f, {{"obj_ids", "6"}}));
    ASSERT_TRUE(res);
    ASSERT_EQ(res->status, 202) << res->body;
  }
  json latest;
  for (int tries = 0; tries < 600; ++tries) {  // up to 60 s
    auto res = c.Get("/v1/stream/cam0/latest");
    ASSERT_TRUE(res);
    latest = json::parse(res->body);
    if (!latest["waiting"].get<bool>() && latest["processed"].get<int>() + latest["dropped"].get<int>() == posted) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  EXPECT_EQ(latest["received"], posted);
  EXPECT_EQ(latest["processed"].get<int>() + latest["dropped"].get<int>(), posted);
  EXPECT_GT(latest["dropped"].get<int>(), 0);  // posting is far faster than detecting
  EXPECT_LT(latest["processed"].get<int>(), posted);
  ASSERT_FALSE(latest["result"].is_null());
  EXPECT_EQ(latest["result"]["detections"][0]["obj_id"], 6);
  auto metrics = c.Get("/v1/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_NE(metrics->body.find("pickpose_stream_dropped_total "), std::string::npos);
}

// The keypoint (RGB) method: colour only (no depth field), the mask check in each detection.
TEST_F(Server, KeypointMethodReadsColourOnly) {
  if (!HaveKeypointWeights()) GTEST_SKIP() << "no keypoint method in this build";
  auto c = Client();
  const Frame& f = CatFrame();
  httplib::MultipartFormDataItems form = {{"color", f.color_png, "color.png", "image/png"},
                                          {"camera", f.camera, "", ""},
                                          {"method", "keypoints", "", ""}};
  auto res = c.Post("/v1/detect", form);
  ASSERT_TRUE(res);
  ASSERT_EQ(res->status, 200) << res->body;
  const json body = json::parse(res->body);
  EXPECT_EQ(body["method"], "keypoints");
  for (const auto& d : body["detections"]) {
    EXPECT_EQ(d["obj_id"], 6);
    ASSERT_TRUE(d["mask_check"].is_object());
    EXPECT_EQ(d["mask_check"]["sigma"], 0.85);
  }
  form.push_back({"obj_ids", "9", "", ""});  // the duck has no keypoint weights
  auto duck = c.Post("/v1/detect", form);
  ASSERT_TRUE(duck);
  EXPECT_EQ(duck->status, 404) << duck->body;
  EXPECT_NE(duck->body.find("has no keypoint weights"), std::string::npos) << duck->body;
}

TEST_F(Server, EventsCarryEachResult) {
  auto c = Client();
  ASSERT_EQ(c.Post("/v1/detect", Form(CatFrame(), {{"obj_ids", "6"}}))->status, 200);
  auto latest = c.Get("/v1/events/latest");
  ASSERT_TRUE(latest);
  const json e = json::parse(latest->body);
  EXPECT_GT(e["seq"].get<int>(), 0);
  EXPECT_EQ(e["detections"][0]["obj_id"], 6);
  auto picture = c.Get("/v1/view/latest.jpg");
  ASSERT_TRUE(picture);
  EXPECT_EQ(picture->status, 200);
  const ImageU8 jpeg = DecodeImageU8(picture->body, "latest.jpg");
  EXPECT_EQ(jpeg.width, 640);
  // The live feed: the first event of a new subscriber is the latest result.
  std::string received;
  auto sse = Client();
  auto res = sse.Get("/v1/events", [&](const char* data, std::size_t n) {
    received.append(data, n);
    return received.find("event: detection") == std::string::npos;  // stop once one arrived
  });
  EXPECT_NE(received.find("event: detection"), std::string::npos);
  EXPECT_NE(received.find("\"obj_id\":6"), std::string::npos);
}

// The page, loaded in headless Chromium, shows the detection posted before (asserted on its DOM).
TEST_F(Server, PageShowsTheDetectionInHeadlessChromium) {
  const char* browser = std::filesystem::exists("/usr/bin/chromium") ? "/usr/bin/chromium" : nullptr;
  if (!browser) GTEST_SKIP() << "no /usr/bin/chromium (scripts/install-deps installs it)";
  auto c = Client();
  ASSERT_EQ(c.Post("/v1/detect", Form(CatFrame(), {{"obj_ids", "6"}}))->status, 200);
  testing::TempDir dir;
  const std::string dom = dir.File("dom.html");
  const std::string cmd = std::string(browser) +
                          " --headless --no-sandbox --disable-gpu --disable-dev-shm-usage --user-data-dir=" + dir.File("profile") +
                          " --timeout=3000 --dump-dom http://127.0.0.1:" + std::to_string(port_) + "/ > " + dom +
                          " 2> " + dir.File("stderr.txt");
  ASSERT_EQ(std::system(cmd.c_str()), 0) << testing::ReadText(dir.File("stderr.txt"));
  const std::string html = testing::ReadText(dom);
  EXPECT_NE(html.find("class=\"detection\" data-obj-id=\"6\""), std::string::npos) << html.substr(0, 3000);
  EXPECT_NE(html.find("latest.jpg?seq="), std::string::npos);
}

// Limits: a detection past the time limit gets 504, and while it still runs the full queue 503.
TEST(ServerLimits, TimeLimitAndFullQueue) {
  if (!HaveLmo()) GTEST_SKIP() << "no LM-O models in ../shared/data";
  testing::TempDir dir;
  ServiceOptions s;
  s.models_dir = kLmoModels;
  s.cache_dir = dir.File("cache");
  s.obj_ids = {6};
  s.threads = 1;
  auto service = std::make_shared<DetectionService>(s);
  ServerOptions o;
  o.port = 0;
  o.log = "";
  o.max_queue = 1;
  o.request_timeout_s = 0.001;
  PerceptionServer server(service, o);
  const int port = server.Bind();
  std::thread t([&] { server.Run(); });
  httplib::Client c("127.0.0.1", port);
  auto slow = c.Post("/v1/detect", Form(CatFrame()));
  ASSERT_TRUE(slow);
  EXPECT_EQ(slow->status, 504) << slow->body;
  auto full = c.Post("/v1/detect", Form(CatFrame()));
  ASSERT_TRUE(full);
  EXPECT_EQ(full->status, 503) << full->body;
  EXPECT_EQ(full->get_header_value("Retry-After"), "1");
  server.Stop();
  t.join();
}

}  // namespace
}  // namespace pickpose
