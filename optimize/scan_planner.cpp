#include "optimize/scan_planner.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "geom/kdtree.h"

namespace scanmerge::optimize {
namespace {

// Checks that every set is strictly ascending, with ids in [0, bound) (bound < 0: no upper bound),
// and returns one past the largest id.
int64_t ValidateFacetSets(std::span<const std::vector<int32_t>> facet_sets, int64_t bound,
                          const char* caller) {
  int64_t end = 0;
  for (size_t i = 0; i < facet_sets.size(); ++i) {
    const std::vector<int32_t>& set = facet_sets[i];
    for (size_t k = 0; k < set.size(); ++k) {
      if (set[k] < 0 || (bound >= 0 && set[k] >= bound) || (k > 0 && set[k] <= set[k - 1])) {
        throw std::invalid_argument(std::string(caller) + ": the facet set of location " +
                                    std::to_string(i) +
                                    " must hold sorted unique ids in [0, number of facets)");
      }
    }
    if (!set.empty()) end = std::max<int64_t>(end, int64_t{set.back()} + 1);
  }
  return end;
}

void ValidateFacetValues(std::span<const double> values, const char* caller) {
  for (double v : values) {
    if (!std::isfinite(v) || v < 0.0) {
      throw std::invalid_argument(std::string(caller) + ": facet values must be finite and >= 0");
    }
  }
}

void ThrowUnlessCountFits(int count, int num_locations, const char* caller) {
  if (count < 0 || count > num_locations) {
    throw std::invalid_argument(std::string(caller) +
                                ": count must be in [0, number of locations]");
  }
}

// An unbiased index in [0, n) from a generator the standard fixes bit for bit (the distributions of
// <random> are implementation-defined).
uint64_t UniformIndex(std::mt19937_64& rng, uint64_t n) {
  constexpr uint64_t kMax = std::numeric_limits<uint64_t>::max();
  const uint64_t limit = kMax - kMax % n;
  uint64_t x = rng();
  while (x >= limit) x = rng();
  return x % n;
}

// Eq. LaserPlan's ratio for one candidate, and the order of Eq. nk1 with its tie-breaks.
struct Candidate {
  int location = -1;
  double score = 0.0;  // A_c
  double ratio = 0.0;  // +inf for a zero denominator

