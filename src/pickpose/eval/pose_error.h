// pickpose/eval/pose_error.h: pose error functions (Hodan et al. 2016/2020, BOP; plank paper).
//
// All inputs in metres and radians. `points` are model points (the eval model's vertices) in the
// model frame. Symmetries are object_from_object transforms S: P and P * S are the same pose.
#pragma once

#include <vector>

#include "pickpose/core/types.h"

namespace pickpose {

class KdTree;

// Rotation angle (radians) between two poses' rotations and translation distance (metres).
struct PoseError {
  double rotation = 0;
  double translation = 0;
};
PoseError ComputePoseError(const Pose& estimate, const Pose& truth);
// Smallest error over truth * S for S in {I} u symmetries, ordered lexicographically: the
// candidates that pass the picking criterion (3 mm, 2 degrees) first, then by the smallest
// translation / 3 mm + rotation / 2 degrees.
PoseError SymmetricPoseError(const Pose& estimate, const Pose& truth, const std::vector<Pose>& symmetries);
// Plank paper criterion: translation < max_translation (3 mm) and rotation < max_rotation
// (2 degrees), minimised over the symmetries.
bool CorrectForPicking(const Pose& estimate, const Pose& truth, const std::vector<Pose>& symmetries,
                       double max_translation = 0.003, double max_rotation = 2.0 * M_PI / 180.0);

// ADD: mean distance of corresponding model points (Hinterstoisser 2012).
double Add(const std::vector<Vec3f>& points, const Pose& estimate, const Pose& truth);
// ADD-S: mean distance to the closest transformed point (kd-tree; exact).
double AddS(const std::vector<Vec3f>& points, const Pose& estimate, const Pose& truth);
// The same with a kd-tree built once over `points` (geometry/kdtree.h), for many poses.
double AddS(const KdTree& tree, const std::vector<Vec3f>& points, const Pose& estimate, const Pose& truth);
// BOP MSSD: min over symmetries of the max distance of corresponding points.
double Mssd(const std::vector<Vec3f>& points, const Pose& estimate, const Pose& truth,
            const std::vector<Pose>& symmetries);
// BOP MSPD: min over symmetries of the max 2-D distance (pixels) of projected points.
double Mspd(const std::vector<Vec3f>& points, const Intrinsics& intrinsics, const Pose& estimate,
            const Pose& truth, const std::vector<Pose>& symmetries);

}  // namespace pickpose
