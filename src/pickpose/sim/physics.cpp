#include "pickpose/sim/physics.h"

#include <btBulletDynamicsCommon.h>
#include <BulletCollision/CollisionShapes/btShapeHull.h>
#include <LinearMath/btConvexHullComputer.h>

#include <algorithm>
#include <cmath>
#include <memory>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/transform.h"
#include "pickpose/sim/bullet_util.h"

namespace pickpose {
namespace bullet_detail {

btTransform ToBt(const Pose& p) {
  const Mat3d& m = p.linear();
  btMatrix3x3 r(btScalar(m(0, 0)), btScalar(m(0, 1)), btScalar(m(0, 2)), btScalar(m(1, 0)), btScalar(m(1, 1)),
                btScalar(m(1, 2)), btScalar(m(2, 0)), btScalar(m(2, 1)), btScalar(m(2, 2)));
  return btTransform(r, btVector3(btScalar(p.translation().x()), btScalar(p.translation().y()),
                                  btScalar(p.translation().z())));
}

Pose FromBt(const btTransform& t) {
  Mat3d m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m(r, c) = t.getBasis()[r][c];
  const btVector3& o = t.getOrigin();
  // Bullet works in float: re-orthonormalise so downstream code gets a proper rotation.
  return MakePose(Orthonormalize(m), Vec3d(o.x(), o.y(), o.z()));
}

Vec3d FromBt(const btVector3& v) { return {v.x(), v.y(), v.z()}; }

}  // namespace bullet_detail

namespace {

using namespace bullet_detail;
constexpr double kPi = 3.14159265358979323846;

// A random rotation: uniform (Shoemake 1992, from three uniforms) or yaw + bounded tilt.
Mat3d RandomRotation(const PhysicsOptions& o, bool upright, Rng& rng) {
  if (o.random_orientation && !upright) {
    const double u1 = rng.Uniform(), u2 = rng.Uniform(), u3 = rng.Uniform();
    const double a = std::sqrt(1 - u1), b = std::sqrt(u1);
    const Eigen::Quaterniond q(b * std::cos(2 * kPi * u3), a * std::sin(2 * kPi * u2), a * std::cos(2 * kPi * u2),
                               b * std::sin(2 * kPi * u3));
    return q.normalized().toRotationMatrix();
  }
  const double yaw = rng.Uniform(-1, 1) * o.yaw_range_deg * kPi / 180 + (rng.Below(2) ? kPi : 0.0);
  const double tilt = rng.Uniform(0, o.max_tilt_deg * kPi / 180);
  const double tilt_axis = rng.Uniform(0, 2 * kPi);
  return AxisAngle(Vec3d(std::cos(tilt_axis), std::sin(tilt_axis), 0), tilt) * AxisAngle(Vec3d::UnitZ(), yaw);
}


// The Bullet world and everything it owns, destroyed in reverse order.
struct World {
  btDefaultCollisionConfiguration config;
  btCollisionDispatcher dispatcher{&config};
  btDbvtBroadphase broadphase;
  btSequentialImpulseConstraintSolver solver;
  btDiscreteDynamicsWorld world{&dispatcher, &broadphase, &solver, &config};
  std::vector<std::unique_ptr<btCollisionShape>> shapes;
  std::vector<std::unique_ptr<btDefaultMotionState>> states;
  std::vector<std::unique_ptr<btRigidBody>> bodies;
  ~World() {
    for (auto& b : bodies)
      if (b && b->isInWorld()) world.removeRigidBody(b.get());
  }
};


}  // namespace

namespace bullet_detail {

void CheckBody(const PhysicsBody& b, std::size_t i) {
  Require(std::isfinite(b.mass) && b.mass >= 0, "physics body ", i, ": mass must be finite and >= 0");
  Require(std::isfinite(b.friction) && b.friction >= 0, "physics body ", i, ": friction must be >= 0");
  Require(b.world_from_body.matrix().allFinite(), "physics body ", i, ": pose is not finite");
  if (b.hull.empty()) {
    Require(b.box_size.allFinite() && (b.box_size.array() > 0).all(), "physics body ", i,
            ": box size must be positive, got ", b.box_size.transpose());
  } else {
    Require(b.hull.size() >= 4, "physics body ", i, ": a convex hull needs >= 4 points, got ", b.hull.size());
    for (const auto& p : b.hull) Require(p.allFinite(), "physics body ", i, ": hull point is not finite");
  }
}

std::unique_ptr<btCollisionShape> MakeShape(const PhysicsBody& b, const PhysicsOptions& o, double* min_half) {
  if (b.hull.empty()) {
    const Vec3d h = b.box_size / 2;
    *min_half = h.minCoeff();
    auto s = std::make_unique<btBoxShape>(btVector3(btScalar(h.x()), btScalar(h.y()), btScalar(h.z())));
    // btBoxShape keeps its outer half extents when the margin changes; the margin is capped at
    // 10% of the smallest half extent so that thin cards keep a box shape.
    s->setMargin(btScalar(std::min(o.collision_margin, 0.1 * h.minCoeff())));
    return s;
  }
  auto full = std::make_unique<btConvexHullShape>();
  Bounds bounds = ComputeBounds(b.hull);
  for (const auto& p : b.hull) full->addPoint(btVector3(p.x(), p.y(), p.z()), false);
  full->recalcLocalAabb();
  *min_half = 0.5 * (bounds.max - bounds.min).minCoeff();
  const double margin = std::min(o.collision_margin, 0.1 * *min_half);
  if (o.max_hull_points > 0 && static_cast<int>(b.hull.size()) > o.max_hull_points) {
    full->setMargin(0);
    btShapeHull reducer(full.get());
    reducer.buildHull(0);
    auto reduced = std::make_unique<btConvexHullShape>();
    const btVector3* v = reducer.getVertexPointer();
    for (int i = 0; i < reducer.numVertices(); ++i) reduced->addPoint(v[i], false);
    reduced->recalcLocalAabb();
    reduced->setMargin(btScalar(margin));
    return reduced;
  }
  full->setMargin(btScalar(margin));
  return full;
}

}  // namespace bullet_detail

std::string PhysicsOptions::Check() const {
  if (!(time_step > 0 && time_step <= 0.05)) return "time_step must be in (0, 0.05] s";
  if (!(max_time > 0 && std::isfinite(max_time))) return "max_time must be positive";
  if (!std::isfinite(gravity)) return "gravity must be finite";
  if (!(collision_margin >= 0 && collision_margin < 0.05)) return "collision_margin must be in [0, 0.05) m";
  if (!(linear_rest > 0) || !(angular_rest > 0)) return "rest thresholds must be positive";
  if (rest_steps < 1) return "rest_steps must be >= 1";
  if (!(spawn_interval >= 0)) return "spawn_interval must be >= 0";
  if (!(drop_clearance >= 0)) return "drop_clearance must be >= 0";
  if (!(max_tilt_deg >= 0 && max_tilt_deg <= 180)) return "max_tilt_deg must be in [0, 180]";
  if (!(yaw_range_deg >= 0 && yaw_range_deg <= 180)) return "yaw_range_deg must be in [0, 180]";
  if (max_hull_points < 0 || (max_hull_points > 0 && max_hull_points < 4)) return "max_hull_points must be 0 or >= 4";
  if (!(linear_damping >= 0 && linear_damping < 1) || !(angular_damping >= 0 && angular_damping < 1))
    return "damping must be in [0, 1)";
  return "";
}

SettleResult DropPile(const std::vector<PhysicsBody>& bodies, const DropRegion& region, const PhysicsOptions& o,
                      Rng& rng) {
  RequireValid(o, "PhysicsOptions");
  Require(region.center.allFinite() && region.half_extent.allFinite() && (region.half_extent.array() >= 0).all(),
          "DropRegion: centre and half extents must be finite, half extents >= 0");
  for (std::size_t i = 0; i < bodies.size(); ++i) CheckBody(bodies[i], i);
  std::vector<int> dynamic;
  for (std::size_t i = 0; i < bodies.size(); ++i)
    if (bodies[i].mass > 0) dynamic.push_back(static_cast<int>(i));
  const double last_spawn = o.spawn_interval * std::max<int>(0, static_cast<int>(dynamic.size()) - 1);
  Require(last_spawn < o.max_time, "PhysicsOptions: max_time ", o.max_time, " s is shorter than the ",
          last_spawn, " s needed to drop ", dynamic.size(), " bodies");

  World w;
  w.world.setGravity(btVector3(0, 0, btScalar(-o.gravity)));
  w.world.getSolverInfo().m_numIterations = 20;
  const std::size_t n = bodies.size();
  w.shapes.resize(n);
  w.states.resize(n);
  w.bodies.resize(n);
  std::vector<double> min_half(n, 0);
  SettleResult result;
  result.world_from_body.resize(n);
  result.linear_velocity.assign(n, Vec3d::Zero());
  result.angular_velocity.assign(n, Vec3d::Zero());
  result.lost.assign(n, false);

  auto create = [&](std::size_t i, const Pose& pose) {
    const PhysicsBody& b = bodies[i];
    w.shapes[i] = MakeShape(b, o, &min_half[i]);
    btVector3 inertia(0, 0, 0);
    if (b.mass > 0) w.shapes[i]->calculateLocalInertia(btScalar(b.mass), inertia);
    w.states[i] = std::make_unique<btDefaultMotionState>(ToBt(pose));
    btRigidBody::btRigidBodyConstructionInfo info(btScalar(b.mass), w.states[i].get(), w.shapes[i].get(), inertia);
    info.m_friction = btScalar(b.friction);
    info.m_restitution = btScalar(b.restitution);
    info.m_rollingFriction = btScalar(b.rolling_friction);
    info.m_spinningFriction = btScalar(b.rolling_friction);
    info.m_linearDamping = btScalar(o.linear_damping);
    info.m_angularDamping = btScalar(o.angular_damping);
    w.bodies[i] = std::make_unique<btRigidBody>(info);
    btRigidBody* body = w.bodies[i].get();
    if (b.mass > 0) {
      // Continuous collision detection for fast thin bodies.
      body->setCcdMotionThreshold(btScalar(0.5 * min_half[i]));
      body->setCcdSweptSphereRadius(btScalar(0.4 * min_half[i]));
      body->setActivationState(DISABLE_DEACTIVATION);
    }
    w.world.addRigidBody(body);
    result.world_from_body[i] = pose;
  };

  for (std::size_t i = 0; i < n; ++i)
    if (bodies[i].mass == 0) create(i, bodies[i].world_from_body);

  auto top_of_pile = [&]() {
    double top = region.center.z();
    for (std::size_t i = 0; i < n; ++i) {
      if (!w.bodies[i] || result.lost[i] || !w.bodies[i]->isInWorld()) continue;
      btVector3 lo, hi;
      w.bodies[i]->getAabb(lo, hi);
      // Static bodies far outside the drop region (a wide table) still count: they are below.
      top = std::max(top, static_cast<double>(hi.z()));
    }
    return top;
  };

  std::size_t next = 0;
  double t = 0, next_spawn = 0;
  int rest_count = 0;
  const double lost_below = region.center.z() - 1.0;
  while (t < o.max_time) {
    while (next < dynamic.size() && t >= next_spawn - 1e-12) {
      const std::size_t i = static_cast<std::size_t>(dynamic[next]);
      const Mat3d r = RandomRotation(o, bodies[i].upright, rng);
      const double x = region.center.x() + rng.Uniform(-1, 1) * region.half_extent.x();
      const double y = region.center.y() + rng.Uniform(-1, 1) * region.half_extent.y();
      // Half height of the rotated body's bounding box.
      double half_z = 0;
      if (bodies[i].hull.empty()) {
        half_z = 0.5 * r.row(2).cwiseAbs().dot(bodies[i].box_size.transpose());
      } else {
        for (const auto& p : bodies[i].hull) half_z = std::max(half_z, std::abs(r.row(2).dot(p.cast<double>())));
      }
      const double z = top_of_pile() + o.drop_clearance + half_z;
      create(i, MakePose(r, Vec3d(x, y, z)));
      ++next;
      next_spawn += o.spawn_interval;
    }
    w.world.stepSimulation(btScalar(o.time_step), 0);
    t += o.time_step;
    ++result.steps;
    bool all_rest = true;
    for (std::size_t k = 0; k < next; ++k) {
      const std::size_t i = static_cast<std::size_t>(dynamic[k]);
      btRigidBody* body = w.bodies[i].get();
      if (result.lost[i]) continue;
      if (body->getWorldTransform().getOrigin().z() < lost_below) {
        result.lost[i] = true;
        result.world_from_body[i] = FromBt(body->getWorldTransform());
        w.world.removeRigidBody(body);
        continue;
      }
      if (body->getLinearVelocity().length() >= o.linear_rest ||
          body->getAngularVelocity().length() >= o.angular_rest)
        all_rest = false;
    }
    rest_count = (all_rest && next == dynamic.size()) ? rest_count + 1 : 0;
    if (rest_count >= o.rest_steps) {
      result.at_rest = true;
      break;
    }
  }
  result.simulated_time = t;
  for (std::size_t i = 0; i < n; ++i) {
    if (!w.bodies[i] || result.lost[i]) continue;
    result.world_from_body[i] = bodies[i].mass > 0 ? FromBt(w.bodies[i]->getWorldTransform()) : bodies[i].world_from_body;
    result.linear_velocity[i] = FromBt(w.bodies[i]->getLinearVelocity());
    result.angular_velocity[i] = FromBt(w.bodies[i]->getAngularVelocity());
  }
  return result;
}

// ---- Oracles independent of Bullet -------------------------------------------------------------

namespace {

// Overlap of the projections of two point sets on axis n (negative when separated).
double Overlap(const std::vector<Vec3d>& a, const std::vector<Vec3d>& b, const Vec3d& n) {
  double amin = 1e300, amax = -1e300, bmin = 1e300, bmax = -1e300;
  for (const auto& p : a) { const double d = p.dot(n); amin = std::min(amin, d); amax = std::max(amax, d); }
  for (const auto& p : b) { const double d = p.dot(n); bmin = std::min(bmin, d); bmax = std::max(bmax, d); }
  return std::min(amax - bmin, bmax - amin);
}

std::vector<Vec3d> BoxCorners(const Vec3d& size, const Pose& pose) {
  std::vector<Vec3d> c;
  for (int i = 0; i < 8; ++i) {
    const Vec3d local((i & 1 ? 0.5 : -0.5) * size.x(), (i & 2 ? 0.5 : -0.5) * size.y(),
                      (i & 4 ? 0.5 : -0.5) * size.z());
    c.push_back(pose * local);
  }
  return c;
}

std::vector<Vec3d> Transformed(const std::vector<Vec3f>& pts, const Pose& pose) {
  std::vector<Vec3d> out;
  out.reserve(pts.size());
  for (const auto& p : pts) out.push_back(pose * p.cast<double>());
  return out;
}

}  // namespace

double BoxPenetration(const Vec3d& size_a, const Pose& world_from_a, const Vec3d& size_b, const Pose& world_from_b) {
  const auto ca = BoxCorners(size_a, world_from_a), cb = BoxCorners(size_b, world_from_b);
  std::vector<Vec3d> axes;
  for (int i = 0; i < 3; ++i) {
    axes.push_back(world_from_a.linear().col(i));
    axes.push_back(world_from_b.linear().col(i));
  }
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      const Vec3d c = world_from_a.linear().col(i).cross(world_from_b.linear().col(j));
      if (c.norm() > 1e-9) axes.push_back(c.normalized());
    }
  double depth = 1e300;
  for (const auto& n : axes) depth = std::min(depth, Overlap(ca, cb, n));
  return std::max(0.0, depth);
}

