#include "pipeline/mesh_stage.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <stdexcept>
#include <string>
#include <string_view>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "geom/colmap_io.h"
#include "geom/error.h"
#include "geom/obj.h"
#include "geom/ply.h"
#include "pipeline/json_io.h"

namespace scanmerge::pipeline {
namespace {

namespace fs = std::filesystem;

nlohmann::json MesherJson(const geom::VisibilityMesherSummary& s) {
  return {{"points", s.num_points},    {"unique_points", s.num_unique_points},
          {"weak_points", s.num_weak}, {"outliers", s.num_outliers},
          {"rays", s.num_rays},        {"crossings", s.num_crossings},
          {"cells", s.num_cells},      {"inside_cells", s.num_inside_cells},
          {"faces", s.num_faces},      {"seconds", s.seconds}};
}

MeshStageSummary SummaryFromJson(const fs::path& path) {
  const nlohmann::json j = ReadJsonFile(path);
  MeshStageSummary s;
  s.outcome = StageOutcome::kSkipped;
  try {
    s.source = j.at("source").get<std::string>();
    s.num_vertices = j.at("vertices").get<int64_t>();
    s.num_faces = j.at("faces").get<int64_t>();
    s.area = j.at("area").get<double>();
  } catch (const nlohmann::json::exception& e) {
    throw Error(path.string(), "", std::string("malformed mesh summary: ") + e.what());
  }
  return s;
}

}  // namespace

void MeshStageOptions::Check() const { mesher.Check(); }

std::string MeshStageSummary::Summary() const {
  std::string text =
      fmt::format("mesh ({}): {} vertices, {} faces, {:.1f} m2{}", source, num_vertices, num_faces,
                  area, outcome == StageOutcome::kSkipped ? " (up to date, skipped)" : "");
  if (outcome == StageOutcome::kRan) text += fmt::format(", {:.2f} s", seconds);
  return text;
}

geom::Mesh ReadUserMesh(const fs::path& path) {
  if (!fs::is_regular_file(path)) throw Error(path.string(), "", "no such mesh file");
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return char(std::tolower(c)); });
  geom::Mesh mesh;
  if (ext == ".ply") {
    mesh = geom::ReadPlyMesh(path.string());
  } else if (ext == ".obj") {
    mesh = geom::ReadObj(path.string());
  } else {
    throw Error(path.string(), "", "unknown mesh format: expected .ply or .obj");
  }
  if (mesh.NumFaces() == 0) throw Error(path.string(), "", "the mesh has no triangles");
  for (size_t v = 0; v < mesh.NumVertices(); ++v) {
    if (!mesh.vertices[v].allFinite())
      throw Error(path.string(), fmt::format("vertex {}", v), "a finite position expected");
  }
  for (size_t f = 0; f < mesh.NumFaces(); ++f) {
    for (int c = 0; c < 3; ++c) {
      const int index = mesh.triangles[f][c];
      if (index < 0 || size_t(index) >= mesh.NumVertices()) {
        throw Error(path.string(), fmt::format("face {}", f),
                    fmt::format("vertex index {} of {} vertices", index, mesh.NumVertices()));
      }
    }
  }
  return mesh;
}

MeshStageSummary RunMeshStage(const Workspace& workspace, const MeshStageOptions& options) {
  options.Check();
  const auto start = std::chrono::steady_clock::now();
  StageSpec spec;
  spec.name = "mesh";
  spec.output = "mesh";
  fs::path user_mesh;
  if (!options.user_mesh.empty()) {
    user_mesh = fs::absolute(options.user_mesh).lexically_normal();
    spec.inputs = {fs::relative(user_mesh, workspace.root()).string()};
    spec.parameters = {{"source", "user"}, {"user_mesh", user_mesh.string()}};
  } else {
    if (!fs::is_directory(workspace.sparse()))
      throw Error(workspace.sparse().string(), "", "no SfM model (sparse/ is missing)");
    spec.inputs = {"sparse"};
    spec.parameters = {{"source", "visibility"},
                       {"ray_weight", options.mesher.ray_weight},
                       {"behind_weight", options.mesher.behind_weight}};
  }

  MeshStageSummary summary;
  const StageOutcome outcome = RunStage(workspace, spec, options.force, [&](const fs::path& out) {
    geom::Mesh mesh;
    nlohmann::json json = {{"format", "scanmerge-mesh-1"}};
    if (!user_mesh.empty()) {
      mesh = ReadUserMesh(user_mesh);
      summary.source = "user";
      json["user_mesh"] = user_mesh.string();
    } else {
      const std::string sparse = workspace.sparse().string();
      const geom::Reconstruction model = geom::ReadColmapModel(sparse);
      if (model.points3D.empty()) throw Error(sparse, "points3D", "the model has no 3D points");
      std::string why;
      if (!model.IsConsistent(&why)) throw Error(sparse, "", "inconsistent model: " + why);
      try {
        mesh = geom::MeshFromVisibility(model, options.mesher, &summary.mesher);
      } catch (const std::invalid_argument& e) {
        // The library's message names the library; the user's line names the file instead.
        std::string what = e.what();
        constexpr std::string_view kPrefix = "MeshFromVisibility: ";
        if (what.starts_with(kPrefix)) what.erase(0, kPrefix.size());
        throw Error(sparse, "points3D", what);
      }
      if (mesh.NumFaces() == 0)
        throw Error(sparse, "", "meshing gave no surface (no ray carved any free space)");
      summary.source = "visibility";
      json["user_mesh"] = nullptr;
      json["mesher"] = MesherJson(summary.mesher);
      spdlog::info("mesh: {}", summary.mesher.Summary());
    }
    summary.num_vertices = int64_t(mesh.NumVertices());
    summary.num_faces = int64_t(mesh.NumFaces());
    summary.area = mesh.SurfaceArea();
    json["source"] = summary.source;
    json["vertices"] = summary.num_vertices;
    json["faces"] = summary.num_faces;
    json["area"] = summary.area;
    geom::PlyWriteOptions ply;
    ply.comments = {"scanmerge mesh (" + summary.source + "), SfM frame"};
    geom::WritePly((out / "mesh.ply").string(), mesh, ply);
    WriteJsonFile(out / "summary.json", json);
  });
  if (outcome == StageOutcome::kSkipped) return SummaryFromJson(workspace.mesh() / "summary.json");
  summary.outcome = outcome;
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace scanmerge::pipeline
