#include "pickpose/calib/sim_captures.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>

#include "pickpose/calib/capture_io.h"
#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/random.h"
#include "pickpose/core/transform.h"
#include "pickpose/io/bop.h"
#include "pickpose/io/image_io.h"
#include "pickpose/io/output.h"
#include "pickpose/render/renderer.h"
#include "pickpose/render/sensor.h"
#include "pickpose/sim/arm.h"
#include "pickpose/sim/content.h"

namespace pickpose {
namespace {

constexpr double kPi = 3.14159265358979323846;
double Rad(double deg) { return deg * kPi / 180.0; }

constexpr double kCardThickness = 0.003;  // m
constexpr double kMarginSquares = 1.0;    // white border (findChessboardCornersSB wants one square)
constexpr int kPxPerSquare = 32;          // texture pixels per square

// A small rigid perturbation: rotation vector and translation with independent normal axes.
Pose Perturbation(Rng& rng, double sigma_mm, double sigma_deg) {
  const Vec3d w(rng.Normal(0, Rad(sigma_deg)), rng.Normal(0, Rad(sigma_deg)), rng.Normal(0, Rad(sigma_deg)));
  const Vec3d e(rng.Normal(0, sigma_mm / 1000), rng.Normal(0, sigma_mm / 1000), rng.Normal(0, sigma_mm / 1000));
  const double angle = w.norm();
  return MakePose(angle > 0 ? AxisAngle(w / angle, angle) : Mat3d::Identity(), e);
}

}  // namespace

Pose SimCalibOptions::DefaultHandFromCamera() {
  Pose p = Pose::Identity();
  p.translation() = Vec3d(0, 0.055, 0);
  return p;
}

std::string SimCalibOptions::Check() const {
  if (captures < 3 || captures > 10000) return "captures must be in 3..10000";
  if (arm != "gen3" && arm != "ur5" && arm != "ur10") return "arm must be gen3, ur5 or ur10, not '" + arm + "'";
  if (camera != "xtion" && camera != "kg3") return "camera must be xtion or kg3, not '" + camera + "'";
  try {
    ParseTarget(target);
  } catch (const Error& e) {
    return e.what();
  }
  if (!(distance > 0.1 && distance < 3)) return "distance must be in (0.1, 3) m";
  if (!(distance_jitter >= 0 && distance_jitter < distance / 2)) return "distance_jitter must be in [0, distance / 2)";
  if (!(aim_jitter >= 0 && aim_jitter < 0.5)) return "aim_jitter must be in [0, 0.5) m";
  if (!(max_tilt_deg >= 0 && max_tilt_deg < 80)) return "max_tilt_deg must be in [0, 80)";
  if (!(max_roll_deg >= 0 && max_roll_deg <= 180)) return "max_roll_deg must be in [0, 180]";
  if (!(pose_noise_mm >= 0 && pose_noise_mm < 100)) return "pose_noise_mm must be in [0, 100)";
  if (!(pose_noise_deg >= 0 && pose_noise_deg < 10)) return "pose_noise_deg must be in [0, 10)";
  if (!std::isfinite(board_x) || !std::isfinite(board_y)) return "board_x and board_y must be finite";
  return {};
}

SimCaptureSet SimulateHandEyeCaptures(const SimCalibOptions& o) {
  RequireValid(o, "sim calib");
  SimCaptureSet set;
  set.target = ParseTarget(o.target);
  const CameraModel cam = CameraPreset(o.camera);
  set.intrinsics = cam.color;
  set.hand_from_camera = o.hand_from_camera;
  const Arm arm = Arm::FromDescription(ArmDescriptionByName(o.arm));
  Rng rng(static_cast<std::uint64_t>(o.seed), 0xCA11B);

  // The board: MakePhotoCard shows its texture unmirrored on the top face (+z), image u along
  // +x and image v (down) along -y; the target frame (x along the board image's u, y along its
  // v, z into the board) is the card's turned by pi about x, at the first inner corner.
  const CalibrationTarget& t = set.target;
  const ImageU8 texture = RenderTargetImage(t, kPxPerSquare, kMarginSquares);
  const double width = (t.cols + 1 + 2 * kMarginSquares) * t.square;
  const double height = (t.rows + 1 + 2 * kMarginSquares) * t.square;
  const Mesh card = MakePhotoCard(texture, width, height, kCardThickness);
  const double edge = (1.0 + kMarginSquares) * t.square;  // card edge to the first inner corner
  const Pose card_from_target =
      MakePose(AxisAngle(Vec3d::UnitX(), kPi), Vec3d(-width / 2 + edge, height / 2 - edge, kCardThickness / 2));
  // The card lies on the floor, its long side along the base's y (the image's x from the views).
  const Pose base_from_card = MakePose(AxisAngle(Vec3d::UnitZ(), kPi / 2), Vec3d(o.board_x, o.board_y, kCardThickness / 2));
  set.base_from_target = base_from_card * card_from_target;
  const Vec3d centre(o.board_x, o.board_y, kCardThickness);

  std::unique_ptr<Renderer> renderer = CreateRenderer(RendererOptions{});
  set.renderer = renderer->Description();
  RenderInstance card_instance;
  card_instance.mesh = renderer->AddMesh(card);
  card_instance.world_from_object = base_from_card;
  card_instance.instance_id = 1;
  RenderInstance floor;
  floor.mesh = renderer->AddMesh(MakeColoredBox(Vec3d(3, 3, 0.02), Rgb8(110, 110, 105)));
  floor.world_from_object = MakePose(Mat3d::Identity(), Vec3d(o.board_x, o.board_y, -0.01));
  floor.instance_id = 2;
  const std::vector<RenderInstance> scene{floor, card_instance};

  // Image "down" points away from the robot base, as in LookAtViews.
  Vec3d away(o.board_x, o.board_y, 0);
  if (away.norm() < 1e-6) away = Vec3d::UnitX();
  away.normalize();
  const Pose camera_from_hand = o.hand_from_camera.inverse();
  IkOptions ik;
  std::vector<double> previous;
  const int max_attempts = 50 * o.captures;
  for (int attempt = 0; attempt < max_attempts && static_cast<int>(set.captures.size()) < o.captures; ++attempt) {
    const bool first = set.captures.empty() && attempt < 5;
    const double tilt = first ? 0.0 : Rad(o.max_tilt_deg) * rng.Uniform(0.3, 1.0);
    const double azimuth = rng.Uniform(0, 2 * kPi);
    const double roll = first ? 0.0 : Rad(o.max_roll_deg) * rng.Uniform(-1.0, 1.0);
    const double dist = o.distance + rng.Uniform(-o.distance_jitter, o.distance_jitter);
    const Vec3d aim = centre + Vec3d(rng.Uniform(-o.aim_jitter, o.aim_jitter), rng.Uniform(-o.aim_jitter, o.aim_jitter), 0);
    const Vec3d dir(std::sin(tilt) * std::cos(azimuth), std::sin(tilt) * std::sin(azimuth), std::cos(tilt));
    const Pose base_from_camera = LookAt(aim + dist * dir, aim, away) * MakePose(AxisAngle(Vec3d::UnitZ(), roll), Vec3d::Zero());
    auto q = arm.Inverse(base_from_camera * camera_from_hand, rng, ik, previous.empty() ? nullptr : &previous);
    if (!q) continue;
    SimCapture c;
    c.joints = *q;
    c.base_from_hand = arm.Forward(*q);
    c.base_from_hand_recorded = c.base_from_hand * Perturbation(rng, o.pose_noise_mm, o.pose_noise_deg);
    const Pose camera_from_base = (c.base_from_hand * o.hand_from_camera).inverse();
    RenderOutput out = renderer->Render(scene, camera_from_base, set.intrinsics);
    c.image = std::move(out.color);
    if (o.color_noise) ApplyColorNoise(c.image, cam.color_noise, rng);
    set.captures.push_back(std::move(c));
    previous = *q;
  }
  Require(static_cast<int>(set.captures.size()) == o.captures, "sim calib: arm '", o.arm, "' reached only ",
          set.captures.size(), " of ", o.captures, " viewpoints ", o.distance, " m above the board at (", o.board_x,
          ", ", o.board_y, ")");
  return set;
}

namespace {

void WriteCapturesInto(const SimCaptureSet& set, const std::string& dir, const SimCalibOptions& options) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(fs::path(dir) / "images", ec);
  Require(!ec, dir, ": cannot create the folder (", ec.message(), ")");
  std::vector<RecordedHandPose> poses;
  for (std::size_t i = 0; i < set.captures.size(); ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "%06zu.png", i);
    WritePng((fs::path(dir) / "images" / name).string(), set.captures[i].image);
    poses.push_back({name, set.captures[i].base_from_hand_recorded});
  }
  WriteHandPoses((fs::path(dir) / "poses.json").string(), poses);
  WriteCameraJson((fs::path(dir) / "camera.json").string(), set.intrinsics, 1.0);
  nlohmann::ordered_json gt;
  const auto ordered = [](const Pose& p) { return nlohmann::ordered_json::parse(PoseToJson(p).dump()); };
  gt["hand_from_camera"] = ordered(set.hand_from_camera);
  gt["base_from_target"] = ordered(set.base_from_target);
  gt["target"] = set.target.ToString();
  gt["arm"] = options.arm;
  gt["camera"] = options.camera;
  gt["seed"] = options.seed;
  gt["pose_noise_mm"] = options.pose_noise_mm;
  gt["pose_noise_deg"] = options.pose_noise_deg;
  nlohmann::ordered_json truth = nlohmann::ordered_json::array();
  for (const SimCapture& c : set.captures) truth.push_back(ordered(c.base_from_hand));
  gt["base_from_hand_true"] = truth;
  gt["renderer"] = set.renderer;
  std::ofstream out(fs::path(dir) / "ground_truth.json");
  Require(static_cast<bool>(out), dir, "/ground_truth.json: cannot write");
  out << gt.dump(2) << "\n";
  out.close();
  Require(out.good(), dir, "/ground_truth.json: write error (disk full?)");
}

}  // namespace

void WriteHandEyeCaptures(const SimCaptureSet& set, const std::string& dir, const SimCalibOptions& options) {
  // Written into "<dir>.partial" and renamed when complete (io/output.h): a full disk or a kill
  // never leaves a capture set that looks complete.
  RequireWritableOutput(dir);
  RemoveStaging(dir);
  try {
    WriteCapturesInto(set, StagingPath(dir), options);
  } catch (...) {
    std::error_code ec;
    std::filesystem::remove_all(StagingPath(dir), ec);
    throw;
  }
  CommitStaged(dir);
}

}  // namespace pickpose
