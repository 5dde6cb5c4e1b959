#include "sim/sfm_simulator.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <map>
#include <numeric>
#include <random>
#include <stdexcept>
#include <string>
#include <thread>

#include <spdlog/spdlog.h>
#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>

#include "optimize/generalized_ba.h"
#include "render/parallel.h"
#include "sim/descriptor_neighbours.h"

namespace scanmerge::sim {
namespace {

constexpr int kCoarseFactor = 8;  // coarse depth maps for pair selection
constexpr int kOverlapSamples = 100;

struct Feature {
  Eigen::Vector2d xy;     // COLMAP pixel coordinates (top-left pixel centre at 0.5, 0.5)
  float size = 0.0f;      // SIFT keypoint diameter, px
  Eigen::Vector3d world;  // true surface point; NaN where the sky was seen
  int32_t face = -1;
  geom::Rgb8 color{0, 0, 0};
  bool HasPoint() const { return std::isfinite(world.x()); }
};

struct ImageData {
  bool filled = false;  // false: a slot of ResizeImages that SetImage has not filled yet
  CapturedView view;
  std::vector<Feature> features;
  // SIFT descriptors, kSiftDescriptorSize bytes per feature: OpenCV rounds SIFT's descriptor to
  // integers 0..255 whether it hands out float or 8-bit ones, so bytes lose nothing.
  std::vector<uint8_t> descriptors;
  render::Image<float> coarse_depth;
};

struct Match {
  int a, b;  // feature indices
  bool correct;
};

struct PairMatches {
  int image_a, image_b;
  std::vector<Match> matches;
  size_t num_candidates = 0;  // passed ratio and mutual tests
};

// Projects a world point; false when behind the camera.
bool Project(const CapturedView& view, const Eigen::Vector3d& world, Eigen::Vector2d* xy,
             double* depth) {
  const Eigen::Vector3d in_cam = view.cam_from_world * world;
  if (in_cam.z() <= 1e-6) return false;
  *xy = view.camera.ImgFromCam(in_cam);
  *depth = in_cam.z();
  return true;
}

bool InImage(const geom::Camera& camera, const Eigen::Vector2d& xy) {
  return xy.x() >= 0 && xy.y() >= 0 && xy.x() < camera.width && xy.y() < camera.height;
}

// A ball holding points, to rule out at once the cameras that see none of them.
struct Ball {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double radius = 0.0;
};

Ball BoundingBall(const std::vector<const Feature*>& features) {
  Ball ball;
  for (const Feature* f : features) ball.centre += f->world;
  ball.centre /= static_cast<double>(features.size());
  for (const Feature* f : features)
    ball.radius = std::max(ball.radius, (f->world - ball.centre).norm());
  return ball;
}

// True when no point of the ball can pass Project and InImage for a pinhole camera: the ball lies
// wholly behind the camera, or wholly beyond one of the four planes through the centre that bound
// the image (x < 0, x > width, y < 0, y > height). The margin (1 mm) is far above the rounding of
// those tests, so a camera ruled out here really counts none of the points.
bool OutsideView(const CapturedView& view, const Ball& ball) {
  const geom::Camera& camera = view.camera;
  if (camera.HasDistortion()) return false;
  constexpr double kMargin = 1e-3;
  const Eigen::Vector3d c = view.cam_from_world * ball.centre;
  const double reach = ball.radius + kMargin;
  if (c.z() + reach < 1e-6) return true;
  const double fx = camera.FocalX(), fy = camera.FocalY();
  const double cx = camera.PrincipalX(), cy = camera.PrincipalY();
  const double w = static_cast<double>(camera.width), h = static_cast<double>(camera.height);
  // Each plane n . p = 0 with the image on its positive side.
  const Eigen::Vector3d planes[4] = {
      {fx, 0.0, cx}, {-fx, 0.0, w - cx}, {0.0, fy, cy}, {0.0, -fy, h - cy}};
  for (const Eigen::Vector3d& n : planes) {
    if (n.dot(c) < -reach * n.norm()) return true;
  }
  return false;
}

// Pixel fundamental matrix x_b^T F x_a = 0 from the true poses.
Eigen::Matrix3d FundamentalMatrix(const CapturedView& a, const CapturedView& b) {
  const geom::Rigid3 b_from_a = b.cam_from_world * a.cam_from_world.Inverse();
  const Eigen::Vector3d t = b_from_a.translation;
  Eigen::Matrix3d tx;
  tx << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  const Eigen::Matrix3d essential = tx * b_from_a.rotation.toRotationMatrix();
  return b.camera.CalibrationMatrix().transpose().inverse() * essential *
         a.camera.CalibrationMatrix().inverse();
}

double LineDistance(const Eigen::Vector3d& line, const Eigen::Vector2d& xy) {
  return std::abs(line.x() * xy.x() + line.y() * xy.y() + line.z()) /
         std::hypot(line.x(), line.y());
}

// Mutual nearest neighbours by descriptor distance that pass Lowe's ratio test both ways.
// Exhaustive, so the ratio test sees every feature of the other image, as real matching does;
// returns pairs (feature of a, feature of b), ascending in a.
std::vector<std::pair<int, int>> MutualRatioMatches(const ImageData& a, const ImageData& b,
                                                    double ratio) {
  const int na = static_cast<int>(a.features.size()), nb = static_cast<int>(b.features.size());
  std::vector<std::pair<int, int>> matches;
  if (na < 2 || nb < 2) return matches;
  thread_local std::vector<NearestDescriptors> of_a, of_b;
  DescriptorNeighbours(a.descriptors, b.descriptors, &of_a, &of_b);
  // The distances are integers below 2^24, so as floats they are exact and the test is the one a
  // float distance matrix gives.
  const float ratio2 = static_cast<float>(ratio * ratio);
  auto passes = [&](const NearestDescriptors& n) {
    return static_cast<float>(n.best) < ratio2 * static_cast<float>(n.second);
  };
  for (int i = 0; i < na; ++i) {
    const int j = of_a[i].arg;
    if (passes(of_a[i]) && passes(of_b[j]) && of_b[j].arg == i) matches.push_back({i, j});
  }
  return matches;
}

// Whether features fa (in a) and fb (in b) see the same surface point.
bool SamePoint(const ImageData& a, const Feature& fa, const ImageData& b, const Feature& fb,
               double tolerance) {
  if (!fa.HasPoint() || !fb.HasPoint()) return false;
  Eigen::Vector2d xy;
  double depth;
  if (!Project(b.view, fa.world, &xy, &depth) || (xy - fb.xy).norm() > tolerance) return false;
  if (!Project(a.view, fb.world, &xy, &depth) || (xy - fa.xy).norm() > tolerance) return false;
  return true;
}

struct UnionFind {
  std::vector<uint32_t> parent;
  explicit UnionFind(size_t n) : parent(n) { std::iota(parent.begin(), parent.end(), 0u); }
  uint32_t Find(uint32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  }
  void Union(uint32_t a, uint32_t b) {
    a = Find(a);
    b = Find(b);
    if (a != b)
      parent[std::max(a, b)] = std::min(a, b);  // the smaller id is the root: order-independent
  }
};

struct Observation {
  int image;
  int feature;
  Eigen::Vector2d xy;  // observed, noisy
};

// Linear (DLT) triangulation refined by Gauss-Newton on the reprojection error.
bool Triangulate(const std::vector<Observation>& obs, const std::vector<geom::Rigid3>& poses,
                 const std::vector<ImageData>& images, Eigen::Vector3d* point) {
  Eigen::MatrixXd a(2 * obs.size(), 4);
  for (size_t k = 0; k < obs.size(); ++k) {
    const geom::Camera& camera = images[obs[k].image].view.camera;
    const Eigen::Vector2d n = camera.CamFromImg(obs[k].xy);
    const Eigen::Matrix<double, 3, 4> p = poses[obs[k].image].ToMatrix3x4();
    a.row(2 * k) = n.x() * p.row(2) - p.row(0);
    a.row(2 * k + 1) = n.y() * p.row(2) - p.row(1);
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(a, Eigen::ComputeFullV);
  const Eigen::Vector4d h = svd.matrixV().col(3);
  if (std::abs(h.w()) < 1e-12) return false;
  Eigen::Vector3d x = h.head<3>() / h.w();
  for (int iter = 0; iter < 8; ++iter) {
    Eigen::Matrix3d jtj = Eigen::Matrix3d::Zero();
    Eigen::Vector3d jtr = Eigen::Vector3d::Zero();
    for (const Observation& o : obs) {
      const geom::Camera& camera = images[o.image].view.camera;
      const geom::Rigid3& pose = poses[o.image];
      const Eigen::Vector3d c = pose * x;
      if (c.z() <= 1e-9) return false;
      // Pinhole Jacobian (the simulator's cameras have no distortion).
      const double fx = camera.FocalX(), fy = camera.FocalY(), iz = 1.0 / c.z();
      Eigen::Matrix<double, 2, 3> jc;
      jc << fx * iz, 0, -fx * c.x() * iz * iz, 0, fy * iz, -fy * c.y() * iz * iz;
      const Eigen::Matrix<double, 2, 3> j = jc * pose.rotation.toRotationMatrix();
      const Eigen::Vector2d r = camera.ImgFromCam(c) - o.xy;
      jtj += j.transpose() * j;
      jtr += j.transpose() * r;
    }
    const Eigen::Vector3d step = jtj.ldlt().solve(-jtr);
    if (!step.allFinite()) return false;
    x += step;
    if (step.norm() < 1e-10 * (1 + x.norm())) break;
  }
  *point = x;
  return x.allFinite();
}

double ReprojectionError(const Observation& o, const std::vector<geom::Rigid3>& poses,
                         const std::vector<ImageData>& images, const Eigen::Vector3d& point) {
  const Eigen::Vector3d c = poses[o.image] * point;
  if (c.z() <= 1e-9) return std::numeric_limits<double>::infinity();
  return (images[o.image].view.camera.ImgFromCam(c) - o.xy).norm();
}

}  // namespace

void SfmSimulatorOptions::Check() const {
  if (max_features <= 0 || !(contrast_threshold > 0) || !(ratio > 0 && ratio <= 1) ||
      !(epipolar_threshold > 0) || !(correct_tolerance > 0) ||
      !(min_overlap >= 0 && min_overlap <= 1) || max_pairs_per_image <= 0 || !(pixel_noise >= 0) ||
      !(max_reprojection_error > 0) || !(min_triangulation_angle_deg >= 0) || threads < 0 ||
      min_pair_inliers < 0) {
    throw std::invalid_argument("SfmSimulatorOptions: out of range");
  }
}

struct SfmSimulator::Impl {
  SfmSimulatorOptions options;
  std::vector<ImageData> images;
  cv::Ptr<cv::SIFT> sift;
};

SfmSimulator::SfmSimulator(const SfmSimulatorOptions& options) : impl_(std::make_unique<Impl>()) {
  options.Check();
  impl_->options = options;
  impl_->options.threads = render::ResolveThreads(options.threads);
  // 8-bit descriptors: the values OpenCV's float ones hold (it rounds them to 0..255), at a quarter
  // of the memory. detectAndCompute changes no state, so the threads of SetImage share the object.
  impl_->sift = cv::SIFT::create(options.max_features, 3, options.contrast_threshold,
                                 /*edgeThreshold=*/10, /*sigma=*/1.6, CV_8U);
}

SfmSimulator::~SfmSimulator() = default;

size_t SfmSimulator::NumImages() const { return impl_->images.size(); }

void SfmSimulator::AddImage(const CapturedView& view, const RenderedView& rendered) {
  ResizeImages(impl_->images.size() + 1);
  SetImage(impl_->images.size() - 1, view, rendered);
}

void SfmSimulator::ResizeImages(size_t num_images) { impl_->images.resize(num_images); }

void SfmSimulator::SetImage(size_t index, const CapturedView& view, const RenderedView& rendered) {
  if (index >= impl_->images.size()) {
    throw std::out_of_range("SfmSimulator::SetImage: slot " + std::to_string(index) + " of " +
                            std::to_string(impl_->images.size()));
  }
  const int w = rendered.rgb.width, h = rendered.rgb.height;
  cv::Mat grey(h, w, CV_8U);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const geom::Rgb8& c = rendered.rgb(x, y);
      grey.at<uint8_t>(y, x) =
          static_cast<uint8_t>((2126 * c[0] + 7152 * c[1] + 722 * c[2] + 5000) / 10000);
    }
  }
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;
  impl_->sift->detectAndCompute(grey, cv::noArray(), keypoints, descriptors);

