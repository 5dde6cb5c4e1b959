#include "render/image_io.h"

#include <cmath>
#include <filesystem>
#include <limits>

#include <gtest/gtest.h>

#include "geom/error.h"
#include "test_util.h"

namespace scanmerge::render {
namespace {

TEST(ImageIo, PngRoundTripIsExactAndLeavesNoTempFile) {
  testing::ScopedTempDir dir;
  Image<geom::Rgb8> image(5, 3, geom::Rgb8{0, 0, 0});
  for (size_t i = 0; i < image.size(); ++i) {
    image.pixels[i] = {static_cast<uint8_t>(i * 17), static_cast<uint8_t>(255 - i),
                       static_cast<uint8_t>(i)};
  }
  const std::string path = dir.File("sub/colour.png");
  WriteImage(path, image);
  const Image<geom::Rgb8> back = ReadColorImage(path);
  ASSERT_EQ(back.width, 5);
  ASSERT_EQ(back.height, 3);
  EXPECT_EQ(back.pixels, image.pixels);
  int w, h;
  ReadImageSize(path, &w, &h);
  EXPECT_EQ(w, 5);
  EXPECT_EQ(h, 3);
  size_t files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir.path() / "sub"))
    files += entry.is_regular_file();
  EXPECT_EQ(files, 1u);
}

TEST(ImageIo, GreyMaskReadsAsReplicatedColour) {
  testing::ScopedTempDir dir;
  Image<uint8_t> mask(2, 2, 0);
  mask(1, 0) = 255;
  const std::string path = dir.File("mask.png");
  WriteImage(path, mask);
  const Image<geom::Rgb8> colour = ReadColorImage(path);
  EXPECT_EQ(colour(1, 0), (geom::Rgb8{255, 255, 255}));
  EXPECT_EQ(colour(0, 1), (geom::Rgb8{0, 0, 0}));
}

TEST(ImageIo, ExrDepthKeepsInfinityAndFloats) {
  testing::ScopedTempDir dir;
  Image<float> depth(4, 2, std::numeric_limits<float>::infinity());
  depth(1, 0) = 1.25f;
  depth(3, 1) = 123.456789f;
  const std::string path = dir.File("depth.exr");
  WriteImage(path, depth);
  const Image<float> back = ReadFloatImage(path);
  ASSERT_EQ(back.width, 4);
  EXPECT_EQ(back(1, 0), 1.25f);
  EXPECT_EQ(back(3, 1), 123.456789f);
  EXPECT_TRUE(std::isinf(back(0, 0)));
}

TEST(ImageIo, IndexMapKeepsMinusOneAndLargeIds) {
  testing::ScopedTempDir dir;
  Image<int32_t> index(3, 1, -1);
  index(1, 0) = 0;
  index(2, 0) = 99'999'999;
  const std::string path = dir.File("index.exr");
  WriteIndexImage(path, index);
  EXPECT_EQ(ReadIndexImage(path).pixels, index.pixels);
}

TEST(ImageIo, MissingAndGarbageFilesAreErrors) {
  testing::ScopedTempDir dir;
  try {
    ReadColorImage(dir.File("missing.png"));
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("missing.png"), std::string::npos);
  }
  testing::WriteText(dir.File("garbage.png"), "not a png at all");
  EXPECT_THROW(ReadColorImage(dir.File("garbage.png")), Error);
  EXPECT_THROW(WriteImage(dir.File("empty.png"), Image<geom::Rgb8>()), Error);
}

// A PNG cut short is an error at the byte where it ends, with nothing else printed: libpng would
// print a line of its own first.
TEST(ImageIo, TruncatedPngNamesTheByteAndPrintsNothingElse) {
  testing::ScopedTempDir dir;
  Image<geom::Rgb8> image(64, 48, geom::Rgb8{0, 0, 0});
  for (size_t i = 0; i < image.pixels.size(); ++i) {
    image.pixels[i] = geom::Rgb8{static_cast<uint8_t>(i * 7), static_cast<uint8_t>(i * 13),
                                 static_cast<uint8_t>(i)};
  }
  WriteImage(dir.File("whole.png"), image);
  const std::string bytes = testing::ReadBytes(dir.File("whole.png"));
  for (const size_t keep : {bytes.size() / 2, bytes.size() - 1, size_t{8}}) {
    testing::WriteText(dir.File("cut.png"), bytes.substr(0, keep));
    ::testing::internal::CaptureStderr();
    try {
      ReadColorImage(dir.File("cut.png"));
      ADD_FAILURE() << keep;
    } catch (const Error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("cut.png: byte "), std::string::npos) << what;
      EXPECT_NE(what.find("truncated PNG"), std::string::npos) << what;
    }
    EXPECT_EQ(::testing::internal::GetCapturedStderr(), "") << keep;
  }
  EXPECT_EQ(ReadColorImage(dir.File("whole.png")).pixels, image.pixels);
}

}  // namespace
}  // namespace scanmerge::render
