// Tests of the EGL renderer against analytic oracles (ray-plane depth, box and sphere surfaces,
// pixel-centre convention). If EGL cannot initialise, every test FAILS with the reason: a
// renderer that silently does nothing must not pass.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "pickpose/core/error.h"
#include "pickpose/core/transform.h"
#include "pickpose/render/renderer.h"
#include "pickpose/render/sensor.h"
#include "pickpose/core/test_support.h"

namespace pickpose {
namespace {

// A quad in the object's z = 0 plane, [-hx, hx] x [-hy, hy], normal +z, uvs (0,0) at (-hx, -hy).
Mesh MakeQuad(float hx, float hy) {
  Mesh m;
  m.vertices = {{-hx, -hy, 0}, {hx, -hy, 0}, {hx, hy, 0}, {-hx, hy, 0}};
  m.normals.assign(4, Vec3f(0, 0, 1));
  m.uvs = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  m.faces = {{0, 1, 2}, {0, 2, 3}};
  return m;
}

Intrinsics OffCentre() { return Intrinsics{640, 480, 550.0, 545.0, 300.7, 260.2}; }

class RendererTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    try {
      renderer_ = CreateRenderer().release();
    } catch (const Error& e) {
      failure_ = e.what();
    }
  }
  static void TearDownTestSuite() {
    delete renderer_;
    renderer_ = nullptr;
  }
  void SetUp() override {
    ASSERT_NE(renderer_, nullptr) << "EGL renderer could not be created: " << failure_;
  }
  static Renderer* renderer_;
  static std::string failure_;
};
Renderer* RendererTest::renderer_ = nullptr;
std::string RendererTest::failure_;

TEST_F(RendererTest, DescriptionNamesThePlatform) {
  const std::string d = renderer_->Description();
  EXPECT_NE(d.find("EGL"), std::string::npos) << d;
  std::cout << "renderer: " << d << "\n";
}

// The exactness oracle: linear depth of a tilted plane equals the ray-plane intersection depth.
TEST_F(RendererTest, TiltedPlaneDepthEqualsRayPlaneIntersection) {
  const Intrinsics k = OffCentre();
  const int mesh = renderer_->AddMesh(MakeQuad(6.0f, 6.0f));
  RenderInstance plane;
  plane.mesh = mesh;
  plane.instance_id = 3;
  plane.world_from_object = MakePose(AxisAngle(Vec3d(1, 0, 0), 0.45) * AxisAngle(Vec3d(0, 1, 0), -0.3),
                                     Vec3d(0.05, -0.02, 1.3));
  const RenderOutput out = renderer_->Render({plane}, Pose::Identity(), k);
  ASSERT_EQ(out.depth.width, k.width);
  ASSERT_EQ(out.depth.height, k.height);
  const Vec3d n = plane.world_from_object.linear().col(2);
  const Vec3d p0 = plane.world_from_object.translation();
  const auto analytic = [&](int u, int v) {
    const Vec3d ray((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);  // z = 1: t is the depth
    return n.dot(p0) / n.dot(ray);
  };
  double worst = 0.0;
  int covered = 0;
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      const float z = out.depth.At(u, v);
      if (z <= 0.0f) continue;
      ++covered;
      worst = std::max(worst, std::abs(z - analytic(u, v)));
      EXPECT_EQ(out.instance.At(u, v), 3);
    }
  }
  EXPECT_EQ(covered, k.width * k.height) << "the plane should cover the whole image";
  EXPECT_LT(worst, 0.5e-3) << "worst depth error " << worst * 1e3 << " mm";
  std::cout << "tilted plane: worst depth error " << worst * 1e3 << " mm over " << covered << " pixels\n";
  for (const auto& c : {std::pair<int, int>{0, 0}, {k.width - 1, 0}, {0, k.height - 1}, {k.width - 1, k.height - 1}}) {
    const double expected = analytic(c.first, c.second);
    EXPECT_GT(expected, 0.5);
    EXPECT_NEAR(out.depth.At(c.first, c.second), expected, 0.5e-3) << "corner " << c.first << "," << c.second;
  }
  // The plane is tilted strongly enough that the corners differ by centimetres.
  EXPECT_GT(std::abs(analytic(0, 0) - analytic(k.width - 1, k.height - 1)), 0.1);
}

