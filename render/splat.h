// Point splatting, the backend-neutral part: laser points projected into pinhole views through a
// z-buffer, giving per view the colour, depth and index of the point that won each pixel (the
// ground-view cube faces and the aerial views of Sec. III-B of the paper are made this way). The
// CPU splatter (cpu_splatter.h) and the GL one follow the rule below operation for operation, so
// that they agree pixel for pixel.
//
// The rasterization rule. A point p (float, scan frame) goes into a view through SplatProjection's
// floats R, t, fx, fy, cx, cy in IEEE single precision, round to nearest, without fused
// multiply-add and in exactly this order:
//   x = ((R00 * p.x + R01 * p.y) + R02 * p.z) + t0      (y with row 1, z with row 2)
//   u = fx * (x / z) + cx                                (v = fy * (y / z) + cy)
// It lands iff near_z < z < +inf, 0 <= u <= width and 0 <= v <= height (a NaN anywhere fails), and
// then covers exactly one pixel: (min(floor(u), width - 1), min(floor(v), height - 1)). The pixel
// centre of the top-left pixel is (0.5, 0.5), as in COLMAP. The right and bottom borders belong to
// the last column and row so that the six closed faces of a cube map leave no direction out: a
// point on a cube edge lands on both faces, one on a corner on all three.
// Of the points landing on a pixel the one with the smallest z wins; equal z (the same float) goes
// to the lower point index. So the images depend neither on the order the points come in, nor on
// how they are chunked, nor on the thread count. Points with a non-finite coordinate never land.
//
// A GL_POINTS backend gets the same pixels by computing u, v in the vertex shader with this formula
// (`precise`, so that no multiply-add is fused, and these floats as uniforms), then emitting the
// vertex at the centre of pixel (px, py), NDC ((2 px + 1) / width - 1, 1 - (2 py + 1) / height),
// with point size 1, so that the rasterizer's own snapping plays no part. Its depth test keeps the
// rule with a 32-bit float depth attachment, gl_FragDepth = z * 2^-k (exact for z < 2^k) and
// GL_LESS, drawing points in increasing index so that the first of equal z stays.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "geom/camera.h"
#include "geom/point_cloud.h"
#include "geom/rigid3.h"
#include "render/image.h"

namespace scanmerge::render {

// One view to splat into: a pinhole camera (SIMPLE_PINHOLE or PINHOLE; distortion is rejected) at a
// pose in the scan frame.
struct SplatView {
  geom::Camera camera;
  geom::Rigid3 cam_from_scan;
};

struct SplatOptions {
  // Points with z <= near_z (metres, in the camera frame) are dropped: behind the camera, or so
  // near it that x / z means nothing.
  float near_z = 1e-3f;
  // Threads; 0 uses every hardware thread. The images do not depend on it.
  int threads = 0;

  // Throws std::invalid_argument unless near_z is finite and > 0 and threads >= 0.
  void Check() const {
    if (!(near_z > 0.0f && near_z < std::numeric_limits<float>::infinity())) {
      throw std::invalid_argument("SplatOptions: near_z must be finite and > 0");
    }
    if (threads < 0) throw std::invalid_argument("SplatOptions: threads must be >= 0");
  }
};

// The floats every backend projects with, made once per view from the double pose and intrinsics.
struct SplatProjection {
  std::array<float, 9> rotation{};  // cam_from_scan, row-major
  std::array<float, 3> translation{};
  float fx = 0, fy = 0, cx = 0, cy = 0;
  int width = 0;
  int height = 0;
  float near_z = 1e-3f;

