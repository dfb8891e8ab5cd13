#include "pickpose/sim/world.h"

#include <btBulletDynamicsCommon.h>
#include <BulletCollision/Gimpact/btGImpactCollisionAlgorithm.h>
#include <BulletCollision/Gimpact/btGImpactShape.h>
#include <LinearMath/btConvexHullComputer.h>

#include <algorithm>
#include <cmath>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/sim/bullet_util.h"

namespace pickpose {

using namespace bullet_detail;

namespace {

enum class Kind { kStatic, kDynamic, kKinematic };

// A convex part as half-spaces n . x <= d in the part's frame, for exact ray casts (Bullet's
// convex casts drop short rays onto boxes now and then: their hit normal falls under its
// threshold at millimetre scales).
struct RayPart {
  Pose body_from_part = Pose::Identity();
  std::vector<Eigen::Vector4d> planes;  // (n, d), n unit
};

RayPart PartPlanes(const PhysicsBody& b, const Pose& body_from_part) {
  RayPart part;
  part.body_from_part = body_from_part;
  if (b.hull.empty()) {
    const Vec3d h = b.box_size / 2;
    for (int a = 0; a < 3; ++a)
      for (double s : {1.0, -1.0}) {
        Eigen::Vector4d p = Eigen::Vector4d::Zero();
        p[a] = s;
        p[3] = h[a];
        part.planes.push_back(p);
      }
    return part;
  }
  btConvexHullComputer hull;
  hull.compute(&b.hull[0].x(), static_cast<int>(sizeof(Vec3f)), static_cast<int>(b.hull.size()), 0, 0);
  for (int f = 0; f < hull.faces.size(); ++f) {
    // Newell's normal over the face's vertex loop (counter-clockwise seen from outside).
    const btConvexHullComputer::Edge* start = &hull.edges[hull.faces[f]];
    const btConvexHullComputer::Edge* e = start;
    Vec3d normal = Vec3d::Zero(), centroid = Vec3d::Zero();
    int count = 0;
    do {
      const btVector3& a = hull.vertices[e->getSourceVertex()];
      const btVector3& c = hull.vertices[e->getTargetVertex()];
      normal += Vec3d((a.y() - c.y()) * (a.z() + c.z()), (a.z() - c.z()) * (a.x() + c.x()), (a.x() - c.x()) * (a.y() + c.y()));
      centroid += FromBt(a);
      ++count;
      e = e->getNextEdgeOfFace();
    } while (e != start && count < 1000);
    if (normal.norm() < 1e-12 || count < 3) continue;
    normal.normalize();
    centroid /= count;
    part.planes.emplace_back(normal.x(), normal.y(), normal.z(), normal.dot(centroid));
  }
  return part;
}

// Entry parameter t in [0, 1] of the segment origin + t * dir into the convex part (Cyrus-Beck),
// with the entered face's normal; false when it misses.
bool ClipRay(const RayPart& part, const Vec3d& origin, const Vec3d& dir, double* t_hit, Vec3d* normal) {
  double t0 = 0, t1 = 1;
  Vec3d n0 = -dir.normalized();
  for (const auto& p : part.planes) {
    const Vec3d n = p.head<3>();
    const double denom = n.dot(dir), num = p[3] - n.dot(origin);
    if (std::abs(denom) < 1e-15) {
      if (num < 0) return false;
      continue;
    }
    const double t = num / denom;
    if (denom < 0) {
      if (t > t0) { t0 = t; n0 = n; }
    } else {
      t1 = std::min(t1, t);
    }
    if (t0 > t1) return false;
  }
  *t_hit = t0;
  *normal = n0;
  return true;
}

struct Entry {
  Kind kind = Kind::kStatic;
  std::vector<RayPart> ray_parts;
  double mass = 0;
  std::unique_ptr<btCollisionShape> shape;
  std::vector<std::unique_ptr<btCollisionShape>> children;  // compound parts
  std::unique_ptr<btDefaultMotionState> state;
  std::unique_ptr<btRigidBody> body;
  // AddMesh: the triangles the GImpact shape reads (it keeps pointers into them).
  std::vector<float> mesh_vertices;
  std::vector<int> mesh_indices;
  std::unique_ptr<btTriangleIndexVertexArray> mesh_array;
  bool present = false;
};


}  // namespace

struct PhysicsWorld::Impl {
  PhysicsOptions options;
  btDefaultCollisionConfiguration config;
  btCollisionDispatcher dispatcher{&config};
  btDbvtBroadphase broadphase;
  btSequentialImpulseConstraintSolver solver;
  btDiscreteDynamicsWorld world{&dispatcher, &broadphase, &solver, &config};
  std::vector<Entry> entries;
  double time = 0;

