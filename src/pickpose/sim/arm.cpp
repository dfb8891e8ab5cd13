#include "pickpose/sim/arm.h"

#include <kdl/chain.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainiksolverpos_lma.hpp>
#include <kdl/frames.hpp>
#include <kdl/jntarray.hpp>
#include <console_bridge/console.h>
#include <urdf_model/model.h>
#include <urdf_parser/urdf_parser.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/transform.h"

namespace pickpose {
namespace {

constexpr double kPi = 3.14159265358979323846;

// One row of a classical (distal) Denavit-Hartenberg table:
// frame_{i-1}_from_frame_i = Rz(theta_i + offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i).
struct DhRow {
  double alpha, a, d, offset;  // rad, m, m, rad
  double lower, upper;         // joint limits, rad
  bool continuous;
};

Pose FixedPart(const DhRow& r) {
  Pose p = Pose::Identity();
  p.rotate(Eigen::AngleAxisd(r.offset, Vec3d::UnitZ()));
  p.translate(Vec3d(0, 0, r.d));
  p.translate(Vec3d(r.a, 0, 0));
  p.rotate(Eigen::AngleAxisd(r.alpha, Vec3d::UnitX()));
  return p;
}

std::string OriginXml(const Pose& p) {
  const Mat3d& m = p.linear();
  // URDF rpy: R = Rz(yaw) Ry(pitch) Rx(roll).
  const double pitch = std::atan2(-m(2, 0), std::hypot(m(0, 0), m(1, 0)));
  const double roll = std::atan2(m(2, 1), m(2, 2));
  const double yaw = std::atan2(m(1, 0), m(0, 0));
  char buf[256];
  std::snprintf(buf, sizeof buf, "<origin xyz=\"%.12g %.12g %.12g\" rpy=\"%.12g %.12g %.12g\"/>",
                p.translation().x(), p.translation().y(), p.translation().z(), roll, pitch, yaw);
  return buf;
}

// URDF of a DH chain. Link i is the frame of joint i rotated by q_i, so joint i's origin is the
// fixed part of row i-1 (the base transform for joint 1) and a fixed joint adds the last row's
// fixed part to reach the flange (frame n of the DH table).
std::string UrdfFromDh(const std::string& name, const Pose& base_from_frame0, const std::vector<DhRow>& rows) {
  std::ostringstream x;
  x << "<?xml version=\"1.0\"?>\n<robot name=\"" << name << "\">\n  <link name=\"base_link\"/>\n";
  for (std::size_t i = 0; i < rows.size(); ++i) x << "  <link name=\"link_" << i + 1 << "\"/>\n";
  x << "  <link name=\"flange\"/>\n";
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const DhRow& r = rows[i];
    const Pose origin = i == 0 ? base_from_frame0 : FixedPart(rows[i - 1]);
    const std::string parent = i == 0 ? "base_link" : "link_" + std::to_string(i);
    x << "  <joint name=\"joint_" << i + 1 << "\" type=\"" << (r.continuous ? "continuous" : "revolute")
      << "\">\n    <parent link=\"" << parent << "\"/>\n    <child link=\"link_" << i + 1 << "\"/>\n    "
      << OriginXml(origin) << "\n    <axis xyz=\"0 0 1\"/>\n";
    if (!r.continuous) {
      char buf[160];
      std::snprintf(buf, sizeof buf, "    <limit lower=\"%.12g\" upper=\"%.12g\" effort=\"100\" velocity=\"1\"/>\n",
                    r.lower, r.upper);
      x << buf;
    }
    x << "  </joint>\n";
  }
  x << "  <joint name=\"flange_joint\" type=\"fixed\">\n    <parent link=\"link_" << rows.size()
    << "\"/>\n    <child link=\"flange\"/>\n    " << OriginXml(FixedPart(rows.back())) << "\n  </joint>\n";
  x << "</robot>\n";
  return x.str();
}

double Deg(double d) { return d * kPi / 180.0; }

KDL::Frame ToKdl(const urdf::Pose& p) {
  return KDL::Frame(KDL::Rotation::Quaternion(p.rotation.x, p.rotation.y, p.rotation.z, p.rotation.w),
                    KDL::Vector(p.position.x, p.position.y, p.position.z));
}

Pose FromKdl(const KDL::Frame& f) {
  Pose p = Pose::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) p.linear()(r, c) = f.M(r, c);
    p.translation()(r) = f.p(r);
  }
  return p;
}