// Distance from p (object frame) to the surface of the box with half extents h.
double BoxSurfaceDistance(const Vec3d& p, const Vec3d& h) {
  const Vec3d q = p.cwiseAbs() - h;
  const double outside = q.cwiseMax(0.0).norm();
  const double inside = std::min(q.maxCoeff(), 0.0);
  return std::abs(outside + inside);
}

TEST_F(RendererTest, BoxPixelsBackprojectOntoTheBoxSurface) {
  const Intrinsics k = OffCentre();
  const Vec3d h(0.08, 0.05, 0.03);
  RenderInstance box;
  box.mesh = renderer_->AddMesh(test_support::BoxMesh(h.cast<float>()));
  box.instance_id = 11;
  box.world_from_object = MakePose(AxisAngle(Vec3d(1, 2, 3).normalized(), 0.9), Vec3d(0.1, 0.05, 0.4));
  const Pose camera_from_world = MakePose(AxisAngle(Vec3d(0, 1, 0), 0.1), Vec3d(-0.05, 0.0, 0.3));
  const RenderOutput out = renderer_->Render({box}, camera_from_world, k);
  const Pose object_from_camera = (camera_from_world * box.world_from_object).inverse();
  int total = 0, good = 0;
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      if (out.instance.At(u, v) != 11) {
        EXPECT_EQ(out.depth.At(u, v), 0.0f);
        continue;
      }
      ++total;
      const Vec3d p = object_from_camera * k.Backproject(u, v, out.depth.At(u, v));
      if (BoxSurfaceDistance(p, h) < 1e-3) ++good;
    }
  }
  EXPECT_GT(total, 5000);
  EXPECT_GE(good, 0.99 * total) << good << " of " << total << " pixels within 1 mm";
  std::cout << "box: " << good << " of " << total << " pixels within 1 mm of the surface\n";
}

// Two tessellations: 18k vertices (16-bit index buffer) and 68k vertices (32-bit indices); the
// sphere has no normals, which exercises the flat-normal path.
TEST_F(RendererTest, SpherePixelsBackprojectOntoTheSphere) {
  const Intrinsics k = OffCentre();
  const double r = 0.1;
  for (const auto& [stacks, slices] : {std::pair<int, int>{96, 192}, std::pair<int, int>{260, 260}}) {
    const Mesh mesh = test_support::SphereMesh(static_cast<float>(r), stacks, slices);
    RenderInstance sphere;
    sphere.mesh = renderer_->AddMesh(mesh);
    sphere.instance_id = 5;
    sphere.world_from_object = MakePose(AxisAngle(Vec3d(0, 0, 1), 0.3), Vec3d(0.03, -0.04, 0.7));
    const RenderOutput out = renderer_->Render({sphere}, Pose::Identity(), k);
    const Vec3d centre = sphere.world_from_object.translation();
    int total = 0, good = 0;
    double worst = 0.0;
    for (int v = 0; v < k.height; ++v) {
      for (int u = 0; u < k.width; ++u) {
        if (out.instance.At(u, v) != 5) continue;
        ++total;
        const double d = std::abs((k.Backproject(u, v, out.depth.At(u, v)) - centre).norm() - r);
        worst = std::max(worst, d);
        if (d < 1e-3) ++good;
      }
    }
    // Disc area of a sphere of radius 0.1 m at 0.7 m: about pi (0.1 * 548 / 0.7)^2 = 19000 pixels.
    EXPECT_GT(total, 17000) << mesh.vertices.size() << " vertices";
    EXPECT_LT(total, 21000) << mesh.vertices.size() << " vertices";
    EXPECT_GE(good, 0.99 * total) << good << " of " << total << " pixels within 1 mm (" << mesh.vertices.size()
                                  << " vertices)";
    std::cout << mesh.vertices.size() << " vertices: " << good << " of " << total
              << " pixels within 1 mm of the sphere, worst " << worst * 1e3 << " mm\n";
  }
}