  ImageData data;
  data.view = view;
  data.features.reserve(keypoints.size());
  data.descriptors.resize(keypoints.size() * kSiftDescriptorSize);
  const Eigen::Matrix3d world_from_cam =
      view.cam_from_world.rotation.conjugate().toRotationMatrix();
  const Eigen::Vector3d centre = view.cam_from_world.Origin();
  for (size_t k = 0; k < keypoints.size(); ++k) {
    Feature f;
    // OpenCV puts the top-left pixel centre at (0, 0), COLMAP at (0.5, 0.5).
    f.xy = Eigen::Vector2d(keypoints[k].pt.x + 0.5, keypoints[k].pt.y + 0.5);
    f.size = keypoints[k].size;
    const int px = std::clamp(static_cast<int>(std::lround(keypoints[k].pt.x)), 0, w - 1);
    const int py = std::clamp(static_cast<int>(std::lround(keypoints[k].pt.y)), 0, h - 1);
    // The z-depth under the keypoint's sub-pixel position: inverse depth is linear in the image
    // over a plane, so interpolating it between the four pixel centres around the keypoint is exact
    // on planar faces; where those straddle the sky or a depth edge, the nearest pixel's depth.
    float depth = rendered.depth(px, py);
    if (w > 1 && h > 1) {
      const int x0 = std::clamp(static_cast<int>(std::floor(keypoints[k].pt.x)), 0, w - 2);
      const int y0 = std::clamp(static_cast<int>(std::floor(keypoints[k].pt.y)), 0, h - 2);
      const float tx = std::clamp(keypoints[k].pt.x - x0, 0.0f, 1.0f);
      const float ty = std::clamp(keypoints[k].pt.y - y0, 0.0f, 1.0f);
      const float d00 = rendered.depth(x0, y0), d10 = rendered.depth(x0 + 1, y0);
      const float d01 = rendered.depth(x0, y0 + 1), d11 = rendered.depth(x0 + 1, y0 + 1);
      const float lo = std::min({d00, d10, d01, d11}), hi = std::max({d00, d10, d01, d11});
      if (std::isfinite(hi) && hi <= 1.05f * lo) {
        depth = 1.0f / ((1 - ty) * ((1 - tx) / d00 + tx / d10) + ty * ((1 - tx) / d01 + tx / d11));
      }
    }
    f.color = rendered.rgb(px, py);
    f.face = rendered.face_id(px, py);
    if (std::isfinite(depth)) {
      const Eigen::Vector2d n = view.camera.CamFromImg(f.xy);
      f.world = centre + world_from_cam * (Eigen::Vector3d(n.x(), n.y(), 1.0) * depth);
    } else {
      f.world = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
    }
    data.features.push_back(f);
    std::copy_n(descriptors.ptr<uint8_t>(static_cast<int>(k)), kSiftDescriptorSize,
                &data.descriptors[k * kSiftDescriptorSize]);
  }
  const int cw = (w + kCoarseFactor - 1) / kCoarseFactor,
            ch = (h + kCoarseFactor - 1) / kCoarseFactor;
  data.coarse_depth = render::Image<float>(cw, ch, std::numeric_limits<float>::infinity());
  for (int y = 0; y < ch; ++y) {
    for (int x = 0; x < cw; ++x) {
      data.coarse_depth(x, y) =
          rendered.depth(std::min(w - 1, x * kCoarseFactor + kCoarseFactor / 2),
                         std::min(h - 1, y * kCoarseFactor + kCoarseFactor / 2));
    }
  }
  data.filled = true;
  impl_->images[index] = std::move(data);
}