namespace {

// Face normals and edge directions of the convex hull of a small point set (brute force: a
// plane through three points is a face plane when every point lies on one side of it).
void HullAxes(const std::vector<Vec3d>& p, std::vector<Vec3d>* normals, std::vector<Vec3d>* edges) {
  const std::size_t n = p.size();
  double scale = 0;
  for (const auto& q : p) scale = std::max(scale, (q - p[0]).norm());
  const double eps = 1e-9 * std::max(scale, 1e-6);
  auto add_unique = [](std::vector<Vec3d>* list, Vec3d v) {
    v.normalize();
    for (const auto& w : *list)
      if (std::abs(w.dot(v)) > 1 - 1e-10) return;
    list->push_back(v);
  };
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = i + 1; j < n; ++j)
      for (std::size_t k = j + 1; k < n; ++k) {
        const Vec3d nrm = (p[j] - p[i]).cross(p[k] - p[i]);
        if (nrm.norm() < eps * scale) continue;
        const Vec3d u = nrm.normalized();
        double lo = 0, hi = 0;
        for (const auto& q : p) {
          const double d = u.dot(q - p[i]);
          lo = std::min(lo, d);
          hi = std::max(hi, d);
        }
        if (lo < -eps && hi > eps) continue;  // points on both sides: not a face plane
        add_unique(normals, u);
        // Every pair of points on this face plane spans an edge or a diagonal of the face;
        // diagonals add harmless extra axes.
        std::vector<std::size_t> on;
        for (std::size_t m = 0; m < n; ++m)
          if (std::abs(u.dot(p[m] - p[i])) <= eps) on.push_back(m);
        for (std::size_t x = 0; x < on.size(); ++x)
          for (std::size_t y = x + 1; y < on.size(); ++y)
            if ((p[on[y]] - p[on[x]]).norm() > eps) add_unique(edges, p[on[y]] - p[on[x]]);
      }
}

}  // namespace