KDL::Frame ToKdl(const Pose& p) {
  const Mat3d& m = p.linear();
  return KDL::Frame(KDL::Rotation(m(0, 0), m(0, 1), m(0, 2), m(1, 0), m(1, 1), m(1, 2), m(2, 0), m(2, 1), m(2, 2)),
                    KDL::Vector(p.translation().x(), p.translation().y(), p.translation().z()));
}

// Collects urdfdom's console_bridge messages while parsing (the library never prints), then
// restores the previous handler.
class CollectMessages : public console_bridge::OutputHandler {
 public:
  CollectMessages() { console_bridge::useOutputHandler(this); }
  ~CollectMessages() override { console_bridge::restorePreviousOutputHandler(); }
  void log(const std::string& text, console_bridge::LogLevel level, const char*, int) override {
    if (level >= console_bridge::CONSOLE_BRIDGE_LOG_WARN) text_ += (text_.empty() ? "" : "; ") + text;
  }
  const std::string& text() const { return text_; }

 private:
  std::string text_;
};

}  // namespace

// Kinova Gen3 7-DoF with spherical wrist: Kinova, "Kinova Gen3 Ultra lightweight robot, User
// Guide" (rev. 2019), section "Kinematics", table "Classical DH parameters" (base frame: alpha =
// pi; theta offsets of pi on joints 2-7; tool frame at the interface module, d7 = -(0.1059 +
// 0.0615) m) and the actuator ranges (joints 2, 4, 6: +-128.9, +-147.8, +-120.3 degrees;
// joints 1, 3, 5, 7 continuous).
ArmDescription KinovaGen3Description() {
  const Pose base = MakePose(AxisAngle(Vec3d::UnitX(), kPi), Vec3d::Zero());
  const std::vector<DhRow> rows = {
      {kPi / 2, 0, -(0.1564 + 0.1284), 0, 0, 0, true},
      {kPi / 2, 0, -(0.0054 + 0.0064), kPi, Deg(-128.9), Deg(128.9), false},
      {kPi / 2, 0, -(0.2104 + 0.2104), kPi, 0, 0, true},
      {kPi / 2, 0, -(0.0064 + 0.0064), kPi, Deg(-147.8), Deg(147.8), false},
      {kPi / 2, 0, -(0.2084 + 0.1059), kPi, 0, 0, true},
      {kPi / 2, 0, 0, kPi, Deg(-120.3), Deg(120.3), false},
      {kPi, 0, -(0.1059 + 0.0615), kPi, 0, 0, true},
  };
  // Link capsules: base and its column, then the actuators (Gen3 user guide: 0.09-0.1 m
  // diameters for the large actuators, about 0.07 m for the wrist).
  return {"gen3", UrdfFromDh("kinova_gen3", base, rows), "base_link", "flange",
          {0.05, 0.05, 0.045, 0.045, 0.045, 0.04, 0.04, 0.04}};
}