SfmResult SfmSimulator::Reconstruct(const SfmError& error) const {
  const SfmSimulatorOptions& options = impl_->options;
  const std::vector<ImageData>& images = impl_->images;
  const int n = static_cast<int>(images.size());
  SfmResult result;
  SfmSummary& summary = result.summary;
  summary.num_images = n;
  for (int i = 0; i < n; ++i) {
    if (!images[i].filled) {
      throw std::logic_error("SfmSimulator: image slot " + std::to_string(i) + " was never set");
    }
  }
  for (const ImageData& image : images) summary.num_features += image.features.size();

  using Clock = std::chrono::steady_clock;
  const Clock::time_point start = Clock::now();
  auto seconds_since = [](Clock::time_point t) {
    return std::chrono::duration<double>(Clock::now() - t).count();
  };

  // 1. Pairs: the share of A's feature points that B sees unoccluded, averaged both ways.
  std::vector<std::vector<float>> visible(n, std::vector<float>(n, 0.0f));
  render::ParallelFor(static_cast<size_t>(n), options.threads, [&](size_t ia) {
    const ImageData& a = images[ia];
    std::vector<const Feature*> samples;
    const size_t stride = std::max<size_t>(1, a.features.size() / kOverlapSamples);
    for (size_t k = 0; k < a.features.size(); k += stride) {
      if (a.features[k].HasPoint()) samples.push_back(&a.features[k]);
    }
    if (samples.empty()) return;
    const Ball ball = BoundingBall(samples);
    for (int ib = 0; ib < n; ++ib) {
      if (ib == static_cast<int>(ia)) continue;
      const ImageData& b = images[ib];
      if (OutsideView(b.view, ball)) continue;  // visible stays 0, as the samples would give
      int seen = 0;
      for (const Feature* f : samples) {
        Eigen::Vector2d xy;
        double depth;
        if (!Project(b.view, f->world, &xy, &depth) || !InImage(b.view.camera, xy)) continue;
        const int cx = std::min(b.coarse_depth.width - 1, static_cast<int>(xy.x() / kCoarseFactor));
        const int cy =
            std::min(b.coarse_depth.height - 1, static_cast<int>(xy.y() / kCoarseFactor));
        if (depth <= b.coarse_depth(cx, cy) * 1.05 + 0.05) ++seen;
      }
      visible[ia][ib] = static_cast<float>(seen) / samples.size();
    }
  });
  std::vector<std::pair<int, int>> pairs;
  {
    std::vector<std::vector<uint8_t>> chosen(n, std::vector<uint8_t>(n, 0));
    for (int a = 0; a < n; ++a) {
      std::vector<std::pair<float, int>> partners;
      for (int b = 0; b < n; ++b) {
        const float overlap = 0.5f * (visible[a][b] + visible[b][a]);
        if (b != a && overlap >= options.min_overlap) partners.push_back({-overlap, b});
      }
      std::sort(partners.begin(), partners.end());
      if (partners.size() > static_cast<size_t>(options.max_pairs_per_image)) {
        partners.resize(options.max_pairs_per_image);
      }
      for (const auto& [neg, b] : partners) chosen[std::min(a, b)][std::max(a, b)] = 1;
    }
    for (int a = 0; a < n; ++a) {
      for (int b = a + 1; b < n; ++b) {
        if (chosen[a][b]) pairs.push_back({a, b});
      }
    }
  }
  summary.num_pairs = pairs.size();

  const double pair_seconds = seconds_since(start);
  const Clock::time_point matching_start = Clock::now();

  // 2. Guided matching with ratio and mutual tests, then the epipolar verification.
  std::vector<PairMatches> pair_matches(pairs.size());
  render::ParallelFor(pairs.size(), options.threads, [&](size_t p) {
    const ImageData& a = images[pairs[p].first];
    const ImageData& b = images[pairs[p].second];
    const Eigen::Matrix3d f_ba = FundamentalMatrix(a.view, b.view);  // x_b^T F x_a = 0
    // Images from one station share their centre: no epipolar geometry, a homography maps one onto
    // the other (COLMAP verifies such panoramic pairs the same way).
    const bool panoramic =
        (a.view.cam_from_world.Origin() - b.view.cam_from_world.Origin()).norm() < 1e-6;
    const Eigen::Matrix3d h_ba =
        b.view.camera.CalibrationMatrix() *
        (b.view.cam_from_world.rotation * a.view.cam_from_world.rotation.conjugate())
            .toRotationMatrix() *
        a.view.camera.CalibrationMatrix().inverse();
    PairMatches& out = pair_matches[p];
    out.image_a = pairs[p].first;
    out.image_b = pairs[p].second;
    const auto candidates = MutualRatioMatches(a, b, options.ratio);
    out.num_candidates = candidates.size();
    for (const auto& [i, k] : candidates) {
      const Feature& fa = a.features[i];
      const Feature& fb = b.features[k];
      const bool correct = SamePoint(a, fa, b, fb, options.correct_tolerance);
      const double d = panoramic
                           ? ((h_ba * fa.xy.homogeneous()).hnormalized() - fb.xy).norm()
                           : std::max(LineDistance(f_ba * fa.xy.homogeneous(), fb.xy),
                                      LineDistance(f_ba.transpose() * fb.xy.homogeneous(), fa.xy));
      const bool verified = options.keep_wrong_matches ? d <= options.epipolar_threshold : correct;
      if (verified) out.matches.push_back({i, k, correct});
    }
    // As COLMAP's two-view verification, a pair with too few inliers is no pair.
    if (static_cast<int>(out.matches.size()) < options.min_pair_inliers) out.matches.clear();
  });

  const double matching_seconds = seconds_since(matching_start);
  const Clock::time_point tracks_start = Clock::now();

  // 3. Tracks: connected features, at most one per image (the lowest feature id wins a conflict).
  std::vector<uint32_t> offset(n + 1, 0);
  for (int i = 0; i < n; ++i)
    offset[i + 1] = offset[i] + static_cast<uint32_t>(images[i].features.size());
  UnionFind sets(offset[n]);
  std::vector<uint8_t> matched(offset[n], 0);
  for (const PairMatches& pm : pair_matches) {
    summary.num_matches += pm.num_candidates;
    summary.num_verified += pm.matches.size();
    for (const Match& m : pm.matches) {
      summary.num_wrong_verified += !m.correct;
      sets.Union(offset[pm.image_a] + m.a, offset[pm.image_b] + m.b);
      matched[offset[pm.image_a] + m.a] = matched[offset[pm.image_b] + m.b] = 1;
    }
  }
  // Only matched features: a singleton is no track, and one map entry per feature is heavy.
  std::map<uint32_t, std::vector<uint32_t>> tracks;
  for (uint32_t id = 0; id < offset[n]; ++id) {
    if (matched[id]) tracks[sets.Find(id)].push_back(id);
  }

  // 4. Observations and triangulation from the SfM poses.
  std::vector<geom::Rigid3> sfm_poses(n);
  for (int i = 0; i < n; ++i) sfm_poses[i] = error.SfmPose(images[i].view.cam_from_world);
  auto image_of = [&](uint32_t id) {
    return static_cast<int>(std::upper_bound(offset.begin(), offset.end(), id) - offset.begin()) -
           1;
  };

  // Observed 2D positions of every feature (noisy where they are in a point).
  std::vector<Eigen::Vector2d> observed(offset[n]);
  std::vector<uint64_t> point_of(offset[n], geom::kInvalidPoint3DId);
  for (int i = 0; i < n; ++i) {
    for (size_t k = 0; k < images[i].features.size(); ++k)
      observed[offset[i] + k] = images[i].features[k].xy;
  }
  double sum_r2 = 0.0, sum_dof = 0.0;
  uint64_t next_point_id = 1;
  for (const auto& [root, members] : tracks) {
    if (members.size() < 2) continue;
    std::vector<Observation> obs;
    int last_image = -1;
    for (uint32_t id : members) {  // ascending: the first feature of each image wins
      const int image = image_of(id);
      if (image == last_image) continue;
      obs.push_back({image, static_cast<int>(id - offset[image]), Eigen::Vector2d::Zero()});
      last_image = image;
    }
    if (obs.size() < 2) continue;
    const Feature* canonical = nullptr;
    for (const Observation& o : obs) {
      const Feature& f = images[o.image].features[o.feature];
      if (f.HasPoint()) {
        canonical = &f;
        break;
      }
    }
    if (canonical == nullptr) continue;  // sky only
    std::mt19937_64 rng(Hash(root) ^ (uint64_t{root} << 32));
    std::normal_distribution<double> normal(0.0, 1.0);
    bool consistent = true;
    for (Observation& o : obs) {
      const ImageData& image = images[o.image];
      const Feature& f = image.features[o.feature];
      Eigen::Vector2d xy;
      double depth;
      const bool same =
          &f == canonical || (f.HasPoint() && Project(image.view, canonical->world, &xy, &depth) &&
                              (xy - f.xy).norm() <= options.correct_tolerance &&
                              (f.world - canonical->world).norm() <=
                                  depth * options.correct_tolerance / image.view.camera.FocalX());
      if (&f == canonical) Project(image.view, canonical->world, &xy, &depth);
      // Verified with the true points, a track can still chain two features that are each within
      // the tolerance of a third but not of each other; without wrong matches, such a feature is
      // left out of the track rather than observed where it is.
      if (!same && !options.keep_wrong_matches) {
        o.image = -1;
        continue;
      }
      consistent &= same;
      const double sigma =
          options.pixel_noise *
          (options.noise_scales_with_feature_size ? std::clamp(f.size / 4.0, 0.5, 4.0) : 1.0);
      const double nx = normal(rng);  // in order: argument evaluation order is unspecified
      const double ny = normal(rng);
      o.xy = (same ? xy : f.xy) + sigma * Eigen::Vector2d(nx, ny);
    }
    std::erase_if(obs, [](const Observation& o) { return o.image < 0; });
    if (obs.size() < 2) continue;
    Eigen::Vector3d point;
    if (!Triangulate(obs, sfm_poses, images, &point)) continue;
    // Drop the observations beyond the reprojection threshold, once, as COLMAP's filter does.
    std::vector<Observation> kept;
    for (const Observation& o : obs) {
      if (ReprojectionError(o, sfm_poses, images, point) <= options.max_reprojection_error)
        kept.push_back(o);
    }
    if (kept.size() < 2) continue;
    if (kept.size() != obs.size() && !Triangulate(kept, sfm_poses, images, &point)) continue;
    double max_angle = 0.0;
    bool in_front = true;
    double r2 = 0.0;
    for (size_t i = 0; i < kept.size(); ++i) {
      const double e = ReprojectionError(kept[i], sfm_poses, images, point);
      in_front &= std::isfinite(e) && e <= options.max_reprojection_error;
      r2 += e * e;
      const Eigen::Vector3d ri = (point - sfm_poses[kept[i].image].Origin()).normalized();
      for (size_t j = i + 1; j < kept.size(); ++j) {
        const Eigen::Vector3d rj = (point - sfm_poses[kept[j].image].Origin()).normalized();
        max_angle = std::max(max_angle, std::acos(std::clamp(ri.dot(rj), -1.0, 1.0)));
      }
    }
    if (!in_front || max_angle < options.min_triangulation_angle_deg * M_PI / 180.0) continue;
    sum_r2 += r2;
    sum_dof += 2.0 * kept.size() - 3.0;

    geom::Point3D p;
    p.point3D_id = next_point_id++;
    p.xyz = point;
    p.rgb = canonical->color;
    p.error = std::sqrt(r2 / kept.size());
    for (const Observation& o : kept) {
      const uint32_t id = offset[o.image] + o.feature;
      observed[id] = o.xy;
      point_of[id] = p.point3D_id;
      p.track.push_back({static_cast<uint32_t>(o.image + 1), static_cast<uint32_t>(o.feature)});
    }
    SfmPointTruth truth;
    truth.point3D_id = p.point3D_id;
    truth.world = canonical->world;
    truth.face = canonical->face;
    truth.consistent = consistent && kept.size() == obs.size();
    result.truth.push_back(truth);
    summary.num_observations += kept.size();
    result.model.points3D.Add(p.point3D_id, std::move(p));
  }

  // 5. The COLMAP model: one camera per distinct set of intrinsics, images in the order added.
  std::vector<uint32_t> camera_of(n, 0);
  for (int i = 0; i < n; ++i) {
    const geom::Camera& c = images[i].view.camera;
    for (const geom::Camera& known : result.model.cameras) {
      if (known.model == c.model && known.width == c.width && known.height == c.height &&
          known.params == c.params) {
        camera_of[i] = known.camera_id;
      }
    }
    if (camera_of[i] == 0) {
      geom::Camera camera = c;
      camera.camera_id = static_cast<uint32_t>(result.model.cameras.size() + 1);
      camera_of[i] = camera.camera_id;
      result.model.cameras.Add(camera.camera_id, camera);
    }
  }
  for (int i = 0; i < n; ++i) {
    geom::Image image;
    image.image_id = static_cast<uint32_t>(i + 1);
    image.camera_id = camera_of[i];
    image.name = images[i].view.name;
    image.cam_from_world = sfm_poses[i];
    image.points2D.resize(images[i].features.size());
    for (size_t k = 0; k < images[i].features.size(); ++k) {
      image.points2D[k].xy = observed[offset[i] + k];
      image.points2D[k].point3D_id = point_of[offset[i] + k];
    }
    result.model.images.Add(image.image_id, std::move(image));
  }
  // 6. The global bundle adjustment; each point's error is then its residual RMS at the optimum.
  if (options.bundle_adjust && !result.model.points3D.empty()) {
    optimize::GeneralizedBaOptions ba;
    ba.omega = 0.0;  // no scan: a plain bundle adjustment
    std::vector<geom::Sim3> no_scans;
    const optimize::GeneralizedBaSummary ba_summary =
        optimize::RunGeneralizedBundleAdjustment(ba, {}, &result.model, &no_scans);
    spdlog::info("sfm: {}", ba_summary.BriefReport());
    for (geom::Point3D& point : result.model.points3D) {
      double r2 = 0.0;
      for (const geom::TrackElement& element : point.track) {
        const geom::Image& image = *result.model.images.Find(element.image_id);
        const geom::Camera& camera = *result.model.cameras.Find(image.camera_id);
        r2 += (camera.ImgFromCam(image.cam_from_world * point.xyz) -
               image.points2D[element.point2D_idx].xy)
                  .squaredNorm();
      }
      point.error = std::sqrt(r2 / point.track.size());
    }
  }
  summary.num_points = result.model.points3D.size();
  summary.mean_track_length =
      summary.num_points == 0 ? 0.0 : double(summary.num_observations) / summary.num_points;
  summary.noise_estimate = sum_dof > 0 ? std::sqrt(sum_r2 / sum_dof) : 0.0;
  spdlog::info(
      "sfm: {} images: pairs {:.1f} s, matching {} pairs {:.1f} s, tracks and {} points "
      "{:.1f} s",
      n, pair_seconds, pairs.size(), matching_seconds, summary.num_points,
      seconds_since(tracks_start));
  return result;
}

}  // namespace scanmerge::sim
