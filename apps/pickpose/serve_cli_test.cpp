// End-to-end test of `pickpose serve` as a process: killed mid-request (SIGKILL), it restarts on
// the same port and serves again (databases cached by the first run are reused or rebuilt).
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>

namespace {

namespace fs = std::filesystem;

const std::string kYcbv = std::string(PICKPOSE_SHARED_DATA) + "/real/ycbv_2frames";
const std::string kBinary = std::string(PICKPOSE_BINARY_DIR) + "/bin/pickpose";

std::string Read(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

int Shell(const std::string& cmd) { return std::system(cmd.c_str()); }

// Starts the server in the background; returns its pid, and its port once it listens (0 if not).
int Start(const fs::path& dir, const std::string& port, const std::string& tag, int* bound_port) {
  const fs::path out = dir / (tag + ".out");
  const std::string cmd = kBinary + " --threads 2 serve --models " + kYcbv + "/models --obj-ids 8 --port " + port +
                          " --cache-dir " + (dir / "cache").string() + " --log " + (dir / (tag + ".log")).string() +
                          " > " + out.string() + " 2>&1 & echo $! > " + (dir / (tag + ".pid")).string();
  Shell(cmd);
  const int pid = std::stoi(Read(dir / (tag + ".pid")));
  *bound_port = 0;
  for (int i = 0; i < 600 && *bound_port == 0; ++i) {  // up to 60 s (the first run builds a database)
    const std::string text = Read(out);
    const std::size_t at = text.find("http://127.0.0.1:");
    if (at != std::string::npos) *bound_port = std::atoi(text.c_str() + at + 17);
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return pid;
}

std::string Detect(int port, const fs::path& dir, const std::string& tag) {
  const std::string frame = kYcbv + "/test/000000/";
  const fs::path body = dir / (tag + ".json");
  Shell("curl -s -o " + body.string() + " -w '%{http_code}' -F depth=@" + frame + "depth/000001.png -F color=@" + frame +
        "rgb/000001.png -F 'camera={\"fx\":1066.778,\"fy\":1067.487,\"cx\":312.9869,\"cy\":241.3109,\"depth_scale\":0.1}' "
        "-F obj_ids=8 http://127.0.0.1:" + std::to_string(port) + "/v1/detect > " + (dir / (tag + ".code")).string());
  return Read(dir / (tag + ".code")) + " " + Read(body);
}

TEST(ServeCli, KilledMidRequestRestartsCleanly) {
  if (!fs::exists(kYcbv + "/models/models_info.json")) GTEST_SKIP() << "no real YCB-V frames in ../shared/data";
  if (Shell("command -v curl > /dev/null") != 0) GTEST_SKIP() << "no curl";
  const fs::path dir = fs::temp_directory_path() / ("pickpose_serve_cli_test_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  int port = 0;
  const int pid = Start(dir, "0", "first", &port);
  ASSERT_GT(port, 0) << Read(dir / "first.out");
  EXPECT_EQ(Detect(port, dir, "warm").substr(0, 3), "200");
  // A request in flight when the server dies: the client sees the connection drop. The kill
  // comes 50 ms after the request starts: the upload takes milliseconds on the loopback, the
  // detection far longer (at 0.2 s a fast run had already answered 200 once).
  Shell("(sleep 0.05; kill -9 " + std::to_string(pid) + ") &");
  const std::string killed = Detect(port, dir, "killed");
  EXPECT_NE(killed.substr(0, 3), "200") << killed;
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  int again = 0;
  const int pid2 = Start(dir, std::to_string(port), "second", &again);
  ASSERT_EQ(again, port) << Read(dir / "second.out");
  const std::string answer = Detect(port, dir, "after");
  EXPECT_EQ(answer.substr(0, 3), "200") << answer;
  EXPECT_NE(answer.find("\"obj_id\":8"), std::string::npos) << answer;
  Shell("kill " + std::to_string(pid2));  // SIGTERM: a clean stop
  for (int i = 0; i < 100 && Shell("kill -0 " + std::to_string(pid2) + " 2> /dev/null") == 0; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_NE(Shell("kill -0 " + std::to_string(pid2) + " 2> /dev/null"), 0) << "the server did not stop on SIGTERM";
  fs::remove_all(dir);
}

}  // namespace
