// pickpose/sim/world.h: a persistent Bullet world for closed-loop picking.
//
// DropPile (physics.h) builds a pile and throws the world away; a pick trial needs the world to
// last: a gripper moves in it, suction pulls on a body, the body is lifted and taken away, the
// rest of the pile settles again and the arm re-images it. PhysicsWorld keeps one
// btDiscreteDynamicsWorld (float build, single-threaded, fixed step: the same inputs give the
// same motion) with three kinds of bodies:
//   - static (mass 0): bins, tables, the floor;
//   - dynamic (mass > 0): planks, objects, photo cards; they fall asleep after 2 s at rest (below
//     the options' rest thresholds) and wake when touched or pushed, so a settled pile stays put;
//   - kinematic: moved by the caller (SetKinematicPose), pushing dynamic bodies but never pushed
//     (the gripper's palm and cups).
// Forces (ApplyForce) act during the next Step only (Bullet clears them after each step).
// Units: metres, seconds, kilograms, newtons; world z up.
#pragma once

#include <memory>
#include <vector>

#include "pickpose/core/types.h"
#include "pickpose/sim/physics.h"

namespace pickpose {

struct RayHit {
  int body = -1;                     // -1: nothing hit
  Vec3d point = Vec3d::Zero();       // m, world
  Vec3d normal = Vec3d::Zero();      // unit, world, pointing back along the ray
  double distance = 0;               // m from the ray's start
  bool Hit() const { return body >= 0; }
};

struct WorldContact {
  int other = -1;                 // the other body
  Vec3d point = Vec3d::Zero();    // m, world, on the queried body
  double distance = 0;            // m: negative = penetration
  double impulse = 0;             // N s: the normal impulse the solver applied here in the last Step
  Vec3d normal = Vec3d::Zero();   // unit, world: from the other body towards the queried one
};

struct SettleSummary {
  double simulated_time = 0;  // s
  bool at_rest = false;       // false when the time limit came first
  std::vector<int> lost;      // bodies that fell below the floor limit (removed)
};

class PhysicsWorld {
 public:
  // Gravity, time step, damping, margins and rest thresholds come from `options` (checked).
  explicit PhysicsWorld(const PhysicsOptions& options = {});
  ~PhysicsWorld();
  PhysicsWorld(PhysicsWorld&&) noexcept;
  PhysicsWorld& operator=(PhysicsWorld&&) noexcept;
  PhysicsWorld(const PhysicsWorld&) = delete;
  PhysicsWorld& operator=(const PhysicsWorld&) = delete;

  // Adds a static (mass 0) or dynamic body at `world_from_body` (body.world_from_body is
  // ignored) and returns its id (ids count up from 0, never reused). Throws Error for invalid
  // bodies (as DropPile).
  int Add(const PhysicsBody& body, const Pose& world_from_body);
  // A dynamic body with the concave shape of `mesh` (triangles, metres, body frame; Bullet's
  // GImpact mesh shape), for bodies whose hollows matter (a gripper's fingers close on the real
  // surface, not on a convex hull that fills it). Slower than a hull: keep the triangles few
  // (SimplifyMesh in physics.h). Ray casts see the mesh's convex hull. Throws Error for a mesh
  // without faces, a non-positive mass or a non-finite pose.
  int AddMesh(const Mesh& mesh, double mass, double friction, const Pose& world_from_body);
  // A kinematic body: collides with dynamic bodies, moved only by SetKinematicPose. `parts` are
  // boxes (or hulls) placed by their world_from_body, read as body_from_part (a compound shape).
  int AddKinematic(const std::vector<PhysicsBody>& parts, const Pose& world_from_body);
  // Removes a body (taken away by the robot, fallen off); its id stays invalid afterwards.
  void Remove(int id);
  bool Contains(int id) const;
  bool IsDynamic(int id) const;

  Pose PoseOf(int id) const;
  Vec3d LinearVelocity(int id) const;
  Vec3d AngularVelocity(int id) const;
  double Mass(int id) const;
  // The ids of the bodies present, ascending.
  std::vector<int> Bodies() const;

  // Where a kinematic body is at the end of the next Step (its velocity follows from the move).
  void SetKinematicPose(int id, const Pose& world_from_body);
  // A force (N, world) at `point` (m, world) on a dynamic body, for the next Step only.
  void ApplyForce(int id, const Vec3d& force, const Vec3d& point);
  // Velocity (m/s, world) of the point of body `id` now at `point` (world).
  Vec3d PointVelocity(int id, const Vec3d& point) const;
  // Whether two bodies collide (default true); a sealed suction cup and the body it holds do
  // not: the seal's forces hold the body, the cup's collision shape would fight them.
  void SetCollision(int a, int b, bool collide);
  // Contacts of body `id` with any other body use this Coulomb coefficient instead of Bullet's
  // product of the two bodies' coefficients (a gripper's pads: the mu 0.5 whatever the
  // object's own friction), and `torsion` (m) as their spinning and rolling friction (torque
  // resisted = torsion x normal force: an elastic pad's contact patch, which a point contact
  // lacks). Throws Error for mu outside (0, 10] or torsion outside [0, 0.1] m.
  void SetContactFriction(int id, double mu, double torsion = 0);

  // One fixed time step (options.time_step).
  void Step();
  double Time() const;
  double TimeStep() const;

  // Steps until every dynamic body has been at rest (options' thresholds) for rest_steps
  // consecutive steps, or `max_time` seconds were simulated; at rest, every dynamic body is put
  // to sleep (it wakes when touched). Dynamic bodies below `floor_z` - 1 m are removed and
  // listed as lost.
  SettleSummary Settle(double max_time, double floor_z = 0.0);

  // The first body along the segment from -> to; `only` restricts the test to one body,
  // `exclude` skips the listed bodies. Static, dynamic and kinematic bodies are all hit.
  RayHit CastRay(const Vec3d& from, const Vec3d& to, int only = -1, const std::vector<int>& exclude = {}) const;
  // Contact points of body `id` with every other body after the last Step (Bullet's contact
  // manifolds; distance < 0 = penetration).
  std::vector<WorldContact> Contacts(int id) const;
  // The bodies that a capsule (segment a-b swept by a sphere of `radius`, world frame) would
  // penetrate, without adding it to the world (Bullet's contactTest), ascending, `exclude`
  // left out. A query for swept links (the arm's capsules, sim/arm.h).
  std::vector<int> CapsuleOverlaps(const Vec3d& a, const Vec3d& b, double radius,
                                   const std::vector<int>& exclude = {}) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pickpose
