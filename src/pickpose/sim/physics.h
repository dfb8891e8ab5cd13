// pickpose/sim/physics.h: piles of rigid bodies settled with Bullet (float build).
//
// Bodies are boxes (btBoxShape) or convex hulls of a point set (btConvexHullShape, optionally
// reduced to at most max_hull_points by btShapeHull). Each pile is simulated in its own
// single-threaded btDiscreteDynamicsWorld, created and destroyed inside DropPile, so the result
// depends only on the inputs and the Rng state (no timestamps, no threads). Units: metres,
// seconds, kilograms; the world z axis points up (gravity along -z).
#pragma once

#include <string>
#include <vector>

#include "pickpose/core/random.h"
#include "pickpose/core/types.h"

namespace pickpose {

// A collision body. Box when hull is empty (box_size = full edge lengths, centred on the body
// origin), else the convex hull of `hull` (points in the body frame).
struct PhysicsBody {
  Vec3d box_size = Vec3d::Zero();  // m
  std::vector<Vec3f> hull;         // m, body frame
  double mass = 1.0;               // kg; 0 = static (never moves)
  double friction = 0.6;           // Coulomb coefficient
  double restitution = 0.05;       // 0..1
  double rolling_friction = 0.002; // m: Bullet rolling friction (stops round hulls rocking forever)
  Pose world_from_body = Pose::Identity();  // static bodies: their pose; dynamic: ignored by DropPile
  bool upright = false;  // dropped with yaw + bounded tilt even when random_orientation is set
};

struct PhysicsOptions {
  double time_step = 1.0 / 240.0;   // s: fixed internal step
  double max_time = 12.0;           // s: simulated time limit
  double gravity = 9.81;            // m/s^2 along -z
  double collision_margin = 0.001;  // m: Bullet margin (thin bodies need a small one)
  double linear_rest = 0.01;        // m/s: a body is at rest below this speed ...
  double angular_rest = 0.05;       // rad/s: ... and below this angular speed
  int rest_steps = 30;              // consecutive steps with every body at rest to stop
  double spawn_interval = 0.12;     // s: time between two drops
  double drop_clearance = 0.10;     // m: a new body appears this far above the pile's top
  double max_tilt_deg = 25.0;       // deg: initial roll/pitch of a dropped body
  double yaw_range_deg = 180.0;     // deg: yaw uniform in +-range, plus a coin flip of 180 degrees
  bool random_orientation = false;  // uniform random rotation instead of yaw + tilt
  int max_hull_points = 64;         // hull vertices kept (btShapeHull); 0 = all points
  double linear_damping = 0.05;     // 1/s
  double angular_damping = 0.1;     // 1/s
  template <class V> void Visit(V& v) {
    v("time_step", time_step, "s", "fixed simulation step");
    v("max_time", max_time, "s", "simulated time limit");
    v("gravity", gravity, "m/s^2", "gravity along -z");
    v("collision_margin", collision_margin, "m", "Bullet collision margin");
    v("linear_rest", linear_rest, "m/s", "rest threshold on linear speed");
    v("angular_rest", angular_rest, "rad/s", "rest threshold on angular speed");
    v("rest_steps", rest_steps, "-", "consecutive steps at rest to stop");
    v("spawn_interval", spawn_interval, "s", "time between drops");
    v("drop_clearance", drop_clearance, "m", "drop height above the pile top");
    v("max_tilt_deg", max_tilt_deg, "deg", "largest initial roll/pitch of a dropped body");
    v("yaw_range_deg", yaw_range_deg, "deg", "initial yaw uniform in +-range (plus 0 or 180 deg)");
    v("random_orientation", random_orientation, "-", "uniform random initial rotation");
    v("max_hull_points", max_hull_points, "-", "hull vertices kept (0 = all)");
    v("linear_damping", linear_damping, "1/s", "linear damping");
    v("angular_damping", angular_damping, "1/s", "angular damping");
  }
  std::string Check() const;
};

// Where dropped bodies appear: uniformly in a horizontal rectangle.
struct DropRegion {
  Vec3d center = Vec3d::Zero();             // m, world; z = lowest drop height
  Vec2d half_extent = Vec2d(0.1, 0.1);      // m, in x and y
};

struct SettleResult {
  std::vector<Pose> world_from_body;   // one per body (static ones unchanged)
  std::vector<Vec3d> linear_velocity;  // m/s at the end
  std::vector<Vec3d> angular_velocity; // rad/s at the end
  double simulated_time = 0;           // s
  int steps = 0;
  bool at_rest = false;                // false when max_time was reached first
  // Bodies that fell more than 1 m below the drop region (off the table): removed from the
  // world at that moment; their pose is where they were removed.
  std::vector<bool> lost;
};

// Drops the dynamic bodies (mass > 0) one by one, in order, every spawn_interval, each at a
// random position of `region` drop_clearance above the highest point of the bodies present, and
// simulates until every body has been at rest for rest_steps consecutive steps (after the last
// drop) or max_time. Static bodies (mass 0) stay at world_from_body. Throws Error for invalid
// bodies (non-positive box sizes, fewer than 4 hull points, non-finite values).
SettleResult DropPile(const std::vector<PhysicsBody>& bodies, const DropRegion& region,
                      const PhysicsOptions& options, Rng& rng);

// Penetration depth of two boxes (metres, 0 when separated or touching): the smallest overlap
// of their projections over the 15 separating-axis candidates (face normals and edge cross
// products), which is exact for boxes. Independent of Bullet (used as a test oracle).
double BoxPenetration(const Vec3d& size_a, const Pose& world_from_a, const Vec3d& size_b, const Pose& world_from_b);

// Penetration depth of the convex hulls of two small point sets (metres, 0 when separated), exact:
// the separating-axis test over every hull face normal of both sets and every cross product of
// their hull edge directions (faces found by brute force over point triples, so at most 64
// points per set; throws Error beyond). Independent of Bullet (used as a test oracle).
double HullPenetration(const std::vector<Vec3f>& a, const Pose& world_from_a, const std::vector<Vec3f>& b,
                       const Pose& world_from_b);

// "Top" object selection. Highest: largest z of the body origin in the base (world) frame.
// Smallest mean depth: smallest mean z in the camera frame of the body's points (e.g. its mesh
// vertices) among the candidates. Both return -1 for an empty set.
int HighestBody(const std::vector<Pose>& base_from_body, const std::vector<int>& candidates);

// The vertices of the exact convex hull of `points` (Bullet's btConvexHullComputer), for a body
// whose shape must not shrink: PhysicsOptions::max_hull_points reduces a hull to the support
// points of a few fixed directions, an inner approximation that can be centimetres narrower
// than the object (a gripper then closes past where the model says the surface is). Non-finite
// points are skipped; fewer than 4 points are returned as they are.
std::vector<Vec3f> ConvexHullVertices(const std::vector<Vec3f>& points);
int SmallestMeanDepth(const std::vector<Pose>& world_from_body, const std::vector<const std::vector<Vec3f>*>& points,
                      const Pose& camera_from_world, const std::vector<int>& candidates);

}  // namespace pickpose
