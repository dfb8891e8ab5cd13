#include "pickpose/ppf/model.h"

#include <gtest/gtest.h>

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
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

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

std::string LoadError(const std::string& path) {
  try {
    PpfModel::Load(path);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

// A database damaged on disk (a half-copied cache, a flipped bit) is refused with a message that
// names the file, never loaded as a different table: the checksum covers every byte.
TEST(PpfModel, TruncatedOrBitFlippedDatabaseIsRefused) {
  PpfModelOptions o;
  o.tau_d = 0.1;
  const PpfModel m = PpfModel::FromMesh(testing_scene::BoxMesh(Vec3f(0.08f, 0.05f, 0.03f)), o);
  const std::string path = TempPath("fault.ppf"), bad = TempPath("fault_bad.ppf");
  m.Save(path);
  const std::string bytes = ReadBytes(path);
  ASSERT_GT(bytes.size(), 1000u);
  EXPECT_EQ(LoadError(path), "");
  const auto write = [&](const std::string& content) { std::ofstream(bad, std::ios::binary) << content; };
  for (std::size_t cut : {std::size_t{0}, std::size_t{4}, std::size_t{11}, std::size_t{40}, bytes.size() / 3,
                          bytes.size() / 2, bytes.size() - 9, bytes.size() - 1}) {
    write(bytes.substr(0, cut));
    const std::string e = LoadError(bad);
    EXPECT_NE(e.find(bad), std::string::npos) << cut << ": " << e;
    EXPECT_TRUE(e.find("truncated") != std::string::npos || e.find("bad magic") != std::string::npos) << cut << ": " << e;
  }
  // One bit in every region: options, points, normals, the table and the checksum itself.
  int checksum_refusals = 0;
  for (std::size_t at = 13; at < bytes.size(); at += bytes.size() / 97) {
    for (std::size_t pos : {at, bytes.size() - 1 - at % 8}) {
      std::string flipped = bytes;
      flipped[pos] = static_cast<char>(flipped[pos] ^ 0x10);
      write(flipped);
      const std::string e = LoadError(bad);
      EXPECT_NE(e, "") << "bit flip at byte " << pos << " of " << bytes.size() << " was loaded";
      EXPECT_NE(e.find(bad), std::string::npos) << e;
      checksum_refusals += e.find("checksum mismatch") != std::string::npos;
    }
  }
  EXPECT_GT(checksum_refusals, 100);  // most flips reach the checksum; the rest fail a size check before it
  // Appended bytes, and a version 1 file (no checksum) from an older build.
  write(bytes + "x");
  EXPECT_NE(LoadError(bad).find("unexpected bytes"), std::string::npos) << LoadError(bad);
  std::string v1 = bytes;
  v1[8] = 1;
  write(v1);
  EXPECT_NE(LoadError(bad).find("version 1, this build reads version 2"), std::string::npos) << LoadError(bad);
  std::remove(path.c_str());
  std::remove(bad.c_str());
}

// Save goes through a temporary file and a rename: a failed save leaves neither a partial
// database nor the temporary behind, and a good save leaves only the database.
TEST(PpfModel, SaveIsAtomicAndFailsClearly) {
  const PpfModel m = PpfModel::FromMesh(testing_scene::BoxMesh(Vec3f(0.08f, 0.05f, 0.03f)));
  const std::filesystem::path dir = TempPath("save_dir");
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  m.Save((dir / "m.ppf").string());
  EXPECT_EQ(LoadError((dir / "m.ppf").string()), "");
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) files += e.is_regular_file();
  EXPECT_EQ(files, 1);
  // A parent that is a regular file cannot hold a folder, even for root (CI runs as root).
  const std::string under_file = (dir / "m.ppf" / "x.ppf").string();
  try {
    m.Save(under_file);
    FAIL() << "saved under a regular file";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("cannot open for writing"), std::string::npos) << e.what();
  }
  // A full disk, simulated by a file size limit (works as root, unlike a read-only folder): in a
  // child process, SIGXFSZ ignored so that writes fail with EFBIG as they would with ENOSPC.
  const std::string full = (dir / "full.ppf").string();
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    std::signal(SIGXFSZ, SIG_IGN);
    const rlimit limit{1000, 1000};
    setrlimit(RLIMIT_FSIZE, &limit);
    try {
      m.Save(full);
    } catch (const Error& e) {
      _exit(std::string(e.what()).find("write error") != std::string::npos ? 0 : 2);
    }
    _exit(1);
  }
  int status = 0;
  waitpid(child, &status, 0);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "status " << status;
  files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) files += e.is_regular_file();
  EXPECT_EQ(files, 1) << "the failed save left a file behind";
  EXPECT_FALSE(std::filesystem::exists(full));
  std::filesystem::remove_all(dir);
}

// Found by fuzz_ppf_model: colour bin counts read from a database (or a config file) whose product
// overflows int made Check() itself undefined behaviour (UBSan: signed integer overflow).
TEST(PpfModel, HugeColourBinCountsAreRefusedWithoutOverflow) {
  PpfModelOptions o;
  o.hue_bins = 1795162115;
  EXPECT_NE(o.Check().find("product <= 4096"), std::string::npos) << o.Check();
  o.hue_bins = 8;
  o.saturation_bins = 1 << 20;
  o.value_bins = 1 << 20;
  EXPECT_NE(o.Check(), "");
  o.saturation_bins = o.value_bins = 3;
  EXPECT_EQ(o.Check(), "");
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
