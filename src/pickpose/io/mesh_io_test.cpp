#include "pickpose/io/mesh_io.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <set>
#include <tuple>

#include "pickpose/core/error.h"
#include "pickpose/io/image_io.h"
#include "pickpose/io/test_util.h"

namespace pickpose {
namespace {

using testing::Exists;
using testing::TempDir;
using testing::WriteText;

const std::string kData = PICKPOSE_SHARED_DATA;

Mesh SmallMesh() {
  Mesh m;
  m.vertices = {{0, 0, 0}, {0.1f, 0, 0}, {0, 0.2f, 0}, {0, 0, 0.3f}};
  m.normals = {{0, 0, -1}, {1, 0, 0}, {0, 1, 0}, {0.6f, 0, 0.8f}};
  m.colors = {Rgb8(1, 2, 3), Rgb8(250, 0, 7), Rgb8(128, 64, 32), Rgb8(0, 255, 9)};
  m.uvs = {{0, 0}, {1, 0}, {0, 1}, {0.25f, 0.75f}};
  m.faces = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  return m;
}

void ExpectSameMesh(const Mesh& a, const Mesh& b, float tol) {
  ASSERT_EQ(a.vertices.size(), b.vertices.size());
  ASSERT_EQ(a.faces.size(), b.faces.size());
  ASSERT_EQ(a.normals.size(), b.normals.size());
  ASSERT_EQ(a.colors.size(), b.colors.size());
  ASSERT_EQ(a.uvs.size(), b.uvs.size());
  for (std::size_t i = 0; i < a.vertices.size(); ++i) {
    EXPECT_LE((a.vertices[i] - b.vertices[i]).norm(), tol) << i;
    if (!a.normals.empty()) { EXPECT_LE((a.normals[i] - b.normals[i]).norm(), 1e-6f) << i; }
    if (!a.colors.empty()) { EXPECT_EQ(a.colors[i], b.colors[i]) << i; }
    if (!a.uvs.empty()) { EXPECT_LE((a.uvs[i] - b.uvs[i]).norm(), 1e-6f) << i; }
  }
  for (std::size_t f = 0; f < a.faces.size(); ++f) EXPECT_EQ(a.faces[f], b.faces[f]);
}

TEST(Ply, AsciiAndBinaryRoundTrip) {
  TempDir dir;
  const Mesh m = SmallMesh();
  for (bool binary : {false, true}) {
    const std::string path = dir.File(binary ? "b.ply" : "a.ply");
    WritePly(path, m, binary);
    ExpectSameMesh(m, ReadPly(path), 0);
    const FileSummary s = SummarizePly(path);
    EXPECT_EQ(s.format, binary ? "ply binary_little_endian" : "ply ascii");
    EXPECT_EQ(s.num_points, 4);
    EXPECT_EQ(s.num_faces, 4);
  }
}

TEST(Ply, ScaleRoundTripsThroughMillimetres) {
  TempDir dir;
  const Mesh m = SmallMesh();
  WritePly(dir.File("mm.ply"), m, false, 1000.0);
  const Mesh raw = ReadPly(dir.File("mm.ply"));
  EXPECT_NEAR(raw.vertices[3].z(), 300.0f, 1e-4f);  // the file holds millimetres
  ExpectSameMesh(m, ReadPly(dir.File("mm.ply"), 0.001), 1e-7f);
}

TEST(Ply, TextureIsWrittenAndReadBeside) {
  TempDir dir;
  Mesh m = SmallMesh();
  m.texture = ImageU8(4, 2, 3, 0);
  m.texture.At(3, 1, 0) = 200;
  WritePly(dir.File("tex.ply"), m, true);
  EXPECT_TRUE(Exists(dir.File("tex.png")));
  const Mesh r = ReadPly(dir.File("tex.ply"));
  ASSERT_TRUE(r.HasTexture());
  EXPECT_EQ(r.texture.width, 4);
  EXPECT_EQ(r.texture.channels, 3);
  EXPECT_EQ(r.texture.At(3, 1, 0), 200);
  // RGBA (alpha 0: unknown colour, as `model scan` writes it) comes back with its alpha; a grey
  // texture as RGB.
  m.texture = ImageU8(4, 2, 4, 255);
  m.texture.At(1, 0, 3) = 0;
  WritePly(dir.File("rgba.ply"), m, true);
  const Mesh a = ReadPly(dir.File("rgba.ply"));
  ASSERT_EQ(a.texture.channels, 4);
  EXPECT_EQ(a.texture.At(1, 0, 3), 0);
  EXPECT_EQ(a.texture.At(2, 0, 3), 255);
  m.texture = ImageU8(4, 2, 1, 9);
  WritePly(dir.File("grey.ply"), m, true);
  const Mesh g = ReadPly(dir.File("grey.ply"));
  ASSERT_EQ(g.texture.channels, 3);
  EXPECT_EQ(g.texture.At(3, 1, 2), 9);
}

TEST(Ply, BigEndianWithSkippedElementsAndLists) {
  // A big-endian file whose vertices carry double coordinates, an unknown scalar, an unknown
  // list; faces are int-counted quads with an extra list; an unknown element comes between.
  std::string header =
      "ply\nformat binary_big_endian 1.0\ncomment made by hand\n"
      "element vertex 4\nproperty double x\nproperty double y\nproperty double z\n"
      "property short quality\nproperty list uchar float junk\nproperty float nx\nproperty float ny\n"
      "property float nz\n"
      "element camera 2\nproperty list int uchar name\nproperty float view\n"
      "element face 1\nproperty list int uint vertex_indices\nproperty list uchar float texcoord\n"
      "end_header\n";
  std::string data;
  auto put = [&](const void* p, int n) {
    const char* c = static_cast<const char*>(p);
    for (int i = n - 1; i >= 0; --i) data.push_back(c[i]);  // little-endian host -> big endian
  };
  const double xyz[4][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  for (auto& v : xyz) {
    for (double c : v) put(&c, 8);
    const std::int16_t q = -3;
    put(&q, 2);
    const unsigned char len = 2;
    data.push_back(static_cast<char>(len));
    const float j[2] = {7, 8};
    put(&j[0], 4);
    put(&j[1], 4);
    const float n[3] = {0, 0, 2};
    for (float c : n) put(&c, 4);
  }
  for (int cam = 0; cam < 2; ++cam) {
    const std::int32_t len = 3;
    put(&len, 4);
    data += "abc";
    const float view = 1;
    put(&view, 4);
  }
  const std::int32_t four = 4;
  put(&four, 4);
  for (std::uint32_t i = 0; i < 4; ++i) put(&i, 4);
  data.push_back(0);  // empty texcoord list
  TempDir dir;
  WriteText(dir.File("be.ply"), header + data);
  const Mesh m = ReadPly(dir.File("be.ply"));
  ASSERT_EQ(m.vertices.size(), 4u);
  EXPECT_EQ(m.vertices[2], Vec3f(1, 1, 0));
  ASSERT_EQ(m.faces.size(), 2u);  // quad fan-triangulated
  EXPECT_EQ(m.faces[0], Vec3i(0, 1, 2));
  EXPECT_EQ(m.faces[1], Vec3i(0, 2, 3));
  EXPECT_FLOAT_EQ(m.normals[1].z(), 1.0f);  // normalised from (0, 0, 2)
}

TEST(Ply, AsciiSkipsUnknownPropertiesAndReadsFloatColours) {
  TempDir dir;
  WriteText(dir.File("a.ply"),
            "ply\r\nformat ascii 1.0\r\nelement vertex 3\r\nproperty float x\r\nproperty float y\r\n"
            "property float z\r\nproperty list uchar int extra\r\nproperty float red\r\nproperty float green\r\n"
            "property float blue\r\nproperty float s\r\nproperty float t\r\nelement face 1\r\n"
            "property list uchar int vertex_index\r\nend_header\r\n"
            "0 0 0 2 5 6 1 0 0.5 0 0\r\n1 0 0 0 0 1 0 1 1\r\n\r\n0 1 0 1 9 0 0 1 0 1\r\n3 0 1 2\r\n");
  const Mesh m = ReadPly(dir.File("a.ply"));
  ASSERT_EQ(m.vertices.size(), 3u);
  EXPECT_EQ(m.colors[0], Rgb8(255, 0, 128));
  EXPECT_FLOAT_EQ(m.uvs[1].y(), 0.0f);   // file v 1 (up) -> mesh v 0 (down)
  EXPECT_FLOAT_EQ(m.uvs[0].y(), 1.0f);
  ASSERT_EQ(m.faces.size(), 1u);
}

TEST(Ply, BadInputsGiveErrorsNamingTheFile) {
  TempDir dir;
  const std::string head = "ply\nformat ascii 1.0\nelement vertex ";
  const std::string props = "\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
  const std::string p = dir.File("bad.ply");

  WriteText(p, head + "4000000000" + props + "0 0 0\n");
  EXPECT_ERROR_WITH(ReadPly(p), "size check");
  EXPECT_ERROR_WITH(ReadPly(p), p);

  WriteText(p, head + "-3" + props);
  EXPECT_ERROR_WITH(ReadPly(p), "non-negative");
  WriteText(p, head + "99999999999999999999999" + props);
  EXPECT_ERROR_WITH(ReadPly(p), "non-negative");

  WriteText(p, head + "2" + props + "0 0 0\n1 1          \n");
  EXPECT_ERROR_WITH(ReadPly(p), "fewer");
  WriteText(p, head + "2" + props + "0 0 0\n1 1 1 1\n");
  EXPECT_ERROR_WITH(ReadPly(p), "has 4 values");
  WriteText(p, head + "2" + props + "0 0 0\n1 x 1\n");
  EXPECT_ERROR_WITH(ReadPly(p), "not a number");
  WriteText(p, head + "2" + props + "0 0 0\n1 nan 1\n");
  EXPECT_ERROR_WITH(ReadPly(p), "non-finite");

  WriteText(p, "ply\nformat binary_middle_endian 1.0\nend_header\n");
  EXPECT_ERROR_WITH(ReadPly(p), "unknown PLY format");
  WriteText(p, "plx\nformat ascii 1.0\nend_header\n");
  EXPECT_ERROR_WITH(ReadPly(p), "not a PLY");
  WriteText(p, "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n");
  EXPECT_ERROR_WITH(ReadPly(p), "end_header");
  WriteText(p, "ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\nend_header\n");
  EXPECT_ERROR_WITH(ReadPly(p), "unknown property type");
  EXPECT_ERROR_WITH(ReadPly(dir.File("missing.ply")), "missing.ply");

  // Face indices out of range and too-short polygons.
  const std::string tri = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                          "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
                          "0 0 0\n1 0 0\n0 1 0\n";
  WriteText(p, tri + "3 0 1 3\n");
  EXPECT_ERROR_WITH(ReadPly(p), "uses vertex 3");
  WriteText(p, tri + "2 0 1\n");
  EXPECT_ERROR_WITH(ReadPly(p), "at least 3");
  WriteText(p, tri + "3 0 -1 2\n");
  EXPECT_ERROR_WITH(ReadPly(p), "invalid vertex index");

  // Truncated binary files, cut at every length.
  const Mesh m = SmallMesh();
  WritePly(dir.File("full.ply"), m, true);
  const std::string full = testing::ReadText(dir.File("full.ply"));
  for (std::size_t cut = 0; cut < full.size(); cut += 7) {
    WriteText(p, full.substr(0, cut));
    EXPECT_THROW(ReadPly(p), Error) << "cut at " << cut;
  }
  // A binary list whose length runs past the end.
  std::string lying = full;
  const std::size_t face_start = lying.size() - 4 * 13;
  lying[face_start] = static_cast<char>(200);
  WriteText(p, lying);
  EXPECT_ERROR_WITH(ReadPly(p), "truncated");
}

TEST(Ply, ZeroNormalTakesTheFacesNormal) {
  TempDir dir;
  WriteText(dir.File("z.ply"),
            "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
            "property float nx\nproperty float ny\nproperty float nz\nelement face 1\n"
            "property list uchar int vertex_indices\nend_header\n"
            "0 0 0 0 0 0\n1 0 0 0 0 1\n0 1 0 0 0 1\n3 0 1 2\n");
  const Mesh m = ReadPly(dir.File("z.ply"));
  EXPECT_LE((m.normals[0] - Vec3f(0, 0, 1)).norm(), 1e-6f);
  WriteText(dir.File("z2.ply"),
            "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
            "property float nx\nproperty float ny\nproperty float nz\nend_header\n0 0 0 0 0 0\n");
  EXPECT_ERROR_WITH(ReadPly(dir.File("z2.ply")), "zero or non-finite normal");
  WriteText(dir.File("z3.ply"),
            "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
            "property float nx\nproperty float ny\nproperty float nz\nelement face 1\n"
            "property list uchar int vertex_indices\nend_header\n"
            "0 0 0 0 0 1\n1 0 0 1 0 0\n0 1 0 0 0 1\n0.9 0 0 0 0 0\n3 0 1 2\n");
  EXPECT_EQ(ReadPly(dir.File("z3.ply")).normals[3], Vec3f(1, 0, 0));  // isolated: nearest vertex
  // A point cloud whose normals are all zero fails at once (no quadratic search).
  std::string cloud = "ply\nformat binary_little_endian 1.0\nelement vertex 200000\nproperty float x\n"
                      "property float y\nproperty float z\nproperty float nx\nproperty float ny\nproperty float nz\n"
                      "end_header\n";
  std::string body(200000 * 24, '\0');
  for (std::size_t i = 0; i < 200000; ++i) {
    const float x = static_cast<float>(i);
    std::memcpy(&body[i * 24], &x, 4);
  }
  WriteText(dir.File("zeros.ply"), cloud + body);
  EXPECT_ERROR_WITH(ReadPly(dir.File("zeros.ply")), "200000 vertices that no face uses");
  std::memcpy(&body[3 * 4], "\0\0\x80\x3f", 4);  // vertex 0 gets normal (1, 0, 0): still too many
  WriteText(dir.File("zeros.ply"), cloud + body);
  EXPECT_ERROR_WITH(ReadPly(dir.File("zeros.ply")), "(1 valid normals");
}

TEST(Ply, RealLmoModel) {
  const std::string path = kData + "/lmo/models/obj_000001.ply";
  if (!Exists(path)) GTEST_SKIP() << path << " absent";
  const Mesh m = ReadPly(path, 0.001);
  EXPECT_EQ(m.vertices.size(), 5841u);
  EXPECT_EQ(m.faces.size(), 11678u);
  ASSERT_TRUE(m.HasNormals());
  ASSERT_TRUE(m.HasColors());
  for (const Vec3f& n : m.normals) EXPECT_NEAR(n.norm(), 1.0f, 1e-5f);
  EXPECT_EQ(m.colors[0], Rgb8(148, 57, 57));
  // models_info.json: min_x -37.9343 mm, size_x 75.8686 mm.
  const Bounds b = ComputeBounds(m.vertices);
  EXPECT_NEAR(b.min.x(), -0.0379343f, 2e-6f);
  EXPECT_NEAR(b.max.x() - b.min.x(), 0.0758686f, 2e-6f);
  const FileSummary s = SummarizePly(path);
  EXPECT_EQ(s.format, "ply ascii");
  EXPECT_EQ(s.fields.size(), 10u);
}

TEST(Ply, RealBinaryAndTexturedModels) {
  const std::string eval = kData + "/lmo/models_eval/obj_000001.ply";
  const std::string dino = kData + "/opencv/parasaurolophus_6700.ply";
  const std::string box = kData + "/palletizer/small_box/small_box_mesh.ply";
  if (!Exists(eval) || !Exists(dino) || !Exists(box)) GTEST_SKIP() << "shared data absent";
  const Mesh e = ReadPly(eval, 0.001);
  EXPECT_EQ(e.vertices.size(), 2825u);
  EXPECT_EQ(e.faces.size(), 5646u);
  EXPECT_EQ(SummarizePly(eval).format, "ply binary_little_endian");
  const Mesh d = ReadPly(dino);
  EXPECT_EQ(d.vertices.size(), 6700u);
  EXPECT_EQ(d.faces.size(), 9140u);
  for (const Vec3f& n : d.normals) EXPECT_NEAR(n.norm(), 1.0f, 1e-5f);  // file normals are not unit
  const Mesh b = ReadPly(box, 0.001);  // carries one zero normal
  EXPECT_EQ(b.uvs.size(), b.vertices.size());
  for (const Vec3f& n : b.normals) EXPECT_NEAR(n.norm(), 1.0f, 1e-5f);
}

TEST(Obj, ReadsPositionsNormalsUvs) {
  TempDir dir;
  WriteText(dir.File("q.obj"),
            "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 2\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
            "f 1/1/1 2/2/1 3/3/1 4/4/1\n");
  const Mesh m = ReadObj(dir.File("q.obj"), 0.5);
  ASSERT_EQ(m.vertices.size(), 4u);
  ASSERT_EQ(m.faces.size(), 2u);
  EXPECT_EQ(ComputeBounds(m.vertices).max, Vec3f(0.5f, 0.5f, 0));
  EXPECT_FLOAT_EQ(m.normals[0].z(), 1.0f);
  EXPECT_FLOAT_EQ(m.uvs[0].y(), 1.0f);  // vt v=0 (bottom) -> mesh v 1
  EXPECT_EQ(ReadMesh(dir.File("q.obj")).faces.size(), 2u);
  EXPECT_ERROR_WITH(ReadMesh(dir.File("q.stl")), "unknown mesh file extension");
  // A material with a diffuse texture next to the file.
  WritePng(dir.File("wood.png"), ImageU8(2, 2, 3, 77));
  WriteText(dir.File("t.mtl"), "newmtl w\nmap_Kd wood.png\n");
  WriteText(dir.File("t.obj"), "mtllib t.mtl\nusemtl w\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n");
  const Mesh t = ReadObj(dir.File("t.obj"));
  ASSERT_TRUE(t.HasTexture());
  EXPECT_EQ(t.texture.At(1, 1, 2), 77);
  EXPECT_TRUE(t.normals.empty());
  WriteText(dir.File("bad.obj"), "v 0 0 0\nf 1 2 3\n");
  EXPECT_THROW(ReadObj(dir.File("bad.obj")), Error);
  EXPECT_ERROR_WITH(ReadObj(dir.File("none.obj")), "none.obj");
}

TEST(Ply, MissingTextureFileIsAnError) {
  TempDir dir;
  WriteText(dir.File("t.ply"), "ply\nformat ascii 1.0\ncomment TextureFile gone.png\nelement vertex 1\n"
                               "property float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n");
  EXPECT_ERROR_WITH(ReadPly(dir.File("t.ply")), "gone.png");
}

// ------------------------------------------------------------------------------------- PCD

PointCloud SmallCloud(bool organized) {
  PointCloud c;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  c.points = {{0, 0, 1}, {0.5f, -0.25f, 2}, {nan, nan, nan}, {1e-3f, 3, -4}, {7, 8, 9}, {-1, -2, -3}};
  c.normals = {{0, 0, -1}, {0, 1, 0}, {nan, nan, nan}, {1, 0, 0}, {0.6f, 0.8f, 0}, {0, 0, 1}};
  c.colors = {Rgb8(1, 2, 3), Rgb8(255, 254, 253), Rgb8(0, 0, 0), Rgb8(9, 99, 199), Rgb8(7, 7, 7), Rgb8(0, 255, 0)};
  c.width = organized ? 3 : 6;
  c.height = organized ? 2 : 1;
  return c;
}

void ExpectSameCloud(const PointCloud& a, const PointCloud& b) {
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.height, b.height);
  ASSERT_EQ(a.normals.size(), b.normals.size());
  ASSERT_EQ(a.colors.size(), b.colors.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      if (std::isnan(a.points[i][k])) {
        EXPECT_TRUE(std::isnan(b.points[i][k]));
      } else {
        EXPECT_EQ(a.points[i][k], b.points[i][k]) << i;
      }
      if (!a.normals.empty()) {
        if (std::isnan(a.normals[i][k])) {
          EXPECT_TRUE(std::isnan(b.normals[i][k]));
        } else {
          EXPECT_NEAR(a.normals[i][k], b.normals[i][k], 1e-7f) << i;
        }
      }
    }
    if (!a.colors.empty()) { EXPECT_EQ(a.colors[i], b.colors[i]) << i; }
  }
}

TEST(Pcd, RoundTripAllFormats) {
  TempDir dir;
  for (bool organized : {false, true}) {
    const PointCloud c = SmallCloud(organized);
    for (PcdFormat f : {PcdFormat::kAscii, PcdFormat::kBinary, PcdFormat::kBinaryCompressed}) {
      const std::string path = dir.File("c" + std::to_string(static_cast<int>(f)) + ".pcd");
      WritePcd(path, c, f);
      SCOPED_TRACE(path);
      ExpectSameCloud(c, ReadPcd(path));
      EXPECT_EQ(SummarizePcd(path).num_points, 6);
    }
  }
  PointCloud bare;
  bare.points = {{1, 2, 3}};
  WritePcd(dir.File("bare.pcd"), bare, PcdFormat::kBinaryCompressed);
  const PointCloud r = ReadPcd(dir.File("bare.pcd"), 0.001);
  EXPECT_FLOAT_EQ(r.points[0].z(), 0.003f);
  EXPECT_TRUE(r.normals.empty());
  PointCloud empty;
  WritePcd(dir.File("empty.pcd"), empty, PcdFormat::kBinaryCompressed);
  EXPECT_TRUE(ReadPcd(dir.File("empty.pcd")).empty());
}

TEST(Pcd, AsciiWithExtraFieldsAndPackedFloatColour) {
  TempDir dir;
  float rgb_float;
  const std::uint32_t packed = (10u << 16) | (20u << 8) | 30u;
  std::memcpy(&rgb_float, &packed, 4);
  WriteText(dir.File("a.pcd"),
            "# comment\nVERSION .7\nFIELDS x y z rgb fpfh nx ny nz\nSIZE 4 4 4 4 4 4 4 4\nTYPE F F F F F F F F\n"
            "COUNT 1 1 1 1 3 1 1 1\nWIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\nDATA ascii\n"
            "1 2 3 " + std::to_string(packed) + " 0 0 0 0 0 3\nnan nan nan 0 1 2 3 0 0 0\n");
  const PointCloud c = ReadPcd(dir.File("a.pcd"));
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c.colors[0], Rgb8(10, 20, 30));
  EXPECT_FLOAT_EQ(c.normals[0].z(), 1.0f);
  EXPECT_TRUE(std::isnan(c.points[1].x()));
  EXPECT_TRUE(std::isnan(c.normals[1].x()));  // zero normal -> NaN (invalid)
}