  bool BetterThan(const Candidate& other) const {
    if (ratio != other.ratio) return ratio > other.ratio;
    if (score != other.score) return score > other.score;
    return location < other.location;
  }
};

// Algorithm 1, selecting while the covered share is below `coverage_threshold`.
ScanPlan RunGreedy(std::span<const std::vector<int32_t>> facet_sets,
                   std::span<const double> facet_values, double coverage_threshold) {
  ValidateFacetValues(facet_values, "PlanScanLocations");
  ValidateFacetSets(facet_sets, static_cast<int64_t>(facet_values.size()), "PlanScanLocations");
  if (facet_sets.size() > static_cast<size_t>(std::numeric_limits<int>::max())) {
    throw std::invalid_argument("PlanScanLocations: too many locations");
  }

  ScanPlan plan;
  plan.num_locations = static_cast<int>(facet_sets.size());
  plan.coverage_threshold = coverage_threshold;
  plan.location_scores = LocationScores(facet_sets, facet_values);

  std::vector<uint8_t> covered(facet_values.size(), 0);  // first the union of all, then of S
  for (const std::vector<int32_t>& set : facet_sets) {
    for (int32_t f : set) covered[f] = 1;
  }
  plan.num_facets_seen = std::count(covered.begin(), covered.end(), uint8_t{1});
  std::fill(covered.begin(), covered.end(), uint8_t{0});

  std::vector<int> unselected;  // candidates not yet selected, ascending
  for (int i = 0; i < plan.num_locations; ++i) {
    if (!facet_sets[i].empty()) unselected.push_back(i);
  }
  plan.num_candidates = static_cast<int>(unselected.size());
  if (unselected.empty()) return plan;

  // iou_with_selected[c] = sum over i in S of IoU_ic, kept up to date as S grows.
  std::vector<double> iou_with_selected(facet_sets.size(), 0.0);
  std::vector<uint8_t> in_newest(facet_values.size(), 0);
  double score_sum = 0.0;
  double iou_sum = 0.0;
  int64_t num_covered = 0;
  const double threshold_count = coverage_threshold * static_cast<double>(plan.num_facets_seen);

  const auto select = [&](int location) {
    unselected.erase(std::find(unselected.begin(), unselected.end(), location));
    score_sum += plan.location_scores[location];
    iou_sum += iou_with_selected[location];
    const std::vector<int32_t>& set = facet_sets[location];
    for (int32_t f : set) {
      if (covered[f] == 0) ++num_covered;
      covered[f] = 1;
      in_newest[f] = 1;
    }
    for (int c : unselected) {
      const std::vector<int32_t>& other = facet_sets[c];
      int64_t common = 0;
      for (int32_t f : other) common += in_newest[f];
      const auto all = static_cast<int64_t>(set.size() + other.size()) - common;
      iou_with_selected[c] += static_cast<double>(common) / static_cast<double>(all);
    }
    for (int32_t f : set) in_newest[f] = 0;

    ScanPlanStep step;
    step.location = location;
    step.location_score = plan.location_scores[location];
    step.objective_numerator = score_sum;
    step.objective_denominator = iou_sum;
    step.objective = iou_sum > 0.0 ? score_sum / iou_sum : std::numeric_limits<double>::infinity();
    step.num_covered_facets = num_covered;
    step.coverage = static_cast<double>(num_covered) / static_cast<double>(plan.num_facets_seen);
    plan.steps.push_back(step);
  };

  // Eq. i1: the largest A_i, the lower index on ties.
  int first = unselected.front();
  for (int c : unselected) {
    if (plan.location_scores[c] > plan.location_scores[first]) first = c;
  }
  select(first);

  // Eq. truncation, tested before each selection; then Eq. nk1 with Eq. LaserPlan's denominator.
  while (!unselected.empty() && static_cast<double>(num_covered) < threshold_count) {
    Candidate best;
    for (int c : unselected) {
      const double denominator = iou_sum + iou_with_selected[c];
      const double numerator = score_sum + plan.location_scores[c];
      const Candidate candidate{
          c, plan.location_scores[c],
          denominator > 0.0 ? numerator / denominator : std::numeric_limits<double>::infinity()};
      if (best.location < 0 || candidate.BetterThan(best)) best = candidate;
    }
    select(best.location);
  }
  return plan;
}

}  // namespace

std::vector<double> FacetSupportAreas(std::span<const double> face_areas,
                                      std::span<const Eigen::Vector3f> face_centers, double radius,
                                      int threads) {
  if (face_areas.size() != face_centers.size()) {
    throw std::invalid_argument("FacetSupportAreas: one centre per face area expected");
  }
  if (!std::isfinite(radius) || !(radius > 0.0)) {
    throw std::invalid_argument("FacetSupportAreas: the radius must be finite and > 0");
  }
  if (threads < 0) throw std::invalid_argument("FacetSupportAreas: threads must be >= 0");
  ValidateFacetValues(face_areas, "FacetSupportAreas");
  for (const Eigen::Vector3f& c : face_centers) {
    if (!c.allFinite()) {
      throw std::invalid_argument("FacetSupportAreas: a face centre is not finite");
    }
  }
  const geom::KdTree tree(face_centers);
  std::vector<double> values(face_areas.size());
  // Each facet's sum is computed alone, in the tree's order, so the values do not depend on the
  // number of threads.
  const auto run = [&](size_t begin, size_t end) {
    for (size_t m = begin; m < end; ++m) {
      // The search returns facet m itself at distance 0: that is Eq. aim's alpha term.
      double sum = 0.0;
      for (const geom::Neighbor& n : tree.Radius(face_centers[m], static_cast<float>(radius))) {
        sum += face_areas[n.index];
      }
      values[m] = sum;
    }
  };
  const size_t n = values.size();
  size_t num_threads = threads > 0 ? static_cast<size_t>(threads)
                                   : std::max(1u, std::thread::hardware_concurrency());
  num_threads = std::clamp<size_t>(n / 4096, 1, num_threads);  // small meshes: not worth a thread
  std::vector<std::thread> workers;
  for (size_t t = 1; t < num_threads; ++t) {
    workers.emplace_back(run, n * t / num_threads, n * (t + 1) / num_threads);
  }
  run(0, n / num_threads);
  for (std::thread& worker : workers) worker.join();
  return values;
}

std::vector<double> FacetSupportAreas(const geom::Mesh& mesh, double radius, int threads) {
  const std::vector<double> areas = mesh.FaceAreas();
  const std::vector<Eigen::Vector3f> centers = mesh.FaceCenters();
  return FacetSupportAreas(areas, centers, radius, threads);
}

std::vector<double> LocationScores(std::span<const std::vector<int32_t>> facet_sets,
                                   std::span<const double> facet_values) {
  ValidateFacetSets(facet_sets, static_cast<int64_t>(facet_values.size()), "LocationScores");
  std::vector<double> scores(facet_sets.size(), 0.0);
  for (size_t i = 0; i < facet_sets.size(); ++i) {
    if (facet_sets[i].empty()) continue;
    double sum = 0.0;
    for (int32_t f : facet_sets[i]) sum += facet_values[f];
    scores[i] = sum / static_cast<double>(facet_sets[i].size());
  }
  return scores;
}

double IntersectionOverUnion(std::span<const int32_t> a, std::span<const int32_t> b) {
  size_t common = 0;
  auto ia = a.begin();
  auto ib = b.begin();
  while (ia != a.end() && ib != b.end()) {
    if (*ia < *ib) {
      ++ia;
    } else if (*ib < *ia) {
      ++ib;
    } else {
      ++common;
      ++ia;
      ++ib;
    }
  }
  const size_t all = a.size() + b.size() - common;
  return all == 0 ? 0.0 : static_cast<double>(common) / static_cast<double>(all);
}

void ScanPlannerOptions::Check() const {
  if (!(coverage_threshold > 0.0 && coverage_threshold <= 1.0)) {
    throw std::invalid_argument("ScanPlannerOptions: coverage_threshold (t_c) must be in (0, 1]");
  }
  if (!std::isfinite(facet_radius) || !(facet_radius > 0.0)) {
    throw std::invalid_argument("ScanPlannerOptions: facet_radius (r_f) must be finite and > 0");
  }
  if (threads < 0) throw std::invalid_argument("ScanPlannerOptions: threads must be >= 0");
}

std::vector<int> ScanPlan::Selected() const {
  std::vector<int> selected;
  selected.reserve(steps.size());
  for (const ScanPlanStep& step : steps) selected.push_back(step.location);
  return selected;
}

std::string ScanPlan::Summary() const {
  std::ostringstream out;
  out << steps.size() << " scans selected of " << num_candidates << " candidate locations ("
      << num_locations << " in all), coverage " << (steps.empty() ? 0.0 : steps.back().coverage)
      << " of " << num_facets_seen << " facets seen, t_c " << coverage_threshold;
  return out.str();
}

ScanPlan PlanScanLocations(std::span<const std::vector<int32_t>> facet_sets,
                           std::span<const double> facet_values,
                           const ScanPlannerOptions& options) {
  options.Check();
  return RunGreedy(facet_sets, facet_values, options.coverage_threshold);
}

ScanPlan PlanScanLocations(std::span<const std::vector<int32_t>> facet_sets, const geom::Mesh& mesh,
                           const ScanPlannerOptions& options) {
  options.Check();
  const std::vector<double> values = FacetSupportAreas(mesh, options.facet_radius, options.threads);
  return RunGreedy(facet_sets, values, options.coverage_threshold);
}

std::vector<CoverageCurvePoint> CoverageCurve(std::span<const std::vector<int32_t>> facet_sets,
                                              std::span<const double> facet_values,
                                              std::span<const double> thresholds) {
  double largest = 0.0;
  for (double t : thresholds) {
    if (!(t > 0.0 && t <= 1.0)) {
      throw std::invalid_argument("CoverageCurve: every t_c must be in (0, 1]");
    }
    largest = std::max(largest, t);
  }
  std::vector<CoverageCurvePoint> curve;
  if (thresholds.empty()) return curve;
  const ScanPlan plan = RunGreedy(facet_sets, facet_values, largest);
  for (double t : thresholds) {
    // The run at t stops after the first step whose coverage is no longer below t.
    const double threshold_count = t * static_cast<double>(plan.num_facets_seen);
    int num_scans = 0;
    for (const ScanPlanStep& step : plan.steps) {
      ++num_scans;
      if (!(static_cast<double>(step.num_covered_facets) < threshold_count)) break;
    }
    curve.push_back({t, num_scans});
  }
  return curve;
}

std::vector<int> RandomSelection(int num_locations, int count, uint64_t seed) {
  if (num_locations < 0) throw std::invalid_argument("RandomSelection: num_locations must be >= 0");
  ThrowUnlessCountFits(count, num_locations, "RandomSelection");
  std::vector<int> order(num_locations);
  for (int i = 0; i < num_locations; ++i) order[i] = i;
  std::mt19937_64 rng(seed);
  for (int k = 0; k < count; ++k) {
    const auto j =
        k + static_cast<int>(UniformIndex(rng, static_cast<uint64_t>(num_locations - k)));
    std::swap(order[k], order[j]);
  }
  order.resize(count);
  return order;
}

std::vector<int> UniformSelection(std::span<const Eigen::Vector3d> positions, int count) {
  if (positions.size() > static_cast<size_t>(std::numeric_limits<int>::max())) {
    throw std::invalid_argument("UniformSelection: too many locations");
  }
  const int n = static_cast<int>(positions.size());
  ThrowUnlessCountFits(count, n, "UniformSelection");
  std::vector<int> picks;
  if (count == 0) return picks;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : positions) {
    if (!p.allFinite()) throw std::invalid_argument("UniformSelection: a position is not finite");
    centroid += p;
  }
  centroid /= static_cast<double>(n);
  int first = 0;
  for (int i = 1; i < n; ++i) {
    if ((positions[i] - centroid).squaredNorm() < (positions[first] - centroid).squaredNorm()) {
      first = i;
    }
  }
  // distance[i]: squared distance to the nearest pick; -1 marks a pick.
  std::vector<double> distance(n, std::numeric_limits<double>::infinity());
  int next = first;
  while (static_cast<int>(picks.size()) < count) {
    picks.push_back(next);
    distance[next] = -1.0;
    int farthest = -1;
    for (int i = 0; i < n; ++i) {
      if (distance[i] < 0.0) continue;
      distance[i] = std::min(distance[i], (positions[i] - positions[next]).squaredNorm());
      if (farthest < 0 || distance[i] > distance[farthest]) farthest = i;
    }
    next = farthest;
  }
  return picks;
}