// Pixel-centre convention: a tiny square (0.6 px wide) centred on the ray through pixel centre
// (u0, v0) lights exactly that pixel; one centred half a pixel off lights none.
TEST_F(RendererTest, PixelCentresAreAtIntegerCoordinates) {
  const Intrinsics k = OffCentre();
  const double z = 1.0;
  const int quad = renderer_->AddMesh(MakeQuad(static_cast<float>(0.3 / k.fx), static_cast<float>(0.3 / k.fy)));
  for (const auto& px : {std::pair<int, int>{123, 77}, {0, 0}, {639, 479}, {301, 260}}) {
    RenderInstance r;
    r.mesh = quad;
    r.instance_id = 9;
    r.world_from_object = MakePose(Mat3d::Identity(), k.Backproject(px.first, px.second, z));
    const RenderOutput out = renderer_->Render({r}, Pose::Identity(), k);
    int lit = 0;
    for (int v = 0; v < k.height; ++v) {
      for (int u = 0; u < k.width; ++u) {
        if (out.instance.At(u, v) == 0) continue;
        ++lit;
        EXPECT_EQ(u, px.first);
        EXPECT_EQ(v, px.second);
        EXPECT_NEAR(out.depth.At(u, v), z, 1e-6);
      }
    }
    EXPECT_EQ(lit, 1) << "pixel " << px.first << "," << px.second;
    // The projection of the point agrees with OpenCV's formula.
    const Vec2d uv = k.Project(r.world_from_object.translation());
    EXPECT_NEAR(uv.x(), px.first, 1e-9);
    EXPECT_NEAR(uv.y(), px.second, 1e-9);
  }
  // Between pixel centres (x + 0.5, y + 0.5) no centre is covered: nothing is drawn.
  RenderInstance r;
  r.mesh = quad;
  r.instance_id = 9;
  r.world_from_object = MakePose(Mat3d::Identity(), k.Backproject(200.5, 150.5, z));
  const RenderOutput out = renderer_->Render({r}, Pose::Identity(), k);
  int lit = 0;
  for (auto id : out.instance.data) lit += id != 0;
  EXPECT_EQ(lit, 0) << "a square between pixel centres must light no pixel";
}

TEST_F(RendererTest, UniformColourTintAndBackground) {
  const Intrinsics k{320, 240, 300.0, 300.0, 159.5, 119.5};
  Mesh box = test_support::BoxMesh(Vec3f(0.05f, 0.05f, 0.05f));
  box.colors.assign(box.vertices.size(), Rgb8(200, 100, 50));
  RenderInstance r;
  r.mesh = renderer_->AddMesh(box);
  r.instance_id = 1;
  r.world_from_object = MakePose(AxisAngle(Vec3d(1, 1, 0).normalized(), 0.5), Vec3d(0, 0, 0.5));
  Light flat;
  flat.ambient = 1.0;
  flat.diffuse = 0.0;
  flat.specular = 0.0;
  RenderOutput out = renderer_->Render({r}, Pose::Identity(), k, flat);
  ASSERT_EQ(out.color.channels, 3);
  int object_pixels = 0;
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      const bool on = out.instance.At(u, v) == 1;
      object_pixels += on;
      EXPECT_EQ(on, out.depth.At(u, v) > 0.0f);
      const Rgb8 expected = on ? Rgb8(200, 100, 50) : Rgb8(0, 0, 0);
      for (int c = 0; c < 3; ++c) ASSERT_NEAR(out.color.At(u, v, c), expected[c], 1) << u << "," << v;
    }
  }
  EXPECT_GT(object_pixels, 1000);
  r.tint = Vec3f(0.5f, 1.0f, 0.0f);
  out = renderer_->Render({r}, Pose::Identity(), k, flat);
  const int u = 160, v = 120;
  ASSERT_EQ(out.instance.At(u, v), 1);
  EXPECT_NEAR(out.color.At(u, v, 0), 100, 1);
  EXPECT_NEAR(out.color.At(u, v, 1), 100, 1);
  EXPECT_NEAR(out.color.At(u, v, 2), 0, 1);
  // Default light: a face turned away from the light is darker than one facing it, never black.
  out = renderer_->Render({r}, Pose::Identity(), k);
  EXPECT_GT(out.color.At(u, v, 0), 0);
}

