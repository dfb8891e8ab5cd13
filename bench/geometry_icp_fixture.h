// bench/geometry_icp_fixture.h: the ICP benchmark scene shared by bench_geometry and the Open3D
// peer (bench_icp_open3d), so that both refine the same model against the same frame.
#pragma once

#include <cmath>
#include <fstream>
#include <memory>
#include <string>

#include "pickpose/core/random.h"
#include "pickpose/core/transform.h"
#include "pickpose/geometry/cloud.h"
#include "pickpose/geometry/icp.h"
#include "pickpose/geometry/normals.h"
#include "pickpose/geometry/sampling.h"
#include "pickpose/core/test_support.h"
#include "pickpose/io/test_support.h"

namespace pickpose {
namespace bench {

inline const std::string kData = PICKPOSE_SHARED_DATA;

inline bool Exists(const std::string& path) { return static_cast<bool>(std::ifstream(path)); }

// ICP fixture: 5000 model samples of the LM-O driller (obj 8) and a VGA frame rendered from a
// different dense sampling, with a table plane behind it; start 20 mm / 8 degrees off.
struct IcpFixture {
  Intrinsics k = test_support::LmoKinectIntrinsics();
  PointCloud model, frame;
  Pose truth = MakePose(AxisAngle(Vec3d(1, 0.5, 0.2).normalized(), 2.2), Vec3d(0.03, -0.02, 0.7));
  Pose init;
  std::unique_ptr<IcpScene> scene;
  IcpFixture() {
    Mesh mesh;
    if (test_support::HasLmoModel(8)) {
      mesh = test_support::ReadLmoModel(8);
    } else {  // a 0.2 x 0.1 x 0.06 m box
      for (int i = 0; i < 8; ++i) mesh.vertices.push_back(Vec3f((i & 1) * 0.2f - 0.1f, ((i >> 1) & 1) * 0.1f - 0.05f, ((i >> 2) & 1) * 0.06f - 0.03f));
      const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
      for (const auto& q : quads) mesh.faces.push_back(Vec3i(q[0], q[1], q[2])), mesh.faces.push_back(Vec3i(q[0], q[2], q[3]));
    }
    Rng a(1), b(2);
    model = SampleSurface(mesh, 5000, a);
    ImageF depth = SplatDepth(SampleSurface(mesh, 400000, b), truth, k);
    for (int v = 0; v < depth.height; ++v)  // table plane 0.85..0.95 m behind the object
      for (int u = 0; u < depth.width; ++u)
        if (depth.At(u, v) == 0) depth.At(u, v) = 0.85f + 0.0002f * v;
    frame = CloudFromDepth(depth, k);
    EstimateNormalsOrganized(frame);
    scene = std::make_unique<IcpScene>(frame, &k);
    init = truth;
    init.linear() = AxisAngle(Vec3d(0.3, -0.8, 0.5).normalized(), 8 * M_PI / 180) * truth.linear();
    init.translation() += 0.02 * Vec3d(0.6, 0.0, -0.8);
  }
};

inline IcpFixture& Icp() {
  static IcpFixture fixture;
  return fixture;
}

}  // namespace bench
}  // namespace pickpose