std::vector<int> MaxCoverageSelection(std::span<const std::vector<int32_t>> facet_sets,
                                      std::span<const double> facet_weights, int count) {
  if (facet_sets.size() > static_cast<size_t>(std::numeric_limits<int>::max())) {
    throw std::invalid_argument("MaxCoverageSelection: too many locations");
  }
  const int n = static_cast<int>(facet_sets.size());
  ThrowUnlessCountFits(count, n, "MaxCoverageSelection");
  ValidateFacetValues(facet_weights, "MaxCoverageSelection");
  const int64_t bound = facet_weights.empty() ? -1 : static_cast<int64_t>(facet_weights.size());
  const int64_t num_facets = ValidateFacetSets(facet_sets, bound, "MaxCoverageSelection");
  const auto weight = [&](int32_t f) { return facet_weights.empty() ? 1.0 : facet_weights[f]; };

  std::vector<uint8_t> covered(num_facets, 0);
  std::vector<uint8_t> picked(n, 0);
  std::vector<int> picks;
  while (static_cast<int>(picks.size()) < count) {
    int best = -1;
    double best_gain = -1.0;
    for (int c = 0; c < n; ++c) {
      if (picked[c] != 0) continue;
      double gain = 0.0;
      for (int32_t f : facet_sets[c]) {
        if (covered[f] == 0) gain += weight(f);
      }
      if (gain > best_gain) {
        best = c;
        best_gain = gain;
      }
    }
    picked[best] = 1;
    picks.push_back(best);
    for (int32_t f : facet_sets[best]) covered[f] = 1;
  }
  return picks;
}

}  // namespace scanmerge::optimize
