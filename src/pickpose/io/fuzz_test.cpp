// Corrupted files (random bytes changed, deterministic seeds) must either read or throw
// pickpose::Error: never crash, hang or throw anything else.
#include <gtest/gtest.h>

#include "pickpose/core/error.h"
#include "pickpose/core/random.h"
#include "pickpose/io/bop.h"
#include "pickpose/io/image_io.h"
#include "pickpose/io/mesh_io.h"
#include "pickpose/io/test_util.h"

namespace pickpose {
namespace {

using testing::ReadText;
using testing::TempDir;
using testing::WriteText;

Mesh Tetra() {
  Mesh m;
  m.vertices = {{0, 0, 0}, {0.1f, 0, 0}, {0, 0.2f, 0}, {0, 0, 0.3f}};
  m.normals = {{0, 0, -1}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  m.colors = {Rgb8(1, 2, 3), Rgb8(4, 5, 6), Rgb8(7, 8, 9), Rgb8(10, 11, 12)};
  m.uvs = {{0, 0}, {1, 0}, {0, 1}, {1, 1}};
  m.faces = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  return m;
}

// Flips 1-4 random bytes (or truncates) `rounds` times and calls read on each variant.
template <class Read>
void Corrupt(const std::string& original, const std::string& path, std::uint64_t seed, int rounds, Read read) {
  Rng rng(seed);
  int ok = 0, failed = 0;
  for (int r = 0; r < rounds; ++r) {
    std::string bytes = original;
    if (rng.Below(8) == 0) {
      bytes.resize(rng.Below(static_cast<std::uint32_t>(bytes.size())));
    } else {
      const int flips = 1 + static_cast<int>(rng.Below(4));
      for (int f = 0; f < flips; ++f) {
        const std::uint32_t at = rng.Below(static_cast<std::uint32_t>(bytes.size()));
        const std::uint32_t kind = rng.Below(3);
        bytes[at] = kind == 0 ? static_cast<char>(rng.Below(256)) : kind == 1 ? '9' : static_cast<char>(bytes[at] ^ 0x80);
      }
    }
    WriteText(path, bytes);
    try {
      read(path);
      ++ok;
    } catch (const Error&) {
      ++failed;
    }
  }
  EXPECT_EQ(ok + failed, rounds);
  EXPECT_GT(failed, 0);  // the corruption did reach the parser
}

TEST(Fuzz, PlyAsciiAndBinary) {
  TempDir dir;
  for (bool binary : {false, true}) {
    WritePly(dir.File("m.ply"), Tetra(), binary);
    Corrupt(ReadText(dir.File("m.ply")), dir.File("c.ply"), binary ? 2 : 1, 300,
            [](const std::string& p) { ReadPly(p); });
  }
}

TEST(Fuzz, PcdAllFormats) {
  TempDir dir;
  PointCloud c;
  for (int i = 0; i < 12; ++i) {
    c.points.emplace_back(i * 0.1f, -i * 0.2f, 1.0f + i);
    c.normals.emplace_back(0, 0, 1);
    c.colors.emplace_back(i, 2 * i, 3 * i);
  }
  c.width = 4;
  c.height = 3;
  for (PcdFormat f : {PcdFormat::kAscii, PcdFormat::kBinary, PcdFormat::kBinaryCompressed}) {
    WritePcd(dir.File("c.pcd"), c, f);
    Corrupt(ReadText(dir.File("c.pcd")), dir.File("x.pcd"), 10 + static_cast<int>(f), 300,
            [](const std::string& p) { ReadPcd(p); });
  }
}

TEST(Fuzz, PngAndJpeg) {
  TempDir dir;
  ImageU8 im(24, 16, 3);
  for (std::size_t i = 0; i < im.data.size(); ++i) im.data[i] = static_cast<std::uint8_t>(i * 13);
  WritePng(dir.File("a.png"), im);
  Corrupt(ReadText(dir.File("a.png")), dir.File("x.png"), 20, 200, [](const std::string& p) { ReadImageU8(p); });
  WritePng(dir.File("d.png"), ImageU16(24, 16, 1, 1234));
  Corrupt(ReadText(dir.File("d.png")), dir.File("x.png"), 21, 200, [](const std::string& p) { ReadImageU16(p); });
  WriteJpeg(dir.File("a.jpg"), im);
  Corrupt(ReadText(dir.File("a.jpg")), dir.File("x.jpg"), 22, 200, [](const std::string& p) { ReadImageU8(p); });
}

TEST(Fuzz, ResultsCsv) {
  TempDir dir;
  PoseEstimate e;
  e.scene_id = 1;
  e.camera_from_object.translation() = Vec3d(0.1, 0.2, 0.9);
  WriteResultsCsv(dir.File("r.csv"), {e, e, e});
  Corrupt(ReadText(dir.File("r.csv")), dir.File("x.csv"), 30, 300, [](const std::string& p) { ReadResultsCsv(p); });
}

}  // namespace
}  // namespace pickpose
