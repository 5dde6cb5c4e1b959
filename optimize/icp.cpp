#include "optimize/icp.h"

#include <algorithm>
#include <cmath>
#include <span>
#include <stdexcept>
#include <vector>

#include <fmt/format.h>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/QR>

#include "optimize/umeyama.h"

namespace scanmerge::optimize {
namespace {

struct Pair {
  int source;
  uint32_t target;
  double distance;  // what trimming ranks: point-to-point or point-to-plane
};

// Nearest target of each transformed source within the gate, then the closest trim_fraction of
// them (ties broken by source index, so the result does not depend on the sort).
template <typename Distance>
std::vector<Pair> FindPairs(std::span<const Eigen::Vector3d> source, const geom::KdTree& tree,
                            const geom::Sim3& target_from_source, const IcpOptions& options,
                            Distance distance) {
  std::vector<Pair> pairs;
  const double gate2 = options.max_distance * options.max_distance;
  for (size_t i = 0; i < source.size(); ++i) {
    const Eigen::Vector3d y = target_from_source * source[i];
    geom::Neighbor nearest;
    if (!tree.Nearest(y.cast<float>(), &nearest) || nearest.distance_squared > gate2) continue;
    double d = 0.0;
    if (!distance(y, nearest.index, &d)) continue;
    pairs.push_back({static_cast<int>(i), nearest.index, d});
  }
  const size_t keep =
      static_cast<size_t>(std::ceil(options.trim_fraction * static_cast<double>(pairs.size())));
  std::sort(pairs.begin(), pairs.end(), [](const Pair& a, const Pair& b) {
    return a.distance != b.distance ? a.distance < b.distance : a.source < b.source;
  });
  pairs.resize(std::min(keep, pairs.size()));
  return pairs;
}

double Rms(const std::vector<Pair>& pairs) {
  if (pairs.empty()) return 0.0;
  double sum = 0.0;
  for (const Pair& p : pairs) sum += p.distance * p.distance;
  return std::sqrt(sum / pairs.size());
}

double MaxMotion(std::span<const Eigen::Vector3d> source, const std::vector<Pair>& pairs,
                 const geom::Sim3& before, const geom::Sim3& after) {
  double motion = 0.0;
  for (const Pair& p : pairs) {
    motion = std::max(motion, (after * source[p.source] - before * source[p.source]).norm());
  }
  return motion;
}

void CheckInputs(std::span<const Eigen::Vector3f> target, const geom::KdTree& tree,
                 const IcpOptions& options) {
  options.Check();
  if (tree.size() != target.size()) {
    throw std::invalid_argument("ICP: the k-d tree does not index the target");
  }
}

}  // namespace

void IcpOptions::Check() const {
  if (max_iterations < 0 || !(std::isfinite(max_distance) && max_distance > 0.0) ||
      !(std::isfinite(trim_fraction) && trim_fraction > 0.0 && trim_fraction <= 1.0) ||
      !(std::isfinite(min_motion) && min_motion >= 0.0) || min_pairs < 3) {
    throw std::invalid_argument(
        "IcpOptions: need max_iterations >= 0, max_distance > 0, trim_fraction in (0, 1], "
        "min_motion >= 0, min_pairs >= 3");
  }
}

std::string IcpSummary::BriefReport() const {
  return fmt::format("ICP: {} iterations, {} pairs, rms {:.4f} -> {:.4f}{}", iterations, num_pairs,
                     initial_rms, final_rms, converged ? ", converged" : "");
}

geom::Sim3 SimilarityIcp(std::span<const Eigen::Vector3d> source,
                         std::span<const Eigen::Vector3f> target, const geom::KdTree& target_tree,
                         const geom::Sim3& initial, const IcpOptions& options,
                         IcpSummary* summary) {
  CheckInputs(target, target_tree, options);
  auto euclidean = [&](const Eigen::Vector3d& y, uint32_t t, double* d) {
    *d = (y - target[t].cast<double>()).norm();
    return true;
  };
  IcpSummary local;
  geom::Sim3 current = initial;
  std::vector<Pair> pairs = FindPairs(source, target_tree, current, options, euclidean);
  local.initial_rms = Rms(pairs);
  std::vector<Eigen::Vector3d> from, to;
  for (int iteration = 0; iteration < options.max_iterations; ++iteration) {
    if (static_cast<int>(pairs.size()) < options.min_pairs) break;
    from.clear();
    to.clear();
    for (const Pair& p : pairs) {
      from.push_back(source[p.source]);
      to.push_back(target[p.target].cast<double>());
    }
    const std::optional<geom::Sim3> update = EstimateSim3(from, to, /*with_scale=*/true);
    if (!update) break;
    ++local.iterations;
    local.num_pairs = static_cast<int>(pairs.size());
    const double motion = MaxMotion(source, pairs, current, *update);
    current = *update;
    pairs = FindPairs(source, target_tree, current, options, euclidean);
    if (motion <= options.min_motion) {
      local.converged = true;
      break;
    }
  }
  local.final_rms = Rms(pairs);
  if (summary != nullptr) *summary = local;
  return current;
}

std::vector<Eigen::Vector3f> EstimateNormals(std::span<const Eigen::Vector3f> points,
                                             const geom::KdTree& tree, int k) {
  if (k < 3) throw std::invalid_argument("EstimateNormals: k must be >= 3");
  std::vector<Eigen::Vector3f> normals(points.size(), Eigen::Vector3f::Zero());
  for (size_t i = 0; i < points.size(); ++i) {
    const std::vector<geom::Neighbor> neighbors = tree.Knn(points[i], static_cast<size_t>(k));
    if (neighbors.size() < 3) continue;
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const geom::Neighbor& n : neighbors) mean += points[n.index].cast<double>();
    mean /= static_cast<double>(neighbors.size());
    Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
    for (const geom::Neighbor& n : neighbors) {
      const Eigen::Vector3d d = points[n.index].cast<double>() - mean;
      covariance += d * d.transpose();
    }
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(covariance);
    const Eigen::Vector3d values = eigen.eigenvalues();  // ascending
    // A line (two vanishing eigenvalues) has no plane.
    if (!(values(1) > 1e-6 * values(2))) continue;
    normals[i] = eigen.eigenvectors().col(0).cast<float>();
  }
  return normals;
}

