// Our COLMAP files against COLMAP itself (Debian's colmap, installed for the slower set): it reads
// the binary model we write, and what it converts to text reads back to the same values.
#include <string>

#include <gtest/gtest.h>

#include "geom/colmap_io.h"
#include "test_util.h"

namespace scanmerge::geom {
namespace {

TEST(ColmapCompat, ColmapReadsOurBinaryAndWeReadItsText) {
  testing::ScopedTempDir dir;
  const Reconstruction model = ReadColmapText((testing::AssetsDir() / "colmap_tiny").string());
  const std::string bin = dir.File("bin"), txt = dir.File("txt");
  WriteColmapBinary(model, bin);
  int code = 0;
  const std::string analysis = testing::RunCommand("colmap model_analyzer --path " + bin, &code);
  ASSERT_EQ(code, 0) << analysis;
  EXPECT_NE(analysis.find("Cameras: " + std::to_string(model.cameras.size())), std::string::npos)
      << analysis;
  EXPECT_NE(analysis.find("Images: " + std::to_string(model.images.size())), std::string::npos)
      << analysis;
  EXPECT_NE(analysis.find("Points: " + std::to_string(model.points3D.size())), std::string::npos)
      << analysis;
  EXPECT_NE(analysis.find("Observations: " + std::to_string(model.NumObservations())),
            std::string::npos)
      << analysis;

  std::filesystem::create_directories(txt);
  const std::string converted = testing::RunCommand(
      "colmap model_converter --input_path " + bin + " --output_path " + txt + " --output_type TXT",
      &code);
  ASSERT_EQ(code, 0) << converted;
  const Reconstruction back = ReadColmapText(txt);
  ASSERT_EQ(back.points3D.size(), model.points3D.size());
  for (const Point3D& p : model.points3D) {
    const Point3D* q = back.points3D.Find(p.point3D_id);
    ASSERT_NE(q, nullptr);
    EXPECT_NEAR((q->xyz - p.xyz).norm(), 0.0, 1e-9 * (1 + p.xyz.norm()));
    EXPECT_EQ(q->track.size(), p.track.size());
  }
  for (const Image& image : model.images) {
    const Image* other = back.images.Find(image.image_id);
    ASSERT_NE(other, nullptr);
    EXPECT_EQ(other->name, image.name);
    EXPECT_NEAR(AngleBetween(other->cam_from_world.rotation, image.cam_from_world.rotation), 0.0,
                1e-9);
    EXPECT_EQ(other->points2D.size(), image.points2D.size());
  }
}

}  // namespace
}  // namespace scanmerge::geom
