#include "geom/visibility_mesher.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <unordered_map>
#include <utility>

#include <CGAL/Delaunay_triangulation_3.h>
#include <CGAL/Delaunay_triangulation_cell_base_3.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Spatial_sort_traits_adapter_3.h>
#include <CGAL/Triangulation_cell_base_with_info_3.h>
#include <CGAL/Triangulation_vertex_base_with_info_3.h>
#include <CGAL/hilbert_sort.h>
#include <CGAL/property_map.h>
// GCC 12 sees an iterator of Boost's edge list as maybe uninitialized (it is set before use).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <boost/graph/adjacency_list.hpp>
#include <boost/graph/boykov_kolmogorov_max_flow.hpp>
#pragma GCC diagnostic pop
#include <fmt/format.h>

#include "geom/kdtree.h"
#include "geom/progress.h"

namespace scanmerge::geom {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using VertexBase = CGAL::Triangulation_vertex_base_with_info_3<int32_t, Kernel>;
using CellBase =
    CGAL::Triangulation_cell_base_with_info_3<int32_t, Kernel,
                                              CGAL::Delaunay_triangulation_cell_base_3<Kernel>>;
using Tds = CGAL::Triangulation_data_structure_3<VertexBase, CellBase>;
using Delaunay = CGAL::Delaunay_triangulation_3<Kernel, Tds>;
using Point = Kernel::Point_3;
using CellHandle = Delaunay::Cell_handle;
using VertexHandle = Delaunay::Vertex_handle;

Point ToPoint(const Eigen::Vector3d& p) { return Point(p.x(), p.y(), p.z()); }

// The three vertices of cell c other than vertex k, in a fixed order.
std::array<Point, 3> FacetPoints(CellHandle c, int k) {
  return {c->vertex((k + 1) & 3)->point(), c->vertex((k + 2) & 3)->point(),
          c->vertex((k + 3) & 3)->point()};
}

// True when q lies strictly on the other side of facet k of c than c's vertex k.
bool BeyondFacet(CellHandle c, int k, const Point& q) {
  const std::array<Point, 3> f = FacetPoints(c, k);
  const CGAL::Orientation inner = CGAL::orientation(f[0], f[1], f[2], c->vertex(k)->point());
  const CGAL::Orientation side = CGAL::orientation(f[0], f[1], f[2], q);
  return side != CGAL::COPLANAR && side != inner;
}

// True when the line through p and q meets the triangle (x, y, z) (its boundary included): the
// three signed volumes have no two strictly opposite signs.
bool LineMeetsTriangle(const Point& p, const Point& q, const std::array<Point, 3>& t) {
  const CGAL::Orientation a = CGAL::orientation(p, q, t[0], t[1]);
  const CGAL::Orientation b = CGAL::orientation(p, q, t[1], t[2]);
  const CGAL::Orientation c = CGAL::orientation(p, q, t[2], t[0]);
  const bool any_positive = a == CGAL::POSITIVE || b == CGAL::POSITIVE || c == CGAL::POSITIVE;
  const bool any_negative = a == CGAL::NEGATIVE || b == CGAL::NEGATIVE || c == CGAL::NEGATIVE;
  return !(any_positive && any_negative);
}

// The finite cell of v's star that the ray from v towards q enters first, and v's index in it;
// {nullptr, -1} when the ray leaves the convex hull at once (v on the hull, q outside).
std::pair<CellHandle, int> ConeCell(const Delaunay& dt, VertexHandle v, const Point& q,
                                    std::vector<CellHandle>* star) {
  star->clear();
  dt.finite_incident_cells(v, std::back_inserter(*star));
  for (CellHandle c : *star) {
    const int i = c->index(v);
    bool inside = true;
    for (int j = 0; j < 4 && inside; ++j) {
      if (j == i) continue;
      // q must not lie strictly beyond any facet through v.
      inside = !BeyondFacet(c, j, q);
    }
    if (inside) return {c, i};
  }
  return {CellHandle(), -1};
}

// Of the infinite cells at hull vertex v, the one whose hull facet faces the direction v -> q
// most (largest cosine between the facet's outward normal and the direction); null if none
// faces it at all.
CellHandle ExitCellAtVertex(const Delaunay& dt, VertexHandle v, const Point& q,
                            std::vector<CellHandle>* star) {
  star->clear();
  dt.incident_cells(v, std::back_inserter(*star));
  const Kernel::Vector_3 d = q - v->point();
  CellHandle best;
  double best_cos = 0.0;
  for (CellHandle c : *star) {
    if (!dt.is_infinite(c)) continue;
    const int k = c->index(dt.infinite_vertex());
    const CellHandle inner = c->neighbor(k);
    const int opposite = inner->index(c);
    const std::array<Point, 3> f = FacetPoints(inner, opposite);
    Kernel::Vector_3 normal = CGAL::cross_product(f[1] - f[0], f[2] - f[0]);
    if (normal * (inner->vertex(opposite)->point() - f[0]) > 0) normal = -normal;
    const double length = std::sqrt(normal.squared_length() * d.squared_length());
    if (length <= 0) continue;
    const double cosine = (normal * d) / length;
    if (cosine > best_cos) {
      best_cos = cosine;
      best = c;
    }
  }
  return best;
}

// Capacities of the s-t graph, accumulated per cell and per cell pair.
struct Energy {
  std::vector<double> source;  // per cell: outside evidence
  std::vector<double> sink;    // per cell: inside evidence
  // (a, b) with a < b: {capacity a -> b, capacity b -> a}.
  std::unordered_map<uint64_t, std::array<double, 2>> pairs;