// Universal Robots UR5 (CB3/e-Series kinematics): Universal Robots, "DH parameters for
// calculations of kinematics and dynamics" (support article): d1 = 0.089159, a2 = -0.425,
// a3 = -0.39225, d4 = 0.10915, d5 = 0.09465, d6 = 0.0823 m; alpha = pi/2, 0, 0, pi/2, -pi/2, 0;
// every joint +-360 degrees.
ArmDescription Ur5Description() {
  const double l = 2 * kPi;
  const std::vector<DhRow> rows = {
      {kPi / 2, 0, 0.089159, 0, -l, l, false},  {0, -0.425, 0, 0, -l, l, false},
      {0, -0.39225, 0, 0, -l, l, false},        {kPi / 2, 0, 0.10915, 0, -l, l, false},
      {-kPi / 2, 0, 0.09465, 0, -l, l, false},  {0, 0, 0.0823, 0, -l, l, false},
  };
  // Link capsules (UR5 drawings: about 0.12 m shoulder and elbow joints, 0.09 m tubes, 0.075 m
  // wrists): base, base column, upper arm, forearm, three wrist links.
  return {"ur5", UrdfFromDh("ur5", Pose::Identity(), rows), "base_link", "flange",
          {0.075, 0.075, 0.06, 0.05, 0.045, 0.045, 0.045}};
}

// UR10 (same UR support article): d1 = 0.1273, a2 = -0.612, a3 = -0.5723, d4 = 0.163941,
// d5 = 0.1157, d6 = 0.0922 m; alpha as for the UR5.
ArmDescription Ur10Description() {
  const double l = 2 * kPi;
  const std::vector<DhRow> rows = {
      {kPi / 2, 0, 0.1273, 0, -l, l, false},   {0, -0.612, 0, 0, -l, l, false},
      {0, -0.5723, 0, 0, -l, l, false},        {kPi / 2, 0, 0.163941, 0, -l, l, false},
      {-kPi / 2, 0, 0.1157, 0, -l, l, false},  {0, 0, 0.0922, 0, -l, l, false},
  };
  // Link capsules (UR10 drawings: about 0.15 m shoulder, 0.12 m elbow, 0.09 m wrists).
  return {"ur10", UrdfFromDh("ur10", Pose::Identity(), rows), "base_link", "flange",
          {0.09, 0.09, 0.075, 0.06, 0.05, 0.05, 0.05}};
}

ArmDescription ArmDescriptionByName(const std::string& name) {
  if (name == "gen3" || name == "kinova_gen3") return KinovaGen3Description();
  if (name == "ur5") return Ur5Description();
  if (name == "ur10") return Ur10Description();
  Fail("unknown arm '", name, "' (known: gen3, ur5, ur10)");
}

std::string IkOptions::Check() const {
  if (restarts < 0) return "restarts must be >= 0";
  if (max_iterations < 1) return "max_iterations must be >= 1";
  if (!(position_tolerance > 0) || !(rotation_tolerance > 0)) return "tolerances must be positive";
  return "";
}

std::string LinkCheckOptions::Check() const {
  if (first_link < 0) return "first_link must be >= 0";
  if (!(margin >= 0) || !std::isfinite(margin)) return "margin must be >= 0";
  if (min_points < 1) return "min_points must be >= 1";
  if (path_samples < 2 || path_samples > 1000) return "path_samples must be in [2, 1000]";
  if (branches < 0 || branches > 100) return "branches must be in [0, 100]";
  if (obstacles.size() % 6 != 0) return "obstacles must be 6 numbers per box (centre x, y, z, size x, y, z)";
  for (std::size_t i = 0; i < obstacles.size(); ++i) {
    if (!std::isfinite(obstacles[i])) return "obstacles must be finite";
    if (i % 6 >= 3 && !(obstacles[i] > 0)) return "obstacle sizes must be positive";
  }
  return "";
}

std::string ViewpointOptions::Check() const {
  if (views < 1) return "views must be >= 1";
  if (!(distance > 0.05) || !std::isfinite(distance)) return "distance must be > 0.05 m";
  if (!(distance_jitter >= 0) || distance_jitter >= distance) return "distance_jitter must be in [0, distance)";
  if (!(max_tilt_deg >= 0 && max_tilt_deg < 89)) return "max_tilt_deg must be in [0, 89)";
  if (max_attempts < views) return "max_attempts must be >= views";
  return "";
}

struct Arm::Impl {
  std::string name;
  KDL::Chain chain;
  std::vector<double> lower, upper;
  std::vector<bool> continuous;
  std::vector<double> link_radii;
};