double HullPenetration(const std::vector<Vec3f>& a, const Pose& world_from_a, const std::vector<Vec3f>& b,
                       const Pose& world_from_b) {
  Require(!a.empty() && !b.empty(), "HullPenetration: empty point set");
  Require(a.size() <= 64 && b.size() <= 64, "HullPenetration: at most 64 points per set (got ", a.size(), " and ",
          b.size(), ")");
  const auto pa = Transformed(a, world_from_a), pb = Transformed(b, world_from_b);
  std::vector<Vec3d> axes, ea, eb;
  HullAxes(pa, &axes, &ea);
  HullAxes(pb, &axes, &eb);
  for (const auto& u : ea)
    for (const auto& v : eb) {
      const Vec3d c = u.cross(v);
      if (c.norm() > 1e-9) axes.push_back(c.normalized());
    }
  if (axes.empty()) axes = {Vec3d::UnitX(), Vec3d::UnitY(), Vec3d::UnitZ()};
  double depth = 1e300;
  for (const auto& n : axes) {
    depth = std::min(depth, Overlap(pa, pb, n));
    if (depth <= 0) return 0;
  }
  return depth;
}

std::vector<Vec3f> ConvexHullVertices(const std::vector<Vec3f>& points) {
  std::vector<Vec3f> finite;
  finite.reserve(points.size());
  for (const Vec3f& p : points)
    if (p.allFinite()) finite.push_back(p);
  if (finite.size() < 4) return finite;
  btConvexHullComputer hull;
  hull.compute(&finite[0].x(), static_cast<int>(sizeof(Vec3f)), static_cast<int>(finite.size()), 0, 0);
  std::vector<Vec3f> out;
  out.reserve(static_cast<std::size_t>(hull.vertices.size()));
  for (int i = 0; i < hull.vertices.size(); ++i)
    out.emplace_back(static_cast<float>(hull.vertices[i].x()), static_cast<float>(hull.vertices[i].y()),
                     static_cast<float>(hull.vertices[i].z()));
  return out.size() >= 4 ? out : finite;
}

