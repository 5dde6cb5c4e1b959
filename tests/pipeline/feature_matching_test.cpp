#include "pipeline/feature_matching.h"

#include <cmath>
#include <limits>
#include <random>

#include <gtest/gtest.h>

namespace scanmerge::pipeline {
namespace {

using ColorImage = render::Image<geom::Rgb8>;

// Random overlapping squares of random colours: corners and blobs at every scale SIFT looks at.
ColorImage TexturedImage(int width, int height, uint64_t seed) {
  std::mt19937_64 rng(seed);
  ColorImage image(width, height, {128, 128, 128});
  for (int k = 0; k < 600; ++k) {
    const int size = 4 + static_cast<int>(rng() % 24);
    const int x0 = static_cast<int>(rng() % static_cast<uint64_t>(width));
    const int y0 = static_cast<int>(rng() % static_cast<uint64_t>(height));
    const geom::Rgb8 c = {static_cast<uint8_t>(rng()), static_cast<uint8_t>(rng()),
                          static_cast<uint8_t>(rng())};
    for (int y = y0; y < std::min(height, y0 + size); ++y) {
      for (int x = x0; x < std::min(width, x0 + size); ++x) image(x, y) = c;
    }
  }
  return image;
}

// x_b = R(angle) (x_a - centre) + centre + shift, in pixel coordinates (pixel centres at +0.5).
struct Motion {
  double angle = 0.0;
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  Eigen::Vector2d shift = Eigen::Vector2d::Zero();

