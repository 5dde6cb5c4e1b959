#include "pipeline/feature_matching.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

namespace scanmerge::pipeline {
namespace {

// Canny works on 16-bit derivatives: log-depth steps are scaled so that a step of 1 is this much.
constexpr double kLogDepthScale = 1000.0;
// Pixels (of the image SIFT runs on) by which OpenCV's SIFT reports keypoints right of and below
// where they are; see DetectSift.
constexpr double kSiftUpscaleOffset = 0.25;

// OpenCV 4.6's SIFT takes 8-bit grey only (it converts to float itself, scaled as it expects).
cv::Mat Grey(const render::Image<geom::Rgb8>& image) {
  const cv::Mat rgb(image.height, image.width, CV_8UC3,
                    const_cast<geom::Rgb8*>(image.pixels.data()));
  cv::Mat grey;
  cv::cvtColor(rgb, grey, cv::COLOR_RGB2GRAY);
  return grey;
}

// OpenCV's descriptor matrix over our row-major descriptors, without a copy.
cv::Mat DescriptorView(const FeatureSet& features) {
  if (features.size() == 0) return cv::Mat();
  return cv::Mat(static_cast<int>(features.size()), 128, CV_32F,
                 const_cast<float*>(features.descriptors.data()));
}

// Best match of each query row whose ratio passes; -1 where it does not.
std::vector<int> RatioMatches(const cv::Mat& query, const cv::Mat& train, double ratio) {
  std::vector<int> best(static_cast<size_t>(query.rows), -1);
  if (query.rows == 0 || train.rows < 2) return best;
  cv::BFMatcher matcher(cv::NORM_L2, false);
  std::vector<std::vector<cv::DMatch>> knn;
  matcher.knnMatch(query, train, knn, 2);
  for (const std::vector<cv::DMatch>& candidates : knn) {
    if (candidates.size() < 2) continue;
    if (candidates[0].distance < ratio * candidates[1].distance) {
      best[static_cast<size_t>(candidates[0].queryIdx)] = candidates[0].trainIdx;
    }
  }
  return best;
}

}  // namespace

void SiftOptions::Check() const {
  if (max_features < 0) throw std::invalid_argument("SiftOptions: max_features must be >= 0");
  if (octave_layers < 1) throw std::invalid_argument("SiftOptions: octave_layers must be >= 1");
  if (!(contrast_threshold > 0.0) || !(edge_threshold > 0.0) || !(sigma > 0.0) ||
      !std::isfinite(contrast_threshold) || !std::isfinite(edge_threshold) ||
      !std::isfinite(sigma)) {
    throw std::invalid_argument("SiftOptions: thresholds and sigma must be finite and > 0");
  }
}

void DepthEdgeOptions::Check() const {
  if (!(canny_low > 0.0) || !(canny_high >= canny_low) || !std::isfinite(canny_high)) {
    throw std::invalid_argument("DepthEdgeOptions: need 0 < canny_low <= canny_high, finite");
  }
  if (dilation_radius < 0) {
    throw std::invalid_argument("DepthEdgeOptions: dilation_radius must be >= 0");
  }
}

void MatchOptions::Check() const {
  if (!(ratio > 0.0 && ratio <= 1.0)) throw std::invalid_argument("MatchOptions: ratio in (0, 1]");
  if (!(max_epipolar_error > 0.0) || !std::isfinite(max_epipolar_error)) {
    throw std::invalid_argument("MatchOptions: max_epipolar_error must be finite and > 0");
  }
  if (!(confidence > 0.0 && confidence < 1.0)) {
    throw std::invalid_argument("MatchOptions: confidence must be in (0, 1)");
  }
  if (max_iterations < 1) throw std::invalid_argument("MatchOptions: max_iterations must be >= 1");
  if (min_matches < 8) throw std::invalid_argument("MatchOptions: min_matches must be >= 8");
}

FeatureSet DetectSift(const render::Image<geom::Rgb8>& image, const SiftOptions& options,
                      double scale) {
  options.Check();
  if (image.empty()) throw std::invalid_argument("DetectSift: empty image");
  if (!(scale > 0.0 && scale <= 1.0))
    throw std::invalid_argument("DetectSift: scale not in (0, 1]");
  cv::Mat grey = Grey(image);
  if (scale < 1.0) {
    const cv::Size size(std::max(1, static_cast<int>(std::lround(image.width * scale))),
                        std::max(1, static_cast<int>(std::lround(image.height * scale))));
    cv::resize(grey, grey, size, 0, 0, cv::INTER_AREA);
  }
  // Pixel coordinates with the image spanning [0, width] scale exactly.
  const double to_full_x = static_cast<double>(image.width) / grey.cols;
  const double to_full_y = static_cast<double>(image.height) / grey.rows;
  const cv::Ptr<cv::SIFT> sift =
      cv::SIFT::create(options.max_features, options.octave_layers, options.contrast_threshold,
                       options.edge_threshold, options.sigma);
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;
  sift->detectAndCompute(grey, cv::noArray(), keypoints, descriptors);
  FeatureSet out;
  out.xy.reserve(keypoints.size());
  out.descriptors.resize(static_cast<Eigen::Index>(keypoints.size()), 128);
  for (size_t i = 0; i < keypoints.size(); ++i) {
    // OpenCV puts the centre of the top-left pixel at (0, 0); COLMAP at (0.5, 0.5). Its SIFT also
    // reports every keypoint a quarter pixel right of and below where it is: its first octave is
    // the image doubled by centre-aligned bilinear resizing, where pixel x_d lies at x_d / 2 - 1/4
    // of the input, and it halves x_d alone (OpenCV's enable_precise_upscale, off by default,
    // exists for this). Left in, the offset cancels between two upright images at the same scale,
    // but a cube face on its side or upside down turns it against the photo's: 1.5 px of a
    // ground image.
    out.xy.emplace_back((keypoints[i].pt.x - kSiftUpscaleOffset + 0.5) * to_full_x,
                        (keypoints[i].pt.y - kSiftUpscaleOffset + 0.5) * to_full_y);
    const float* d = descriptors.ptr<float>(static_cast<int>(i));
    Eigen::Map<const Eigen::Matrix<float, 1, 128>> row(d);
    if (options.root_sift) {
      const float l1 = row.cwiseAbs().sum();
      out.descriptors.row(static_cast<Eigen::Index>(i)) =
          l1 > 0.0f ? (row / l1).cwiseSqrt().eval() : row.eval();
    } else {
      out.descriptors.row(static_cast<Eigen::Index>(i)) = row;
    }
  }
  return out;
}

render::Image<uint8_t> SyntheticKeypointMask(const render::SplatOutput& view,
                                             const DepthEdgeOptions& options) {
  options.Check();
  const int w = view.depth.width;
  const int h = view.depth.height;
  if (view.mask.width != w || view.mask.height != h) {
    throw std::invalid_argument("SyntheticKeypointMask: depth and mask differ in size");
  }
  render::Image<uint8_t> allowed(w, h, 0);
  if (w == 0 || h == 0) return allowed;

  // Log depth, with empty pixels set beyond the farthest depth by a clear step (a factor of 4).
  float max_log = -std::numeric_limits<float>::infinity();
  for (float d : view.depth.pixels) {
    if (std::isfinite(d) && d > 0.0f) max_log = std::max(max_log, std::log(d));
  }
  if (!std::isfinite(max_log)) return allowed;  // nothing seen
  const float far_log = max_log + std::log(4.0f);
  cv::Mat log_depth(h, w, CV_32F);
  for (int y = 0; y < h; ++y) {
    float* row = log_depth.ptr<float>(y);
    for (int x = 0; x < w; ++x) {
      const float d = view.depth(x, y);
      row[x] = std::isfinite(d) && d > 0.0f ? std::log(d) : far_log;
    }
  }
  // The 3x3 Sobel kernel answers 4 to a unit step between neighbours.
  cv::Mat dx, dy, dx16, dy16, edges;
  cv::Sobel(log_depth, dx, CV_32F, 1, 0, 3, 1.0, 0.0, cv::BORDER_REPLICATE);
  cv::Sobel(log_depth, dy, CV_32F, 0, 1, 3, 1.0, 0.0, cv::BORDER_REPLICATE);
  dx.convertTo(dx16, CV_16S, kLogDepthScale / 4.0);
  dy.convertTo(dy16, CV_16S, kLogDepthScale / 4.0);
  cv::Canny(dx16, dy16, edges, options.canny_low * kLogDepthScale,
            options.canny_high * kLogDepthScale, true);
  if (options.dilation_radius > 0) {
    const int size = 2 * options.dilation_radius + 1;
    cv::dilate(edges, edges, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(size, size)));
  }
  for (int y = 0; y < h; ++y) {
    const uint8_t* edge_row = edges.ptr<uint8_t>(y);
    for (int x = 0; x < w; ++x) {
      allowed(x, y) = view.mask(x, y) != 0 && edge_row[x] == 0 ? 1 : 0;
    }
  }
  return allowed;
}

