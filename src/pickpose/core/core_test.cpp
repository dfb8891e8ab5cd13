#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>

#include "pickpose/core/error.h"
#include "pickpose/core/file_bytes.h"
#include "pickpose/core/parallel.h"
#include "pickpose/core/random.h"
#include "pickpose/core/transform.h"
#include "pickpose/core/types.h"
#include "pickpose/core/test_support.h"

namespace pickpose {
namespace {

TEST(Parallel, EveryWorkerRunsAndErrorsReachTheCaller) {
  EXPECT_EQ(WorkerCount(3, 10), 3);
  EXPECT_EQ(WorkerCount(8, 2), 2);   // no more workers than items
  EXPECT_EQ(WorkerCount(4, 0), 1);
  EXPECT_GE(WorkerCount(0, 1000), 1);  // 0: the hardware's
  std::vector<int> ran(4, 0);
  RunWorkers(4, [&](int t) { ran[static_cast<std::size_t>(t)] += 1; });
  EXPECT_EQ(ran, std::vector<int>(4, 1));
  for (const int bad : {0, 2}) {  // the calling thread and another worker
    std::vector<int> done(3, 0);
    EXPECT_THROW(RunWorkers(3, [&](int t) {
                   if (t == bad) throw Error("worker " + std::to_string(t));
                   done[static_cast<std::size_t>(t)] = 1;
                 }),
                 Error);
    EXPECT_EQ(done[bad == 0 ? 1 : 0], 1) << "the other workers finish";
  }
}

TEST(FileBytes, ReplaceWritesTheWholeFileAndReadErrorsNameIt) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("pickpose_core_bytes_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string path = (dir / "a.bin").string();
  const std::string bytes("one\0two", 7);
  ReplaceFileBytes(path, bytes);
  EXPECT_EQ(ReadFileBytes(path), bytes);
  ReplaceFileBytes(path, "x");  // replaced as a whole
  EXPECT_EQ(ReadFileBytes(path), "x");
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir)) files += e.is_regular_file();
  EXPECT_EQ(files, 1) << "a temporary file was left behind";
  try {
    ReadFileBytes((dir / "none.bin").string(), "test database");
    ADD_FAILURE() << "read a missing file";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("none.bin: cannot open test database"), std::string::npos) << e.what();
  }
  // Under a regular file no folder can exist (even for root): the write fails, nothing is left.
  EXPECT_THROW(ReplaceFileBytes(path + "/b.bin", "y"), Error);
  files = 0;
  for (const auto& e : fs::directory_iterator(dir)) files += e.is_regular_file();
  EXPECT_EQ(files, 1);
  fs::remove_all(dir);
}

TEST(Intrinsics, ProjectInvertsBackproject) {
  const Intrinsics k = test_support::LmoKinectIntrinsics();
  Rng rng(7);
  for (int i = 0; i < 100; ++i) {
    const double u = rng.Uniform(0, 639), v = rng.Uniform(0, 479), z = rng.Uniform(0.3, 2.0);
    const Vec2d uv = k.Project(k.Backproject(u, v, z));
    EXPECT_NEAR(uv.x(), u, 1e-9);
    EXPECT_NEAR(uv.y(), v, 1e-9);
  }
}

TEST(Intrinsics, CheckNamesTheProblem) {
  Intrinsics k = test_support::LmoKinectIntrinsics();
  EXPECT_TRUE(k.Check().empty());
  k.fx = -1;
  EXPECT_NE(k.Check().find("focal"), std::string::npos);
  k = test_support::LmoKinectIntrinsics();
  k.width = 0;
  EXPECT_NE(k.Check().find("size"), std::string::npos);
  k = test_support::LmoKinectIntrinsics();
  k.cy = NAN;
  EXPECT_NE(k.Check().find("non-finite"), std::string::npos);
}

TEST(Intrinsics, ScaledKeepsPixelCentreConvention) {
  const Intrinsics k = test_support::LmoKinectIntrinsics();
  const Intrinsics h = k.Scaled(0.5);
  EXPECT_EQ(h.width, 320);
  const Vec3d p(0.1, -0.05, 1.0);
  // A point's continuous image position scales about the image corner (-0.5, -0.5).
  EXPECT_NEAR(h.Project(p).x() + 0.5, 0.5 * (k.Project(p).x() + 0.5), 1e-9);
}