// Texture orientation: uv v points down the image (row 0 of the texture at v = 0).
TEST_F(RendererTest, TextureRowsFollowUvDown) {
  const Intrinsics k{320, 240, 300.0, 300.0, 159.5, 119.5};
  Mesh quad = MakeQuad(0.2f, 0.2f);  // object y = -0.2 (up in the image) has v = 0
  quad.texture = ImageU8(4, 4, 3, 0);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 4; ++x) {
      quad.texture.At(x, y, 0) = y < 2 ? 255 : 0;  // top rows red
      quad.texture.At(x, y, 1) = y < 2 ? 0 : 255;  // bottom rows green
      quad.texture.At(x, y, 2) = x < 2 ? 0 : 255;  // right columns blue
    }
  RenderInstance r;
  r.mesh = renderer_->AddMesh(quad);
  r.instance_id = 2;
  r.world_from_object = MakePose(Mat3d::Identity(), Vec3d(0, 0, 0.5));
  Light flat;
  flat.ambient = 1.0;
  flat.diffuse = 0.0;
  flat.specular = 0.0;
  const RenderOutput out = renderer_->Render({r}, Pose::Identity(), k, flat);
  // Quad spans u, v in 159.5 +- 120, 119.5 +- 120 (clipped vertically).
  EXPECT_GT(out.color.At(100, 60, 0), 200);  // top left: red, no blue
  EXPECT_LT(out.color.At(100, 60, 1), 50);
  EXPECT_LT(out.color.At(100, 60, 2), 50);
  EXPECT_LT(out.color.At(220, 180, 0), 50);  // bottom right: green and blue
  EXPECT_GT(out.color.At(220, 180, 1), 200);
  EXPECT_GT(out.color.At(220, 180, 2), 200);
}

TEST_F(RendererTest, InstanceIdsOcclusionAndRenderAlone) {
  const Intrinsics k = OffCentre();
  const int box = renderer_->AddMesh(test_support::BoxMesh(Vec3f(0.05f, 0.05f, 0.05f)));
  RenderInstance front, back, side;
  front.mesh = back.mesh = side.mesh = box;
  front.instance_id = 7;
  front.world_from_object = MakePose(Mat3d::Identity(), Vec3d(0.0, 0.0, 0.6));
  back.instance_id = 300;
  back.world_from_object = MakePose(AxisAngle(Vec3d(0, 1, 0), 0.4), Vec3d(0.06, 0.02, 0.9));
  side.instance_id = 65535;
  side.world_from_object = MakePose(Mat3d::Identity(), Vec3d(-0.25, 0.0, 0.8));
  const RenderOutput all = renderer_->Render({front, back, side}, Pose::Identity(), k);
  const RenderOutput alone = renderer_->RenderAlone(back, Pose::Identity(), k);
  EXPECT_TRUE(alone.color.Empty());
  int visible = 0, alone_pixels = 0, occluded = 0, side_pixels = 0;
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      const auto id = all.instance.At(u, v);
      EXPECT_TRUE(id == 0 || id == 7 || id == 300 || id == 65535) << id;
      EXPECT_EQ(id == 0, all.depth.At(u, v) == 0.0f);
      side_pixels += id == 65535;
      const bool b_visible = id == 300;
      const bool b_alone = alone.instance.At(u, v) == 300;
      EXPECT_EQ(alone.instance.At(u, v) != 0, b_alone);
      visible += b_visible;
      alone_pixels += b_alone;
      if (b_visible) {
        EXPECT_TRUE(b_alone) << "visible mask must be inside the alone mask at " << u << "," << v;
        EXPECT_FLOAT_EQ(all.depth.At(u, v), alone.depth.At(u, v));
      }
      if (b_alone && id == 7) {
        ++occluded;
        EXPECT_LT(all.depth.At(u, v), alone.depth.At(u, v));
      }
    }
  }
  EXPECT_GT(visible, 1000);
  EXPECT_GT(occluded, 1000) << "the front box should hide part of the back box";
  EXPECT_EQ(alone_pixels, visible + occluded);
  EXPECT_GT(side_pixels, 1000);
}

