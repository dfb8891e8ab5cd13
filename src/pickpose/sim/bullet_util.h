// pickpose/sim/bullet_util.h: conversions and shapes shared by the simulator's Bullet code
// (physics.cpp, world.cpp). Private to the sim module: include only from its .cpp files.
#pragma once

#include <btBulletDynamicsCommon.h>

#include <cstddef>
#include <memory>

#include "pickpose/core/types.h"
#include "pickpose/sim/physics.h"

namespace pickpose::bullet_detail {

btTransform ToBt(const Pose& p);
// Bullet works in float: the rotation is re-orthonormalised.
Pose FromBt(const btTransform& t);
Vec3d FromBt(const btVector3& v);
inline btVector3 ToBt(const Vec3d& v) { return btVector3(btScalar(v.x()), btScalar(v.y()), btScalar(v.z())); }

// Throws Error naming body i for non-finite or non-positive sizes, masses, poses.
void CheckBody(const PhysicsBody& b, std::size_t i);
// Box or (reduced) convex hull with the options' margin; min_half = smallest half extent.
std::unique_ptr<btCollisionShape> MakeShape(const PhysicsBody& b, const PhysicsOptions& o, double* min_half);

}  // namespace pickpose::bullet_detail