geom::Sim3 PointToPlaneIcp(std::span<const Eigen::Vector3d> source,
                           std::span<const Eigen::Vector3f> target,
                           std::span<const Eigen::Vector3f> target_normals,
                           const geom::KdTree& target_tree, const geom::Sim3& initial,
                           const IcpOptions& options, IcpSummary* summary) {
  CheckInputs(target, target_tree, options);
  if (target_normals.size() != target.size()) {
    throw std::invalid_argument("PointToPlaneIcp: one normal per target point expected");
  }
  auto plane = [&](const Eigen::Vector3d& y, uint32_t t, double* d) {
    const Eigen::Vector3d n = target_normals[t].cast<double>();
    if (n.squaredNorm() == 0.0) return false;
    *d = std::abs(n.dot(y - target[t].cast<double>()));
    return true;
  };
  IcpSummary local;
  geom::Sim3 current = initial;
  std::vector<Pair> pairs = FindPairs(source, target_tree, current, options, plane);
  local.initial_rms = Rms(pairs);
  for (int iteration = 0; iteration < options.max_iterations; ++iteration) {
    if (static_cast<int>(pairs.size()) < options.min_pairs) break;
    // r = n . (y + w x y + t - p) for a small rotation w and translation t, in the target frame.
    Eigen::Matrix<double, 6, 6> normal_matrix = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> rhs = Eigen::Matrix<double, 6, 1>::Zero();
    for (const Pair& p : pairs) {
      const Eigen::Vector3d y = current * source[p.source];
      const Eigen::Vector3d n = target_normals[p.target].cast<double>();
      Eigen::Matrix<double, 6, 1> jacobian;
      jacobian << y.cross(n), n;
      const double r = n.dot(y - target[p.target].cast<double>());
      normal_matrix += jacobian * jacobian.transpose();
      rhs -= jacobian * r;
    }
    // Directions the planes do not fix (a single plane's in-plane motion) get no update.
    Eigen::CompleteOrthogonalDecomposition<Eigen::Matrix<double, 6, 6>> solver(normal_matrix);
    solver.setThreshold(1e-9);
    const Eigen::Matrix<double, 6, 1> x = solver.solve(rhs);
    if (!x.allFinite()) break;
    const Eigen::Vector3d w = x.head<3>();
    const double angle = w.norm();
    const Eigen::Quaterniond rotation =
        angle > 0.0 ? Eigen::Quaterniond(Eigen::AngleAxisd(angle, w / angle))
                    : Eigen::Quaterniond::Identity();
    const geom::Sim3 update = geom::Sim3(1.0, rotation, x.tail<3>()) * current;
    ++local.iterations;
    local.num_pairs = static_cast<int>(pairs.size());
    const double motion = MaxMotion(source, pairs, current, update);
    current = update;
    pairs = FindPairs(source, target_tree, current, options, plane);
    if (motion <= options.min_motion) {
      local.converged = true;
      break;
    }
  }
  local.final_rms = Rms(pairs);
  if (summary != nullptr) *summary = local;
  return current;
}

