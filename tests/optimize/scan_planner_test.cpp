#include "optimize/scan_planner.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <set>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

namespace scanmerge::optimize {
namespace {

using FacetSets = std::vector<std::vector<int32_t>>;

// The toy of the hand computation below: 16 facets, a_m = 5 for facets 0-5, 2 for 6-9, 1 for 10-15.
struct Toy {
  FacetSets sets = {
      {0, 1, 2, 3, 4, 5},       // L0: A = 30/6 = 5
      {2, 3, 4, 5, 6, 7, 15},   // L1: A = (20 + 4 + 1)/7 = 25/7 = 3.571
      {5, 6, 7, 8, 9},          // L2: A = (5 + 8)/5 = 2.6
      {0, 10, 11, 12, 13, 14},  // L3: A = (5 + 5)/6 = 1.667
      {4, 5, 10, 11},           // L4: A = (10 + 2)/4 = 3
  };
  std::vector<double> values = {5, 5, 5, 5, 5, 5, 2, 2, 2, 2, 1, 1, 1, 1, 1, 1};
};

// IoUs of the toy (|intersection| / |union|):
//   IoU01 = 4/9  IoU02 = 1/10  IoU03 = 1/11  IoU04 = 2/8
//   IoU12 = 3/9  IoU13 = 0     IoU14 = 2/9
//   IoU23 = 0    IoU24 = 1/8
//   IoU34 = 2/8
// Step 1 (Eq. i1): L0, the largest A. Coverage 6/16.
// Step 2, S = {0}: ratio (5 + A_c) / IoU0c:
//   L1 8.571/0.444 = 19.3   L2 7.6/0.1 = 76   L3 6.667/0.0909 = 73.3   L4 8/0.25 = 32   -> L2
//   (not L1, the largest A, nor L3, the smallest overlap). Coverage 10/16.
// Step 3, S = {0, 2}, sum A = 7.6, sum IoU = 0.1:
//   L1 11.171/(0.1 + 4/9 + 3/9) = 12.73   L3 9.267/(0.1 + 1/11) = 48.5
//   L4 10.6/(0.1 + 0.25 + 0.125) = 22.3   -> L3. Coverage 15/16.
// Step 4, S = {0, 2, 3}, sum A = 9.267, sum IoU = 0.1 + 1/11 = 0.1909:
//   L1 12.838/(0.1909 + 4/9 + 3/9 + 0) = 13.25   L4 12.267/(0.1909 + 0.25 + 0.125 + 0.25) = 15.03
//   -> L4, which adds no facet. Coverage 15/16.
// Step 5: L1. Coverage 16/16.
// Eq. nk1 as printed (IoUs with the unselected in the denominator) would rank step 2 by A alone and
// take L1.
TEST(ScanPlanner, ToySelectionByHand) {
  const Toy toy;
  ScanPlannerOptions options;
  options.coverage_threshold = 1.0;
  const ScanPlan plan = PlanScanLocations(toy.sets, toy.values, options);
  EXPECT_EQ(plan.Selected(), (std::vector<int>{0, 2, 3, 4, 1}));
  ASSERT_EQ(plan.steps.size(), 5u);
  EXPECT_EQ(plan.num_locations, 5);
  EXPECT_EQ(plan.num_candidates, 5);
  EXPECT_EQ(plan.num_facets_seen, 16);

  const std::vector<double> expected_scores = {5.0, 25.0 / 7, 2.6, 10.0 / 6, 3.0};
  ASSERT_EQ(plan.location_scores.size(), 5u);
  for (int i = 0; i < 5; ++i) EXPECT_NEAR(plan.location_scores[i], expected_scores[i], 1e-12);

  const std::vector<int64_t> covered = {6, 10, 15, 15, 16};
  const std::vector<double> numerators = {5.0, 7.6, 7.6 + 10.0 / 6, 7.6 + 10.0 / 6 + 3,
                                          7.6 + 10.0 / 6 + 3 + 25.0 / 7};
  const std::vector<double> denominators = {
      0.0, 0.1, 0.1 + 1.0 / 11, 0.1 + 1.0 / 11 + 0.25 + 0.125 + 0.25,
      0.1 + 1.0 / 11 + 0.25 + 0.125 + 0.25 + 4.0 / 9 + 3.0 / 9 + 2.0 / 9};
  for (size_t k = 0; k < 5; ++k) {
    const ScanPlanStep& step = plan.steps[k];
    EXPECT_NEAR(step.location_score, expected_scores[step.location], 1e-12) << "step " << k;
    EXPECT_EQ(step.num_covered_facets, covered[k]) << "step " << k;
    EXPECT_DOUBLE_EQ(step.coverage, covered[k] / 16.0) << "step " << k;
    EXPECT_NEAR(step.objective_numerator, numerators[k], 1e-12) << "step " << k;
    EXPECT_NEAR(step.objective_denominator, denominators[k], 1e-12) << "step " << k;
    if (k == 0) {
      EXPECT_EQ(step.objective, std::numeric_limits<double>::infinity());
    } else {
      EXPECT_NEAR(step.objective, numerators[k] / denominators[k], 1e-12) << "step " << k;
    }
  }
}

TEST(ScanPlanner, TruncationIncludesTheScanThatReachesTc) {
  // Coverage after each step of the toy: 6/16, 10/16, 15/16, 15/16, 16/16. Selection goes on while
  // the coverage is below t_c, so a t_c met exactly stops there and one just above takes one more.
  const Toy toy;
  const auto count = [&](double tc) {
    ScanPlannerOptions options;
    options.coverage_threshold = tc;
    return PlanScanLocations(toy.sets, toy.values, options).steps.size();
  };
  EXPECT_EQ(count(0.01), 1u);      // the first pick is made whatever t_c
  EXPECT_EQ(count(0.125), 1u);     // the paper's t_c
  EXPECT_EQ(count(6.0 / 16), 1u);  // reached exactly by the first scan
  EXPECT_EQ(count(0.376), 2u);
  EXPECT_EQ(count(10.0 / 16), 2u);
  EXPECT_EQ(count(0.63), 3u);
  EXPECT_EQ(count(15.0 / 16), 3u);
  EXPECT_EQ(count(0.94), 5u);  // 15/16 again after step 4: it does not stop there
  EXPECT_EQ(count(1.0), 5u);
}

TEST(ScanPlanner, CoverageCurveOfToy) {
  const Toy toy;
  const std::vector<CoverageCurvePoint> curve = CoverageCurve(toy.sets, toy.values);
  ASSERT_EQ(curve.size(), 5u);
  const std::vector<int> expected = {1, 1, 1, 2, 5};
  for (size_t k = 0; k < 5; ++k) {
    EXPECT_EQ(curve[k].coverage_threshold, kPaperCoverageThresholds[k]);
    EXPECT_EQ(curve[k].num_scans, expected[k]) << "t_c " << curve[k].coverage_threshold;
  }
}

FacetSets RandomFacetSets(std::mt19937& rng, int num_locations, int num_facets, int per_location) {
  FacetSets sets(num_locations);
  std::uniform_int_distribution<int> start(0, num_facets - 1);
  std::uniform_int_distribution<int> spread(-per_location, per_location);
  for (auto& set : sets) {
    // A window of nearby facets, as the rays of a station see, wrapped around.
    const int centre = start(rng);
    std::set<int32_t> ids;
    for (int k = 0; k < per_location; ++k) {
      ids.insert(((centre + spread(rng)) % num_facets + num_facets) % num_facets);
    }
    set.assign(ids.begin(), ids.end());
  }
  return sets;
}

TEST(ScanPlanner, CurveIsMonotoneAndMatchesSingleRuns) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> value(0.01, 2.0);
  for (int trial = 0; trial < 10; ++trial) {
    const FacetSets sets = RandomFacetSets(rng, 30, 500, 40);
    std::vector<double> values(500);
    for (double& v : values) v = value(rng);
    const std::vector<double> thresholds = {0.05, 1.0 / 16, 0.1, 1.0 / 8, 0.2, 1.0 / 4,
                                            0.4,  1.0 / 2,  0.7, 0.9,     1.0};
    const std::vector<CoverageCurvePoint> curve = CoverageCurve(sets, values, thresholds);
    ASSERT_EQ(curve.size(), thresholds.size());
    for (size_t k = 0; k < curve.size(); ++k) {
      if (k > 0) {
        EXPECT_GE(curve[k].num_scans, curve[k - 1].num_scans);
      }
      ScanPlannerOptions options;
      options.coverage_threshold = thresholds[k];
      const ScanPlan plan = PlanScanLocations(sets, values, options);
      EXPECT_EQ(static_cast<size_t>(curve[k].num_scans), plan.steps.size());
      // Stopped at the first set reaching t_c: the one before was still below it.
      EXPECT_GE(plan.steps.back().coverage, thresholds[k]);
      if (plan.steps.size() > 1) {
        EXPECT_LT(plan.steps[plan.steps.size() - 2].coverage, thresholds[k]);
      }
    }
  }
}

TEST(ScanPlanner, FirstPickIsLargestScore) {
  std::mt19937 rng(6);
  std::uniform_real_distribution<double> value(0.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    const FacetSets sets = RandomFacetSets(rng, 25, 300, 30);
    std::vector<double> values(300);
    for (double& v : values) v = value(rng);
    const std::vector<double> scores = LocationScores(sets, values);
    const ScanPlan plan = PlanScanLocations(sets, values);
    ASSERT_FALSE(plan.steps.empty());
    EXPECT_EQ(plan.steps[0].location,
              std::max_element(scores.begin(), scores.end()) - scores.begin());
  }
}

TEST(ScanPlanner, TiesGoToHigherScoreThenLowerIndex) {
  ScanPlannerOptions all;
  all.coverage_threshold = 1.0;
  // Equal A and no overlaps: index order.
  const FacetSets disjoint = {{0, 1}, {2, 3}, {4, 5}};
  EXPECT_EQ(PlanScanLocations(disjoint, std::vector<double>(6, 1.0), all).Selected(),
            (std::vector<int>{0, 1, 2}));
  // Identical sets: the lower index first, then the disjoint one (its ratio +inf beats the copy's
  // (1 + 1) / 1); that covers everything, so the copy is never taken.
  const FacetSets copies = {{0, 1}, {0, 1}, {2, 3}};
  EXPECT_EQ(PlanScanLocations(copies, std::vector<double>(4, 1.0), all).Selected(),
            (std::vector<int>{0, 2}));
  // An equal finite ratio: the higher A wins although its index is higher. Facets 0-5 are worth 8,
  // 6-7 worth 0, 8-17 worth 6.5.
  //   L0 = {0..5}:            A0 = 8, the first pick.
  //   L1 = {4, 5, 6, 7}:      A1 = 16/4 = 4,           IoU01 = 2/8 = 0.25,   ratio 12/0.25 = 48.
  //   L2 = {0..4, 8..17}:     A2 = (40 + 65)/15 = 7,   IoU02 = 5/16,         ratio 15/0.3125 = 48.
  // (Every number here is exact in binary, so the tie is exact.)
  std::vector<int32_t> l2 = {0, 1, 2, 3, 4};
  for (int32_t f = 8; f < 18; ++f) l2.push_back(f);
  const FacetSets tied = {{0, 1, 2, 3, 4, 5}, {4, 5, 6, 7}, l2};
  std::vector<double> a(18, 6.5);
  std::fill(a.begin(), a.begin() + 6, 8.0);
  a[6] = a[7] = 0.0;
  const ScanPlan plan = PlanScanLocations(tied, a, all);
  EXPECT_EQ(plan.Selected(), (std::vector<int>{0, 2, 1}));
  EXPECT_EQ(plan.steps[1].objective, 48.0);
}

TEST(ScanPlanner, ZeroDenominatorRanksByScore) {
  // No set overlaps another: every ratio is +inf, so the order is A descending, then the index.
  const FacetSets sets = {{0}, {1, 2}, {3}, {4, 5, 6}, {}};
  const std::vector<double> values = {1, 3, 3, 2, 3, 3, 3};  // A = 1, 3, 2, 3, - (empty)
  ScanPlannerOptions options;
  options.coverage_threshold = 1.0;
  const ScanPlan plan = PlanScanLocations(sets, values, options);
  EXPECT_EQ(plan.Selected(), (std::vector<int>{1, 3, 2, 0}));
  EXPECT_EQ(plan.num_candidates, 4);  // the location that sees nothing is never selected
  for (const ScanPlanStep& step : plan.steps) {
    EXPECT_EQ(step.objective_denominator, 0.0);
    EXPECT_EQ(step.objective, std::numeric_limits<double>::infinity());
  }
  EXPECT_EQ(plan.location_scores[4], 0.0);
}

TEST(ScanPlanner, NothingSeenGivesEmptyPlan) {
  const FacetSets sets = {{}, {}};
  const ScanPlan plan = PlanScanLocations(sets, std::vector<double>{1, 2});
  EXPECT_TRUE(plan.steps.empty());
  EXPECT_EQ(plan.num_candidates, 0);
  EXPECT_EQ(plan.num_facets_seen, 0);
  EXPECT_NE(plan.Summary().find("0 scans selected"), std::string::npos);
  EXPECT_EQ(CoverageCurve(sets, std::vector<double>{1, 2})[0].num_scans, 0);
}

// Right triangle with legs `leg` in the plane z = 0 at (x, y): area leg^2 / 2, centre (x, y) +
// leg/3.
void AddTriangle(geom::Mesh* mesh, float x, float y, float leg) {
  const int base = static_cast<int>(mesh->vertices.size());
  mesh->vertices.emplace_back(x, y, 0.0f);
  mesh->vertices.emplace_back(x + leg, y, 0.0f);
  mesh->vertices.emplace_back(x, y + leg, 0.0f);
  mesh->triangles.emplace_back(base, base + 1, base + 2);
}

TEST(ScanPlanner, FacetSupportAreasKnownAnswer) {
  // A cluster of three small facets (centres (0.01, 0.01), (0.06, 0.01), (0.02, 0.07): pairwise
  // 0.05, 0.061 and 0.072 apart, all within r_f = 0.1), an isolated small facet 0.15 from the
  // cluster, and one large facet far away: the paper's Fig. aim cases (c), (b) and (a).
  geom::Mesh mesh;
  AddTriangle(&mesh, 0.0f, 0.0f, 0.03f);   // area 0.00045
  AddTriangle(&mesh, 0.05f, 0.0f, 0.03f);  // area 0.00045
  AddTriangle(&mesh, 0.0f, 0.05f, 0.06f);  // area 0.0018
  AddTriangle(&mesh, 0.2f, 0.0f, 0.03f);   // area 0.00045, centre (0.21, 0.01)
  AddTriangle(&mesh, 10.0f, 10.0f, 3.0f);  // area 4.5
  const std::vector<double> a = FacetSupportAreas(mesh, 0.1);
  const std::vector<double> expected = {0.0027, 0.0027, 0.0027, 0.00045, 4.5};
  ASSERT_EQ(a.size(), expected.size());
  for (size_t m = 0; m < a.size(); ++m) {
    EXPECT_NEAR(a[m], expected[m], 1e-7 * expected[m]) << "facet " << m;
  }
  // Low texture (one large facet) and complex structure (many small ones) both beat a lone small
  // facet, as Fig. aim argues.
  EXPECT_GT(a[4], a[3]);
  EXPECT_GT(a[0], a[3]);
  // At r_f = 0.18 the isolated facet reaches facet 1 (0.15 away) but not facets 0 (0.20) and 2
  // (0.199).
  const std::vector<double> wide = FacetSupportAreas(mesh, 0.18);
  EXPECT_NEAR(wide[0], 0.0027, 1e-6 * 0.0027);
  EXPECT_NEAR(wide[1], 0.0027 + 0.00045, 1e-6 * 0.00315);
  EXPECT_NEAR(wide[3], 0.00045 * 2, 1e-6 * 0.0009);

  // The span form gives the same.
  const std::vector<double> areas = mesh.FaceAreas();
  const std::vector<Eigen::Vector3f> centers = mesh.FaceCenters();
  EXPECT_EQ(FacetSupportAreas(areas, centers, 0.1), a);
}

TEST(ScanPlanner, FacetSupportAreasIndependentOfThreads) {
  // 30000 small random facets in a 2 m cube, so that r_f = 0.1 finds a few dozen neighbours each
  // and the work is split over threads.
  std::mt19937 rng(8);
  std::uniform_real_distribution<float> coord(0.0f, 2.0f), leg(0.005f, 0.05f);
  geom::Mesh mesh;
  for (int f = 0; f < 30000; ++f) {
    AddTriangle(&mesh, coord(rng), coord(rng), leg(rng));
    mesh.vertices.back().z() = coord(rng);
  }
  const std::vector<double> one = FacetSupportAreas(mesh, 0.1, 1);
  EXPECT_EQ(FacetSupportAreas(mesh, 0.1, 3), one);
  EXPECT_EQ(FacetSupportAreas(mesh, 0.1, 0), one);
  // Spot-check one value by brute force.
  const std::vector<double> areas = mesh.FaceAreas();
  const std::vector<Eigen::Vector3f> centers = mesh.FaceCenters();
  for (size_t m : {0u, 12345u, 29999u}) {
    double sum = 0.0;
    for (size_t k = 0; k < centers.size(); ++k) {
      if ((centers[k] - centers[m]).squaredNorm() < 0.1f * 0.1f) sum += areas[k];
    }
    EXPECT_NEAR(one[m], sum, 1e-12) << "facet " << m;
  }
  EXPECT_THROW(FacetSupportAreas(mesh, 0.1, -1), std::invalid_argument);
}

TEST(ScanPlanner, MeshOverloadUsesFacetRadius) {
  geom::Mesh mesh;
  AddTriangle(&mesh, 0.0f, 0.0f, 0.03f);
  AddTriangle(&mesh, 0.05f, 0.0f, 0.03f);
  AddTriangle(&mesh, 5.0f, 0.0f, 0.3f);
  // Facets 0 and 1 (area 0.00045 each) are 0.05 apart, facet 2 (area 0.045) far away. At r_f = 0.1
  // location 0 (sees facet 0) scores 0.0009, at r_f = 0.01 only 0.00045; location 1 scores 0.045.
  const FacetSets sets = {{0}, {2}};
  ScanPlannerOptions options;
  options.coverage_threshold = 1.0;
  const ScanPlan plan = PlanScanLocations(sets, mesh, options);
  EXPECT_EQ(plan.Selected(), (std::vector<int>{1, 0}));
  EXPECT_NEAR(plan.location_scores[0], 0.0009, 1e-6 * 0.0009);
  options.facet_radius = 0.01;
  EXPECT_NEAR(PlanScanLocations(sets, mesh, options).location_scores[0], 0.00045, 1e-6 * 0.00045);
}

TEST(ScanPlanner, IntersectionOverUnion) {
  const std::vector<int32_t> a = {0, 1, 2}, b = {1, 2, 3}, c = {7}, none;
  EXPECT_DOUBLE_EQ(IntersectionOverUnion(a, b), 0.5);
  EXPECT_DOUBLE_EQ(IntersectionOverUnion(a, a), 1.0);
  EXPECT_DOUBLE_EQ(IntersectionOverUnion(a, c), 0.0);
  EXPECT_DOUBLE_EQ(IntersectionOverUnion(a, none), 0.0);
  EXPECT_DOUBLE_EQ(IntersectionOverUnion(none, none), 0.0);
}

TEST(ScanPlanner, RejectsBadInput) {
  const std::vector<double> values(4, 1.0);
  EXPECT_THROW(PlanScanLocations(FacetSets{{0, 2, 1}}, values), std::invalid_argument);
  EXPECT_THROW(PlanScanLocations(FacetSets{{0, 1, 1}}, values), std::invalid_argument);
  EXPECT_THROW(PlanScanLocations(FacetSets{{0, 4}}, values), std::invalid_argument);
  EXPECT_THROW(PlanScanLocations(FacetSets{{-1, 2}}, values), std::invalid_argument);
  EXPECT_THROW(PlanScanLocations(FacetSets{{0}}, std::vector<double>{-1.0}), std::invalid_argument);
  EXPECT_THROW(PlanScanLocations(FacetSets{{0}},
                                 std::vector<double>{std::numeric_limits<double>::quiet_NaN()}),
               std::invalid_argument);
  ScanPlannerOptions options;
  options.coverage_threshold = 0.0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options.coverage_threshold = 1.5;
  EXPECT_THROW(PlanScanLocations(FacetSets{{0}}, values, options), std::invalid_argument);
  options = {};
  options.facet_radius = 0.0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = {};
  options.threads = -1;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  EXPECT_NO_THROW(ScanPlannerOptions().Check());
  EXPECT_THROW(CoverageCurve(FacetSets{{0}}, values, std::vector<double>{0.5, 0.0}),
               std::invalid_argument);

  const std::vector<Eigen::Vector3f> centers = {{0, 0, 0}, {1, 0, 0}};
  EXPECT_THROW(FacetSupportAreas(std::vector<double>{1.0}, centers, 0.1), std::invalid_argument);
  EXPECT_THROW(FacetSupportAreas(std::vector<double>{1.0, 1.0}, centers, 0.0),
               std::invalid_argument);
  EXPECT_THROW(FacetSupportAreas(std::vector<double>{1.0, -1.0}, centers, 0.1),
               std::invalid_argument);
  const std::vector<Eigen::Vector3f> bad_centers = {
      {0, 0, 0}, {std::numeric_limits<float>::quiet_NaN(), 0, 0}};
  EXPECT_THROW(FacetSupportAreas(std::vector<double>{1.0, 1.0}, bad_centers, 0.1),
               std::invalid_argument);
}

// Baselines.

void ExpectDistinctInRange(const std::vector<int>& picks, size_t count, int num_locations) {
  EXPECT_EQ(picks.size(), count);
  EXPECT_EQ(std::set<int>(picks.begin(), picks.end()).size(), picks.size()) << "duplicates";
  for (int p : picks) {
    EXPECT_GE(p, 0);
    EXPECT_LT(p, num_locations);
  }
}

TEST(ScanPlannerBaselines, RandomSelection) {
  for (int count : {0, 1, 7, 20}) {
    ExpectDistinctInRange(RandomSelection(20, count, 3), count, 20);
  }
  EXPECT_EQ(RandomSelection(50, 10, 9), RandomSelection(50, 10, 9));
  EXPECT_NE(RandomSelection(50, 10, 9), RandomSelection(50, 10, 10));
  // Uniform: over 10000 seeds each of 10 locations comes first about 1000 times (sd 30).
  std::vector<int> firsts(10, 0);
  for (uint64_t seed = 0; seed < 10000; ++seed) ++firsts[RandomSelection(10, 1, seed)[0]];
  for (int f : firsts) {
    EXPECT_GT(f, 850);
    EXPECT_LT(f, 1150);
  }
  EXPECT_THROW(RandomSelection(5, 6, 0), std::invalid_argument);
}

TEST(ScanPlannerBaselines, UniformSelectionIsFarthestPointSampling) {
  // Five stations on a line at x = 0..4, centroid x = 2: start at 2, then 0 (tied with 4, lower
  // index), then 4 (2 away from its nearest pick), then 1 and 3 (1 away each).
  std::vector<Eigen::Vector3d> line;
  for (int i = 0; i < 5; ++i) line.emplace_back(i, 0, 0);
  EXPECT_EQ(UniformSelection(line, 5), (std::vector<int>{2, 0, 4, 1, 3}));
  EXPECT_EQ(UniformSelection(line, 2), (std::vector<int>{2, 0}));
  // Repeated positions still give distinct picks.
  const std::vector<Eigen::Vector3d> same(4, Eigen::Vector3d(1, 1, 1));
  ExpectDistinctInRange(UniformSelection(same, 4), 4, 4);
  EXPECT_TRUE(UniformSelection(line, 0).empty());
  EXPECT_THROW(UniformSelection(line, 6), std::invalid_argument);
}

TEST(ScanPlannerBaselines, MaxCoverageSelection) {
  const Toy toy;
  // By count: L1 (7 facets), then L3 (6 new), L2 (8, 9), L0 (1), L4 (none new).
  EXPECT_EQ(MaxCoverageSelection(toy.sets, {}, 5), (std::vector<int>{1, 3, 2, 0, 4}));
  // By weight (the toy's a_m as weights): L0 (30, against 25, 13, 10, 12); then L2 (facets 6-9: 8,
  // against L1's 5, L3's 5, L4's 2); then L3 (5, against L1's 1 and L4's 2); then L1 (1); then L4.
  EXPECT_EQ(MaxCoverageSelection(toy.sets, toy.values, 5), (std::vector<int>{0, 2, 3, 1, 4}));
  EXPECT_EQ(MaxCoverageSelection(toy.sets, toy.values, 2), (std::vector<int>{0, 2}));
  EXPECT_THROW(MaxCoverageSelection(toy.sets, {}, 6), std::invalid_argument);
  EXPECT_THROW(MaxCoverageSelection(toy.sets, std::vector<double>(10, 1.0), 2),
               std::invalid_argument);  // ids beyond the weights
}

}  // namespace
}  // namespace scanmerge::optimize
