// The greedy laser-scan station planner of the paper's Sec. III-B (Eqs. Fi, aim, Ai, IoUij, i1,
// nk1, truncation; Algorithm 1), and the baselines it is compared with (random, uniform,
// max-coverage).
//
// Input per potential location i: F_i, the facets its rays hit, as sorted unique facet ids. Eq.
// aim's a_{i,m} (a hit facet's area plus the areas of the facets whose centres lie within r_f of
// its centre) depends on the facet only, not on the location, so it is one value a_m per facet,
// computed once.
//
// Objective. Eq. nk1's denominator sums the IoUs of the selected set with every *unselected*
// location, which is the same for every candidate and so cannot steer the choice. We maximise the
// objective of Eq. LaserPlan instead, restricted to the selected set S plus the candidate c:
//   (sum_{i in S} A_i + A_c) / (sum_{i<j in S} IoU_ij + sum_{i in S} IoU_ic).
// Ties go to the higher A_c, then to the lower index. A zero denominator (c overlaps nothing
// selected, and nothing selected overlaps) makes the ratio +inf, and such candidates are ranked by
// A_c among themselves, ahead of every finite ratio.
//
// Truncation. Algorithm 1 selects i_1 by Eq. i1, then selects while Eq. truncation holds (the
// covered share |U_S F_i| / |U_all F_i| is below t_c), testing before each selection. So the scan
// whose selection makes the coverage reach t_c is included, and the plan ends with the first set
// that reaches it (all candidates together cover everything, so every t_c in (0, 1] is reached).
// Eq. LaserPlan's constraint, read literally, would keep the final set below t_c; we follow
// Algorithm 1, whose last scan crosses it.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "geom/mesh.h"

namespace scanmerge::optimize {

// Eq. aim for every facet: a_m = area_m + the areas of the other facets whose centres lie strictly
// closer than `radius` (r_f) to facet m's centre, on `threads` threads (0: every hardware thread;
// the values do not depend on it). Throws std::invalid_argument for unequal lengths, a radius not
// finite and > 0, an area not finite and >= 0, a non-finite centre, or threads < 0.
std::vector<double> FacetSupportAreas(std::span<const double> face_areas,
                                      std::span<const Eigen::Vector3f> face_centers, double radius,
                                      int threads = 0);
std::vector<double> FacetSupportAreas(const geom::Mesh& mesh, double radius, int threads = 0);

// Eq. Ai for every location: the mean of a_m over F_i; 0 for an empty F_i.
std::vector<double> LocationScores(std::span<const std::vector<int32_t>> facet_sets,
                                   std::span<const double> facet_values);

// Eq. IoUij of two sorted unique id sets: |a n b| / |a u b|, and 0 when both are empty.
double IntersectionOverUnion(std::span<const int32_t> a, std::span<const int32_t> b);

struct ScanPlannerOptions {
  double coverage_threshold = 0.125;  // t_c (the paper: 1/8)
  double facet_radius = 0.1;          // r_f in metres, for Eq. aim (the paper: 0.1 m)
  int threads = 0;                    // for Eq. aim; 0 uses every hardware thread

  // Throws std::invalid_argument unless t_c is in (0, 1], r_f is finite and > 0 and threads >= 0.
  void Check() const;
};

struct ScanPlanStep {
  int location = -1;
  double location_score = 0.0;  // A_i of the location selected
  // Eq. LaserPlan's ratio over the set selected so far: the sum of A and the sum of pairwise IoUs;
  // objective = numerator / denominator, +inf while the denominator is 0 (always at the first
  // step).
  double objective_numerator = 0.0;
  double objective_denominator = 0.0;
  double objective = 0.0;
  int64_t num_covered_facets = 0;  // |U_S F_i| after this step
  double coverage = 0.0;           // num_covered_facets / num_facets_seen
};

struct ScanPlan {
  std::vector<ScanPlanStep> steps;      // in the order selected
  std::vector<double> location_scores;  // A_i of every location
  int num_locations = 0;
  int num_candidates = 0;       // locations with a non-empty F_i; the others are never selected
  int64_t num_facets_seen = 0;  // |U_all F_i|
  double coverage_threshold = 0.0;

  std::vector<int> Selected() const;
  // One line: scans selected of candidates, the coverage reached, t_c.
  std::string Summary() const;
};

// Algorithm 1 on F_i (facet_sets[i], sorted unique ids < facet_values.size()) and a_m
// (facet_values, finite and >= 0). No location sees anything: an empty plan. Throws
// std::invalid_argument for options failing Check() and for a malformed facet set (unsorted,
// duplicate or out-of-range ids, naming the location).
ScanPlan PlanScanLocations(std::span<const std::vector<int32_t>> facet_sets,
                           std::span<const double> facet_values,
                           const ScanPlannerOptions& options = {});
// The same with a_m from the mesh: FacetSupportAreas(mesh, options.facet_radius, options.threads).
ScanPlan PlanScanLocations(std::span<const std::vector<int32_t>> facet_sets, const geom::Mesh& mesh,
                           const ScanPlannerOptions& options = {});

// The t_c values of the paper's Fig. t_c.
inline constexpr std::array<double, 5> kPaperCoverageThresholds = {1.0 / 16, 1.0 / 8, 1.0 / 4,
                                                                   1.0 / 2, 1.0};

struct CoverageCurvePoint {
  double coverage_threshold = 0.0;
  int num_scans = 0;
};

// The number of scans Algorithm 1 selects at each t_c (each in (0, 1]). The greedy order does not
// depend on t_c, only where it stops, so one run serves all; the counts are non-decreasing in t_c.
std::vector<CoverageCurvePoint> CoverageCurve(
    std::span<const std::vector<int32_t>> facet_sets, std::span<const double> facet_values,
    std::span<const double> thresholds = kPaperCoverageThresholds);

// Baselines, each returning `count` distinct location indices in the order picked; each throws
// std::invalid_argument when count exceeds the number of locations.

// Uniformly at random (a partial Fisher-Yates shuffle); the same seed gives the same picks
// anywhere.
std::vector<int> RandomSelection(int num_locations, int count, uint64_t seed);

// Evenly spread: farthest-point sampling over the locations' positions, starting from the location
// nearest their centroid; ties go to the lower index. Throws std::invalid_argument for a non-finite
// position.
std::vector<int> UniformSelection(std::span<const Eigen::Vector3d> positions, int count);

// Pure max-coverage greedy: each step the location whose facets add the most uncovered weight, ties
// to the lower index. Weights are per facet; issue 4's baseline passes the facet areas (covered
// surface, the quantity a scan campaign buys), and an empty span counts facets. Validates facet
// sets as PlanScanLocations does; weights must be finite, >= 0 and cover every id.
std::vector<int> MaxCoverageSelection(std::span<const std::vector<int32_t>> facet_sets,
                                      std::span<const double> facet_weights, int count);

}  // namespace scanmerge::optimize
