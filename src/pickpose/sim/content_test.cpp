#include "pickpose/sim/content.h"

#include <gtest/gtest.h>

#include "pickpose/core/error.h"
#include "pickpose/sim/physics.h"

namespace pickpose {
namespace {

TEST(Content, BoxMeshHasPerFaceVerticesAndOutwardCcwFaces) {
  const Vec3d size(0.6, 0.1, 0.02);
  const PlankAtlas atlas = MakePlankAtlas(size, 1000);
  const Mesh m = MakeBoxMesh(size, atlas);
  ASSERT_EQ(m.vertices.size(), 24u);
  ASSERT_EQ(m.faces.size(), 12u);
  ASSERT_EQ(m.uvs.size(), 24u);
  ASSERT_TRUE(m.HasNormals());
  for (const auto& f : m.faces) {
    const Vec3f a = m.vertices[f[0]], b = m.vertices[f[1]], c = m.vertices[f[2]];
    const Vec3f n = (b - a).cross(c - a);
    const Vec3f centre = (a + b + c) / 3;
    EXPECT_GT(n.dot(centre), 0) << "face must be counter-clockwise seen from outside";
    EXPECT_GT(n.normalized().dot(m.normals[f[0]]), 0.999f);
  }
  for (const auto& v : m.vertices) {
    EXPECT_NEAR(std::abs(v.x()), 0.3, 1e-6);
    EXPECT_NEAR(std::abs(v.y()), 0.05, 1e-6);
    EXPECT_NEAR(std::abs(v.z()), 0.01, 1e-6);
  }
  for (const auto& uv : m.uvs) {
    EXPECT_GE(uv.x(), 0);
    EXPECT_LE(uv.x(), 1);
    EXPECT_GE(uv.y(), 0);
    EXPECT_LE(uv.y(), 1);
  }
  // Atlas at 1 px/mm: top face 600 x 100 pixels.
  EXPECT_EQ(atlas.rect[0][2], 600);
  EXPECT_EQ(atlas.rect[0][3], 100);
}

TEST(Content, ProceduralPlanksAreDeterministicAndVaried) {
  PlankOptions po;
  WoodOptions wo;
  Rng a(1), b(1), c(2);
  const Plank pa = MakeProceduralPlank(po, wo, a), pb = MakeProceduralPlank(po, wo, b);
  const Plank pc = MakeProceduralPlank(po, wo, c);
  EXPECT_EQ(pa.mesh.texture.data, pb.mesh.texture.data);
  EXPECT_EQ(pa.size, pb.size);
  EXPECT_NE(pa.mesh.texture.data, pc.mesh.texture.data);
  EXPECT_TRUE(pa.mesh.HasTexture());
  for (int i = 0; i < 3; ++i) {
    const double nominal = i == 0 ? po.length : i == 1 ? po.width : po.thickness;
    EXPECT_LE(std::abs(pa.size[i] - nominal), po.size_jitter + 1e-12);
  }
  // The texture is wood-coloured (red > green > blue on average) and not flat.
  double mean[3] = {0, 0, 0}, var = 0;
  const auto& t = pa.mesh.texture;
  const std::size_t n = t.data.size() / 3;
  for (std::size_t i = 0; i < n; ++i)
    for (int ch = 0; ch < 3; ++ch) mean[ch] += t.data[i * 3 + ch];
  for (double& m : mean) m /= n;
  for (std::size_t i = 0; i < n; ++i) var += std::pow(t.data[i * 3] - mean[0], 2);
  EXPECT_GT(mean[0], mean[1]);
  EXPECT_GT(mean[1], mean[2]);
  EXPECT_GT(std::sqrt(var / n), 5.0);
}

TEST(Content, GrainRunsAlongTheLongAxis) {
  // Along x (u) neighbouring texels differ less than along y (v) on the top face.
  PlankOptions po;
  WoodOptions wo;
  wo.knots_per_metre = 0;
  Rng rng(4);
  const Vec3d size(0.6, 0.1, 0.02);
  const PlankAtlas atlas = MakePlankAtlas(size, 1000);
  const ImageU8 tex = ProceduralWoodTexture(size, atlas, wo, rng);
  double du = 0, dv = 0;
  const auto& r = atlas.rect[0];
  for (int y = r[1] + 1; y < r[1] + r[3] - 1; ++y)
    for (int x = r[0] + 1; x < r[0] + r[2] - 1; ++x) {
      du += std::abs(tex.At(x + 1, y) - tex.At(x, y));
      dv += std::abs(tex.At(x, y + 1) - tex.At(x, y));
    }
  EXPECT_LT(du, 0.8 * dv);
}

// The cell's boxes as the arm's link checks take them; a turned box is refused.
TEST(Content, AxisAlignedBoxesFlattenCentresAndSizes) {
  const std::vector<StaticBox> bin = MakeBin(BinOptions{}, Vec3d(0.5, 0, -0.4));
  const std::vector<double> flat = AxisAlignedBoxes(bin);
  ASSERT_EQ(flat.size(), 6 * bin.size());
  for (std::size_t i = 0; i < bin.size(); ++i)
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(flat[6 * i + k], bin[i].world_from_box.translation()[k]);
      EXPECT_EQ(flat[6 * i + 3 + k], bin[i].size[k]);
    }
  std::vector<StaticBox> turned = bin;
  turned[1].world_from_box.linear() = Eigen::AngleAxisd(0.3, Vec3d::UnitZ()).toRotationMatrix();
  EXPECT_THROW(AxisAlignedBoxes(turned), Error);
}

TEST(Content, BadOptionsThrow) {
  WoodOptions wo;
  wo.palette = "oak";
  Rng rng(1);
  EXPECT_THROW(MakeProceduralPlank(PlankOptions{}, wo, rng), Error);
  PlankOptions po;
  po.thickness = -1;
  EXPECT_THROW(MakeProceduralPlank(po, WoodOptions{}, rng), Error);
  EXPECT_FALSE(po.Check().empty());
}

TEST(Content, BoxSymmetriesMapTheBoxOntoItself) {
  const Vec3d size(0.6, 0.1, 0.02);
  const Mesh m = MakeColoredBox(size, Rgb8(1, 2, 3));
  for (const Pose& s : BoxSymmetries()) {
    for (const auto& v : m.vertices) {
      const Vec3d w = s * v.cast<double>();
      EXPECT_NEAR(std::abs(w.x()), 0.3, 1e-6);
      EXPECT_NEAR(std::abs(w.y()), 0.05, 1e-6);
      EXPECT_NEAR(std::abs(w.z()), 0.01, 1e-6);
    }
  }
}

// A centred box has all three; the same box off its origin, or with an edge raised, has none; one
// end longer keeps only the turn about the long axis.
TEST(Content, BoxSymmetriesOfAMeshAreThoseThatMapItsVerticesOntoThemselves) {
  const Mesh box = MakeColoredBox(Vec3d(0.6, 0.1, 0.02), Rgb8(1, 2, 3));
  EXPECT_EQ(BoxSymmetriesOf(box).size(), 3u);
  Mesh off = box;
  for (auto& v : off.vertices) v += Vec3f(0.01f, 0.01f, 0.01f);  // off its origin along every axis
  EXPECT_TRUE(BoxSymmetriesOf(off).empty());
  Mesh raised = box;  // the edge at +x, +z raised 5 mm
  for (auto& v : raised.vertices)
    if (v.x() > 0 && v.z() > 0) v.z() += 0.005f;
  // Rz(pi) maps (+x, +z) to (-x, +z) (not raised) and Rx(pi) maps it to (+x, -z); Ry(pi) maps
  // it to (-x, -z): none keeps the raised corner edge.
  EXPECT_TRUE(BoxSymmetriesOf(raised).empty());
  Mesh long_end = box;  // the +x end 5 mm longer: only the turn about x keeps it
  for (auto& v : long_end.vertices)
    if (v.x() > 0) v.x() += 0.005f;
  const std::vector<Pose> kept = BoxSymmetriesOf(long_end);
  ASSERT_EQ(kept.size(), 1u);
  EXPECT_TRUE(kept[0].isApprox(BoxSymmetries()[0]));
  EXPECT_TRUE(BoxSymmetriesOf(Mesh{}).empty());
}

TEST(Content, BinPartsDoNotOverlap) {
  const auto bin = MakeBin(BinOptions{}, Vec3d(0.5, 0, 0));
  for (std::size_t i = 0; i < bin.size(); ++i)
    for (std::size_t j = i + 1; j < bin.size(); ++j)
      EXPECT_LT(BoxPenetration(bin[i].size, bin[i].world_from_box, bin[j].size, bin[j].world_from_box), 1e-9)
          << i << " " << j;
}

TEST(Content, PhotoCardShowsThePhotoOnTop) {
  ImageU8 photo(8, 6, 3, 10);
  const Mesh card = MakePhotoCard(photo, 0.1, 0.075, 0.0005);
  ASSERT_TRUE(card.HasTexture());
  EXPECT_EQ(card.texture.width, 12);
  // The top face's uvs span the photo part of the texture.
  EXPECT_FLOAT_EQ(card.uvs[0].x(), 0.0f);
  EXPECT_FLOAT_EQ(card.uvs[1].x(), 8.0f / 12.0f);
  // Image row 0 (v = 0) at +y: seen from above (camera x along +x, y along -y) it is not mirrored.
  EXPECT_GT(card.vertices[3].y(), card.vertices[0].y());
  EXPECT_FLOAT_EQ(card.uvs[0].y(), 1.0f);
  EXPECT_FLOAT_EQ(card.uvs[3].y(), 0.0f);
}

}  // namespace
}  // namespace pickpose
