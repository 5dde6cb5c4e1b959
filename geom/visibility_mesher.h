// A surface mesh from SfM points and the rays that saw them, in the spirit of Vu et al. (PAMI 2012)
// and Labatut et al. (2009): the Delaunay tetrahedralisation of the points, free space carved by
// every camera-to-point ray, each tetrahedron labelled inside or outside by a minimum s-t cut, and
// the triangles between an inside and an outside tetrahedron kept.
//
// Before the tetrahedralisation, points with no triangulation angle and statistical outliers are
// left out (see the options). The energy (visibility only, no smoothness term). Source = outside
// (free space), sink = inside. For each observation, a ray from the camera centre c to the point p:
//   - the tetrahedron holding c is linked to the source with weight w (c is in free space);
//   - each triangle the segment c -> p crosses costs w when the tetrahedron on the camera's side is
//     outside and the one on the point's side inside (the ray would pass through matter);
//   - the tetrahedron just behind p (along c -> p, in p's star) is linked to the sink with weight
//     w (the surface is at p, matter is behind it).
// Outside the convex hull, each of CGAL's infinite cells (a hull facet's cone to infinity) is a
// node like the others: a ray that leaves the hull through it towards its camera makes it free
// space. Cells no ray reached (neither tree of the flow claims them) are inside: a region no
// camera looked into is taken as matter, so the surface is the boundary of the observed free
// space, and the ground under a scene (the hull's underside, which no ray leaves through) is kept.
// No smoothness term is added on purpose: it would trade the large triangles of sparse
// (low-texture) regions against many small ones and flatten complex structure, and the planner
// reads exactly these two signals (Eq. aim).
//
// The property the planner relies on follows from the Delaunay triangulation: where points are
// sparse (little texture) the triangles are large; where structure is complex the points, and
// so the triangles, are many.
//
// CGAL and Boost stay in the .cpp.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "geom/mesh.h"
#include "geom/reconstruction.h"

namespace scanmerge::geom {

struct VisibilityMesherOptions {
  // w above: the weight of each ray's free-space and behind-the-point terms. Only ratios between
  // rays matter, so every ray weighs the same; it is an option so that the energy can be tested.
  double ray_weight = 1.0;
  // The tetrahedron behind p is taken `behind_weight` * w: above 1, the point's surface evidence
  // outweighs one ray that passes it.
  double behind_weight = 1.0;
  // Statistical outlier removal before meshing: a point whose mean distance to its
  // `outlier_neighbors` nearest points exceeds `outlier_factor` times the median of that over all
  // points is left out. Wrong matches triangulate far off the scene, where no ray passes to cut
  // them away, and would span huge triangles (which the planner would read as low texture).
  // outlier_factor 0 keeps every point.
  int outlier_neighbors = 8;
  double outlier_factor = 10.0;
  // A point whose rays meet at less than this angle (the largest over pairs of its cameras) has no
  // depth to speak of, and is left out; COLMAP's triangulator uses 1.5 degrees. Images of one
  // ground station share a centre, so a match between two of them triangulates anywhere.
  double min_triangulation_angle_deg = 1.5;

  // Throws std::invalid_argument unless both weights are finite and > 0, outlier_neighbors >= 1,
  // outlier_factor is finite and >= 0 and the angle is in [0, 90).
  void Check() const;
};

struct VisibilityMesherSummary {
  int64_t num_points = 0;         // input points
  int64_t num_unique_points = 0;  // after merging exact duplicates
  int64_t num_weak = 0;           // distinct points left out for their triangulation angle
  int64_t num_outliers = 0;       // distinct points left out as outliers (after those)
  int64_t num_rays = 0;           // observations cast
  int64_t num_cells = 0;          // finite tetrahedra
  int64_t num_inside_cells = 0;
  int64_t num_crossings = 0;  // triangle crossings of all rays
  int64_t num_faces = 0;      // triangles kept
  double seconds = 0.0;

  std::string Summary() const;
};

// points[i] is seen from camera_centers[j] for every j in observations[i]. Throws
// std::invalid_argument for a non-finite point or centre, a camera index out of range, unequal
// points and observations, fewer than 4 distinct points (after outlier removal) or all of them
// coplanar. The mesh's
// vertices are the points used (in input order), triangles wind counter-clockwise seen from
// outside (the free-space side).
Mesh MeshFromVisibility(const std::vector<Eigen::Vector3d>& points,
                        const std::vector<Eigen::Vector3d>& camera_centers,
                        const std::vector<std::vector<int32_t>>& observations,
                        const VisibilityMesherOptions& options = {},
                        VisibilityMesherSummary* summary = nullptr);

// The same for a COLMAP-like model: its 3D points, seen from the centres of the images in their
// tracks.
Mesh MeshFromVisibility(const Reconstruction& model, const VisibilityMesherOptions& options = {},
                        VisibilityMesherSummary* summary = nullptr);

}  // namespace scanmerge::geom