std::vector<geom::Sim3> AlignScansToEachOther(std::span<const std::vector<Eigen::Vector3f>> points,
                                              std::span<const std::vector<Eigen::Vector3f>> normals,
                                              std::vector<geom::Sim3> world_from_scan, int rounds,
                                              int max_source_points, const IcpOptions& options) {
  options.Check();
  if (normals.size() != points.size() || world_from_scan.size() != points.size()) {
    throw std::invalid_argument(
        "AlignScansToEachOther: one point list, normal list and pose per scan");
  }
  for (size_t i = 0; i < points.size(); ++i) {
    if (normals[i].size() != points[i].size()) {
      throw std::invalid_argument("AlignScansToEachOther: one normal per point expected");
    }
  }
  if (rounds < 0 || max_source_points < 1) {
    throw std::invalid_argument("AlignScansToEachOther: rounds >= 0 and max_source_points >= 1");
  }
  // Each scan's bounding box in its own frame, grown by the pairing distance: only the others'
  // points inside it can pair, and only they go into its target, so that a site of many scans
  // builds trees of the neighbours' overlap, not of every other scan whole.
  std::vector<Eigen::AlignedBox3f> reach(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    for (const Eigen::Vector3f& p : points[i]) reach[i].extend(p);
    if (reach[i].isEmpty()) continue;
    const float grow = static_cast<float>(options.max_distance);
    reach[i].min().array() -= grow;
    reach[i].max().array() += grow;
  }
  for (int round = 0; round < rounds; ++round) {
    for (size_t i = 0; i < points.size(); ++i) {
      if (reach[i].isEmpty()) continue;  // no points of its own to align
      // The other scans' points within scan i's reach, in its current frame.
      std::vector<Eigen::Vector3f> target, target_normals;
      const geom::Sim3 scan_from_world = world_from_scan[i].Inverse();
      for (size_t j = 0; j < points.size(); ++j) {
        if (j == i) continue;
        const geom::Sim3 i_from_j = scan_from_world * world_from_scan[j];
        const Eigen::Matrix3f rotation = i_from_j.rotation.toRotationMatrix().cast<float>();
        // The reach seen from scan j (the box of its corners there, a millimetre wider than
        // rounding could need): the points outside it are not moved into scan i's frame at all.
        const geom::Sim3 j_from_i = i_from_j.Inverse();
        Eigen::AlignedBox3f reach_in_j;
        for (int c = 0; c < 8; ++c) {
          const Eigen::Vector3d corner =
              reach[i].corner(static_cast<Eigen::AlignedBox3f::CornerType>(c)).cast<double>();
          reach_in_j.extend((j_from_i * corner).cast<float>());
        }
        reach_in_j.min().array() -= 1e-3f;
        reach_in_j.max().array() += 1e-3f;
        for (size_t k = 0; k < points[j].size(); ++k) {
          if (!reach_in_j.contains(points[j][k])) continue;
          const Eigen::Vector3f p = (i_from_j * points[j][k].cast<double>()).cast<float>();
          if (!reach[i].contains(p)) continue;
          target.push_back(p);
          target_normals.push_back(rotation * normals[j][k]);
        }
      }
      if (static_cast<int>(target.size()) < options.min_pairs) continue;
      const size_t stride =
          std::max<size_t>(1, (points[i].size() + static_cast<size_t>(max_source_points) - 1) /
                                  static_cast<size_t>(max_source_points));
      std::vector<Eigen::Vector3d> source;
      for (size_t k = 0; k < points[i].size(); k += stride) {
        source.push_back(points[i][k].cast<double>());
      }
      const geom::KdTree tree{std::span<const Eigen::Vector3f>(target)};
      IcpSummary summary;
      const geom::Sim3 update =
          PointToPlaneIcp(source, target, target_normals, tree, geom::Sim3(), options, &summary);
      if (summary.iterations == 0) continue;  // too few pairs: no overlap to align by
      world_from_scan[i] = world_from_scan[i] * update;
    }
  }
  return world_from_scan;
}

}  // namespace scanmerge::optimize
