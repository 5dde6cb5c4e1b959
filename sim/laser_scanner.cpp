#include "sim/laser_scanner.h"

#include <cmath>
#include <random>
#include <stdexcept>

#include "render/parallel.h"

namespace scanmerge::sim {
namespace {

constexpr double kDeg = M_PI / 180.0;

// Laser returns are processed in blocks of whole columns so memory stays bounded for millions of
// rays.
constexpr int kColumnsPerBlock = 64;
// Returns per task when a block's returns are shaded in parallel.
constexpr size_t kShadeChunk = 4096;

}  // namespace

void LaserScannerOptions::Check() const {
  if (!(instrument_height > 0) || !(angular_step_deg > 0.001 && angular_step_deg <= 10) ||
      !(min_elevation_deg >= -90 && min_elevation_deg < max_elevation_deg &&
        max_elevation_deg <= 90) ||
      !(min_range >= 0 && min_range < max_range) || !(range_noise >= 0) ||
      !(range_noise_ppm >= 0)) {
    throw std::invalid_argument("LaserScannerOptions: out of range");
  }
}

int LaserScannerOptions::NumColumns() const {
  return static_cast<int>(std::lround(360.0 / angular_step_deg));
}

int LaserScannerOptions::NumRows() const {
  return static_cast<int>(
             std::floor((max_elevation_deg - min_elevation_deg) / angular_step_deg + 1e-9)) +
         1;
}

void PriorPoseOptions::Check() const {
  if (!(position_sigma >= 0) || !(heading_sigma_deg >= 0))
    throw std::invalid_argument("PriorPoseOptions");
}

geom::Scan SimulateScan(const ViewRenderer& renderer, const geom::Rigid3& world_from_scan,
                        bool indoor, const LaserScannerOptions& options, uint64_t seed) {
  options.Check();
  const int cols = options.NumColumns();
  const int rows = options.NumRows();
  const Eigen::Quaternionf rotation = world_from_scan.rotation.cast<float>();
  const Eigen::Vector3f origin = world_from_scan.translation.cast<float>();
  const float exposure = renderer.Exposure(indoor);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);

  geom::Scan scan;
  scan.grid_rows = static_cast<uint32_t>(rows);
  scan.grid_cols = static_cast<uint32_t>(cols);
  std::vector<float> cos_el(rows), sin_el(rows);
  for (int r = 0; r < rows; ++r) {
    const double el = (options.min_elevation_deg + r * options.angular_step_deg) * kDeg;
    cos_el[r] = static_cast<float>(std::cos(el));
    sin_el[r] = static_cast<float>(std::sin(el));
  }

