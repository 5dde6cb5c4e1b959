// Wavefront OBJ meshes: positions (optionally with r g b), texture coordinates, normals and
// polygonal faces, read into and written from geom::Mesh.
#pragma once

#include <string>

#include "geom/mesh.h"

namespace scanmerge::geom {

// Reads `v x y z [w]` or `v x y z r g b` (colours as floats 0..1, as MeshLab and others write them;
// either every vertex has a colour or none), `vt u v [w]`, `vn x y z`, and `f` with corners `v`,
// `v/vt`, `v//vn` or `v/vt/vn`, indices 1-based or negative (relative to the elements defined so
// far). Polygons are triangulated as a fan around their first corner. `usemtl` gives each later
// face a material id, the index of its name in order of first appearance; faces before the first
// `usemtl` get -1, and a file without `usemtl` has no material_ids. Comments (`#` to the end of the
// line), `mtllib`, `g`, `o` and `s` are ignored; any other statement (`l`, `p`, curves) is an
// Error, not a silent skip.
//
// UVs and normals are per vertex in Mesh, so a position used with different vt/vn is split: there
// is one output vertex per distinct (v, vt, vn). Output vertex i < the number of `v` lines is file
// vertex i with the first vt/vn it was used with (unused vertices are kept); the splits follow, in
// order of first use. When some corners name a vt (vn) and others do not, those others get UV (0,
// 0) (normal zero).
//
// Throws scanmerge::Error naming the file and the line for: an index 0 or out of range, a token
// that is not a number, NaN or Inf, a colour outside 0..1, a face of fewer than 3 corners, a
// malformed corner, a file without vertices.
Mesh ReadObj(const std::string& path);

// Writes v (with r g b when the mesh has colours), vt when it has UVs, vn when it has normals, and
// triangles with the matching corner form, through AtomicFile. Material ids become `usemtl
// material_<id>` wherever the id changes; ReadObj numbers materials by first appearance, so ids
// that are not already in that order come back renumbered. Throws scanmerge::Error when the mesh is
// inconsistent, or when a face with id -1 follows one with a material (OBJ cannot unset a
// material).
void WriteObj(const std::string& path, const Mesh& mesh);

}  // namespace scanmerge::geom
