#include "render/hole_fill.h"

#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

#include "render/splat.h"

namespace scanmerge::render {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

SplatOutput EmptyOutput(int width, int height) {
  SplatOutput out;
  out.rgb = Image<geom::Rgb8>(width, height, geom::Rgb8{0, 0, 0});
  out.depth = Image<float>(width, height, kInf);
  out.index = Image<int32_t>(width, height, -1);
  out.mask = Image<uint8_t>(width, height, 0);
  return out;
}

// A real pixel with values derived from its place, so that a copy tells where it came from.
void SetReal(SplatOutput* out, int x, int y) {
  const int32_t id = y * out->mask.width + x;
  out->rgb(x, y) = {static_cast<uint8_t>(x), static_cast<uint8_t>(y), static_cast<uint8_t>(id)};
  out->depth(x, y) = 1.0f + 0.25f * id;
  out->index(x, y) = 1000 + id;
  out->mask(x, y) = 1;
}

// Every pixel against every real pixel: the nearest by squared distance, then smaller x, then
// smaller y, within the radius.
SplatOutput BruteForce(const SplatOutput& in, double max_radius) {
  SplatOutput out = in;
  const int w = in.mask.width, h = in.mask.height;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      if (in.mask(x, y)) continue;
      int64_t best = std::numeric_limits<int64_t>::max();
      int bx = -1, by = -1;
      for (int sx = 0; sx < w; ++sx) {
        for (int sy = 0; sy < h; ++sy) {
          if (!in.mask(sx, sy)) continue;
          const int64_t d = int64_t{sx - x} * (sx - x) + int64_t{sy - y} * (sy - y);
          if (d < best) {
            best = d;
            bx = sx;
            by = sy;
          }
        }
      }
      if (bx >= 0 && static_cast<double>(best) <= max_radius * max_radius) {
        out.rgb(x, y) = in.rgb(bx, by);
        out.depth(x, y) = in.depth(bx, by);
        out.index(x, y) = in.index(bx, by);
      } else {
        out.rgb(x, y) = {0, 0, 0};
        out.depth(x, y) = kInf;
        out.index(x, y) = -1;
      }
    }
  }
  return out;
}

void ExpectSame(const SplatOutput& actual, const SplatOutput& expected) {
  int differences = 0;
  for (size_t i = 0; i < expected.mask.pixels.size(); ++i) {
    if (actual.index.pixels[i] != expected.index.pixels[i] ||
        actual.rgb.pixels[i] != expected.rgb.pixels[i] ||
        std::bit_cast<uint32_t>(actual.depth.pixels[i]) !=
            std::bit_cast<uint32_t>(expected.depth.pixels[i]) ||
        actual.mask.pixels[i] != expected.mask.pixels[i]) {
      if (++differences <= 3) {
        ADD_FAILURE() << "pixel (" << i % expected.mask.width << ", " << i / expected.mask.width
                      << "): index " << actual.index.pixels[i] << " vs "
                      << expected.index.pixels[i];
      }
    }
  }
  EXPECT_EQ(differences, 0);
}

SplatOutput RandomOutput(int width, int height, double density, uint32_t seed) {
  SplatOutput out = EmptyOutput(width, height);
  std::mt19937 random(seed);
  std::bernoulli_distribution real(density);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      if (real(random)) SetReal(&out, x, y);
    }
  }
  return out;
}

TEST(HoleFillTest, SingleMissingPixelTakesItsNearestNeighbour) {
  // Every pixel real but (2, 2); of its four neighbours at distance 1, (1, 2) has the smallest x.
  SplatOutput out = EmptyOutput(5, 5);
  for (int y = 0; y < 5; ++y) {
    for (int x = 0; x < 5; ++x) {
      if (x != 2 || y != 2) SetReal(&out, x, y);
    }
  }
  const HoleFillSummary summary = FillHoles(HoleFillOptions(), &out);
  EXPECT_EQ(summary.real, 24);
  EXPECT_EQ(summary.filled, 1);
  EXPECT_EQ(summary.empty, 0);
  EXPECT_EQ(out.mask(2, 2), 0);
  EXPECT_EQ(out.index(2, 2), 1000 + 2 * 5 + 1);
  EXPECT_EQ(out.depth(2, 2), out.depth(1, 2));
  EXPECT_EQ(out.rgb(2, 2), out.rgb(1, 2));

  // With (1, 2) missing too, (2, 2)'s nearest are (2, 1), (3, 2) and (2, 3): (2, 1) by x, then y.
  out.mask(1, 2) = 0;
  FillHoles(HoleFillOptions(), &out);
  EXPECT_EQ(out.index(2, 2), 1000 + 1 * 5 + 2);
  EXPECT_EQ(out.index(1, 2), 1000 + 2 * 5 + 0);  // (0, 2), smaller x than (1, 1), (1, 3)
}