  Eigen::Matrix2d R() const { return Eigen::Rotation2Dd(angle).toRotationMatrix(); }
  Eigen::Vector2d Apply(const Eigen::Vector2d& a) const {
    return R() * (a - centre) + centre + shift;
  }
  Eigen::Vector2d Invert(const Eigen::Vector2d& b) const {
    return R().transpose() * (b - centre - shift) + centre;
  }
};

// The image seen after `motion`, bilinearly sampled; grey where the source has no pixel.
ColorImage Warp(const ColorImage& source, const Motion& motion) {
  ColorImage out(source.width, source.height, {128, 128, 128});
  for (int y = 0; y < out.height; ++y) {
    for (int x = 0; x < out.width; ++x) {
      const Eigen::Vector2d a = motion.Invert({x + 0.5, y + 0.5}) - Eigen::Vector2d(0.5, 0.5);
      const int x0 = static_cast<int>(std::floor(a.x()));
      const int y0 = static_cast<int>(std::floor(a.y()));
      if (x0 < 0 || y0 < 0 || x0 + 1 >= source.width || y0 + 1 >= source.height) continue;
      const double fx = a.x() - x0, fy = a.y() - y0;
      for (int k = 0; k < 3; ++k) {
        const double v =
            (1 - fx) * (1 - fy) * source(x0, y0)[k] + fx * (1 - fy) * source(x0 + 1, y0)[k] +
            (1 - fx) * fy * source(x0, y0 + 1)[k] + fx * fy * source(x0 + 1, y0 + 1)[k];
        out(x, y)[k] = static_cast<uint8_t>(std::lround(v));
      }
    }
  }
  return out;
}

TEST(FeatureMatching, RecoversRotatedAndShiftedImage) {
  const ColorImage a = TexturedImage(320, 240, 7);
  Motion motion;
  motion.angle = 20.0 * M_PI / 180.0;
  motion.centre = {160.0, 120.0};
  motion.shift = {12.0, -8.0};
  const ColorImage b = Warp(a, motion);

  const SiftOptions sift;
  const FeatureSet fa = DetectSift(a, sift);
  const FeatureSet fb = DetectSift(b, sift);
  ASSERT_GT(fa.size(), 200u);
  ASSERT_GT(fb.size(), 200u);
  EXPECT_EQ(fa.descriptors.rows(), static_cast<Eigen::Index>(fa.size()));

  MatchSummary summary;
  const std::vector<FeatureMatch> matches = MatchAndVerify(fa, fb, MatchOptions(), &summary);
  EXPECT_GE(summary.raw, summary.verified);
  ASSERT_GT(matches.size(), 100u);
  int correct = 0;
  for (const FeatureMatch& m : matches) {
    const Eigen::Vector2d expected = motion.Apply(fa.xy[m.index_a]);
    if ((expected - fb.xy[m.index_b]).norm() < 1.5) ++correct;
  }
  // Verified matches are the true correspondences, to SIFT's localisation.
  EXPECT_GT(correct, 0.97 * static_cast<double>(matches.size()));

  // An empty side matches nothing (and does not throw).
  EXPECT_TRUE(MatchDescriptors(fa, FeatureSet(), MatchOptions()).empty());
  EXPECT_TRUE(MatchAndVerify(FeatureSet(), fb, MatchOptions(), nullptr).empty());
}

// Gaussian blobs drawn at known places are found there, in COLMAP's convention, at full size and
// at a third of it: no quarter-pixel offset from SIFT's doubled first octave survives.
TEST(FeatureMatching, KeypointsLieWhereTheBlobsAre) {
  for (const double scale : {1.0, 1.0 / 3.0}) {
    Eigen::Vector2d sum = Eigen::Vector2d::Zero();
    int found = 0;
    for (int trial = 0; trial < 30; ++trial) {
      const double sigma = (2.0 + 0.05 * trial) / scale;
      const Eigen::Vector2d centre(0.5 + 60.0 / scale + trial * 2.37,
                                   0.5 + 80.0 / scale + trial * 1.13);
      const int size = static_cast<int>(200 / scale);
      ColorImage image(size, size, {50, 50, 50});
      for (int y = 0; y < size; ++y) {
        for (int x = 0; x < size; ++x) {
          const double r2 = (Eigen::Vector2d(x + 0.5, y + 0.5) - centre).squaredNorm();
          const auto v =
              static_cast<uint8_t>(std::lround(50 + 150 * std::exp(-r2 / (2 * sigma * sigma))));
          image(x, y) = {v, v, v};
        }
      }
      const FeatureSet features = DetectSift(image, SiftOptions(), scale);
      double best = std::numeric_limits<double>::infinity();
      Eigen::Vector2d nearest = Eigen::Vector2d::Zero();
      for (const Eigen::Vector2d& xy : features.xy) {
        if ((xy - centre).norm() < best) {
          best = (xy - centre).norm();
          nearest = xy;
        }
      }
      if (best > 3.0 / scale) continue;
      sum += nearest - centre;
      ++found;
    }
    ASSERT_GE(found, 25) << scale;
    const Eigen::Vector2d mean = sum / found;
    // In pixels of the image SIFT ran on: uncorrected, the mean is (0.25, 0.25).
    EXPECT_LT(mean.cwiseAbs().maxCoeff() * scale, 0.05) << scale << ": " << mean.transpose();
  }
}

TEST(FeatureMatching, UnrelatedImagesGiveNoVerifiedMatches) {
  const FeatureSet fa = DetectSift(TexturedImage(320, 240, 1), SiftOptions());
  const FeatureSet fb = DetectSift(TexturedImage(320, 240, 2), SiftOptions());
  MatchSummary summary;
  const std::vector<FeatureMatch> matches = MatchAndVerify(fa, fb, MatchOptions(), &summary);
  // A few chance matches pass the ratio test; a fundamental matrix gathering min_matches of them
  // should not exist.
  EXPECT_LT(summary.raw, 60);
  EXPECT_LT(matches.size(), 30u);
}

TEST(FeatureMatching, DetectionIsDeterministic) {
  const ColorImage a = TexturedImage(200, 150, 3);
  const FeatureSet f1 = DetectSift(a, SiftOptions());
  const FeatureSet f2 = DetectSift(a, SiftOptions());
  ASSERT_EQ(f1.size(), f2.size());
  EXPECT_EQ(f1.xy, f2.xy);
  EXPECT_EQ(f1.descriptors, f2.descriptors);
}

TEST(FeatureMatching, RootSiftDescriptorsHaveUnitLength) {
  const FeatureSet f = DetectSift(TexturedImage(200, 150, 4), SiftOptions());
  ASSERT_GT(f.size(), 10u);
  for (Eigen::Index i = 0; i < f.descriptors.rows(); ++i) {
    EXPECT_NEAR(f.descriptors.row(i).norm(), 1.0, 1e-4);
  }
}

// A view of two walls: depth `near` left of column `step`, `far` right of it.
render::SplatOutput StepView(int width, int height, int step, float near, float far) {
  render::SplatOutput view;
  view.rgb = TexturedImage(width, height, 5);
  view.depth = render::Image<float>(width, height, near);
  view.index = render::Image<int32_t>(width, height, 0);
  view.mask = render::Image<uint8_t>(width, height, 1);
  for (int y = 0; y < height; ++y) {
    for (int x = step; x < width; ++x) view.depth(x, y) = far;
  }
  return view;
}

TEST(DepthEdges, StepIsMaskedWithinTheRadius) {
  const render::SplatOutput view = StepView(120, 80, 60, 2.0f, 6.0f);
  DepthEdgeOptions options;
  options.dilation_radius = 3;
  const render::Image<uint8_t> allowed = SyntheticKeypointMask(view, options);
  for (int y = 10; y < 70; ++y) {
    // Canny puts the edge on one side of the step; the dilation covers radius 3 around it.
    for (int x = 58; x <= 61; ++x) EXPECT_EQ(allowed(x, y), 0) << x << "," << y;
    for (int x = 0; x < 50; ++x) EXPECT_EQ(allowed(x, y), 1) << x << "," << y;
    for (int x = 70; x < 120; ++x) EXPECT_EQ(allowed(x, y), 1) << x << "," << y;
  }
}

TEST(DepthEdges, SmoothSlopeAndSmallStepsKeepEveryPixel) {
  render::SplatOutput view = StepView(120, 80, 60, 4.0f, 4.04f);  // a 1 % step: below canny_low
  for (int y = 0; y < 80; ++y) {
    for (int x = 0; x < 120; ++x) view.depth(x, y) *= 1.0f + 0.002f * static_cast<float>(x);
  }
  const render::Image<uint8_t> allowed = SyntheticKeypointMask(view, DepthEdgeOptions());
  for (uint8_t a : allowed.pixels) ASSERT_EQ(a, 1);
}

TEST(DepthEdges, FilledAndEmptyPixelsAreNotAllowed) {
  render::SplatOutput view = StepView(60, 40, 60, 3.0f, 3.0f);  // one plane, no step
  for (int y = 0; y < 40; ++y) view.mask(10, y) = 0;            // filled column
  for (int y = 0; y < 40; ++y) {
    for (int x = 40; x < 60; ++x) {
      view.depth(x, y) = std::numeric_limits<float>::infinity();  // sky
      view.mask(x, y) = 0;
    }
  }
  const render::Image<uint8_t> allowed = SyntheticKeypointMask(view, DepthEdgeOptions());
  EXPECT_EQ(allowed(10, 20), 0);
  EXPECT_EQ(allowed(20, 20), 1);
  EXPECT_EQ(allowed(37, 20), 0);  // next to the sky: an edge of depth
  EXPECT_EQ(allowed(50, 20), 0);
}

TEST(DepthEdges, FilterRemovesKeypointsNearTheStepAndKeepsOthers) {
  const render::SplatOutput view = StepView(320, 240, 160, 2.0f, 5.0f);
  const FeatureSet all = DetectSift(view.rgb, SiftOptions());
  const render::Image<uint8_t> allowed = SyntheticKeypointMask(view, DepthEdgeOptions());
  const FeatureSet kept = FilterFeatures(all, allowed);
  int near_before = 0;
  for (const Eigen::Vector2d& xy : all.xy) near_before += std::abs(xy.x() - 160.0) < 3.0;
  ASSERT_GT(near_before, 0) << "the texture should give keypoints near the step";
  EXPECT_LT(kept.size(), all.size());
  EXPECT_GT(kept.size(), all.size() * 9 / 10);
  for (size_t i = 0; i < kept.size(); ++i) {
    EXPECT_GE(std::abs(kept.xy[i].x() - 160.0), 3.0) << kept.xy[i].transpose();
    // Descriptors follow their keypoints.
    bool found = false;
    for (size_t j = 0; j < all.size() && !found; ++j) {
      found = all.xy[j] == kept.xy[i] && all.descriptors.row(static_cast<Eigen::Index>(j)) ==
                                             kept.descriptors.row(static_cast<Eigen::Index>(i));
    }
    EXPECT_TRUE(found);
  }
}

TEST(FeatureMatching, OptionsAreChecked) {
  SiftOptions sift;
  sift.max_features = -1;
  EXPECT_THROW(sift.Check(), std::invalid_argument);
  MatchOptions match;
  match.ratio = 1.5;
  EXPECT_THROW(match.Check(), std::invalid_argument);
  DepthEdgeOptions edges;
  edges.canny_high = 0.01;
  EXPECT_THROW(edges.Check(), std::invalid_argument);
  EXPECT_THROW(DetectSift(ColorImage(), SiftOptions()), std::invalid_argument);
}

}  // namespace
}  // namespace scanmerge::pipeline
