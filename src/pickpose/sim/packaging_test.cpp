#include "pickpose/sim/packaging.h"

#include <gtest/gtest.h>

#include "pickpose/core/error.h"
#include "pickpose/io/bop.h"
#include "pickpose/io/mesh_io.h"
#include "pickpose/io/test_util.h"

namespace pickpose {
namespace {

TEST(Packaging, TheSetIsWrittenAsABopModelsFolderThatReadsBack) {
  testing::TempDir dir;
  const std::string models = dir.File("models");
  WritePackagingModels(models);
  const BopModels read = ReadBopModels(models);
  const std::vector<PackagingObject> set = MakePackagingObjects();
  ASSERT_EQ(read.objects.size(), set.size());
  for (const PackagingObject& o : set) {
    const BopObjectInfo& info = read.object(o.info.obj_id);
    EXPECT_NEAR(info.diameter, o.info.diameter, 1e-5) << o.name;
    EXPECT_EQ(info.symmetries_discrete.size(), o.info.symmetries_discrete.size()) << o.name;
    EXPECT_EQ(info.symmetries_continuous.size(), o.info.symmetries_continuous.size()) << o.name;
    EXPECT_TRUE(info.Symmetric()) << o.name;
    char name[32];
    std::snprintf(name, sizeof name, "/obj_%06d.ply", o.info.obj_id);
    const Mesh mesh = ReadPly(models + name, 0.001);  // BOP millimetres
    ASSERT_EQ(mesh.vertices.size(), o.mesh.vertices.size()) << o.name;
    EXPECT_TRUE(mesh.HasTexture()) << o.name << ": the print travels with the model";
    EXPECT_TRUE(mesh.vertices[0].isApprox(o.mesh.vertices[0], 1e-5f)) << o.name;
  }
}

// Each item fits the Robotiq 2F-85 (85 mm stroke, 6 mm of clearance a side) across one side, is
// centred on its bounding box, and the prints follow the seed while the shapes do not.
TEST(Packaging, ItemsFitTheTwoFingerStrokeAndOnlyThePrintsFollowTheSeed) {
  const std::vector<PackagingObject> a = MakePackagingObjects(1), b = MakePackagingObjects(2);
  ASSERT_EQ(a.size(), 3u);
  for (std::size_t i = 0; i < a.size(); ++i) {
    const Vec3f size = a[i].info.bounds.max - a[i].info.bounds.min;
    EXPECT_LE(size.minCoeff() + 0.012, 0.085) << a[i].name;
    EXPECT_LT((a[i].info.bounds.max + a[i].info.bounds.min).norm(), 1e-6) << a[i].name;
    EXPECT_GT(a[i].info.diameter, size.maxCoeff()) << a[i].name;
    EXPECT_EQ(a[i].mesh.vertices, b[i].mesh.vertices) << a[i].name;
    EXPECT_NE(a[i].mesh.texture.data, b[i].mesh.texture.data) << a[i].name;
  }
  EXPECT_NEAR(a[1].info.diameter, std::hypot(0.066, 0.115), 1e-4) << "the can";
}

TEST(Packaging, AnUnwritableFolderIsAnError) {
  testing::TempDir dir;
  testing::WriteText(dir.File("file"), "x");
  EXPECT_THROW(WritePackagingModels(dir.File("file") + "/models"), Error);
}

}  // namespace
}  // namespace pickpose
