#include "pickpose/sim/arm.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "pickpose/core/error.h"
#include "pickpose/core/transform.h"

namespace pickpose {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Independent forward kinematics straight from the classical DH tables (not through URDF/KDL).
Pose Dh(double theta, double d, double a, double alpha) {
  Pose p = Pose::Identity();
  p.rotate(Eigen::AngleAxisd(theta, Vec3d::UnitZ()));
  p.translate(Vec3d(0, 0, d));
  p.translate(Vec3d(a, 0, 0));
  p.rotate(Eigen::AngleAxisd(alpha, Vec3d::UnitX()));
  return p;
}

Pose Gen3Dh(const std::vector<double>& q) {
  Pose p = Dh(0, 0, 0, kPi);
  const double d[7] = {-0.2848, -0.0118, -0.4208, -0.0128, -0.3143, 0, -0.1674};
  const double alpha[7] = {kPi / 2, kPi / 2, kPi / 2, kPi / 2, kPi / 2, kPi / 2, kPi};
  for (int i = 0; i < 7; ++i) p = p * Dh(q[i] + (i == 0 ? 0 : kPi), d[i], 0, alpha[i]);
  return p;
}

Pose Ur5Dh(const std::vector<double>& q) {
  const double d[6] = {0.089159, 0, 0, 0.10915, 0.09465, 0.0823};
  const double a[6] = {0, -0.425, -0.39225, 0, 0, 0};
  const double alpha[6] = {kPi / 2, 0, 0, kPi / 2, -kPi / 2, 0};
  Pose p = Pose::Identity();
  for (int i = 0; i < 6; ++i) p = p * Dh(q[i], d[i], a[i], alpha[i]);
  return p;
}

TEST(Arm, ForwardMatchesDhTables) {
  Rng rng(7);
  const Arm gen3 = Arm::FromDescription(KinovaGen3Description());
  const Arm ur5 = Arm::FromDescription(Ur5Description());
  ASSERT_EQ(gen3.dof(), 7);
  ASSERT_EQ(ur5.dof(), 6);
  for (int k = 0; k < 50; ++k) {
    const auto q7 = gen3.RandomJoints(rng);
    EXPECT_LT((gen3.Forward(q7).matrix() - Gen3Dh(q7).matrix()).norm(), 1e-9);
    const auto q6 = ur5.RandomJoints(rng);
    EXPECT_LT((ur5.Forward(q6).matrix() - Ur5Dh(q6).matrix()).norm(), 1e-9);
  }
  // Gen3 at zero stands straight up: the axial link lengths add up in z, the two small
  // offsets of actuators 2 and 4 (0.0118 + 0.0128 m) are sideways; the tool z points up.
  const Pose zero = gen3.Forward(std::vector<double>(7, 0.0));
  EXPECT_NEAR(zero.translation().z(), 0.2848 + 0.4208 + 0.3143 + 0.1674, 1e-9);
  EXPECT_NEAR(zero.translation().head<2>().norm(), 0.0118 + 0.0128, 1e-9);
  EXPECT_NEAR(zero.linear().col(2).z(), 1.0, 1e-9);
}

TEST(Arm, JointLimitsFromTheUserGuide) {
  const Arm gen3 = Arm::FromDescription(KinovaGen3Description());
  EXPECT_NEAR(gen3.upper()[1], 128.9 * kPi / 180, 1e-9);
  EXPECT_NEAR(gen3.upper()[3], 147.8 * kPi / 180, 1e-9);
  EXPECT_NEAR(gen3.upper()[5], 120.3 * kPi / 180, 1e-9);
  EXPECT_NEAR(gen3.upper()[0], 2 * kPi, 1e-12);  // continuous
}

void CheckIkRoundTrip(const Arm& arm, int targets, std::uint64_t seed) {
  Rng rng(seed);
  int solved = 0;
  for (int k = 0; k < targets; ++k) {
    const Pose target = arm.Forward(arm.RandomJoints(rng));
    const auto q = arm.Inverse(target, rng);
    if (!q) continue;
    ASSERT_TRUE(arm.WithinLimits(*q));
    const Pose reached = arm.Forward(*q);
    const double dp = (reached.translation() - target.translation()).norm();
    const double dr = RotationAngle(reached.linear(), target.linear());
    if (dp < 1e-3 && dr < 0.1 * kPi / 180) ++solved;
  }
  EXPECT_GE(solved, static_cast<int>(std::ceil(0.99 * targets))) << arm.name() << ": " << solved << "/" << targets;
}

TEST(Arm, InverseThenForwardGen3) { CheckIkRoundTrip(Arm::FromDescription(KinovaGen3Description()), 100, 11); }
TEST(Arm, InverseThenForwardUr5) { CheckIkRoundTrip(Arm::FromDescription(Ur5Description()), 100, 12); }
TEST(Arm, InverseThenForwardUr10) { CheckIkRoundTrip(Arm::FromDescription(Ur10Description()), 100, 13); }

TEST(Arm, UnreachableGivesNoSolution) {
  const Arm ur5 = Arm::FromDescription(Ur5Description());
  Rng rng(3);
  IkOptions o;
  o.restarts = 3;
  EXPECT_FALSE(ur5.Inverse(MakePose(Mat3d::Identity(), Vec3d(3, 0, 0)), rng, o).has_value());
}

TEST(Arm, LookAtViewsSeeTheTarget) {
  const Arm arm = Arm::FromDescription(Ur5Description());
  Rng rng(5);
  const Pose hand_from_camera = MakePose(Mat3d::Identity(), Vec3d(0, 0.05, 0.02));
  ViewpointOptions o;
  o.views = 4;
  o.distance = 0.6;
  const Vec3d target(0.5, 0.1, 0.0);
  const auto views = LookAtViews(arm, hand_from_camera, target, o, rng);
  ASSERT_EQ(views.size(), 4u);
  for (const auto& v : views) {
    const Pose expected = arm.Forward(v.joints) * hand_from_camera;
    EXPECT_LT((expected.matrix() - v.base_from_camera.matrix()).norm(), 1e-12);
    // The target lies on the optical axis (within the IK tolerance), about `distance` away.
    const Vec3d in_camera = v.base_from_camera.inverse() * target;
    EXPECT_NEAR(in_camera.x(), 0, 2e-3);
    EXPECT_NEAR(in_camera.y(), 0, 2e-3);
    EXPECT_NEAR(in_camera.z(), 0.6, o.distance_jitter + 2e-3);
    // Looking down: the optical axis has a negative z component in the base frame.
    EXPECT_LT(v.base_from_camera.linear().col(2).z(), -0.8);
  }
}

// The Gen3 with a tool 15 cm in front of its flange (the 2F-85's) pointing straight down reaches
// 0.5 m out at every yaw but not 0.8 m; tilted 20 degrees towards the base it reaches 0.8 m.
TEST(Arm, ReachMapOfTheGen3FromAbove) {
  const Arm arm = Arm::FromDescription(KinovaGen3Description());
  const Pose hand_from_tool = MakePose(Mat3d::Identity(), Vec3d(0, 0, 0.15));
  ReachMapOptions o;
  o.region = {0.5, 0.0, 0.8, 0.0};
  o.step = 0.3;
  o.yaws = 6;
  o.pregrasp = 0.10;
  Rng rng(3);
  const ReachMap down = ComputeReachMap(arm, hand_from_tool, o, rng);
  ASSERT_EQ(down.xs.size(), 2u);
  ASSERT_EQ(down.ys.size(), 1u);
  ASSERT_EQ(down.reached.size(), 2u);
  EXPECT_EQ(down.yaws, 6);
  EXPECT_EQ(down.reached[0], 6);
  EXPECT_EQ(down.reached[1], 0);
  o.tilt_deg = 20;
  const ReachMap tilted = ComputeReachMap(arm, hand_from_tool, o, rng);
  EXPECT_GE(tilted.reached[1], 3);
  o.region = {0.5, 0, 0.4, 0.1};
  EXPECT_THROW(ComputeReachMap(arm, hand_from_tool, o, rng), Error);
  o.region = {-5, -5, 5, 5};
  o.step = 0.01;
  EXPECT_THROW(ComputeReachMap(arm, hand_from_tool, o, rng), Error);
}

// The link capsules run from the base to the flange, joined end to end, with the DH lengths.
TEST(Arm, LinkCapsulesRunFromTheBaseToTheFlange) {
  for (const ArmDescription& d : {KinovaGen3Description(), Ur5Description(), Ur10Description()}) {
    const Arm arm = Arm::FromDescription(d);
    Rng rng(5);
    for (int trial = 0; trial < 20; ++trial) {
      const std::vector<double> q = arm.RandomJoints(rng);
      const std::vector<LinkCapsule> links = arm.LinkCapsules(q);
      ASSERT_EQ(links.size(), d.link_radii.size()) << d.name;
      EXPECT_NEAR(links.front().a.norm(), 0.0, 1e-12) << d.name;
      EXPECT_NEAR((links.back().b - arm.Forward(q).translation()).norm(), 0.0, 1e-9) << d.name;
      double length = 0;
      for (std::size_t k = 0; k < links.size(); ++k) {
        if (k > 0) {
          EXPECT_NEAR((links[k].a - links[k - 1].b).norm(), 0.0, 1e-12);
        }
        EXPECT_EQ(links[k].radius, d.link_radii[k]);
        length += (links[k].b - links[k].a).norm();
      }
      // The DH rows' |a| + |d| (each link is one of them here): Gen3 1.2119 m, UR5 1.1933 m, UR10 1.6844 m.
      const double expected = d.name == "gen3" ? 0.2848 + 0.0118 + 0.4208 + 0.0128 + 0.3143 + 0.1674
                              : d.name == "ur5" ? 0.089159 + 0.425 + 0.39225 + 0.10915 + 0.09465 + 0.0823
                                                : 0.1273 + 0.612 + 0.5723 + 0.163941 + 0.1157 + 0.0922;
      EXPECT_NEAR(length, expected, 1e-6) << d.name;
    }
  }
  ArmDescription bad = Ur5Description();
  bad.link_radii.pop_back();
  EXPECT_THROW(Arm::FromDescription(bad), Error);
  bad = Ur5Description();
  bad.link_radii[2] = -0.1;
  EXPECT_THROW(Arm::FromDescription(bad), Error);
}

// A measured wall through the forearm of an approach is found; the same points beside the arm,
// or at the base (never checked), are not.
TEST(Arm, LinkCollisionFindsMeasuredPointsInTheLinksAlongTheApproach) {
  const Arm arm = Arm::FromDescription(Ur10Description());
  Rng rng(3);
  // Straight down at 0.7 m, from a pre-grasp 20 cm above.
  const Pose down = MakePose(AxisAngle(Vec3d::UnitX(), kPi), Vec3d(0.7, 0.1, 0.25));
  Pose pre = down;
  pre.translation().z() += 0.2;
  const auto q_pre = arm.Inverse(pre, rng);
  ASSERT_TRUE(q_pre.has_value());
  const auto path = ApproachPath(arm, pre, down, *q_pre, 5, rng);
  ASSERT_TRUE(path.has_value());
  ASSERT_EQ(path->size(), 5u);
  EXPECT_NEAR((arm.Forward(path->back()).translation() - down.translation()).norm(), 0.0, 1e-3);
  EXPECT_NEAR((arm.Forward((*path)[2]).translation() - 0.5 * (pre.translation() + down.translation())).norm(), 0.0, 1e-3);
  LinkCheckOptions o;
  EXPECT_EQ(LinkCollision(arm, *path, {}, o), std::make_pair(-1, -1));
  // A patch of points at the middle of the forearm (capsule 3) at the grasp.
  const std::vector<LinkCapsule> links = arm.LinkCapsules(path->back());
  const Vec3d mid = 0.5 * (links[3].a + links[3].b);
  std::vector<Vec3f> wall;
  for (int i = -2; i <= 2; ++i) wall.push_back((mid + Vec3d(0, 0.01 * i, 0)).cast<float>());
  const auto hit = LinkCollision(arm, *path, wall, o);
  EXPECT_EQ(hit.second, 3);
  EXPECT_GE(hit.first, 0);
  // Two points are under min_points (sensor outliers).
  EXPECT_EQ(LinkCollision(arm, *path, {wall[0], wall[1]}, o), std::make_pair(-1, -1));
  // The same patch moved 0.3 m away from every link.
  std::vector<Vec3f> away;
  for (const Vec3f& p : wall) away.push_back(p + Vec3f(0, 0, 0.6));
  bool clear = true;
  for (const auto& q : *path)
    for (const LinkCapsule& l : arm.LinkCapsules(q))
      for (const Vec3f& p : away) {
        const Vec3d ab = l.b - l.a, x = p.cast<double>();
        const double t = ab.squaredNorm() > 0 ? std::clamp((x - l.a).dot(ab) / ab.squaredNorm(), 0.0, 1.0) : 0.0;
        clear = clear && (x - (l.a + t * ab)).norm() > l.radius + o.margin;
      }
  ASSERT_TRUE(clear);
  EXPECT_EQ(LinkCollision(arm, *path, away, o), std::make_pair(-1, -1));
  // Points at the base are not checked (first_link 2: the base and its column).
  std::vector<Vec3f> base;
  for (int i = 0; i < 5; ++i) base.push_back(Vec3f(0.01f * i, 0, 0.01f));
  EXPECT_EQ(LinkCollision(arm, *path, base, o), std::make_pair(-1, -1));
  o.first_link = 0;
  EXPECT_EQ(LinkCollision(arm, *path, base, o).second, 0);
  o.min_points = 0;
  EXPECT_THROW(LinkCollision(arm, *path, base, o), Error);
}

// With a floor slab as a known obstacle, an elbow-down seed (the elbow through the floor) gives
// way to another branch whose links clear it; a box around the grasp itself leaves no approach.
TEST(Arm, ClearApproachTakesAnotherBranchOrRefusesAsACollision) {
  const Arm arm = Arm::FromDescription(Ur10Description());
  Rng rng(21);
  const Pose grasp = MakePose(AxisAngle(Vec3d::UnitX(), kPi), Vec3d(0.9, 0.0, 0.25));
  Pose pre = grasp;
  pre.translation().z() += 0.2;
  LinkCheckOptions o;
  o.obstacles = {0.5, 0, -0.05, 3, 3, 0.1};  // the floor: top at z = 0
  // An elbow-down solution of the pre-grasp (the elbow below the shoulder), found among random starts.
  std::optional<std::vector<double>> down;
  for (int i = 0; i < 200 && !down; ++i) {
    IkOptions one;
    one.restarts = 0;
    const std::vector<double> start = arm.RandomJoints(rng);
    const auto q = arm.Inverse(pre, rng, one, &start);
    if (q && arm.LinkCapsules(*q)[2].b.z() < 0) down = q;
  }
  ASSERT_TRUE(down.has_value()) << "no elbow-down solution found";
  const auto through = ApproachPath(arm, pre, grasp, *down, o.path_samples, rng);
  ASSERT_TRUE(through.has_value());
  EXPECT_GE(LinkCollision(arm, *through, {}, o).second, 2);
  std::string refusal, reason;
  const auto path = PlanClearApproach(arm, pre, grasp, {&*down}, {}, o, IkOptions{}, rng, &refusal, &reason);
  ASSERT_TRUE(path.has_value()) << refusal << ": " << reason;
  EXPECT_EQ(LinkCollision(arm, *path, {}, o), std::make_pair(-1, -1));
  EXPECT_NEAR((arm.Forward(path->back()).translation() - grasp.translation()).norm(), 0.0, 1e-3);
  for (const auto& q : *path)
    for (std::size_t k = 2; k < arm.LinkCapsules(q).size(); ++k) {
      const LinkCapsule l = arm.LinkCapsules(q)[k];
      EXPECT_GT(std::min(l.a.z(), l.b.z()), l.radius);
    }
  // A known box around the wrist at the grasp: every branch meets it.
  o.obstacles.insert(o.obstacles.end(), {0.9, 0.0, 0.4, 0.3, 0.3, 0.1});
  EXPECT_FALSE(PlanClearApproach(arm, pre, grasp, {&*down}, {}, o, IkOptions{}, rng, &refusal, &reason).has_value());
  EXPECT_EQ(refusal, "arm_collision");
  EXPECT_NE(reason.find("link"), std::string::npos) << reason;
  // Out of reach: unreachable, not a collision.
  const Pose far = MakePose(AxisAngle(Vec3d::UnitX(), kPi), Vec3d(2.5, 0.0, 0.25));
  Pose far_pre = far;
  far_pre.translation().z() += 0.2;
  EXPECT_FALSE(PlanClearApproach(arm, far_pre, far, {}, {}, o, IkOptions{}, rng, &refusal, &reason).has_value());
  EXPECT_EQ(refusal, "unreachable");
  o.obstacles = {1, 2, 3, 0, 1, 1};
  EXPECT_NE(o.Check(), "");
  o.obstacles = {1, 2, 3, 1};
  EXPECT_NE(o.Check(), "");
}

TEST(Arm, BadInputsThrow) {
  EXPECT_THROW(ArmDescriptionByName("ur99"), Error);
  ArmDescription broken = Ur5Description();
  broken.urdf = "<robot name='x'><link name='a'/>";
  EXPECT_THROW(Arm::FromDescription(broken), Error);
  ArmDescription wrong_tip = Ur5Description();
  wrong_tip.tip_link = "nope";
  EXPECT_THROW(Arm::FromDescription(wrong_tip), Error);
  const Arm arm = Arm::FromDescription(Ur5Description());
  EXPECT_THROW(arm.Forward({0, 0}), Error);
}

}  // namespace
}  // namespace pickpose