  void AddEdge(int32_t from, int32_t to, double w) {
    const bool forward = from < to;
    const uint64_t key = forward ? (uint64_t(uint32_t(from)) << 32) | uint32_t(to)
                                 : (uint64_t(uint32_t(to)) << 32) | uint32_t(from);
    pairs[key][forward ? 0 : 1] += w;
  }
};

// Walks the segment from point vertex v towards camera centre c, adding its terms to `energy`.
// Returns the number of triangles crossed.
int64_t CastRay(const Delaunay& dt, VertexHandle v, const Point& camera, double w,
                double behind_weight, std::vector<CellHandle>* star, Energy* energy) {
  const Point& p = v->point();
  // Behind the point: the cell of p's star along the ray's continuation.
  const Point behind(2 * p.x() - camera.x(), 2 * p.y() - camera.y(), 2 * p.z() - camera.z());
  CellHandle behind_cell = ConeCell(dt, v, behind, star).first;
  // On the hull (the ground under a scene, say) the cell behind is an infinite one.
  if (behind_cell == CellHandle()) behind_cell = ExitCellAtVertex(dt, v, behind, star);
  if (behind_cell != CellHandle()) energy->sink[behind_cell->info()] += behind_weight * w;

  auto [cell, apex] = ConeCell(dt, v, camera, star);
  if (cell == CellHandle()) {
    // v is on the hull and the ray leaves it at once: the infinite cell beyond the hull facet at v
    // that faces the camera most is free space.
    const CellHandle exit_cell = ExitCellAtVertex(dt, v, camera, star);
    if (exit_cell != CellHandle()) energy->source[exit_cell->info()] += w;
    return 0;
  }
  int64_t crossings = 0;
  // Leave the cone cell through the facet opposite p, unless the camera is inside it.
  int exit = apex;
  const int64_t max_steps = int64_t(dt.number_of_cells()) + 8;
  for (int64_t step = 0; step < max_steps; ++step) {
    if (!BeyondFacet(cell, exit, camera)) {
      energy->source[cell->info()] += w;  // the camera's own cell is free space
      return crossings;
    }
    const CellHandle next = cell->neighbor(exit);
    energy->AddEdge(next->info(), cell->info(), w);
    ++crossings;
    if (dt.is_infinite(next)) {
      // Left the convex hull towards a camera outside it: the region beyond this hull facet is
      // free space.
      energy->source[next->info()] += w;
      return crossings;
    }
    const int entry = next->index(cell);
    cell = next;
    exit = -1;
    for (int k = 0; k < 4; ++k) {
      if (k != entry && LineMeetsTriangle(p, camera, FacetPoints(cell, k))) {
        exit = k;
        break;
      }
    }
    if (exit < 0) {
      // Only rounding in a degenerate configuration gets here; the camera is taken to be in this
      // cell.
      energy->source[cell->info()] += w;
      return crossings;
    }
  }
  return crossings;
}

using Traits = boost::adjacency_list_traits<boost::vecS, boost::vecS, boost::directedS>;
using Graph = boost::adjacency_list<
    boost::vecS, boost::vecS, boost::directedS,
    boost::property<boost::vertex_index_t, int64_t,
                    boost::property<boost::vertex_color_t, boost::default_color_type,
                                    boost::property<boost::vertex_distance_t, int64_t,
                                                    boost::property<boost::vertex_predecessor_t,
                                                                    Traits::edge_descriptor>>>>,
    boost::property<
        boost::edge_capacity_t, double,
        boost::property<boost::edge_residual_capacity_t, double,
                        boost::property<boost::edge_reverse_t, Traits::edge_descriptor>>>>;

void AddArc(Graph* g, int64_t a, int64_t b, double forward, double backward) {
  auto capacity = boost::get(boost::edge_capacity, *g);
  auto reverse = boost::get(boost::edge_reverse, *g);
  const auto ab = boost::add_edge(a, b, *g).first;
  const auto ba = boost::add_edge(b, a, *g).first;
  capacity[ab] = forward;
  capacity[ba] = backward;
  reverse[ab] = ba;
  reverse[ba] = ab;
}

// True for each cell on the outside (source) side of the minimum cut.
std::vector<bool> SolveLabels(const Energy& energy, int64_t num_cells) {
  Graph g(num_cells + 2);
  const int64_t s = num_cells, t = num_cells + 1;
  for (int64_t c = 0; c < num_cells; ++c) {
    if (energy.source[c] > 0) AddArc(&g, s, c, energy.source[c], 0.0);
    if (energy.sink[c] > 0) AddArc(&g, c, t, energy.sink[c], 0.0);
  }
  // Sorted keys, so that the graph (and any tie in the cut) does not depend on hashing order.
  std::vector<uint64_t> keys;
  keys.reserve(energy.pairs.size());
  for (const auto& [key, capacity] : energy.pairs) keys.push_back(key);
  std::sort(keys.begin(), keys.end());
  for (uint64_t key : keys) {
    const std::array<double, 2>& capacity = energy.pairs.at(key);
    AddArc(&g, int64_t(key >> 32), int64_t(key & 0xFFFFFFFFu), capacity[0], capacity[1]);
  }
  boost::boykov_kolmogorov_max_flow(g, s, t);
  auto color = boost::get(boost::vertex_color, g);
  std::vector<bool> outside(num_cells);
  // Black: the source tree (reachable from the source in the residual graph). White (sink tree)
  // and gray (free: no evidence) are inside.
  for (int64_t c = 0; c < num_cells; ++c) outside[c] = color[c] == boost::black_color;
  return outside;
}

}  // namespace