TEST(HoleFillTest, NearestRealPixelWithinTheRadius) {
  SplatOutput out = EmptyOutput(32, 24);
  SetReal(&out, 10, 10);
  SetReal(&out, 25, 5);
  HoleFillOptions options;
  options.max_radius = 5.0f;
  const HoleFillSummary summary = FillHoles(options, &out);
  int64_t filled = 0;
  for (int y = 0; y < 24; ++y) {
    for (int x = 0; x < 32; ++x) {
      const int d1 = (x - 10) * (x - 10) + (y - 10) * (y - 10);
      const int d2 = (x - 25) * (x - 25) + (y - 5) * (y - 5);
      const int nearest = std::min(d1, d2);
      if (nearest == 0) {
        EXPECT_EQ(out.mask(x, y), 1);
      } else if (nearest <= 25) {
        ++filled;
        EXPECT_EQ(out.mask(x, y), 0);
        EXPECT_EQ(out.index(x, y), d1 <= d2 ? 1000 + 10 * 32 + 10 : 1000 + 5 * 32 + 25);
      } else {
        EXPECT_EQ(out.index(x, y), -1) << x << " " << y;
        EXPECT_EQ(out.depth(x, y), kInf);
        EXPECT_EQ(out.rgb(x, y), (geom::Rgb8{0, 0, 0}));
      }
    }
  }
  EXPECT_EQ(summary.filled, filled);
  EXPECT_EQ(summary.real, 2);
  EXPECT_EQ(summary.empty, 32 * 24 - 2 - filled);
  EXPECT_EQ(filled, 2 * 80);  // 81 lattice points within radius 5 of each, less the centre
}

TEST(HoleFillTest, MatchesBruteForce) {
  for (double density : {0.003, 0.05, 0.3, 0.9}) {
    for (float radius : {0.0f, 1.0f, 1.5f, 3.2f, 7.0f, kInf}) {
      const SplatOutput in = RandomOutput(41, 29, density, static_cast<uint32_t>(density * 1000));
      SplatOutput out = in;
      HoleFillOptions options;
      options.max_radius = radius;
      FillHoles(options, &out);
      SCOPED_TRACE(testing::Message() << "density " << density << " radius " << radius);
      ExpectSame(out, BruteForce(in, radius));
    }
  }
}

TEST(HoleFillTest, TallAndWideImages) {
  for (auto [w, h] : {std::pair{1, 50}, std::pair{50, 1}, std::pair{3, 97}, std::pair{97, 3}}) {
    const SplatOutput in = RandomOutput(w, h, 0.08, 7);
    SplatOutput out = in;
    HoleFillOptions options;
    options.max_radius = kInf;
    FillHoles(options, &out);
    ExpectSame(out, BruteForce(in, kInf));
  }
}

TEST(HoleFillTest, FillingAgainChangesNothing) {
  const SplatOutput in = RandomOutput(60, 40, 0.1, 3);
  SplatOutput once = in;
  FillHoles(HoleFillOptions(), &once);
  SplatOutput twice = once;
  FillHoles(HoleFillOptions(), &twice);
  ExpectSame(twice, once);
}

TEST(HoleFillTest, SameResultAtAnyThreadCount) {
  const SplatOutput in = RandomOutput(203, 117, 0.02, 9);
  SplatOutput one = in;
  FillHoles(HoleFillOptions{.max_radius = 9.0f, .threads = 1}, &one);
  for (int threads : {2, 3, 16}) {
    SplatOutput many = in;
    FillHoles(HoleFillOptions{.max_radius = 9.0f, .threads = threads}, &many);
    ExpectSame(many, one);
  }
}

TEST(HoleFillTest, NoRealPixelsLeaveEverythingEmpty) {
  SplatOutput out = EmptyOutput(9, 7);
  out.index(3, 3) = 77;  // stale values of a pixel that is not real are cleared
  out.depth(3, 3) = 2.0f;
  const HoleFillSummary summary = FillHoles(HoleFillOptions{.max_radius = kInf}, &out);
  EXPECT_EQ(summary.empty, 63);
  ExpectSame(out, EmptyOutput(9, 7));
}

TEST(HoleFillTest, RejectsBadInput) {
  SplatOutput out = EmptyOutput(4, 4);
  EXPECT_THROW(FillHoles(HoleFillOptions{.max_radius = -1.0f}, &out), std::invalid_argument);
  EXPECT_THROW(FillHoles(HoleFillOptions{.max_radius = std::nanf("")}, &out),
               std::invalid_argument);
  EXPECT_THROW(FillHoles(HoleFillOptions{.threads = -2}, &out), std::invalid_argument);
  out.depth = Image<float>(4, 3, kInf);
  EXPECT_THROW(FillHoles(HoleFillOptions(), &out), std::invalid_argument);
}

}  // namespace
}  // namespace scanmerge::render