Arm Arm::FromDescription(const ArmDescription& d) {
  urdf::ModelInterfaceSharedPtr model;
  std::string messages;
  {
    CollectMessages collect;
    model = urdf::parseURDF(d.urdf);
    messages = collect.text();
  }
  Require(model != nullptr, "arm '", d.name, "': the URDF could not be parsed (", messages, ")");
  urdf::LinkConstSharedPtr link = model->getLink(d.tip_link);
  Require(link != nullptr, "arm '", d.name, "': tip link '", d.tip_link, "' not in the URDF");
  Require(model->getLink(d.base_link) != nullptr, "arm '", d.name, "': base link '", d.base_link,
          "' not in the URDF");
  auto impl = std::make_shared<Impl>();
  impl->name = d.name;
  impl->link_radii = d.link_radii;
  // Walk from the tip to the base, then add the segments base first.
  std::vector<KDL::Segment> segments;
  std::vector<urdf::JointConstSharedPtr> joints;
  while (link->name != d.base_link) {
    urdf::JointConstSharedPtr joint = link->parent_joint;
    Require(joint != nullptr, "arm '", d.name, "': link '", link->name, "' is not below '", d.base_link, "'");
    const KDL::Frame origin = ToKdl(joint->parent_to_joint_origin_transform);
    const KDL::Vector axis(joint->axis.x, joint->axis.y, joint->axis.z);
    switch (joint->type) {
      case urdf::Joint::REVOLUTE:
      case urdf::Joint::CONTINUOUS:
        // Same construction as kdl_parser: the joint axis expressed in the parent frame.
        segments.emplace_back(link->name, KDL::Joint(joint->name, origin.p, origin.M * axis, KDL::Joint::RotAxis),
                              origin);
        break;
      case urdf::Joint::FIXED:
        segments.emplace_back(link->name, KDL::Joint(joint->name, KDL::Joint::None), origin);
        break;
      default:
        Fail("arm '", d.name, "': joint '", joint->name, "' has an unsupported type (only revolute, continuous, fixed)");
    }
    joints.push_back(joint);
    link = link->getParent();
    Require(link != nullptr, "arm '", d.name, "': chain ends before the base link");
  }
  for (std::size_t i = segments.size(); i-- > 0;) {
    impl->chain.addSegment(segments[i]);
    const auto& j = joints[i];
    if (j->type == urdf::Joint::FIXED) continue;
    const bool cont = j->type == urdf::Joint::CONTINUOUS || !j->limits;
    impl->continuous.push_back(cont);
    impl->lower.push_back(cont ? -2 * kPi : j->limits->lower);
    impl->upper.push_back(cont ? 2 * kPi : j->limits->upper);
  }
  Require(impl->chain.getNrOfJoints() > 0, "arm '", d.name, "': the chain has no joints");
  Require(d.link_radii.empty() || d.link_radii.size() == impl->chain.getNrOfSegments(), "arm '", d.name, "': ",
          d.link_radii.size(), " link radii for ", impl->chain.getNrOfSegments(), " chain segments");
  for (double r : d.link_radii) Require(r > 0 && std::isfinite(r), "arm '", d.name, "': link radius ", r, " is not positive");
  Arm arm;
  arm.impl_ = impl;
  return arm;
}

const std::string& Arm::name() const { return impl_->name; }
int Arm::dof() const { return static_cast<int>(impl_->chain.getNrOfJoints()); }
const std::vector<double>& Arm::lower() const { return impl_->lower; }
const std::vector<double>& Arm::upper() const { return impl_->upper; }

bool Arm::WithinLimits(const std::vector<double>& q) const {
  if (static_cast<int>(q.size()) != dof()) return false;
  for (int i = 0; i < dof(); ++i) {
    if (!(q[i] >= impl_->lower[i] - 1e-12 && q[i] <= impl_->upper[i] + 1e-12)) return false;
  }
  return true;
}