TEST_F(RendererTest, ReentrantAcrossImageSizes) {
  const int box = renderer_->AddMesh(test_support::BoxMesh(Vec3f(0.05f, 0.04f, 0.03f)));
  RenderInstance r;
  r.mesh = box;
  r.instance_id = 4;
  r.world_from_object = MakePose(AxisAngle(Vec3d(1, 0, 1).normalized(), 0.7), Vec3d(0, 0, 0.5));
  const Intrinsics big = OffCentre();
  const Intrinsics small{160, 120, 137.5, 136.25, 74.925, 64.8};
  const RenderOutput a = renderer_->Render({r}, Pose::Identity(), big);
  const RenderOutput b = renderer_->Render({r}, Pose::Identity(), small);
  const RenderOutput c = renderer_->Render({r}, Pose::Identity(), big);
  ASSERT_EQ(b.depth.width, 160);
  ASSERT_EQ(b.instance.height, 120);
  EXPECT_EQ(a.depth.data, c.depth.data);
  EXPECT_EQ(a.color.data, c.color.data);
  EXPECT_EQ(a.instance.data, c.instance.data);
  int small_pixels = 0, big_pixels = 0;
  for (auto id : b.instance.data) small_pixels += id == 4;
  for (auto id : a.instance.data) big_pixels += id == 4;
  // A quarter-resolution camera sees the object on about 1/16 of the pixels.
  EXPECT_NEAR(small_pixels * 16.0 / big_pixels, 1.0, 0.1);
}

TEST_F(RendererTest, EmptySceneIsBackground) {
  const Intrinsics k{64, 48, 50.0, 50.0, 31.5, 23.5};
  const RenderOutput out = renderer_->Render({}, Pose::Identity(), k);
  for (float z : out.depth.data) ASSERT_EQ(z, 0.0f);
  for (auto id : out.instance.data) ASSERT_EQ(id, 0);
  for (auto c : out.color.data) ASSERT_EQ(c, 0);
}

TEST_F(RendererTest, BadInputThrowsError) {
  const int box = renderer_->AddMesh(test_support::BoxMesh(Vec3f(0.05f, 0.05f, 0.05f)));
  RenderInstance r;
  r.mesh = box;
  r.instance_id = 1;
  EXPECT_THROW(renderer_->Render({r}, Pose::Identity(), Intrinsics{}), Error);
  Intrinsics nan_k = OffCentre();
  nan_k.fx = std::nan("");
  EXPECT_THROW(renderer_->Render({r}, Pose::Identity(), nan_k), Error);
  RenderInstance bad = r;
  bad.mesh = 12345;
  EXPECT_THROW(renderer_->Render({bad}, Pose::Identity(), OffCentre()), Error);
  bad = r;
  bad.instance_id = 70000;
  EXPECT_THROW(renderer_->Render({bad}, Pose::Identity(), OffCentre()), Error);
  bad = r;
  bad.world_from_object.translation().x() = std::nan("");
  EXPECT_THROW(renderer_->RenderAlone(bad, Pose::Identity(), OffCentre()), Error);
  EXPECT_THROW(renderer_->Render({r}, Pose::Identity(), Intrinsics{20000, 100, 500, 500, 9999.5, 49.5}), Error);
  Mesh m = MakeQuad(1, 1);
  m.faces.push_back(Vec3i(0, 1, 4));
  EXPECT_THROW(renderer_->AddMesh(m), Error);
  m = MakeQuad(1, 1);
  m.vertices[2].x() = std::numeric_limits<float>::infinity();
  EXPECT_THROW(renderer_->AddMesh(m), Error);
  EXPECT_THROW(renderer_->AddMesh(Mesh{}), Error);
  m = MakeQuad(1, 1);
  m.colors.resize(2);
  EXPECT_THROW(renderer_->AddMesh(m), Error);
  // The renderer still works after errors.
  r.world_from_object = MakePose(Mat3d::Identity(), Vec3d(0, 0, 0.5));
  const RenderOutput out = renderer_->Render({r}, Pose::Identity(), OffCentre());
  EXPECT_EQ(out.instance.At(301, 260), 1);
}