void VisibilityMesherOptions::Check() const {
  if (!(std::isfinite(ray_weight) && ray_weight > 0))
    throw std::invalid_argument("VisibilityMesherOptions: ray_weight must be finite and > 0");
  if (!(std::isfinite(behind_weight) && behind_weight > 0))
    throw std::invalid_argument("VisibilityMesherOptions: behind_weight must be finite and > 0");
  if (outlier_neighbors < 1)
    throw std::invalid_argument("VisibilityMesherOptions: outlier_neighbors must be >= 1");
  if (!(std::isfinite(outlier_factor) && outlier_factor >= 0))
    throw std::invalid_argument("VisibilityMesherOptions: outlier_factor must be finite and >= 0");
  if (!(min_triangulation_angle_deg >= 0 && min_triangulation_angle_deg < 90))
    throw std::invalid_argument(
        "VisibilityMesherOptions: min_triangulation_angle_deg must be in [0, 90)");
}

std::string VisibilityMesherSummary::Summary() const {
  return fmt::format(
      "{} points ({} distinct; left out: {} weak, {} outliers), {} rays crossing {} triangles, {} "
      "tetrahedra "
      "({} inside), {} faces, {:.2f} s",
      num_points, num_unique_points, num_weak, num_outliers, num_rays, num_crossings, num_cells,
      num_inside_cells, num_faces, seconds);
}