Pose Arm::Forward(const std::vector<double>& q) const {
  Require(static_cast<int>(q.size()) == dof(), "arm '", name(), "': ", q.size(), " joint values for ", dof(),
          " joints");
  KDL::JntArray jq(dof());
  for (int i = 0; i < dof(); ++i) jq(i) = q[i];
  KDL::ChainFkSolverPos_recursive fk(impl_->chain);
  KDL::Frame out;
  Require(fk.JntToCart(jq, out) >= 0, "arm '", name(), "': forward kinematics failed");
  return FromKdl(out);
}

std::vector<LinkCapsule> Arm::LinkCapsules(const std::vector<double>& q) const {
  Require(static_cast<int>(q.size()) == dof(), "arm '", name(), "': ", q.size(), " joint values for ", dof(),
          " joints");
  std::vector<LinkCapsule> out;
  if (impl_->link_radii.empty()) return out;
  KDL::JntArray jq(dof());
  for (int i = 0; i < dof(); ++i) jq(i) = q[i];
  KDL::ChainFkSolverPos_recursive fk(impl_->chain);
  const int segments = static_cast<int>(impl_->chain.getNrOfSegments());
  Vec3d previous = Vec3d::Zero();  // the base's origin
  for (int k = 0; k < segments; ++k) {
    KDL::Frame f;
    Require(fk.JntToCart(jq, f, k + 1) >= 0, "arm '", name(), "': forward kinematics failed");
    const Vec3d origin(f.p.x(), f.p.y(), f.p.z());
    out.push_back({previous, origin, impl_->link_radii[k]});
    previous = origin;
  }
  return out;
}

std::vector<double> Arm::RandomJoints(Rng& rng) const {
  std::vector<double> q(dof());
  for (int i = 0; i < dof(); ++i) {
    const double lo = std::max(impl_->lower[i], -kPi), hi = std::min(impl_->upper[i], kPi);
    q[i] = rng.Uniform(lo, hi);
  }
  return q;
}

std::optional<std::vector<double>> Arm::Inverse(const Pose& base_from_hand, Rng& rng, const IkOptions& options,
                                                const std::vector<double>* seed) const {
  RequireValid(options, "IkOptions");
  Require(base_from_hand.matrix().allFinite(), "arm '", name(), "': IK target is not finite");
  const int n = dof();
  Eigen::Matrix<double, 6, 1> weights;
  weights << 1, 1, 1, 0.1, 0.1, 0.1;  // metres vs radians (KDL's default weighting)
  KDL::ChainIkSolverPos_LMA solver(impl_->chain, weights, 1e-7, options.max_iterations);
  const KDL::Frame goal = ToKdl(base_from_hand);
  KDL::JntArray init(n), out(n);
  for (int attempt = 0; attempt <= options.restarts + 1; ++attempt) {
    std::vector<double> start;
    if (attempt == 0) {
      if (!seed || static_cast<int>(seed->size()) != n) continue;
      start = *seed;
    } else {
      start = RandomJoints(rng);
    }
    for (int i = 0; i < n; ++i) init(i) = start[i];
    solver.CartToJnt(init, goal, out);
    std::vector<double> q(n);
    bool ok = true;
    for (int i = 0; i < n && ok; ++i) {
      double v = out(i);
      if (!std::isfinite(v)) { ok = false; break; }
      // Bring the angle into the limits by whole turns (nearest to zero first).
      v = std::remainder(v, 2 * kPi);
      if (v < impl_->lower[i]) v += 2 * kPi;
      if (v > impl_->upper[i]) v -= 2 * kPi;
      ok = v >= impl_->lower[i] && v <= impl_->upper[i];
      q[i] = v;
    }
    if (!ok) continue;
    const Pose reached = Forward(q);
    const double dp = (reached.translation() - base_from_hand.translation()).norm();
    const double dr = RotationAngle(reached.linear(), base_from_hand.linear());
    if (dp <= options.position_tolerance && dr <= options.rotation_tolerance) return q;
  }
  return std::nullopt;
}