TEST(Pcd, BadInputsGiveErrorsNamingTheFile) {
  TempDir dir;
  const std::string p = dir.File("bad.pcd");
  auto header = [](const std::string& points, const std::string& data) {
    return "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH " + points + "\nHEIGHT 1\nPOINTS " +
           points + "\nDATA " + data + "\n";
  };
  for (const char* data : {"ascii", "binary", "binary_compressed"}) {
    WriteText(p, header("4000000000", data) + std::string(64, '\0'));
    EXPECT_ERROR_WITH(ReadPcd(p), "size check");
    EXPECT_ERROR_WITH(ReadPcd(p), p);
  }
  // The compressed block claims more than the header's points.
  std::string block(8, '\0');
  const std::uint32_t sizes[2] = {4, 0xFFFFFFF0u};
  std::memcpy(block.data(), sizes, 8);
  WriteText(p, header("1", "binary_compressed") + block + "abcd");
  EXPECT_ERROR_WITH(ReadPcd(p), "uncompressed size");
  // Corrupt LZF stream.
  const std::uint32_t honest[2] = {4, 12};
  std::memcpy(block.data(), honest, 8);
  WriteText(p, header("1", "binary_compressed") + block + "\xff\xff\xff\xff");
  EXPECT_ERROR_WITH(ReadPcd(p), "LZF");

  WriteText(p, header("2", "binary") + std::string(20, '\0'));
  EXPECT_ERROR_WITH(ReadPcd(p), "size check");
  WriteText(p, header("2", "ascii") + "1 2 3\n4 5          \n");
  EXPECT_ERROR_WITH(ReadPcd(p), "has 2 values");
  WriteText(p, header("2", "ascii") + "1 2 3\n");
  EXPECT_ERROR_WITH(ReadPcd(p), "size check");
  WriteText(p, header("3", "ascii") + "1 2 3\n1 2 3            \n");
  EXPECT_ERROR_WITH(ReadPcd(p), "truncated");
  WriteText(p, header("1", "ascii") + "1 two 3\n");
  EXPECT_ERROR_WITH(ReadPcd(p), "not a number");
  WriteText(p, header("1", "lzma") + "1 2 3\n");
  EXPECT_ERROR_WITH(ReadPcd(p), "unknown PCD data format");
  WriteText(p, "VERSION 0.7\nFIELDS x y z\nSIZE 4 4\nTYPE F F F\nWIDTH 1\nHEIGHT 1\nDATA ascii\n1 2 3\n");
  EXPECT_ERROR_WITH(ReadPcd(p), "SIZE");
  WriteText(p, "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nHEIGHT 2\nPOINTS 3\nDATA ascii\n");
  EXPECT_ERROR_WITH(ReadPcd(p), "does not equal POINTS");
  WriteText(p, "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH -1\nHEIGHT 1\nDATA ascii\n");
  EXPECT_ERROR_WITH(ReadPcd(p), "non-negative");
  WriteText(p, "VERSION 0.7\nFIELDS a b\nSIZE 4 4\nTYPE F F\nWIDTH 1\nHEIGHT 1\nDATA ascii\n1 2\n");
  EXPECT_ERROR_WITH(ReadPcd(p), "no x, y, z");
  WriteText(p, "hello\n");
  EXPECT_ERROR_WITH(ReadPcd(p), "unknown PCD keyword");

  // Truncations of a real compressed file at every length.
  WritePcd(dir.File("full.pcd"), SmallCloud(true), PcdFormat::kBinaryCompressed);
  const std::string full = testing::ReadText(dir.File("full.pcd"));
  for (std::size_t cut = 0; cut + 1 < full.size(); cut += 5) {
    WriteText(p, full.substr(0, cut));
    EXPECT_THROW(ReadPcd(p), Error) << "cut at " << cut;
  }
}