  // GCC contracts a * b + c into a fused multiply-add whenever the target has one (-march=native,
  // say), which would change the floats; contraction is off for these two functions.
#pragma GCC push_options
#pragma GCC optimize("fp-contract=off")
  // The rotation matrix of the quaternion rounded to float, with entries below 1e-12 in magnitude
  // set to zero: quaternion round-off leaves about 2e-16 where an axis-aligned view such as a cube
  // face has 0, and exact zeros make points on face edges land as the rule says. Throws
  // std::invalid_argument for a camera that is not valid, not pinhole, has a focal length <= 0 or a
  // side outside [1, 2^20], and for a non-finite pose or values beyond float.
  static SplatProjection FromView(const SplatView& view, float near_z) {
    const geom::Camera& camera = view.camera;
    const std::string name = "SplatProjection: camera " + std::to_string(camera.camera_id);
    if (!camera.IsValid()) throw std::invalid_argument(name + " has bad parameters for its model");
    if (camera.HasDistortion()) {
      throw std::invalid_argument(name + " is not SIMPLE_PINHOLE or PINHOLE");
    }
    constexpr uint64_t kMaxSide = uint64_t{1} << 20;
    if (camera.width < 1 || camera.height < 1 || camera.width > kMaxSide ||
        camera.height > kMaxSide) {
      throw std::invalid_argument(name + " must be 1 to 2^20 pixels wide and high");
    }
    const geom::Rigid3& pose = view.cam_from_scan;
    if (!pose.rotation.coeffs().allFinite() || !pose.translation.allFinite()) {
      throw std::invalid_argument(name + " has a non-finite pose");
    }
    SplatProjection projection;
    const Eigen::Matrix3d rotation = pose.rotation.toRotationMatrix();
    for (int i = 0; i < 9; ++i) {
      const double r = rotation(i / 3, i % 3);
      projection.rotation[i] = std::abs(r) < 1e-12 ? 0.0f : static_cast<float>(r);
    }
    auto to_float = [&](double value) {
      const float f = static_cast<float>(value);
      if (!std::isfinite(f)) throw std::invalid_argument(name + " has values beyond float");
      return f;
    };
    for (int i = 0; i < 3; ++i) projection.translation[i] = to_float(pose.translation[i]);
    projection.fx = to_float(camera.FocalX());
    projection.fy = to_float(camera.FocalY());
    projection.cx = to_float(camera.PrincipalX());
    projection.cy = to_float(camera.PrincipalY());
    if (!(projection.fx > 0.0f && projection.fy > 0.0f)) {
      throw std::invalid_argument(name + " has a focal length <= 0");
    }
    projection.width = static_cast<int>(camera.width);
    projection.height = static_cast<int>(camera.height);
    projection.near_z = near_z;
    return projection;
  }

  // The rule above: true when the point lands, with its pixel and z.
  bool Project(const Eigen::Vector3f& p, int* px, int* py, float* z) const {
    const std::array<float, 9>& r = rotation;
    const float x = ((r[0] * p.x() + r[1] * p.y()) + r[2] * p.z()) + translation[0];
    const float y = ((r[3] * p.x() + r[4] * p.y()) + r[5] * p.z()) + translation[1];
    const float depth = ((r[6] * p.x() + r[7] * p.y()) + r[8] * p.z()) + translation[2];
    const float u = fx * (x / depth) + cx;
    const float v = fy * (y / depth) + cy;
    if (!(depth > near_z && depth < std::numeric_limits<float>::infinity() && u >= 0.0f &&
          u <= static_cast<float>(width) && v >= 0.0f && v <= static_cast<float>(height))) {
      return false;
    }
    *px = std::min(static_cast<int>(u), width - 1);  // u >= 0: truncation is floor
    *py = std::min(static_cast<int>(v), height - 1);
    *z = depth;
    return true;
  }
#pragma GCC pop_options
};

// The images of one view. A real pixel is one a point landed on.
struct SplatOutput {
  Image<geom::Rgb8> rgb;  // colour of the winning point; (0, 0, 0) where none
  Image<float> depth;     // z of the winning point in the camera frame, metres; +inf where none
  Image<int32_t> index;   // index of the winning point; -1 where none
  Image<uint8_t> mask;    // 1: real pixel; 0: empty, or filled by FillHoles (hole_fill.h)
};

struct SplatSummary {
  int64_t points = 0;   // points added
  int64_t landed = 0;   // (point, view) pairs that landed on a pixel, winning or not
  int64_t covered = 0;  // real pixels, over all views
};

// A splatter renders a frame in three steps: Begin with the views, Add the points in any number of
// chunks (each with the index of its first point, so that indices run on across chunks), Finish.
// Only one chunk's points need be in memory at a time, so scans of any size go through.
class Splatter {
 public:
  virtual ~Splatter() = default;

  // Starts a frame. The images of views[i] go to (*outputs)[i]; outputs is resized to the views,
  // its images are reused where their sizes already fit, and it must stay alive and untouched
  // until Finish. Throws std::invalid_argument for a view SplatProjection::FromView rejects.
  virtual void Begin(std::span<const SplatView> views, std::vector<SplatOutput>* outputs) = 0;
  // Splats points[i] with colors[i] as point first_index + i. Indices must be unique within the
  // frame for the tie rule to mean anything. Throws std::invalid_argument for spans of different
  // lengths, first_index < 0 or an index beyond 2^31 - 1; std::logic_error outside Begin..Finish.
  virtual void Add(std::span<const Eigen::Vector3f> points_in_scan,
                   std::span<const geom::Rgb8> colors, int64_t first_index) = 0;
  // Completes the images (pixels no point landed on get the sentinels) and ends the frame.
  virtual SplatSummary Finish() = 0;

  // One chunk: Begin, Add(points, colors, 0), Finish.
  SplatSummary Render(std::span<const Eigen::Vector3f> points_in_scan,
                      std::span<const geom::Rgb8> colors, std::span<const SplatView> views,
                      std::vector<SplatOutput>* outputs) {
    Begin(views, outputs);
    Add(points_in_scan, colors, 0);
    return Finish();
  }
};

}  // namespace scanmerge::render
