#include "pickpose/ppf/model.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "pickpose/core/error.h"
#include "pickpose/ppf/test_scene.h"

namespace pickpose {
namespace {

std::string TempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("pickpose_ppf_" + name)).string();
}

TEST(PpfModel, BoxMeshBuildsAndPairsAreConsistent) {
  const Mesh box = testing_scene::BoxMesh(Vec3f(0.10f, 0.06f, 0.04f));
  PpfModelOptions o;
  const PpfModel m = PpfModel::FromMesh(box, o);
  EXPECT_NEAR(m.diameter(), std::sqrt(0.01 + 0.0036 + 0.0016), 1e-4);
  EXPECT_GT(m.cloud().size(), 100u);
  EXPECT_TRUE(m.cloud().HasNormals());
  EXPECT_GT(m.num_entries(), m.cloud().size());
  // Every stored entry can be found again from its own pair: check one reference exhaustively.
  const auto& pts = m.cloud().points;
  const auto& nrm = m.cloud().normals;
  for (std::size_t j = 1; j < pts.size(); j += 7) {
    const PpfFeature f = ComputePpf(pts[0], nrm[0], pts[j], nrm[j]);
    if (f.distance > m.diameter()) continue;
    const std::int64_t slot = m.FindSlot(m.PairKey(m.quantizer().Key(f), 0, 0));
    ASSERT_GE(slot, 0);
    bool found = false;
    const float alpha = PlanarAngle(m.reference_frames()[0] * pts[j]);
    for (auto* e = m.slot_begin(slot); e != m.slot_end(slot); ++e)
      if (e->ref == 0 && std::abs(e->alpha - alpha) < 1e-5f) found = true;
    EXPECT_TRUE(found) << j;
  }
  // Box normals are the face normals: unit and axis-aligned.
  for (const auto& n : nrm) EXPECT_NEAR(n.cwiseAbs().maxCoeff(), 1.0f, 1e-4);
}

TEST(PpfModel, PlanarPlankWorks) {
  // A plank: 8 vertices, 12 triangles, thin. Surface sampling (not the vertices) must give many points.
  const Mesh plank = testing_scene::BoxMesh(Vec3f(1.0f, 0.2f, 0.02f));
  const PpfModel m = PpfModel::FromMesh(plank);
  EXPECT_GT(m.cloud().size(), 150u);
  // A single flat rectangle (2 triangles) is planar but not degenerate.
  Mesh quad;
  quad.vertices = {{0, 0, 0}, {0.3f, 0, 0}, {0.3f, 0.1f, 0}, {0, 0.1f, 0}};
  quad.faces = {{0, 1, 2}, {0, 2, 3}};
  const PpfModel q = PpfModel::FromMesh(quad);
  EXPECT_GT(q.cloud().size(), 20u);
}

TEST(PpfModel, SaveLoadRoundTrip) {
  PpfModelOptions o;
  o.method = "cppf";
  Mesh box = testing_scene::BoxMesh(Vec3f(0.08f, 0.05f, 0.03f));
  box.colors.resize(box.vertices.size());
  for (std::size_t i = 0; i < box.colors.size(); ++i) box.colors[i] = Rgb8(40 * i, 255 - 30 * i, 90);
  const PpfModel m = PpfModel::FromMesh(box, o);
  const std::string path = TempPath("roundtrip.ppf");
  m.Save(path);
  const PpfModel l = PpfModel::Load(path);
  EXPECT_EQ(l.options().method, "cppf");
  EXPECT_EQ(l.diameter(), m.diameter());
  ASSERT_EQ(l.cloud().size(), m.cloud().size());
  EXPECT_EQ(l.num_entries(), m.num_entries());
  EXPECT_EQ(l.num_keys(), m.num_keys());
  for (std::size_t i = 0; i < m.cloud().size(); ++i) {
    EXPECT_EQ(l.cloud().points[i], m.cloud().points[i]);
    EXPECT_EQ(l.cloud().colors[i], m.cloud().colors[i]);
  }
  for (std::size_t s = 0; s < m.num_slots(); s += 13) EXPECT_EQ(l.slot_end(s) - l.slot_begin(s), m.slot_end(s) - m.slot_begin(s));
  // Truncated and foreign files give clear errors.
  {
    std::ifstream in(path, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::ofstream(TempPath("trunc.ppf"), std::ios::binary).write(bytes.data(), bytes.size() / 2);
    std::ofstream(TempPath("foreign.ppf"), std::ios::binary) << "ply\nformat ascii 1.0\n";
  }
  EXPECT_THROW(PpfModel::Load(TempPath("trunc.ppf")), Error);
  try {
    PpfModel::Load(TempPath("foreign.ppf"));
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("magic"), std::string::npos) << e.what();
  }
  EXPECT_THROW(PpfModel::Load(TempPath("does_not_exist.ppf")), Error);
  std::remove(path.c_str());
  std::remove(TempPath("trunc.ppf").c_str());
  std::remove(TempPath("foreign.ppf").c_str());
}

TEST(PpfModel, DegenerateInputsGiveClearErrors) {
  PointCloud line;
  for (int i = 0; i < 50; ++i) line.points.push_back(Vec3f(0.01f * i, 0.02f * i, 0));
  try {
    PpfModel::FromCloud(line);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("collinear"), std::string::npos) << e.what();
  }
  PointCloud same;
  same.points.assign(10, Vec3f(1, 2, 3));
  EXPECT_THROW(PpfModel::FromCloud(same), Error);
  EXPECT_THROW(PpfModel::FromCloud(PointCloud{}), Error);
  PointCloud zero_normals;
  for (int i = 0; i < 30; ++i) zero_normals.points.push_back(Vec3f(0.01f * (i % 5), 0.01f * (i / 5), 0.001f * i));
  zero_normals.normals.assign(30, Vec3f::Zero());
  try {
    PpfModel::FromCloud(zero_normals);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("normal"), std::string::npos) << e.what();
  }
  Mesh no_faces;
  no_faces.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  EXPECT_THROW(PpfModel::FromMesh(no_faces), Error);
  Mesh nan_mesh = testing_scene::BoxMesh(Vec3f(0.1f, 0.1f, 0.1f));
  nan_mesh.vertices[0].x() = std::nanf("");
  EXPECT_THROW(PpfModel::FromMesh(nan_mesh), Error);
  PpfModelOptions bad;
  bad.method = "lppf";
  EXPECT_THROW(PpfModel::FromMesh(testing_scene::BoxMesh(Vec3f(0.1f, 0.1f, 0.1f)), bad), Error);
  PpfModelOptions cppf;
  cppf.method = "cppf";
  EXPECT_THROW(PpfModel::FromMesh(testing_scene::BoxMesh(Vec3f(0.1f, 0.1f, 0.1f)), cppf), Error);  // no colours
}

TEST(PpfModel, BareCloudNormalsPointOutwards) {
  // Dense samples of a sphere without normals.
  Rng rng(5);
  PointCloud sphere;
  for (int i = 0; i < 20000; ++i) {
    Vec3f v(rng.Normal(), rng.Normal(), rng.Normal());
    sphere.points.push_back(0.05f * v.normalized());
  }
  const PpfModel m = PpfModel::FromCloud(sphere);
  ASSERT_GT(m.cloud().size(), 100u);
  int outwards = 0;
  for (std::size_t i = 0; i < m.cloud().size(); ++i)
    if (m.cloud().normals[i].dot(m.cloud().points[i].normalized()) > 0.9f) ++outwards;
  EXPECT_GT(outwards, static_cast<int>(0.95 * m.cloud().size()));
}

}  // namespace
}  // namespace pickpose