FeatureSet FilterFeatures(const FeatureSet& features, const render::Image<uint8_t>& allowed) {
  std::vector<Eigen::Index> keep;
  for (size_t i = 0; i < features.size(); ++i) {
    const int x = static_cast<int>(std::floor(features.xy[i].x()));
    const int y = static_cast<int>(std::floor(features.xy[i].y()));
    if (x >= 0 && y >= 0 && x < allowed.width && y < allowed.height && allowed(x, y) != 0) {
      keep.push_back(static_cast<Eigen::Index>(i));
    }
  }
  FeatureSet out;
  out.xy.reserve(keep.size());
  out.descriptors.resize(static_cast<Eigen::Index>(keep.size()), 128);
  for (size_t k = 0; k < keep.size(); ++k) {
    out.xy.push_back(features.xy[static_cast<size_t>(keep[k])]);
    out.descriptors.row(static_cast<Eigen::Index>(k)) = features.descriptors.row(keep[k]);
  }
  return out;
}

std::vector<FeatureMatch> MatchDescriptors(const FeatureSet& a, const FeatureSet& b,
                                           const MatchOptions& options) {
  options.Check();
  const cv::Mat da = DescriptorView(a);
  const cv::Mat db = DescriptorView(b);
  const std::vector<int> a_to_b = RatioMatches(da, db, options.ratio);
  std::vector<int> b_to_a;
  if (options.mutual) b_to_a = RatioMatches(db, da, options.ratio);
  std::vector<FeatureMatch> out;
  for (size_t i = 0; i < a_to_b.size(); ++i) {
    const int j = a_to_b[i];
    if (j < 0) continue;
    if (options.mutual && b_to_a[static_cast<size_t>(j)] != static_cast<int>(i)) continue;
    out.push_back({static_cast<int>(i), j});
  }
  return out;
}