Mesh MeshFromVisibility(const std::vector<Eigen::Vector3d>& points,
                        const std::vector<Eigen::Vector3d>& camera_centers,
                        const std::vector<std::vector<int32_t>>& observations,
                        const VisibilityMesherOptions& options, VisibilityMesherSummary* summary) {
  const auto start = std::chrono::steady_clock::now();
  options.Check();
  if (observations.size() != points.size())
    throw std::invalid_argument("MeshFromVisibility: one observation list per point expected");
  for (size_t i = 0; i < points.size(); ++i) {
    if (!points[i].allFinite())
      throw std::invalid_argument(fmt::format("MeshFromVisibility: point {} is not finite", i));
    for (int32_t j : observations[i]) {
      if (j < 0 || size_t(j) >= camera_centers.size())
        throw std::invalid_argument(fmt::format(
            "MeshFromVisibility: point {} names camera {} of {}", i, j, camera_centers.size()));
    }
  }
  for (size_t j = 0; j < camera_centers.size(); ++j) {
    if (!camera_centers[j].allFinite())
      throw std::invalid_argument(fmt::format("MeshFromVisibility: camera {} is not finite", j));
  }

  // Exact duplicates would be one vertex: each point maps to the first of its coordinates.
  std::vector<int32_t> order(points.size());
  std::iota(order.begin(), order.end(), 0);
  auto less = [&](int32_t a, int32_t b) {
    const Eigen::Vector3d &pa = points[a], &pb = points[b];
    if (pa.x() != pb.x()) return pa.x() < pb.x();
    if (pa.y() != pb.y()) return pa.y() < pb.y();
    if (pa.z() != pb.z()) return pa.z() < pb.z();
    return a < b;
  };
  std::sort(order.begin(), order.end(), less);
  std::vector<int32_t> representative(points.size());
  std::vector<std::pair<Point, int32_t>> unique;
  for (size_t k = 0; k < order.size(); ++k) {
    const int32_t i = order[k];
    if (k > 0 && points[order[k - 1]] == points[i]) {
      representative[i] = representative[order[k - 1]];
    } else {
      representative[i] = i;
      unique.emplace_back(ToPoint(points[i]), i);
    }
  }
  const size_t num_unique = unique.size();
  if (options.min_triangulation_angle_deg > 0) {
    // Over the observations of every point merged into each distinct one.
    std::vector<std::vector<int32_t>> cameras_of(points.size());
    for (size_t i = 0; i < points.size(); ++i) {
      std::vector<int32_t>& c = cameras_of[representative[i]];
      c.insert(c.end(), observations[i].begin(), observations[i].end());
    }
    const double max_cos = std::cos(options.min_triangulation_angle_deg * M_PI / 180.0);
    size_t kept = 0;
    for (size_t k = 0; k < unique.size(); ++k) {
      const int32_t i = unique[k].second;
      std::vector<Eigen::Vector3d> rays;
      for (int32_t j : cameras_of[i]) {
        const Eigen::Vector3d d = camera_centers[j] - points[i];
        if (d.norm() > 0) rays.push_back(d.normalized());
      }
      bool wide = false;
      for (size_t a = 0; a < rays.size() && !wide; ++a) {
        for (size_t b = a + 1; b < rays.size() && !wide; ++b) wide = rays[a].dot(rays[b]) < max_cos;
      }
      if (wide) unique[kept++] = unique[k];
    }
    unique.resize(kept);
  }
  const size_t num_strong = unique.size();
  if (options.outlier_factor > 0 && unique.size() > size_t(options.outlier_neighbors)) {
    std::vector<Eigen::Vector3f> xyz(unique.size());
    for (size_t k = 0; k < unique.size(); ++k) xyz[k] = points[unique[k].second].cast<float>();
    const KdTree tree(xyz);
    std::vector<double> spread(unique.size());
    for (size_t k = 0; k < unique.size(); ++k) {
      double sum = 0.0;
      const std::vector<Neighbor> near = tree.Knn(xyz[k], size_t(options.outlier_neighbors) + 1);
      for (const Neighbor& n : near) sum += std::sqrt(double(n.distance_squared));  // self: 0
      spread[k] = sum / double(near.size() - 1);
    }
    std::vector<double> sorted = spread;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    const double limit = options.outlier_factor * sorted[sorted.size() / 2];
    size_t kept = 0;
    for (size_t k = 0; k < unique.size(); ++k) {
      if (spread[k] <= limit) unique[kept++] = unique[k];
    }
    unique.resize(kept);
  }

  // Inserted along a Hilbert curve with each point's predecessor as the hint: fast, and unlike
  // CGAL's range insertion (a randomised order from a global generator) the same input always
  // gives the same triangulation, degenerate (cospherical) point sets included.
  CGAL::hilbert_sort(unique.begin(), unique.end(),
                     CGAL::Spatial_sort_traits_adapter_3<
                         Kernel, CGAL::First_of_pair_property_map<std::pair<Point, int32_t>>>());
  Delaunay dt;
  {
    CellHandle hint;
    for (const auto& [point, index] : unique) {
      const VertexHandle v = dt.insert(point, hint);
      v->info() = index;
      hint = v->cell();
    }
  }
  if (dt.dimension() < 3) {
    throw std::invalid_argument(
        "MeshFromVisibility: the points span no volume (fewer than 4 distinct, or coplanar)");
  }
  std::vector<VertexHandle> vertex_of(points.size());
  for (auto v = dt.finite_vertices_begin(); v != dt.finite_vertices_end(); ++v) {
    vertex_of[v->info()] = v;
  }
  int32_t num_cells = 0;
  for (auto c = dt.all_cells_begin(); c != dt.all_cells_end(); ++c) c->info() = num_cells++;

  Energy energy;
  energy.source.assign(num_cells, 0.0);
  energy.sink.assign(num_cells, 0.0);

  VisibilityMesherSummary result;
  result.num_points = int64_t(points.size());
  result.num_unique_points = int64_t(num_unique);
  result.num_weak = int64_t(num_unique - num_strong);
  result.num_outliers = int64_t(num_strong - unique.size());
  std::vector<CellHandle> star;
  {
    Progress progress("visibility rays", points.size());
    for (size_t i = 0; i < points.size(); ++i) {
      // An outlier has no vertex, and casts no ray.
      const VertexHandle v = vertex_of[representative[i]];
      if (v != VertexHandle()) {
        for (int32_t j : observations[i]) {
          const Point camera = ToPoint(camera_centers[j]);
          if (camera == v->point()) continue;  // no direction
          result.num_crossings +=
              CastRay(dt, v, camera, options.ray_weight, options.behind_weight, &star, &energy);
          ++result.num_rays;
        }
      }
      progress.Add();
    }
    progress.Finish();
  }

  const std::vector<bool> outside = SolveLabels(energy, num_cells);

  // The interface: every finite triangle between an inside and an outside cell, wound
  // counter-clockwise seen from the outside one.
  Mesh mesh;
  std::vector<int32_t> new_index(points.size(), -1);
  auto vertex_index = [&](VertexHandle v) {
    int32_t& index = new_index[v->info()];
    if (index < 0) {
      index = int32_t(mesh.vertices.size());
      mesh.vertices.push_back(points[v->info()].cast<float>());
    }
    return index;
  };
  for (auto f = dt.finite_facets_begin(); f != dt.finite_facets_end(); ++f) {
    const CellHandle a = f->first;
    const int k = f->second;
    const CellHandle b = a->neighbor(k);
    const bool a_out = outside[a->info()];
    const bool b_out = outside[b->info()];
    if (a_out == b_out) continue;
    // The triangle (a's facet k) faces out of a; it must face the outside cell. Its orientation is
    // tested against a's fourth vertex, or b's when a is infinite (its fourth vertex has no
    // point).
    std::array<VertexHandle, 3> v = {a->vertex((k + 1) & 3), a->vertex((k + 2) & 3),
                                     a->vertex((k + 3) & 3)};
    const bool use_a = !dt.is_infinite(a);
    const Point& fourth = use_a ? a->vertex(k)->point() : b->vertex(b->index(a))->point();
    const bool faces_fourth =
        CGAL::orientation(v[0]->point(), v[1]->point(), v[2]->point(), fourth) == CGAL::POSITIVE;
    // Facing the outside cell = facing the fourth vertex when that cell is the outside one.
    const bool fourth_is_outside = use_a ? a_out : b_out;
    if (faces_fourth != fourth_is_outside) std::swap(v[1], v[2]);
    mesh.triangles.emplace_back(vertex_index(v[0]), vertex_index(v[1]), vertex_index(v[2]));
  }
  // Vertices in input order and triangles sorted, whatever order the facets came in.
  {
    std::vector<int32_t> used;
    for (size_t i = 0; i < new_index.size(); ++i) {
      if (new_index[i] >= 0) used.push_back(int32_t(i));
    }
    std::vector<int32_t> remap(mesh.vertices.size());
    std::vector<Eigen::Vector3f> vertices(used.size());
    for (size_t k = 0; k < used.size(); ++k) {
      remap[new_index[used[k]]] = int32_t(k);
      vertices[k] = points[used[k]].cast<float>();
    }
    for (Eigen::Vector3i& t : mesh.triangles) {
      for (int c = 0; c < 3; ++c) t[c] = remap[t[c]];
      // Lowest index first, winding kept.
      while (t[0] > t[1] || t[0] > t[2]) t = Eigen::Vector3i(t[1], t[2], t[0]);
    }
    mesh.vertices = std::move(vertices);
    // CGAL visits each facet from the cell at the lower address, so the facet order depends on
    // the allocator; sorted, the mesh does not.
    std::sort(mesh.triangles.begin(), mesh.triangles.end(),
              [](const Eigen::Vector3i& a, const Eigen::Vector3i& b) {
                return std::lexicographical_compare(a.data(), a.data() + 3, b.data(), b.data() + 3);
              });
  }

  result.num_cells = int64_t(dt.number_of_finite_cells());
  for (auto c = dt.finite_cells_begin(); c != dt.finite_cells_end(); ++c) {
    if (!outside[c->info()]) ++result.num_inside_cells;
  }
  result.num_faces = int64_t(mesh.triangles.size());
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (summary != nullptr) *summary = result;
  return mesh;
}

