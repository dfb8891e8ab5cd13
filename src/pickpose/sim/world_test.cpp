#include "pickpose/sim/world.h"

#include <gtest/gtest.h>

#include <cmath>

#include "pickpose/core/error.h"
#include "pickpose/core/transform.h"

namespace pickpose {
namespace {

PhysicsBody Box(const Vec3d& size, double mass) {
  PhysicsBody b;
  b.box_size = size;
  b.mass = mass;
  return b;
}

TEST(PhysicsWorld, ABoxFallsAndRestsOnTheFloor) {
  PhysicsWorld w;
  const int floor = w.Add(Box(Vec3d(2, 2, 0.1), 0), MakePose(Mat3d::Identity(), Vec3d(0, 0, -0.05)));
  const int box = w.Add(Box(Vec3d(0.1, 0.1, 0.1), 1.0), MakePose(Mat3d::Identity(), Vec3d(0, 0, 0.3)));
  EXPECT_TRUE(w.IsDynamic(box));
  EXPECT_FALSE(w.IsDynamic(floor));
  const SettleSummary s = w.Settle(5.0);
  EXPECT_TRUE(s.at_rest);
  EXPECT_TRUE(s.lost.empty());
  EXPECT_NEAR(w.PoseOf(box).translation().z(), 0.05, 2e-3);
  EXPECT_NEAR(w.PoseOf(floor).translation().z(), -0.05, 1e-9);
  EXPECT_EQ(w.Bodies(), (std::vector<int>{floor, box}));
}

// The arm's link capsules are checked against the world without joining it.
TEST(PhysicsWorld, CapsuleOverlapsTheBodiesItCrossesOnly) {
  PhysicsWorld w;
  const int wall = w.Add(Box(Vec3d(0.02, 1, 0.3), 0), MakePose(Mat3d::Identity(), Vec3d(0.5, 0, 0.15)));
  const int box = w.Add(Box(Vec3d(0.1, 0.1, 0.1), 1.0), MakePose(Mat3d::Identity(), Vec3d(0, 0, 0.05)));
  // Through the wall, slanted.
  EXPECT_EQ(w.CapsuleOverlaps(Vec3d(0.3, 0, 0.1), Vec3d(0.7, 0.1, 0.2), 0.03), std::vector<int>({wall}));
  // Beside it: clear by 1 cm; touching it: 1 cm in.
  EXPECT_TRUE(w.CapsuleOverlaps(Vec3d(0.45, -0.2, 0.1), Vec3d(0.45, 0.2, 0.1), 0.03).empty());
  EXPECT_EQ(w.CapsuleOverlaps(Vec3d(0.47, -0.2, 0.1), Vec3d(0.47, 0.2, 0.1), 0.03), std::vector<int>({wall}));
  // Over both; the wall excluded; a zero-length capsule is a sphere.
  EXPECT_EQ(w.CapsuleOverlaps(Vec3d(0, 0, 0.05), Vec3d(0.6, 0, 0.05), 0.02), std::vector<int>({wall, box}));
  EXPECT_EQ(w.CapsuleOverlaps(Vec3d(0, 0, 0.05), Vec3d(0.6, 0, 0.05), 0.02, {wall}), std::vector<int>({box}));
  EXPECT_EQ(w.CapsuleOverlaps(Vec3d(0, 0, 0.12), Vec3d(0, 0, 0.12), 0.03), std::vector<int>({box}));
  EXPECT_TRUE(w.CapsuleOverlaps(Vec3d(0, 0, 0.14), Vec3d(0, 0, 0.14), 0.03).empty());
  EXPECT_THROW(w.CapsuleOverlaps(Vec3d(0, 0, 0), Vec3d(1, 0, 0), 0), Error);
  EXPECT_THROW(w.CapsuleOverlaps(Vec3d(0, 0, NAN), Vec3d(1, 0, 0), 0.1), Error);
}

TEST(PhysicsWorld, RayHitsTheNearestBodyUnlessFiltered) {
  PhysicsWorld w;
  const int low = w.Add(Box(Vec3d(1, 1, 0.1), 0), MakePose(Mat3d::Identity(), Vec3d(0, 0, 0)));
  const int high = w.Add(Box(Vec3d(0.2, 0.2, 0.1), 0), MakePose(Mat3d::Identity(), Vec3d(0, 0, 0.5)));
  const RayHit a = w.CastRay(Vec3d(0, 0, 2), Vec3d(0, 0, -2));
  ASSERT_TRUE(a.Hit());
  EXPECT_EQ(a.body, high);
  EXPECT_NEAR(a.point.z(), 0.55, 1e-4);
  EXPECT_NEAR(a.distance, 1.45, 1e-4);
  EXPECT_NEAR(a.normal.z(), 1.0, 1e-6);
  EXPECT_EQ(w.CastRay(Vec3d(0, 0, 2), Vec3d(0, 0, -2), low).body, low);
  EXPECT_EQ(w.CastRay(Vec3d(0, 0, 2), Vec3d(0, 0, -2), -1, {high}).body, low);
  EXPECT_FALSE(w.CastRay(Vec3d(3, 3, 2), Vec3d(3, 3, -2)).Hit());
  w.Remove(high);
  EXPECT_FALSE(w.Contains(high));
  EXPECT_EQ(w.CastRay(Vec3d(0, 0, 2), Vec3d(0, 0, -2)).body, low);
  EXPECT_THROW(w.PoseOf(high), Error);
}

TEST(PhysicsWorld, RaysAreExactOnShortSegmentsBoxesAndHulls) {
  PhysicsWorld w;
  const int plank = w.Add(Box(Vec3d(0.6, 0.1, 0.02), 0), MakePose(Mat3d::Identity(), Vec3d(0.6, 0, 0.01)));
  // 10 mm rays ending 5 mm under a plank's face (Bullet's convex cast dropped these).
  for (int k = 0; k < 36; ++k) {
    const Vec3d q(0.6 + 0.015 * std::cos(k * 0.1745), 0.015 * std::sin(k * 0.1745), 0.02);
    const RayHit h = w.CastRay(q + Vec3d(0, 0, 0.005), q - Vec3d(0, 0, 0.005));
    ASSERT_TRUE(h.Hit()) << k;
    EXPECT_EQ(h.body, plank);
    EXPECT_NEAR(h.distance, 0.005, 1e-9);
  }
  // A hull: an octahedron of radius 0.1 turned about z; a ray along x meets the face x + y + z = 0.1
  // (turned) at the distance that face gives.
  PhysicsBody octa;
  octa.mass = 0;
  for (int a = 0; a < 3; ++a)
    for (float s : {0.1f, -0.1f}) {
      Vec3f p = Vec3f::Zero();
      p[a] = s;
      octa.hull.push_back(p);
    }
  const Pose pose = MakePose(AxisAngle(Vec3d::UnitZ(), 0.4), Vec3d(2, 0, 0));
  const int id = w.Add(octa, pose);
  const Vec3d from = pose * Vec3d(0.5, 0.02, 0.03), to = pose * Vec3d(-0.5, 0.02, 0.03);
  const RayHit h = w.CastRay(from, to);
  ASSERT_TRUE(h.Hit());
  EXPECT_EQ(h.body, id);
  // In the body frame: x + 0.02 + 0.03 = 0.1 gives x = 0.05, 0.45 from the start.
  EXPECT_NEAR(h.distance, 0.45, 1e-6);
  EXPECT_NEAR(h.normal.dot(pose.linear() * Vec3d(1, 1, 1).normalized()), 1.0, 1e-6);
}

TEST(PhysicsWorld, AForceAboveTheWeightLiftsAndAKinematicBodyPushes) {
  PhysicsWorld w;
  w.Add(Box(Vec3d(2, 2, 0.1), 0), MakePose(Mat3d::Identity(), Vec3d(0, 0, -0.05)));
  const int box = w.Add(Box(Vec3d(0.1, 0.1, 0.1), 0.5), MakePose(Mat3d::Identity(), Vec3d(0, 0, 0.05)));
  w.Settle(2.0);
  // 2 x the weight, upwards through the centre, for 0.5 s: a = g, z = g t^2 / 2 = 1.23 m.
  for (int i = 0; i < 120; ++i) {
    w.ApplyForce(box, Vec3d(0, 0, 2 * 0.5 * 9.81), w.PoseOf(box).translation());
    w.Step();
  }
  EXPECT_GT(w.PoseOf(box).translation().z(), 0.9);
  EXPECT_THROW(w.ApplyForce(0, Vec3d::UnitZ(), Vec3d::Zero()), Error);  // static
  // A kinematic paddle sweeps along x and pushes a resting box.
  PhysicsWorld k;
  k.Add(Box(Vec3d(4, 4, 0.1), 0), MakePose(Mat3d::Identity(), Vec3d(0, 0, -0.05)));
  const int b = k.Add(Box(Vec3d(0.1, 0.1, 0.1), 0.5), MakePose(Mat3d::Identity(), Vec3d(0.3, 0, 0.05)));
  k.Settle(2.0);
  PhysicsBody part = Box(Vec3d(0.02, 0.4, 0.2), 0);
  const int paddle = k.AddKinematic({part}, MakePose(Mat3d::Identity(), Vec3d(0, 0, 0.1)));
  for (int i = 0; i < 240; ++i) {
    k.SetKinematicPose(paddle, MakePose(Mat3d::Identity(), Vec3d(0.5 * (i + 1) / 240.0, 0, 0.1)));
    k.Step();
  }
  EXPECT_NEAR(k.PoseOf(paddle).translation().x(), 0.5, 1e-6);
  EXPECT_GT(k.PoseOf(b).translation().x(), 0.5);
  EXPECT_FALSE(k.Contacts(paddle).empty());
  EXPECT_THROW(k.SetKinematicPose(b, Pose::Identity()), Error);
}

TEST(PhysicsWorld, BodiesFallingOffAreLostAndBadInputIsRefused) {
  PhysicsWorld w;
  const int box = w.Add(Box(Vec3d(0.1, 0.1, 0.1), 1.0), MakePose(Mat3d::Identity(), Vec3d(0, 0, 0.3)));
  const SettleSummary s = w.Settle(2.0, 0.0);
  EXPECT_EQ(s.lost, std::vector<int>{box});
  EXPECT_FALSE(w.Contains(box));
  EXPECT_THROW(w.Add(Box(Vec3d(-1, 1, 1), 1), Pose::Identity()), Error);
  Pose nan = Pose::Identity();
  nan.translation().x() = std::nan("");
  EXPECT_THROW(w.Add(Box(Vec3d(1, 1, 1), 1), nan), Error);
  EXPECT_THROW(w.AddKinematic({}, Pose::Identity()), Error);
  PhysicsOptions bad;
  bad.time_step = 0;
  EXPECT_THROW(PhysicsWorld{bad}, Error);
}

}  // namespace
}  // namespace pickpose