Pose LookAt(const Vec3d& eye, const Vec3d& target, const Vec3d& down_hint) {
  Require(eye.allFinite() && target.allFinite(), "LookAt: non-finite eye or target");
  Vec3d z = target - eye;
  Require(z.norm() > 1e-9, "LookAt: eye and target coincide");
  z.normalize();
  Vec3d y = down_hint - down_hint.dot(z) * z;
  if (y.norm() < 1e-6) {
    const Vec3d alt = std::abs(z.x()) < 0.9 ? Vec3d::UnitX() : Vec3d::UnitY();
    y = alt - alt.dot(z) * z;
  }
  y.normalize();
  const Vec3d x = y.cross(z);
  Mat3d r;
  r.col(0) = x;
  r.col(1) = y;
  r.col(2) = z;
  return MakePose(r, eye);
}

std::vector<ArmView> LookAtViews(const Arm& arm, const Pose& hand_from_camera, const Vec3d& target_in_base,
                                 const ViewpointOptions& options, Rng& rng) {
  RequireValid(options, "ViewpointOptions");
  // Image "down" points away from the robot base (horizontal direction base -> target).
  Vec3d away(target_in_base.x(), target_in_base.y(), 0);
  if (away.norm() < 1e-6) away = Vec3d::UnitX();
  away.normalize();
  std::vector<ArmView> views;
  std::vector<double> previous;
  const Pose camera_from_hand = hand_from_camera.inverse();
  IkOptions ik;
  for (int attempt = 0; attempt < options.max_attempts && static_cast<int>(views.size()) < options.views;
       ++attempt) {
    const double tilt = (views.empty() && attempt < 5) ? 0.0 : Deg(options.max_tilt_deg) * rng.Uniform(0.3, 1.0);
    const double azimuth = rng.Uniform(0, 2 * kPi);
    const double dist = options.distance + rng.Uniform(-options.distance_jitter, options.distance_jitter);
    const Vec3d dir(std::sin(tilt) * std::cos(azimuth), std::sin(tilt) * std::sin(azimuth), std::cos(tilt));
    const Pose base_from_camera = LookAt(target_in_base + dist * dir, target_in_base, away);
    const Pose base_from_hand = base_from_camera * camera_from_hand;
    auto q = arm.Inverse(base_from_hand, rng, ik, previous.empty() ? nullptr : &previous);
    if (!q) continue;
    ArmView v;
    v.joints = *q;
    v.base_from_hand = arm.Forward(*q);
    v.base_from_camera = v.base_from_hand * hand_from_camera;
    views.push_back(v);
    previous = *q;
  }
  Require(static_cast<int>(views.size()) == options.views, "arm '", arm.name(), "': only ", views.size(), " of ",
          options.views, " viewpoints at ", options.distance, " m from (", target_in_base.transpose(),
          ") are reachable");
  return views;
}

std::string ReachMapOptions::Check() const {
  if (region.size() != 4 || !(region[2] >= region[0]) || !(region[3] >= region[1]))
    return "region must be x0, y0, x1, y1 with x1 >= x0 and y1 >= y0";
  for (double r : region)
    if (!std::isfinite(r) || std::abs(r) > 10) return "region must lie within 10 m of the base";
  if (!(step >= 0.005 && step <= 1)) return "step must be in [0.005, 1] m";
  const double cells = (std::floor((region[2] - region[0]) / step) + 1) * (std::floor((region[3] - region[1]) / step) + 1);
  if (cells > 10000) return "the grid has more than 10000 cells (a larger step or a smaller region)";
  if (!(std::abs(height) <= 2)) return "height must be in [-2, 2] m";
  if (yaws < 1 || yaws > 72) return "yaws must be in [1, 72]";
  if (!(pregrasp >= 0 && pregrasp <= 1)) return "pregrasp must be in [0, 1] m";
  if (!(tilt_deg >= 0 && tilt_deg <= 60)) return "tilt_deg must be in [0, 60]";
  return ik.Check();
}