Mesh MeshFromVisibility(const Reconstruction& model, const VisibilityMesherOptions& options,
                        VisibilityMesherSummary* summary) {
  std::vector<Eigen::Vector3d> centers;
  std::unordered_map<uint32_t, int32_t> camera_index;
  for (const Image& image : model.images) {
    camera_index.emplace(image.image_id, int32_t(centers.size()));
    centers.push_back(image.cam_from_world.Origin());
  }
  std::vector<Eigen::Vector3d> points;
  std::vector<std::vector<int32_t>> observations;
  points.reserve(model.points3D.size());
  observations.reserve(model.points3D.size());
  for (const Point3D& point : model.points3D) {
    points.push_back(point.xyz);
    std::vector<int32_t>& seen = observations.emplace_back();
    for (const TrackElement& element : point.track) {
      const auto it = camera_index.find(element.image_id);
      if (it == camera_index.end()) {
        throw std::invalid_argument(fmt::format(
            "MeshFromVisibility: point {} names image {}, which the model does not hold",
            point.point3D_id, element.image_id));
      }
      seen.push_back(it->second);
    }
    // One ray per image, however many of its 2D points the track holds.
    std::sort(seen.begin(), seen.end());
    seen.erase(std::unique(seen.begin(), seen.end()), seen.end());
  }
  return MeshFromVisibility(points, centers, observations, options, summary);
}

}  // namespace scanmerge::geom