// Back-face culling keeps closed, outward-wound meshes identical (checks the winding convention
// through the y flip) and removes a quad seen from behind.
TEST(RendererCullingTest, ClosedMeshesUnchangedBackFacesRemoved) {
  std::unique_ptr<Renderer> plain, culled;
  try {
    plain = CreateRenderer();
    RendererOptions o;
    o.cull_back_faces = true;
    culled = CreateRenderer(o);
  } catch (const Error& e) {
    FAIL() << "EGL renderer could not be created: " << e.what();
  }
  const Mesh box = test_support::BoxMesh(Vec3f(0.05f, 0.03f, 0.02f));
  RenderInstance r;
  r.instance_id = 1;
  r.world_from_object = MakePose(AxisAngle(Vec3d(1, 2, 0.5).normalized(), 2.0), Vec3d(0.02, 0, 0.4));
  r.mesh = plain->AddMesh(box);
  const RenderOutput a = plain->Render({r}, Pose::Identity(), OffCentre());
  r.mesh = culled->AddMesh(box);
  const RenderOutput b = culled->Render({r}, Pose::Identity(), OffCentre());
  EXPECT_EQ(a.depth.data, b.depth.data);
  EXPECT_EQ(a.instance.data, b.instance.data);
  int pixels = 0;
  for (auto id : a.instance.data) pixels += id;
  EXPECT_GT(pixels, 1000);
  // A quad with normal +z faces away from the camera (the camera looks along +z).
  RenderInstance q;
  q.instance_id = 2;
  q.world_from_object = MakePose(Mat3d::Identity(), Vec3d(0, 0, 0.5));
  q.mesh = culled->AddMesh(MakeQuad(0.1f, 0.1f));
  const RenderOutput back = culled->Render({q}, Pose::Identity(), OffCentre());
  for (auto id : back.instance.data) ASSERT_EQ(id, 0);
  q.world_from_object = MakePose(AxisAngle(Vec3d(1, 0, 0), M_PI), Vec3d(0, 0, 0.5));  // now facing the camera
  const RenderOutput front = culled->Render({q}, Pose::Identity(), OffCentre());
  EXPECT_EQ(front.instance.At(301, 260), 2);
}

// Explicit platforms: surfaceless works on Mesa; any platform either works or throws Error.
TEST(RendererPlatformTest, ExplicitPlatforms) {
  for (const std::string platform : {"surfaceless", "device"}) {
    RendererOptions o;
    o.platform = platform;
    try {
      std::unique_ptr<Renderer> r = CreateRenderer(o);
      std::cout << platform << ": " << r->Description() << "\n";
      const RenderOutput out = r->Render({}, Pose::Identity(), Intrinsics{32, 24, 30, 30, 15.5, 11.5});
      EXPECT_EQ(out.depth.width, 32);
    } catch (const Error& e) {
      std::cout << platform << ": " << e.what() << "\n";
      EXPECT_NE(std::string(e.what()).find("EGL"), std::string::npos);
    }
  }
}