ReachMap ComputeReachMap(const Arm& arm, const Pose& hand_from_tool, const ReachMapOptions& o, Rng& rng) {
  RequireValid(o, "reach map");
  Require(hand_from_tool.matrix().allFinite(), "ComputeReachMap: hand_from_tool is not finite");
  ReachMap map;
  map.yaws = o.yaws;
  for (double x = o.region[0]; x <= o.region[2] + 1e-9; x += o.step) map.xs.push_back(x);
  for (double y = o.region[1]; y <= o.region[3] + 1e-9; y += o.step) map.ys.push_back(y);
  const Pose tool_from_hand = hand_from_tool.inverse();
  const double t = o.tilt_deg * kPi / 180;
  const Pose back = MakePose(Mat3d::Identity(), Vec3d(0, 0, -o.pregrasp));  // tool frame: the pre-grasp
  for (const double y : map.ys)
    for (const double x : map.xs) {
      Vec3d outward(x, y, 0);
      outward = outward.norm() > 1e-6 ? Vec3d(outward.normalized()) : Vec3d::UnitX();
      const Vec3d z = -(std::cos(t) * Vec3d::UnitZ() - std::sin(t) * outward);  // approach: down, away from the base
      const Vec3d e1 = z.unitOrthogonal(), e2 = z.cross(e1);
      int reached = 0;
      for (int k = 0; k < o.yaws; ++k) {
        const double a = kPi * k / o.yaws;
        const Vec3d xa = std::cos(a) * e1 + std::sin(a) * e2;
        Mat3d r;
        r << xa, z.cross(xa), z;
        const Pose base_from_tool = MakePose(r, Vec3d(x, y, o.height));
        const auto pre = arm.Inverse(base_from_tool * back * tool_from_hand, rng, o.ik);
        if (pre && arm.Inverse(base_from_tool * tool_from_hand, rng, o.ik, &*pre)) ++reached;
      }
      map.reached.push_back(reached);
    }
  return map;
}

std::optional<std::vector<std::vector<double>>> ApproachPath(const Arm& arm, const Pose& base_from_pregrasp_hand,
                                                             const Pose& base_from_grasp_hand,
                                                             const std::vector<double>& q_pre, int samples, Rng& rng,
                                                             const IkOptions& ik) {
  Require(samples >= 2, "ApproachPath: samples must be >= 2 (got ", samples, ")");
  std::vector<std::vector<double>> path = {q_pre};
  const Eigen::Quaterniond r0(base_from_pregrasp_hand.linear()), r1(base_from_grasp_hand.linear());
  // From the previous configuration only: a random restart could land on another branch, and the
  // arm would not move there along the straight line.
  IkOptions step = ik;
  step.restarts = 0;
  for (int i = 1; i < samples; ++i) {
    const double s = static_cast<double>(i) / (samples - 1);
    Pose target = Pose::Identity();
    target.linear() = r0.slerp(s, r1).toRotationMatrix();
    target.translation() = (1 - s) * base_from_pregrasp_hand.translation() + s * base_from_grasp_hand.translation();
    const auto q = arm.Inverse(target, rng, step, &path.back());
    if (!q) return std::nullopt;
    // A step of the straight approach that turns a joint by more than 0.5 rad is a branch change
    // (through a singularity), not the straight line.
    // (IK brings angles into the limits by whole turns: compared modulo a turn.)
    for (std::size_t j = 0; j < q->size(); ++j)
      if (std::abs(std::remainder((*q)[j] - path.back()[j], 2 * kPi)) > 0.5) return std::nullopt;
    path.push_back(*q);
  }
  return path;
}