  const int threads = render::ResolveThreads(0);
  std::vector<render::Ray> rays;
  std::vector<render::Hit> hits;
  std::vector<Eigen::Vector3f> points;
  std::vector<uint8_t> needs_shadow;
  std::vector<uint32_t> returns;  // rays of the block with a return, in scan order
  std::vector<float> ranges;      // their noisy ranges
  for (int c0 = 0; c0 < cols; c0 += kColumnsPerBlock) {
    const int c1 = std::min(cols, c0 + kColumnsPerBlock);
    const size_t n = static_cast<size_t>(c1 - c0) * rows;
    rays.assign(n, render::Ray());
    hits.assign(n, render::Hit());
    for (int c = c0; c < c1; ++c) {
      const double az = c * 2.0 * M_PI / cols;
      const float ca = static_cast<float>(std::cos(az)), sa = static_cast<float>(std::sin(az));
      for (int r = 0; r < rows; ++r) {
        render::Ray& ray = rays[static_cast<size_t>(c - c0) * rows + r];
        ray.origin = origin;
        ray.direction = rotation * Eigen::Vector3f(cos_el[r] * ca, cos_el[r] * sa, sin_el[r]);
        // From 0, not min_range: a surface inside the minimum range still stops the beam (its
        // return is dropped below); starting at min_range would let the beam pass through it.
        ray.t_near = 0.0f;
        ray.t_far = static_cast<float>(options.max_range);
      }
    }
    renderer.caster().Intersect(rays, hits, render::RayCoherence::kCoherent);
    points.assign(n, Eigen::Vector3f::Zero());
    needs_shadow.assign(n, 0);
    for (size_t i = 0; i < n; ++i) {
      if (!hits[i].valid() || hits[i].t < options.min_range) continue;
      points[i] = rays[i].origin + hits[i].t * rays[i].direction;
      needs_shadow[i] = (renderer.scene().face_labels[hits[i].prim_id] & kIndoor) == 0;
    }
    const std::vector<uint8_t> shadowed = renderer.SunShadows(points, needs_shadow);
    // The range noise is one stream in scan order; with it drawn first, the shading can run in
    // parallel, each return into its own slot.
    returns.clear();
    ranges.clear();
    for (size_t i = 0; i < n; ++i) {
      const render::Hit& hit = hits[i];
      if (!hit.valid() || hit.t < options.min_range) continue;
      const double range = hit.t;
      const double sigma = options.range_noise + options.range_noise_ppm * 1e-6 * range;
      returns.push_back(static_cast<uint32_t>(i));
      ranges.push_back(static_cast<float>(range + sigma * normal(rng)));
    }
    const size_t first = scan.size();
    scan.points.xyz.resize(first + returns.size());
    scan.points.rgb.resize(first + returns.size());
    scan.points.intensity.resize(first + returns.size());
    scan.grid_index.resize(first + returns.size());
    const size_t chunks = (returns.size() + kShadeChunk - 1) / kShadeChunk;
    render::ParallelFor(chunks, threads, [&](size_t chunk) {
      const size_t end = std::min(returns.size(), (chunk + 1) * kShadeChunk);
      for (size_t k = chunk * kShadeChunk; k < end; ++k) {
        const size_t i = returns[k];
        const render::Hit& hit = hits[i];
        const int c = c0 + static_cast<int>(i / rows);
        const int r = static_cast<int>(i % rows);
        const Eigen::Vector3f dir_in_scan(cos_el[r] * std::cos(c * 2.0f * float(M_PI) / cols),
                                          cos_el[r] * std::sin(c * 2.0f * float(M_PI) / cols),
                                          sin_el[r]);
        const int face = static_cast<int>(hit.prim_id);
        const Rgb radiance =
            renderer.Radiance(face, hit.u, hit.v, rays[i].direction, shadowed[i] != 0);
        const float incidence = std::abs(hit.normal.dot(rays[i].direction));
        scan.points.xyz[first + k] = ranges[k] * dir_in_scan;
        scan.points.rgb[first + k] = ViewRenderer::ToSrgb8(exposure * radiance);
        scan.points.intensity[first + k] =
            std::clamp(Luminance(renderer.Albedo(face, hit.u, hit.v)) * incidence, 0.0f, 1.0f);
        scan.grid_index[first + k] = static_cast<uint32_t>(r) * cols + static_cast<uint32_t>(c);
      }
    });
  }
  return scan;
}

geom::Rigid3 PerturbPrior(const geom::Rigid3& pose, const PriorPoseOptions& options,
                          uint64_t seed) {
  options.Check();
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  // Level the instrument: keep only the heading of the true rotation, then add the compass error.
  const Eigen::Vector3d x_axis = pose.rotation * Eigen::Vector3d::UnitX();
  const double heading =
      std::atan2(x_axis.y(), x_axis.x()) + options.heading_sigma_deg * kDeg * normal(rng);
  geom::Rigid3 prior;
  prior.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(heading, Eigen::Vector3d::UnitZ()));
  // One draw per statement: the order of evaluation of function arguments is unspecified.
  const double dx = options.position_sigma * normal(rng);
  const double dy = options.position_sigma * normal(rng);
  prior.translation = pose.translation + Eigen::Vector3d(dx, dy, 0.0);
  return prior;
}

}  // namespace scanmerge::sim