// Depth rendered at the kg3 depth sensor and registered into the colour camera equals the depth
// rendered directly at the colour camera (checks RegisterDepth and the color_from_depth
// convention: depth_from_world = color_from_depth^-1 * color_from_world).
TEST_F(RendererTest, RegisteredDepthMatchesDirectColourRender) {
  const CameraModel cam = CameraPreset("kg3");
  const int box = renderer_->AddMesh(test_support::BoxMesh(Vec3f(0.1f, 0.06f, 0.04f)));
  const int wall = renderer_->AddMesh(MakeQuad(2.0f, 2.0f));
  RenderInstance b, w;
  b.mesh = box;
  b.instance_id = 1;
  b.world_from_object = MakePose(AxisAngle(Vec3d(0.3, 1, 0.2).normalized(), 0.6), Vec3d(0.02, 0.01, 0.7));
  w.mesh = wall;
  w.instance_id = 2;
  w.world_from_object = MakePose(AxisAngle(Vec3d(1, 0, 0), 0.3), Vec3d(0, 0, 1.2));
  const Pose color_from_world = Pose::Identity();
  const RenderOutput direct = renderer_->Render({b, w}, color_from_world, cam.color);
  const Pose depth_from_world = cam.color_from_depth.inverse() * color_from_world;
  const RenderOutput at_depth = renderer_->Render({b, w}, depth_from_world, cam.depth);
  const ImageF registered = RegisterDepth(at_depth.depth, cam.depth, cam.color, cam.color_from_depth);
  int both = 0, close = 0, direct_pixels = 0;
  for (int v = 0; v < cam.color.height; ++v) {
    for (int u = 0; u < cam.color.width; ++u) {
      const float a = direct.depth.At(u, v), r = registered.At(u, v);
      direct_pixels += a > 0;
      if (a <= 0 || r <= 0) continue;
      ++both;
      // A registered pixel carries the depth of its depth pixel's centre: up to half a depth
      // pixel of slope (about 1 mm here), more at the edges.
      close += std::abs(a - r) < 2e-3;
    }
  }
  EXPECT_GT(both, 0.97 * direct_pixels) << "registration should cover almost every directly rendered pixel";
  EXPECT_GT(close, 0.97 * both) << close << " of " << both << " registered depths within 2 mm";
}

struct NameCollector {
  std::vector<std::string> names;
  template <class T>
  void operator()(const char* name, T&, const char*, const char* doc) {
    names.push_back(name);
    EXPECT_NE(std::string(doc), "");
  }
};

TEST(RendererOptionsTest, VisitListsEveryField) {
  RendererOptions o;
  NameCollector c;
  o.Visit(c);
  EXPECT_EQ(c.names, (std::vector<std::string>{"platform", "z_near", "z_far", "cull_back_faces"}));
}

TEST(RendererOptionsTest, CheckExplains) {
  RendererOptions o;
  EXPECT_EQ(o.Check(), "");
  o.platform = "x11";
  EXPECT_NE(o.Check().find("platform"), std::string::npos);
  o = RendererOptions{};
  o.z_far = 0.01;
  EXPECT_NE(o.Check(), "");
  EXPECT_THROW(CreateRenderer(o), Error);
}

// Two renderers share the EGL display; destroying one leaves the other working.
TEST(RendererLifetimeTest, TwoRenderersIndependent) {
  std::unique_ptr<Renderer> a, b;
  try {
    a = CreateRenderer();
    b = CreateRenderer();
  } catch (const Error& e) {
    FAIL() << "EGL renderer could not be created: " << e.what();
  }
  const int ma = a->AddMesh(test_support::BoxMesh(Vec3f(0.05f, 0.05f, 0.05f)));
  const int mb = b->AddMesh(test_support::BoxMesh(Vec3f(0.05f, 0.05f, 0.05f)));
  RenderInstance r;
  r.instance_id = 1;
  r.world_from_object = MakePose(Mat3d::Identity(), Vec3d(0, 0, 0.5));
  r.mesh = ma;
  const RenderOutput out_a = a->Render({r}, Pose::Identity(), OffCentre());
  a.reset();
  r.mesh = mb;
  const RenderOutput out_b = b->Render({r}, Pose::Identity(), OffCentre());
  EXPECT_EQ(out_a.depth.data, out_b.depth.data);
  EXPECT_EQ(out_b.instance.At(301, 260), 1);
}

}  // namespace
}  // namespace pickpose