std::pair<int, int> LinkCollision(const Arm& arm, const std::vector<std::vector<double>>& path,
                                  const std::vector<Vec3f>& points, const LinkCheckOptions& options) {
  RequireValid(options, "LinkCheckOptions");
  if (!options.enabled) return {-1, -1};
  for (std::size_t c = 0; c < path.size(); ++c) {
    const std::vector<LinkCapsule> links = arm.LinkCapsules(path[c]);
    for (std::size_t k = options.first_link; k < links.size(); ++k) {
      const LinkCapsule& l = links[k];
      const Vec3d ab = l.b - l.a;
      const double len2 = ab.squaredNorm(), r = l.radius + options.margin, r2 = r * r;
      const Vec3d lo = l.a.cwiseMin(l.b) - Vec3d::Constant(r), hi = l.a.cwiseMax(l.b) + Vec3d::Constant(r);
      // The known boxes: the capsule's axis sampled every 5 mm against each box (the distance of a
      // point to an axis-aligned box: the norm of how far it lies outside along each axis).
      const int steps = std::max(1, static_cast<int>(std::ceil(std::sqrt(len2) / 0.005)));
      for (std::size_t o = 0; o + 5 < options.obstacles.size(); o += 6) {
        const Vec3d centre(options.obstacles[o], options.obstacles[o + 1], options.obstacles[o + 2]);
        const Vec3d half = 0.5 * Vec3d(options.obstacles[o + 3], options.obstacles[o + 4], options.obstacles[o + 5]);
        for (int i = 0; i <= steps; ++i) {
          const Vec3d p = l.a + (static_cast<double>(i) / steps) * ab;
          const Vec3d out = ((p - centre).cwiseAbs() - half).cwiseMax(0.0);
          if (out.squaredNorm() <= r2) return {static_cast<int>(c), static_cast<int>(k)};
        }
      }
      int inside = 0;
      for (const Vec3f& pf : points) {
        const Vec3d p = pf.cast<double>();
        if ((p.array() < lo.array()).any() || (p.array() > hi.array()).any()) continue;
        const double t = len2 > 0 ? std::clamp((p - l.a).dot(ab) / len2, 0.0, 1.0) : 0.0;
        if ((p - (l.a + t * ab)).squaredNorm() <= r2 && ++inside >= options.min_points)
          return {static_cast<int>(c), static_cast<int>(k)};
      }
    }
  }
  return {-1, -1};
}

std::optional<std::vector<std::vector<double>>> PlanClearApproach(
    const Arm& arm, const Pose& base_from_pregrasp_hand, const Pose& base_from_grasp_hand,
    const std::vector<const std::vector<double>*>& seeds, const std::vector<Vec3f>& points, const LinkCheckOptions& links,
    const IkOptions& ik, Rng& rng, std::string* refusal, std::string* reason) {
  RequireValid(links, "LinkCheckOptions");
  const std::size_t seeded = std::max<std::size_t>(seeds.size(), 1);
  const std::size_t tries = seeded + (links.enabled ? links.branches : 0);
  int collisions = 0;
  std::string first;
  for (std::size_t t = 0; t < tries; ++t) {
    // Other branches only where one was reached and collided: when the IK's restarts found no
    // solution at all, more random starts would not either (and proving that is what costs).
    if (t >= seeded && collisions == 0) break;
    // The seeds first (each then falls back to random restarts), then random starts alone: each
    // converged start may be another branch of the arm (elbow up or down, wrist flipped).
    const std::vector<double>* seed = t < seeds.size() ? seeds[t] : nullptr;
    const auto pre = arm.Inverse(base_from_pregrasp_hand, rng, ik, seed);
    if (!pre) continue;
    auto path = ApproachPath(arm, base_from_pregrasp_hand, base_from_grasp_hand, *pre, links.path_samples, rng, ik);
    if (!path) continue;
    const auto [at, link] = LinkCollision(arm, *path, points, links);
    if (link < 0) return path;
    if (collisions++ == 0)
      first = "link " + std::to_string(link) + " of the arm meets the measured scene or a known obstacle on the approach (configuration " +
              std::to_string(at) + " of " + std::to_string(path->size() - 1) + ")";
  }
  if (refusal) *refusal = collisions > 0 ? "arm_collision" : "unreachable";
  if (reason)
    *reason = collisions > 0 ? first + (collisions > 1 ? "; " + std::to_string(collisions) + " arm configurations tried" : "")
                             : "the arm reaches no pre-grasp and approach to the grasp";
  return std::nullopt;
}

}  // namespace pickpose