int HighestBody(const std::vector<Pose>& base_from_body, const std::vector<int>& candidates) {
  int best = -1;
  for (int i : candidates) {
    Require(i >= 0 && i < static_cast<int>(base_from_body.size()), "HighestBody: index ", i, " out of range");
    if (best < 0 || base_from_body[i].translation().z() > base_from_body[best].translation().z()) best = i;
  }
  return best;
}

int SmallestMeanDepth(const std::vector<Pose>& world_from_body, const std::vector<const std::vector<Vec3f>*>& points,
                      const Pose& camera_from_world, const std::vector<int>& candidates) {
  Require(points.size() == world_from_body.size(), "SmallestMeanDepth: one point set per body expected");
  int best = -1;
  double best_depth = 0;
  for (int i : candidates) {
    Require(i >= 0 && i < static_cast<int>(world_from_body.size()), "SmallestMeanDepth: index ", i, " out of range");
    Require(points[i] && !points[i]->empty(), "SmallestMeanDepth: body ", i, " has no points");
    const Pose camera_from_body = camera_from_world * world_from_body[i];
    double sum = 0;
    for (const auto& p : *points[i]) sum += (camera_from_body * p.cast<double>()).z();
    const double mean = sum / points[i]->size();
    if (best < 0 || mean < best_depth) { best = i; best_depth = mean; }
  }
  return best;
}

}  // namespace pickpose