  ~Impl() {
    for (auto& e : entries)
      if (e.present) world.removeRigidBody(e.body.get());
  }

  Entry& Get(int id) {
    Require(id >= 0 && id < static_cast<int>(entries.size()) && entries[id].present, "PhysicsWorld: no body ", id);
    return entries[id];
  }
  const Entry& Get(int id) const { return const_cast<Impl*>(this)->Get(id); }

  int Insert(Entry e, const Pose& pose, double friction, double restitution, double rolling, double min_half) {
    const int id = static_cast<int>(entries.size());
    btVector3 inertia(0, 0, 0);
    if (e.kind == Kind::kDynamic) e.shape->calculateLocalInertia(btScalar(e.mass), inertia);
    e.state = std::make_unique<btDefaultMotionState>(ToBt(pose));
    btRigidBody::btRigidBodyConstructionInfo info(e.kind == Kind::kDynamic ? btScalar(e.mass) : btScalar(0),
                                                  e.state.get(), e.shape.get(), inertia);
    info.m_friction = btScalar(friction);
    info.m_restitution = btScalar(restitution);
    info.m_rollingFriction = btScalar(rolling);
    info.m_spinningFriction = btScalar(rolling);
    info.m_linearDamping = btScalar(options.linear_damping);
    info.m_angularDamping = btScalar(options.angular_damping);
    e.body = std::make_unique<btRigidBody>(info);
    e.body->setUserIndex(id);
    if (e.kind == Kind::kDynamic) {
      // Continuous collision detection for thin bodies (planks, cards), as in DropPile.
      e.body->setCcdMotionThreshold(btScalar(0.5 * min_half));
      e.body->setCcdSweptSphereRadius(btScalar(0.4 * min_half));
      // Resting bodies fall asleep (Bullet's deactivation: after 2 s below the rest thresholds,
      // or at once when Settle finds the pile at rest) and stay put until something touches
      // them: a real pile held by friction does not creep, Bullet's stacked boards do.
      e.body->setSleepingThresholds(btScalar(options.linear_rest), btScalar(options.angular_rest));
    } else if (e.kind == Kind::kKinematic) {
      e.body->setCollisionFlags(e.body->getCollisionFlags() | btCollisionObject::CF_KINEMATIC_OBJECT);
      e.body->setActivationState(DISABLE_DEACTIVATION);
    }
    world.addRigidBody(e.body.get());
    e.present = true;
    entries.push_back(std::move(e));
    return id;
  }
};

PhysicsWorld::PhysicsWorld(const PhysicsOptions& options) : impl_(std::make_unique<Impl>()) {
  RequireValid(options, "PhysicsWorld options");
  impl_->options = options;
  impl_->world.setGravity(btVector3(0, 0, btScalar(-options.gravity)));
  impl_->world.getSolverInfo().m_numIterations = 20;
  // Two friction directions per contact, kept from step to step: with Bullet's default (one
  // direction, rebuilt every step) a can held between two pads walked out along the pads'
  // width at 7 of 12 closing directions (trial_jaw_physics_test), though friction could carry
  // 15 times its weight; with these it holds at every one.
  impl_->world.getSolverInfo().m_solverMode |= SOLVER_USE_2_FRICTION_DIRECTIONS | SOLVER_ENABLE_FRICTION_DIRECTION_CACHING;
  btGImpactCollisionAlgorithm::registerAlgorithm(&impl_->dispatcher);  // AddMesh bodies
}

PhysicsWorld::~PhysicsWorld() = default;
PhysicsWorld::PhysicsWorld(PhysicsWorld&&) noexcept = default;
PhysicsWorld& PhysicsWorld::operator=(PhysicsWorld&&) noexcept = default;

int PhysicsWorld::Add(const PhysicsBody& body, const Pose& world_from_body) {
  CheckBody(body, impl_->entries.size());
  Require(world_from_body.matrix().allFinite(), "PhysicsWorld::Add: pose is not finite");
  Entry e;
  e.kind = body.mass > 0 ? Kind::kDynamic : Kind::kStatic;
  e.mass = body.mass;
  double min_half = 0;
  e.shape = MakeShape(body, impl_->options, &min_half);
  e.ray_parts.push_back(PartPlanes(body, Pose::Identity()));
  return impl_->Insert(std::move(e), world_from_body, body.friction, body.restitution, body.rolling_friction, min_half);
}

int PhysicsWorld::AddMesh(const Mesh& mesh, double mass, double friction, const Pose& world_from_body) {
  Require(!mesh.faces.empty() && !mesh.vertices.empty(), "PhysicsWorld::AddMesh: the mesh has no faces");
  Require(std::isfinite(mass) && mass > 0, "PhysicsWorld::AddMesh: mass must be > 0");
  Require(std::isfinite(friction) && friction >= 0, "PhysicsWorld::AddMesh: friction must be >= 0");
  Require(world_from_body.matrix().allFinite(), "PhysicsWorld::AddMesh: pose is not finite");
  Entry e;
  e.kind = Kind::kDynamic;
  e.mass = mass;
  for (const Vec3f& v : mesh.vertices) {
    Require(v.allFinite(), "PhysicsWorld::AddMesh: a vertex is not finite");
    e.mesh_vertices.insert(e.mesh_vertices.end(), {v.x(), v.y(), v.z()});
  }
  for (const auto& f : mesh.faces)
    for (int k = 0; k < 3; ++k) {
      Require(f[k] >= 0 && f[k] < static_cast<int>(mesh.vertices.size()), "PhysicsWorld::AddMesh: a face indexes no vertex");
      e.mesh_indices.push_back(f[k]);
    }
  e.mesh_array = std::make_unique<btTriangleIndexVertexArray>(
      static_cast<int>(mesh.faces.size()), e.mesh_indices.data(), 3 * static_cast<int>(sizeof(int)),
      static_cast<int>(mesh.vertices.size()), e.mesh_vertices.data(), 3 * static_cast<int>(sizeof(float)));
  auto shape = std::make_unique<btGImpactMeshShape>(e.mesh_array.get());
  shape->setMargin(btScalar(std::min(impl_->options.collision_margin, 0.0005)));
  shape->updateBound();
  e.shape = std::move(shape);
  PhysicsBody hull;
  hull.hull = ConvexHullVertices(mesh.vertices);
  e.ray_parts.push_back(PartPlanes(hull, Pose::Identity()));
  const Bounds b = ComputeBounds(mesh.vertices);
  return impl_->Insert(std::move(e), world_from_body, friction, 0.05, 0.002, 0.5 * (b.max - b.min).minCoeff());
}

int PhysicsWorld::AddKinematic(const std::vector<PhysicsBody>& parts, const Pose& world_from_body) {
  Require(!parts.empty(), "PhysicsWorld::AddKinematic: no parts");
  Require(world_from_body.matrix().allFinite(), "PhysicsWorld::AddKinematic: pose is not finite");
  Entry e;
  e.kind = Kind::kKinematic;
  auto compound = std::make_unique<btCompoundShape>();
  double friction = 0;
  for (std::size_t i = 0; i < parts.size(); ++i) {
    PhysicsBody part = parts[i];
    part.mass = 0;
    CheckBody(part, i);
    double min_half = 0;
    e.children.push_back(MakeShape(part, impl_->options, &min_half));
    compound->addChildShape(ToBt(part.world_from_body), e.children.back().get());
    e.ray_parts.push_back(PartPlanes(part, part.world_from_body));
    friction = std::max(friction, part.friction);
  }
  e.shape = std::move(compound);
  return impl_->Insert(std::move(e), world_from_body, friction, 0.0, 0.0, 0.0);
}

void PhysicsWorld::Remove(int id) {
  Entry& e = impl_->Get(id);
  impl_->world.removeRigidBody(e.body.get());
  e.present = false;
}

bool PhysicsWorld::Contains(int id) const {
  return id >= 0 && id < static_cast<int>(impl_->entries.size()) && impl_->entries[id].present;
}

bool PhysicsWorld::IsDynamic(int id) const { return impl_->Get(id).kind == Kind::kDynamic; }

Pose PhysicsWorld::PoseOf(int id) const {
  const Entry& e = impl_->Get(id);
  if (e.kind == Kind::kKinematic) {
    btTransform t;
    e.state->getWorldTransform(t);
    return FromBt(t);
  }
  return FromBt(e.body->getWorldTransform());
}

Vec3d PhysicsWorld::LinearVelocity(int id) const { return FromBt(impl_->Get(id).body->getLinearVelocity()); }
Vec3d PhysicsWorld::AngularVelocity(int id) const { return FromBt(impl_->Get(id).body->getAngularVelocity()); }
double PhysicsWorld::Mass(int id) const { return impl_->Get(id).mass; }

std::vector<int> PhysicsWorld::Bodies() const {
  std::vector<int> ids;
  for (std::size_t i = 0; i < impl_->entries.size(); ++i)
    if (impl_->entries[i].present) ids.push_back(static_cast<int>(i));
  return ids;
}

void PhysicsWorld::SetKinematicPose(int id, const Pose& world_from_body) {
  Entry& e = impl_->Get(id);
  Require(e.kind == Kind::kKinematic, "PhysicsWorld::SetKinematicPose: body ", id, " is not kinematic");
  Require(world_from_body.matrix().allFinite(), "PhysicsWorld::SetKinematicPose: pose is not finite");
  e.state->setWorldTransform(ToBt(world_from_body));
}

void PhysicsWorld::ApplyForce(int id, const Vec3d& force, const Vec3d& point) {
  Entry& e = impl_->Get(id);
  Require(e.kind == Kind::kDynamic, "PhysicsWorld::ApplyForce: body ", id, " is not dynamic");
  Require(force.allFinite() && point.allFinite(), "PhysicsWorld::ApplyForce: force or point is not finite");
  const btVector3 rel = ToBt(point) - e.body->getCenterOfMassPosition();
  e.body->activate(true);  // a sleeping body feels the force
  e.body->applyForce(ToBt(force), rel);
}

Vec3d PhysicsWorld::PointVelocity(int id, const Vec3d& point) const {
  const Entry& e = impl_->Get(id);
  return FromBt(e.body->getVelocityInLocalPoint(ToBt(point) - e.body->getCenterOfMassPosition()));
}

void PhysicsWorld::SetCollision(int a, int b, bool collide) {
  Entry& ea = impl_->Get(a);
  Entry& eb = impl_->Get(b);
  ea.body->setIgnoreCollisionCheck(eb.body.get(), !collide);
  eb.body->setIgnoreCollisionCheck(ea.body.get(), !collide);
}

namespace {

// Bullet calls this for every new contact of a body flagged CF_CUSTOM_MATERIAL_CALLBACK: the
// body's user index 2 holds its contact friction in millionths (-1: none), index 3 its torsion.
bool OverrideContactFriction(btManifoldPoint& cp, const btCollisionObjectWrapper* a, int, int,
                             const btCollisionObjectWrapper* b, int, int) {
  const btCollisionObject* oa = a->getCollisionObject();
  const btCollisionObject* ob = b->getCollisionObject();
  const btCollisionObject* o = oa->getUserIndex2() >= ob->getUserIndex2() ? oa : ob;
  if (o->getUserIndex2() < 0) return true;
  cp.m_combinedFriction = btScalar(o->getUserIndex2() * 1e-6);
  const btScalar torsion = btScalar(std::max(0, o->getUserIndex3()) * 1e-6);  // user index 3: torsion in micrometres
  if (torsion > 0) {
    cp.m_combinedSpinningFriction = torsion;
    cp.m_combinedRollingFriction = torsion;
  }
  return true;
}

}  // namespace

void PhysicsWorld::SetContactFriction(int id, double mu, double torsion) {
  Require(std::isfinite(mu) && mu > 0 && mu <= 10, "PhysicsWorld::SetContactFriction: mu must be in (0, 10]");
  Require(std::isfinite(torsion) && torsion >= 0 && torsion <= 0.1, "PhysicsWorld::SetContactFriction: torsion must be in [0, 0.1] m");
  Entry& e = impl_->Get(id);
  gContactAddedCallback = OverrideContactFriction;
  e.body->setUserIndex2(static_cast<int>(std::lround(mu * 1e6)));
  e.body->setUserIndex3(static_cast<int>(std::lround(torsion * 1e6)));
  e.body->setCollisionFlags(e.body->getCollisionFlags() | btCollisionObject::CF_CUSTOM_MATERIAL_CALLBACK);
}

void PhysicsWorld::Step() {
  impl_->world.stepSimulation(btScalar(impl_->options.time_step), 0);
  impl_->time += impl_->options.time_step;
}

double PhysicsWorld::Time() const { return impl_->time; }
double PhysicsWorld::TimeStep() const { return impl_->options.time_step; }

SettleSummary PhysicsWorld::Settle(double max_time, double floor_z) {
  Require(std::isfinite(max_time) && max_time >= 0, "PhysicsWorld::Settle: max_time must be >= 0");
  SettleSummary s;
  const PhysicsOptions& o = impl_->options;
  int rest = 0;
  while (s.simulated_time < max_time) {
    Step();
    s.simulated_time += o.time_step;
    bool all_rest = true;
    for (std::size_t i = 0; i < impl_->entries.size(); ++i) {
      Entry& e = impl_->entries[i];
      if (!e.present || e.kind != Kind::kDynamic) continue;
      if (e.body->getWorldTransform().getOrigin().z() < floor_z - 1.0) {
        Remove(static_cast<int>(i));
        s.lost.push_back(static_cast<int>(i));
        continue;
      }
      if (e.body->getLinearVelocity().length() >= o.linear_rest || e.body->getAngularVelocity().length() >= o.angular_rest)
        all_rest = false;
    }
    rest = all_rest ? rest + 1 : 0;
    if (rest >= o.rest_steps) {
      s.at_rest = true;
      // At rest, the pile sleeps (until something touches it): Bullet's stacked boards would
      // otherwise creep below the rest thresholds, up to 1 cm during a grasp's approach.
      for (Entry& e : impl_->entries)
        if (e.present && e.kind == Kind::kDynamic) {
          e.body->setLinearVelocity(btVector3(0, 0, 0));
          e.body->setAngularVelocity(btVector3(0, 0, 0));
          e.body->setActivationState(ISLAND_SLEEPING);
        }
      break;
    }
  }
  return s;
}

RayHit PhysicsWorld::CastRay(const Vec3d& from, const Vec3d& to, int only, const std::vector<int>& exclude) const {
  Require(from.allFinite() && to.allFinite(), "PhysicsWorld::CastRay: non-finite ray");
  RayHit hit;
  const double length = (to - from).norm();
  if (length <= 0) return hit;
  const Vec3d lo = from.cwiseMin(to), hi = from.cwiseMax(to);
  double best = 2;
  for (std::size_t i = 0; i < impl_->entries.size(); ++i) {
    const Entry& e = impl_->entries[i];
    const int id = static_cast<int>(i);
    if (!e.present || (only >= 0 && id != only)) continue;
    if (std::find(exclude.begin(), exclude.end(), id) != exclude.end()) continue;
    btVector3 amin, amax;
    e.body->getAabb(amin, amax);
    if ((FromBt(amax).array() < lo.array() - 1e-6).any() || (FromBt(amin).array() > hi.array() + 1e-6).any()) continue;
    const Pose world_from_body = PoseOf(id);
    for (const RayPart& part : e.ray_parts) {
      const Pose part_from_world = (world_from_body * part.body_from_part).inverse();
      const Vec3d o = part_from_world * from, d = part_from_world.linear() * (to - from);
      double t = 0;
      Vec3d n;
      if (!ClipRay(part, o, d, &t, &n) || t >= best) continue;
      best = t;
      hit.body = id;
      hit.point = from + t * (to - from);
      hit.normal = (world_from_body * part.body_from_part).linear() * n;
      hit.distance = t * length;
    }
  }
  return hit;
}

std::vector<WorldContact> PhysicsWorld::Contacts(int id) const {
  const Entry& e = impl_->Get(id);
  std::vector<WorldContact> out;
  btDispatcher* d = impl_->world.getDispatcher();
  for (int m = 0; m < d->getNumManifolds(); ++m) {
    const btPersistentManifold* manifold = d->getManifoldByIndexInternal(m);
    const btCollisionObject* a = manifold->getBody0();
    const btCollisionObject* b = manifold->getBody1();
    const bool is_a = a == e.body.get(), is_b = b == e.body.get();
    if (!is_a && !is_b) continue;
    for (int p = 0; p < manifold->getNumContacts(); ++p) {
      const btManifoldPoint& pt = manifold->getContactPoint(p);
      WorldContact c;
      c.other = (is_a ? b : a)->getUserIndex();
      c.point = FromBt(is_a ? pt.getPositionWorldOnA() : pt.getPositionWorldOnB());
      c.distance = pt.getDistance();
      c.impulse = pt.getAppliedImpulse();
      // m_normalWorldOnB points from B towards A.
      c.normal = FromBt(is_a ? pt.m_normalWorldOnB : -pt.m_normalWorldOnB);
      out.push_back(c);
    }
  }
  return out;
}

std::vector<int> PhysicsWorld::CapsuleOverlaps(const Vec3d& a, const Vec3d& b, double radius,
                                               const std::vector<int>& exclude) const {
  Require(a.allFinite() && b.allFinite() && radius > 0 && std::isfinite(radius),
          "PhysicsWorld::CapsuleOverlaps: the capsule is not finite or its radius not positive");
  const Vec3d axis = b - a;
  const double length = axis.norm();
  // btCapsuleShapeZ: along the body's z, `length` between the sphere centres.
  btCapsuleShapeZ shape{btScalar(radius), btScalar(length)};
  shape.setMargin(btScalar(0));
  Pose pose = Pose::Identity();
  if (length > 1e-12) pose.linear() = Eigen::Quaterniond::FromTwoVectors(Vec3d::UnitZ(), axis / length).toRotationMatrix();
  pose.translation() = 0.5 * (a + b);
  btCollisionObject probe;
  probe.setCollisionShape(&shape);
  probe.setWorldTransform(ToBt(pose));
  probe.setUserIndex(-1);
  struct Collect : btCollisionWorld::ContactResultCallback {
    const btCollisionObject* self = nullptr;
    std::vector<int> hit;
    btScalar addSingleResult(btManifoldPoint& cp, const btCollisionObjectWrapper* w0, int, int,
                             const btCollisionObjectWrapper* w1, int, int) override {
      if (cp.getDistance() < 0) {
        const btCollisionObject* other = w0->getCollisionObject() == self ? w1->getCollisionObject() : w0->getCollisionObject();
        hit.push_back(other->getUserIndex());
      }
      return 0;
    }
  } collect;
  collect.self = &probe;
  impl_->world.contactTest(&probe, collect);
  std::vector<int> out;
  for (int id : collect.hit)
    if (id >= 0 && std::find(exclude.begin(), exclude.end(), id) == exclude.end() &&
        std::find(out.begin(), out.end(), id) == out.end())
      out.push_back(id);
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace pickpose
