#include "pipeline/match_figures.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace scanmerge::pipeline {
namespace {

cv::Mat ToMat(const render::Image<geom::Rgb8>& image) {
  cv::Mat mat(image.height, image.width, CV_8UC3);
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) {
      const geom::Rgb8& c = image(x, y);
      mat.at<cv::Vec3b>(y, x) = cv::Vec3b(c[0], c[1], c[2]);
    }
  }
  return mat;
}

render::Image<geom::Rgb8> FromMat(const cv::Mat& mat) {
  render::Image<geom::Rgb8> image(mat.cols, mat.rows, {0, 0, 0});
  for (int y = 0; y < mat.rows; ++y) {
    for (int x = 0; x < mat.cols; ++x) {
      const cv::Vec3b& c = mat.at<cv::Vec3b>(y, x);
      image(x, y) = {c[0], c[1], c[2]};
    }
  }
  return image;
}

// A colour from near (red) through green to far (blue), t in [0, 1].
cv::Vec3b RangeColor(double t) {
  t = std::clamp(t, 0.0, 1.0);
  const double r = std::clamp(1.5 - std::abs(4.0 * t - 0.5), 0.0, 1.0);
  const double g = std::clamp(1.5 - std::abs(4.0 * t - 2.0), 0.0, 1.0);
  const double b = std::clamp(1.5 - std::abs(4.0 * t - 3.5), 0.0, 1.0);
  return cv::Vec3b(static_cast<uint8_t>(255 * r), static_cast<uint8_t>(255 * g),
                   static_cast<uint8_t>(255 * b));
}

}  // namespace

render::Image<geom::Rgb8> DrawMatches(const render::Image<geom::Rgb8>& synthetic,
                                      const render::Image<geom::Rgb8>& captured,
                                      std::span<const Eigen::Vector2d> xy_synthetic,
                                      std::span<const Eigen::Vector2d> xy_captured) {
  if (synthetic.empty() || captured.empty()) {
    throw std::invalid_argument("DrawMatches: empty image");
  }
  if (xy_synthetic.size() != xy_captured.size()) {
    throw std::invalid_argument("DrawMatches: keypoint lists differ in length");
  }
  const int height = std::max(synthetic.height, captured.height);
  const double scale_s = static_cast<double>(height) / synthetic.height;
  const double scale_c = static_cast<double>(height) / captured.height;
  cv::Mat left, right;
  cv::resize(ToMat(synthetic), left,
             cv::Size(static_cast<int>(std::lround(synthetic.width * scale_s)), height), 0, 0,
             cv::INTER_LINEAR);
  cv::resize(ToMat(captured), right,
             cv::Size(static_cast<int>(std::lround(captured.width * scale_c)), height), 0, 0,
             cv::INTER_LINEAR);
  cv::Mat canvas;
  cv::hconcat(left, right, canvas);
  const int radius = std::max(2, height / 150);
  for (size_t i = 0; i < xy_synthetic.size(); ++i) {
    // Pixel coordinates (centre of the top-left pixel at 0.5) to OpenCV's (at 0).
    const cv::Point2d a((xy_synthetic[i].x()) * scale_s - 0.5,
                        (xy_synthetic[i].y()) * scale_s - 0.5);
    const cv::Point2d b(xy_captured[i].x() * scale_c - 0.5 + left.cols,
                        xy_captured[i].y() * scale_c - 0.5);
    const cv::Vec3b c = RangeColor(static_cast<double>(i % 16) / 15.0);
    const cv::Scalar color(c[0], c[1], c[2]);
    cv::line(canvas, a, b, color, 1, cv::LINE_AA);
    cv::circle(canvas, a, radius, color, 1, cv::LINE_AA);
    cv::circle(canvas, b, radius, color, 1, cv::LINE_AA);
  }
  return FromMat(canvas);
}

render::Image<geom::Rgb8> OverlayScan(const render::Image<geom::Rgb8>& captured,
                                      const geom::Camera& camera, const geom::Rigid3& cam_from_sfm,
                                      const geom::Sim3& sfm_from_scan,
                                      const geom::PointCloud& points_in_scan, double opacity,
                                      OverlaySummary* summary) {
  if (captured.width != static_cast<int>(camera.width) ||
      captured.height != static_cast<int>(camera.height)) {
    throw std::invalid_argument("OverlayScan: the image is not the camera's size");
  }
  if (!(opacity >= 0.0 && opacity <= 1.0)) {
    throw std::invalid_argument("OverlayScan: opacity must be in [0, 1]");
  }
  const int w = captured.width;
  const int h = captured.height;
  // cam_from_scan as one similarity: x_cam = s R_c R x + R_c t + t_c.
  const geom::Sim3 cam_from_scan = geom::Sim3(cam_from_sfm) * sfm_from_scan;
  const Eigen::Matrix3d sr = cam_from_scan.scale * cam_from_scan.rotation.toRotationMatrix();
  render::Image<float> depth(w, h, std::numeric_limits<float>::infinity());
  OverlaySummary counts;
  for (const Eigen::Vector3f& p : points_in_scan.xyz) {
    const Eigen::Vector3d x = sr * p.cast<double>() + cam_from_scan.translation;
    if (!(x.z() > 1e-3) || !x.allFinite()) continue;
    const Eigen::Vector2d uv = camera.ImgFromCam(x);
    if (!(uv.x() >= 0.0 && uv.y() >= 0.0 && uv.x() < w && uv.y() < h)) continue;
    ++counts.projected;
    float& d = depth(static_cast<int>(uv.x()), static_cast<int>(uv.y()));
    d = std::min(d, static_cast<float>(x.norm()));
  }
  std::vector<float> finite;
  for (float d : depth.pixels) {
    if (std::isfinite(d)) finite.push_back(d);
  }
  render::Image<geom::Rgb8> out = captured;
  counts.visible = static_cast<int64_t>(finite.size());
  if (!finite.empty()) {
    std::sort(finite.begin(), finite.end());
    const double near = finite[finite.size() / 50];
    const double far = finite[finite.size() - 1 - finite.size() / 50];
    const double span = std::max(far - near, 1e-6);
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        const float d = depth(x, y);
        if (!std::isfinite(d)) continue;
        const cv::Vec3b c = RangeColor((d - near) / span);
        geom::Rgb8& pixel = out(x, y);
        for (int k = 0; k < 3; ++k) {
          pixel[k] = static_cast<uint8_t>(std::lround((1.0 - opacity) * pixel[k] + opacity * c[k]));
        }
      }
    }
  }
  if (summary != nullptr) *summary = counts;
  return out;
}

}  // namespace scanmerge::pipeline