TEST(Pcd, RealPclSceneContainsTheMilkCarton) {
  const std::string scene_path = kData + "/pcl/milk_cartoon_all_small_clorox.pcd";
  const std::string milk_path = kData + "/pcl/milk.pcd";
  const std::string color_path = kData + "/pcl/milk_color.pcd";
  if (!Exists(scene_path) || !Exists(milk_path) || !Exists(color_path)) GTEST_SKIP() << "pcl data absent";
  const PointCloud scene = ReadPcd(scene_path);
  EXPECT_EQ(scene.width, 640);
  EXPECT_EQ(scene.height, 480);
  EXPECT_TRUE(scene.Organized());
  EXPECT_TRUE(scene.HasColors());
  std::size_t nan = 0;
  std::set<std::tuple<float, float, float>> in_scene;
  for (const Vec3f& p : scene.points) {
    if (!p.allFinite()) ++nan;
    else in_scene.emplace(p.x(), p.y(), p.z());
  }
  EXPECT_GT(nan, 0u);
  const PointCloud milk = ReadPcd(milk_path);
  ASSERT_EQ(milk.size(), 13704u);
  std::size_t found = 0;
  for (const Vec3f& p : milk.points) found += in_scene.count({p.x(), p.y(), p.z()});
  EXPECT_EQ(found, milk.size());  // exact subset: the decoder is bit exact
  const PointCloud milk_color = ReadPcd(color_path);
  ASSERT_TRUE(milk_color.HasColors());
  std::size_t coloured = 0;
  for (const Rgb8& c : milk_color.colors) coloured += (c.cast<int>().sum() > 0);
  EXPECT_GT(coloured, milk_color.size() / 2);
  const FileSummary s = SummarizePcd(scene_path);
  EXPECT_EQ(s.format, "pcd binary_compressed");
  EXPECT_EQ(s.width, 640);
}

}  // namespace
}  // namespace pickpose