namespace pickpose {
namespace {

// A triangle-mesh body (AddMesh, GImpact) rests on its triangles: a cube lands on a face at
// its half height; an empty mesh, a zero mass and a negative pad torsion are refused.
TEST(PhysicsWorld, MeshBodiesRestOnTheirTrianglesAndBadMeshesAreRefused) {
  PhysicsWorld world;
  PhysicsBody table;
  table.box_size = Vec3d(1, 1, 0.1);
  table.mass = 0;
  world.Add(table, MakePose(Mat3d::Identity(), Vec3d(0, 0, -0.05)));
  Mesh cube;
  for (int c = 0; c < 8; ++c)
    cube.vertices.emplace_back((c & 1) ? 0.03f : -0.03f, ((c >> 1) & 1) ? 0.03f : -0.03f, ((c >> 2) & 1) ? 0.03f : -0.03f);
  const int f[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                        {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  for (const auto& t : f) cube.faces.emplace_back(t[0], t[1], t[2]);
  const int id = world.AddMesh(cube, 0.3, 0.6, MakePose(Mat3d::Identity(), Vec3d(0, 0, 0.05)));
  world.Settle(3.0);
  EXPECT_NEAR(world.PoseOf(id).translation().z(), 0.03, 0.003) << "the cube rests on its bottom face";
  EXPECT_TRUE(world.IsDynamic(id));
  EXPECT_THROW(world.AddMesh(Mesh{}, 0.3, 0.6, Pose::Identity()), Error);
  EXPECT_THROW(world.AddMesh(cube, 0, 0.6, Pose::Identity()), Error);
  EXPECT_THROW(world.SetContactFriction(id, 0.5, -1), Error);
  EXPECT_NO_THROW(world.SetContactFriction(id, 0.5, 0.003));
}

}  // namespace
}  // namespace pickpose