std::vector<FeatureMatch> VerifyMatches(const FeatureSet& a, const FeatureSet& b,
                                        const std::vector<FeatureMatch>& matches,
                                        const MatchOptions& options) {
  options.Check();
  if (static_cast<int>(matches.size()) < options.min_matches) return {};
  std::vector<cv::Point2d> pa, pb;
  pa.reserve(matches.size());
  pb.reserve(matches.size());
  for (const FeatureMatch& m : matches) {
    const Eigen::Vector2d& xa = a.xy.at(static_cast<size_t>(m.index_a));
    const Eigen::Vector2d& xb = b.xy.at(static_cast<size_t>(m.index_b));
    pa.emplace_back(xa.x(), xa.y());
    pb.emplace_back(xb.x(), xb.y());
  }
  cv::Mat inlier_mask;
  cv::Mat fundamental;
  try {
    fundamental = cv::findFundamentalMat(pa, pb, cv::USAC_MAGSAC, options.max_epipolar_error,
                                         options.confidence, options.max_iterations, inlier_mask);
  } catch (const cv::Exception&) {
    return {};  // degenerate input: OpenCV refuses it rather than returning no model
  }
  if (fundamental.empty() || inlier_mask.empty()) return {};
  std::vector<FeatureMatch> out;
  for (size_t i = 0; i < matches.size(); ++i) {
    if (inlier_mask.at<uint8_t>(static_cast<int>(i)) != 0) out.push_back(matches[i]);
  }
  if (static_cast<int>(out.size()) < options.min_matches) return {};
  return out;
}

std::vector<FeatureMatch> MatchAndVerify(const FeatureSet& a, const FeatureSet& b,
                                         const MatchOptions& options, MatchSummary* summary) {
  const std::vector<FeatureMatch> raw = MatchDescriptors(a, b, options);
  std::vector<FeatureMatch> verified = VerifyMatches(a, b, raw, options);
  if (summary != nullptr) {
    summary->raw = static_cast<int>(raw.size());
    summary->verified = static_cast<int>(verified.size());
  }
  return verified;
}

}  // namespace scanmerge::pipeline
