// `scanmerge mesh`: the surface mesh the planner casts its rays at (the paper's Sec. III-A,
// "Surface Meshing"). From the SfM model's points and their observations by the visibility mesher
// (geom/visibility_mesher.h), or a user's mesh (PLY or OBJ) checked and copied. Writes
// mesh/mesh.ply (binary, in the SfM frame) and mesh/summary.json (docs/workspace.md).
#pragma once

#include <filesystem>
#include <string>

#include "geom/visibility_mesher.h"
#include "pipeline/stage.h"
#include "pipeline/workspace.h"

namespace scanmerge::pipeline {

struct MeshStageOptions {
  // A user's mesh (.ply or .obj) to use instead of meshing the SfM points; empty: mesh them.
  std::filesystem::path user_mesh;
  geom::VisibilityMesherOptions mesher;
  bool force = false;  // run even when the manifest says the output is up to date

  // Throws std::invalid_argument for bad mesher options.
  void Check() const;
};

struct MeshStageSummary {
  StageOutcome outcome = StageOutcome::kRan;
  std::string source;  // "visibility" or "user"
  int64_t num_vertices = 0;
  int64_t num_faces = 0;
  double area = 0.0;                     // m2 in the SfM frame
  geom::VisibilityMesherSummary mesher;  // for source "visibility"
  double seconds = 0.0;

  std::string Summary() const;
};

// Throws scanmerge::Error when sparse/ is missing or malformed, the model has no 3D points or they
// span no volume, or the user's mesh is unreadable, has no triangles, a non-finite vertex or a
// vertex index out of range. On a skip (up to date), the summary is read back from
// mesh/summary.json.
MeshStageSummary RunMeshStage(const Workspace& workspace, const MeshStageOptions& options);

// A user's mesh: PLY or OBJ by extension, checked as RunMeshStage says.
geom::Mesh ReadUserMesh(const std::filesystem::path& path);

}  // namespace scanmerge::pipeline