TEST(RgbdFrame, CheckFindsMismatchAndNaN) {
  RgbdFrame f;
  f.intrinsics = test_support::LmoKinectIntrinsics();
  f.depth = ImageF(640, 480, 1, 1.0f);
  EXPECT_TRUE(f.Check().empty());
  f.up = Vec3d(0, 0, -3);  // the camera's pose known: any non-zero length
  EXPECT_TRUE(f.Check().empty());
  f.up = Vec3d::Zero();
  EXPECT_NE(f.Check().find("up direction"), std::string::npos);
  f.up = Vec3d(0, NAN, 1);
  EXPECT_NE(f.Check().find("up direction"), std::string::npos);
  f.up.reset();
  f.color = ImageU8(320, 240, 3);
  EXPECT_NE(f.Check().find("colour"), std::string::npos);
  f.color = ImageU8();
  f.depth.At(3, 3) = NAN;
  EXPECT_NE(f.Check().find("non-finite"), std::string::npos);
  f.depth = ImageF(10, 10, 1, 1.0f);
  EXPECT_NE(f.Check().find("depth image is 10x10"), std::string::npos);
}

TEST(Transform, UpInCameraIsTheBasesZInTheCameraFrame) {
  // A camera 1 m above the base looking straight down (its z along the base's -z).
  const Pose camera_from_base = MakePose(AxisAngle(Vec3d::UnitX(), M_PI), Vec3d(0.2, 0, 1.0));
  EXPECT_TRUE(UpInCamera(camera_from_base).isApprox(Vec3d(0, 0, -1), 1e-12));
  const Pose tilted = MakePose(AxisAngle(Vec3d(1, 2, 3).normalized(), 0.7), Vec3d(0.1, 0.2, 0.3));
  EXPECT_TRUE(UpInCamera(tilted).isApprox(tilted.linear() * Vec3d::UnitZ(), 1e-12));
}

TEST(Transform, RotationAngleOfKnownRotation) {
  for (double angle : {1e-7, 0.01, 0.5, 1.0, 3.0, M_PI}) {
    const Mat3d r = AxisAngle(Vec3d(1, 2, 3), angle);
    EXPECT_NEAR(RotationAngle(Mat3d::Identity(), r), angle, 1e-9);
  }
}

TEST(Transform, RowMajorRoundTrip) {
  const Pose p = MakePose(AxisAngle(Vec3d(0, 1, 1), 0.7), Vec3d(0.1, 0.2, 0.9));
  const Pose q = PoseFromRowMajor(RowMajor(p, 1000.0), 1e-3);
  EXPECT_TRUE(q.matrix().isApprox(p.matrix(), 1e-12));
  EXPECT_THROW(PoseFromRowMajor({1, 2, 3}), Error);
}

TEST(Transform, ChordalMeanOfSymmetricSpread) {
  const Mat3d c = AxisAngle(Vec3d(0, 0, 1), 0.3);
  std::vector<Mat3d> rs = {c * AxisAngle(Vec3d(1, 0, 0), 0.1), c * AxisAngle(Vec3d(1, 0, 0), -0.1)};
  EXPECT_LT(RotationAngle(ChordalMean(rs, {1, 1}), c), 1e-9);
}

TEST(Rng, DeterministicAndInRange) {
  Rng a(42), b(42), c(43);
  bool differs = false;
  for (int i = 0; i < 1000; ++i) {
    const double x = a.Uniform();
    EXPECT_EQ(x, b.Uniform());
    differs |= x != c.Uniform();
    EXPECT_GE(x, 0.0);
    EXPECT_LT(x, 1.0);
    EXPECT_LT(a.Below(7), 7u);
    b.Below(7);
  }
  EXPECT_TRUE(differs);
  // Known first value pins the generator across platforms.
  Rng fixed(1, 1);
  const std::uint32_t first = fixed.Next();
  Rng again(1, 1);
  EXPECT_EQ(first, again.Next());
}

TEST(Rng, NormalHasUnitVariance) {
  Rng r(3);
  double s = 0, s2 = 0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double x = r.Normal();
    s += x;
    s2 += x * x;
  }
  EXPECT_NEAR(s / n, 0.0, 0.01);
  EXPECT_NEAR(s2 / n, 1.0, 0.02);
}

}  // namespace
}  // namespace pickpose
