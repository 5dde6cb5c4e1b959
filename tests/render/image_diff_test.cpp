#include "render/image_diff.h"

#include <cmath>
#include <limits>
#include <stdexcept>

#include <gtest/gtest.h>

#include "geom/error.h"
#include "render/image_io.h"
#include "test_util.h"

namespace scanmerge::render {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

TEST(ImageDiffTest, EqualColorImages) {
  const Image<geom::Rgb8> a(4, 3, {10, 20, 30});
  Image<geom::Rgb8> diff;
  const ImageDiffSummary s = DiffColorImages(a, a, 0.0, &diff);
  EXPECT_EQ(s.pixels, 12);
  EXPECT_EQ(s.mae, 0.0);
  EXPECT_TRUE(std::isinf(s.psnr));
  EXPECT_EQ(s.max_abs, 0.0);
  EXPECT_EQ(s.failing_pixels, 0);
  for (const geom::Rgb8& p : diff.pixels) EXPECT_EQ(p, (geom::Rgb8{0, 0, 0}));
  EXPECT_NE(s.ToString().find("PSNR inf"), std::string::npos);
}

// One channel of one pixel of 4 off by 12, another pixel off by 3 in all channels.
TEST(ImageDiffTest, ColorKnownAnswers) {
  Image<geom::Rgb8> a(2, 2, {100, 100, 100});
  Image<geom::Rgb8> b = a;
  b(1, 0) = {112, 100, 100};
  b(0, 1) = {97, 97, 97};
  Image<geom::Rgb8> diff;
  const ImageDiffSummary s = DiffColorImages(a, b, 5.0, &diff);
  EXPECT_DOUBLE_EQ(s.mae, (12.0 + 9.0) / 12.0);
  EXPECT_DOUBLE_EQ(s.max_abs, 12.0);
  EXPECT_NEAR(s.psnr, 10 * std::log10(255.0 * 255.0 / ((144.0 + 27.0) / 12.0)), 1e-12);
  EXPECT_EQ(s.failing_pixels, 1);  // only the pixel off by 12 exceeds 5
  EXPECT_DOUBLE_EQ(s.failing_fraction, 0.25);
  EXPECT_EQ(diff(1, 0), (geom::Rgb8{255, 0, 255}));
  EXPECT_EQ(diff(0, 0), (geom::Rgb8{0, 0, 0}));
  EXPECT_EQ(diff(0, 1), HeatColor(3.0 / 10.0));  // full scale 2 * threshold

  ImageTolerance tolerance;
  tolerance.pixel_threshold = 5.0;
  tolerance.max_failing_fraction = 0.25;
  std::string why;
  EXPECT_TRUE(WithinTolerance(s, tolerance, &why)) << why;
  tolerance.max_failing_fraction = 0.2;
  EXPECT_FALSE(WithinTolerance(s, tolerance, &why));
  EXPECT_NE(why.find("failing fraction 0.25 > 0.2"), std::string::npos) << why;
  tolerance.max_failing_fraction = 1.0;
  tolerance.max_abs = 11.0;
  EXPECT_FALSE(WithinTolerance(s, tolerance, &why));
  EXPECT_NE(why.find("max abs 12 > 11"), std::string::npos) << why;
  tolerance.max_abs.reset();
  tolerance.min_psnr = 40.0;
  EXPECT_FALSE(WithinTolerance(s, tolerance, &why));  // PSNR is about 36.7 dB
  tolerance.min_psnr = 35.0;
  tolerance.max_mae = 2.0;  // MAE is 1.75
  EXPECT_TRUE(WithinTolerance(s, tolerance, &why)) << why;
  tolerance.kind = DiffKind::kDepth;
  EXPECT_FALSE(WithinTolerance(s, tolerance, &why));
}

TEST(ImageDiffTest, DepthKnownAnswers) {
  Image<float> a(3, 1, kInf), b(3, 1, kInf);
  a(0, 0) = 2.0f;
  b(0, 0) = 2.5f;  // both hit, 0.5 m apart
  a(1, 0) = 4.0f;  // hit/miss
  // pixel 2: both miss
  Image<geom::Rgb8> diff;
  const ImageDiffSummary s = DiffDepthImages(a, b, 0.1, &diff);
  EXPECT_EQ(s.both_hit, 1);
  EXPECT_EQ(s.hit_miss, 1);
  EXPECT_DOUBLE_EQ(s.mae, 0.5);
  EXPECT_DOUBLE_EQ(s.max_abs, 0.5);
  EXPECT_NEAR(s.psnr, 10 * std::log10(2.5 * 2.5 / 0.25), 1e-12);
  EXPECT_EQ(s.failing_pixels, 2);
  EXPECT_NEAR(s.hit_miss_fraction, 1.0 / 3.0, 1e-15);
  EXPECT_EQ(diff(1, 0), (geom::Rgb8{255, 0, 255}));
  EXPECT_EQ(diff(2, 0), (geom::Rgb8{40, 40, 40}));
  EXPECT_EQ(diff(0, 0), HeatColor(1.0));

  ImageTolerance tolerance;
  tolerance.kind = DiffKind::kDepth;
  tolerance.pixel_threshold = 0.1;  // as the summary was made with
  tolerance.max_failing_fraction = 0.7;
  tolerance.max_hit_miss_fraction = 0.3;
  std::string why;
  EXPECT_FALSE(WithinTolerance(s, tolerance, &why));
  EXPECT_NE(why.find("hit/miss"), std::string::npos) << why;
  // NaN counts as no hit, like +inf.
  Image<float> c = b;
  c(0, 0) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(DiffDepthImages(a, c, 0.1).hit_miss, 2);
}

TEST(ImageDiffTest, RejectsMismatchedOrBadInput) {
  const Image<geom::Rgb8> a(2, 2, {0, 0, 0}), b(2, 3, {0, 0, 0});
  EXPECT_THROW(DiffColorImages(a, b, 0.0), std::invalid_argument);
  EXPECT_THROW(DiffColorImages(a, a, -1.0), std::invalid_argument);
  EXPECT_THROW(DiffColorImages(Image<geom::Rgb8>(), Image<geom::Rgb8>(), 0.0),
               std::invalid_argument);
  EXPECT_THROW(DiffDepthImages(Image<float>(1, 1, 0.f), Image<float>(1, 1, 0.f), NAN),
               std::invalid_argument);
}

TEST(ImageDiffTest, ToleranceFilesRoundTripAndErrorsNameTheKey) {
  testing::ScopedTempDir dir;
  ImageTolerance tolerance;
  tolerance.kind = DiffKind::kDepth;
  tolerance.pixel_threshold = 0.01;
  tolerance.max_failing_fraction = 0.02;
  tolerance.max_hit_miss_fraction = 0.001;
  tolerance.min_psnr = 30;
  const std::string path = dir.File("face.tolerance.json");
  WriteTolerance(path, tolerance);
  const ImageTolerance back = ReadTolerance(path);
  EXPECT_EQ(back.kind, DiffKind::kDepth);
  EXPECT_EQ(back.pixel_threshold, 0.01);
  EXPECT_EQ(back.max_failing_fraction, 0.02);
  EXPECT_EQ(back.max_hit_miss_fraction, 0.001);
  EXPECT_EQ(back.min_psnr, 30.0);
  EXPECT_FALSE(back.max_mae.has_value());

  auto error_of = [&](const std::string& text) -> std::string {
    testing::WriteText(dir.File("bad.json"), text);
    try {
      ReadTolerance(dir.File("bad.json"));
    } catch (const Error& e) {
      EXPECT_EQ(e.file(), dir.File("bad.json"));
      return e.where() + ": " + e.what();
    }
    return "no error";
  };
  EXPECT_NE(error_of("{").find("byte"), std::string::npos);
  EXPECT_EQ(error_of(R"({"kind": "color", "pixel_threshold": 1})").rfind("format", 0), 0u);
  EXPECT_EQ(error_of(R"({"format": "scanmerge-tolerance-1", "kind": "rgb", "pixel_threshold": 1})")
                .rfind("kind", 0),
            0u);
  EXPECT_EQ(error_of(R"({"format": "scanmerge-tolerance-1", "kind": "color"})")
                .rfind("pixel_threshold", 0),
            0u);
  EXPECT_EQ(error_of(R"({"format": "scanmerge-tolerance-1", "kind": "color", )"
                     R"("pixel_threshold": 1, "max_mae": -2})")
                .rfind("max_mae", 0),
            0u);
  EXPECT_EQ(error_of(R"({"format": "scanmerge-tolerance-1", "kind": "color", )"
                     R"("pixel_threshold": 1, "max_hit_miss_fraction": 0.1})")
                .rfind("max_hit_miss_fraction", 0),
            0u);
  EXPECT_THROW(ReadTolerance(dir.File("missing.json")), Error);
  EXPECT_EQ(TolerancePathFor("golden/a.depth.exr"), "golden/a.depth.tolerance.json");
  EXPECT_EQ(TolerancePathFor("golden/face_px.png"), "golden/face_px.tolerance.json");
}

TEST(ImageDiffTest, GoldenFilesAndFileDiff) {
  testing::ScopedTempDir dir;
  Image<geom::Rgb8> golden(8, 8, {50, 60, 70});
  WriteImage(dir.File("g.png"), golden);
  ImageTolerance tolerance;
  tolerance.pixel_threshold = 2;
  tolerance.max_failing_fraction = 1.0 / 64;
  WriteTolerance(TolerancePathFor(dir.File("g.png")), tolerance);
  Image<geom::Rgb8> image = golden;
  image(3, 3) = {0, 0, 0};
  image(4, 4) = {51, 61, 71};
  ImageDiffSummary summary;
  std::string why;
  EXPECT_TRUE(MatchesGolden(image, dir.File("g.png"), &summary, &why)) << why;
  EXPECT_EQ(summary.failing_pixels, 1);
  image(5, 5) = {0, 0, 0};
  EXPECT_FALSE(MatchesGolden(image, dir.File("g.png"), &summary, &why));
  // A depth golden needs a depth tolerance.
  EXPECT_THROW(MatchesGolden(Image<float>(8, 8, 1.0f), dir.File("g.png")), Error);

  WriteImage(dir.File("h.png"), image);
  const ImageDiffSummary files =
      DiffImageFiles(dir.File("g.png"), dir.File("h.png"), DiffKind::kColor, 2.0);
  EXPECT_EQ(files.failing_pixels, 2);
  WriteImage(dir.File("small.png"), Image<geom::Rgb8>(4, 4, {0, 0, 0}));
  EXPECT_THROW(DiffImageFiles(dir.File("g.png"), dir.File("small.png"), DiffKind::kColor, 0),
               Error);
  EXPECT_THROW(DiffImageFiles(dir.File("g.png"), dir.File("none.png"), DiffKind::kColor, 0), Error);

  Image<float> depth(4, 4, 2.0f);
  depth(0, 0) = kInf;
  WriteImage(dir.File("d.exr"), depth);
  const ImageDiffSummary same =
      DiffImageFiles(dir.File("d.exr"), dir.File("d.exr"), DiffKind::kDepth, 0.0);
  EXPECT_EQ(same.both_hit, 15);
  EXPECT_EQ(same.failing_pixels, 0);
}

TEST(ImageDiffTest, HeatColorEnds) {
  EXPECT_EQ(HeatColor(0.0), (geom::Rgb8{20, 30, 140}));
  EXPECT_EQ(HeatColor(1.0), (geom::Rgb8{220, 20, 20}));
  EXPECT_EQ(HeatColor(7.0), HeatColor(1.0));
  EXPECT_EQ(HeatColor(NAN), (geom::Rgb8{0, 0, 0}));
  EXPECT_EQ(HeatColor(0.5), (geom::Rgb8{40, 200, 60}));
}

}  // namespace
}  // namespace scanmerge::render
