// `scanmerge info FILE_OR_MODEL_DIR`: what a file holds (counts, bounds, camera models, scan
// headers), for every format scanmerge reads. Big PLY and PTX files are streamed, never held whole.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <string>

#include <fmt/format.h>

#include "app/commands.h"
#include "geom/colmap_io.h"
#include "geom/error.h"
#include "geom/obj.h"
#include "geom/ply.h"
#include "geom/ptx.h"

namespace scanmerge::app {
namespace {

namespace fs = std::filesystem;

struct Bounds {
  Eigen::Vector3d min = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d max = -Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  void Add(const Eigen::Vector3d& p) {
    min = min.cwiseMin(p);
    max = max.cwiseMax(p);
  }
  std::string ToString() const {
    if (!(min.x() <= max.x())) return "empty";
    return fmt::format("[{:.3f}, {:.3f}, {:.3f}] .. [{:.3f}, {:.3f}, {:.3f}]", min.x(), min.y(),
                       min.z(), max.x(), max.y(), max.z());
  }
};

const char* FormatName(geom::PlyFormat format) {
  switch (format) {
    case geom::PlyFormat::kAscii:
      return "ascii";
    case geom::PlyFormat::kBinaryLittleEndian:
      return "binary_little_endian";
    case geom::PlyFormat::kBinaryBigEndian:
      return "binary_big_endian";
  }
  return "?";
}

void PrintColmap(const std::string& dir) {
  const geom::Reconstruction model = geom::ReadColmapModel(dir);
  const bool binary = fs::exists(fs::path(dir) / "cameras.bin");
  fmt::print("COLMAP model ({}): {}\n", binary ? "binary" : "text", dir);
  std::map<std::string, int> models;
  for (const geom::Camera& camera : model.cameras)
    ++models[std::string(geom::ModelName(camera.model))];
  fmt::print("  cameras: {}", model.cameras.size());
  for (const auto& [name, count] : models) fmt::print("  {} x {}", count, name);
  fmt::print("\n  images: {}\n", model.images.size());
  size_t points2D = 0;
  for (const geom::Image& image : model.images) points2D += image.points2D.size();
  Bounds bounds;
  for (const geom::Point3D& point : model.points3D) bounds.Add(point.xyz);
  const size_t observations = model.NumObservations();
  fmt::print("  2D points: {}\n  3D points: {}, bounds {}\n", points2D, model.points3D.size(),
             bounds.ToString());
  fmt::print("  observations: {}, mean track length {:.2f}, mean reprojection error {:.3f} px\n",
             observations,
             model.points3D.empty() ? 0.0 : double(observations) / model.points3D.size(),
             model.MeanReprojectionError());
}

void PrintPly(const std::string& path) {
  geom::PlyVertexStream stream(path);
  const geom::PlyHeader& header = stream.header();
  fmt::print("PLY ({}): {}\n", FormatName(header.format), path);
  for (const geom::PlyElement& element : header.elements) {
    fmt::print("  element {} x {}:", element.name, element.count);
    for (const geom::PlyProperty& property : element.properties) {
      if (property.is_list) {
        fmt::print(" {}(list {} {})", property.name, geom::PlyTypeName(property.count_type),
                   geom::PlyTypeName(property.type));
      } else {
        fmt::print(" {}({})", property.name, geom::PlyTypeName(property.type));
      }
    }
    fmt::print("\n");
  }
  for (const std::string& comment : header.comments) fmt::print("  comment {}\n", comment);
  Bounds bounds;
  geom::PointCloud chunk;
  while (stream.Next(1 << 20, &chunk) > 0) {
    for (const Eigen::Vector3f& p : chunk.xyz) bounds.Add(p.cast<double>());
  }
  fmt::print("  vertex bounds {}\n", bounds.ToString());
  // Faces are read whole (meshes are small next to scans), so a broken face list is reported too.
  const geom::PlyElement* faces = header.Find("face");
  if (faces != nullptr && faces->count > 0) {
    const geom::Mesh mesh = geom::ReadPlyMesh(path);
    fmt::print("  triangles: {}, area {:.3f} m2\n", mesh.NumFaces(), mesh.SurfaceArea());
  }
}

void PrintPtx(const std::string& path) {
  geom::PtxReader reader(path);
  fmt::print("PTX: {}\n", path);
  geom::Scan scan;
  while (reader.Next(&scan)) {
    Eigen::Vector3f lo, hi;
    scan.points.Bounds(&lo, &hi);
    const uint64_t cells = uint64_t{scan.grid_rows} * scan.grid_cols;
    fmt::print("  scan {}: {} columns x {} rows, {} points kept ({:.1f} %), {}{}\n", scan.name,
               scan.grid_cols, scan.grid_rows, scan.size(),
               cells == 0 ? 0.0 : 100.0 * scan.size() / cells,
               scan.points.HasColors() ? "rgb" : "no colour",
               scan.points.HasIntensity() ? " + intensity" : "");
    Bounds bounds;
    if (scan.size() > 0) {
      bounds.Add(lo.cast<double>());
      bounds.Add(hi.cast<double>());
    }
    fmt::print("    bounds in the scan frame {}\n", bounds.ToString());
    if (scan.world_from_scan) {
      const Eigen::Vector3d& t = scan.world_from_scan->translation;
      fmt::print("    registered: scanner at [{:.3f}, {:.3f}, {:.3f}]\n", t.x(), t.y(), t.z());
    }
  }
}

void PrintObj(const std::string& path) {
  const geom::Mesh mesh = geom::ReadObj(path);
  Bounds bounds;
  for (const Eigen::Vector3f& v : mesh.vertices) bounds.Add(v.cast<double>());
  int materials = 0;
  for (int32_t id : mesh.material_ids) materials = std::max(materials, id + 1);
  fmt::print(
      "OBJ: {}\n  vertices: {}{}{}\n  triangles: {}, area {:.3f} m2, materials: {}\n  bounds {}\n",
      path, mesh.NumVertices(), mesh.uvs.empty() ? "" : " with uvs",
      mesh.normals.empty() ? "" : " with normals", mesh.NumFaces(), mesh.SurfaceArea(), materials,
      bounds.ToString());
}

void PrintInfo(const std::string& path) {
  if (fs::is_directory(path)) {
    PrintColmap(path);
    return;
  }
  if (!fs::exists(path)) throw Error(path, "", "no such file or folder");
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  if (ext == ".ply") {
    PrintPly(path);
  } else if (ext == ".ptx") {
    PrintPtx(path);
  } else if (ext == ".obj") {
    PrintObj(path);
  } else {
    throw Error(path, "", "unknown format: expected .ply, .ptx, .obj or a COLMAP model folder");
  }
}

void RegisterInfoCommand(CLI::App& app, CommandRegistry* registry) {
  auto path = std::make_shared<std::string>();
  CLI::App* command =
      app.add_subcommand("info", "print what a PLY, PTX, OBJ file or COLMAP model holds");
  command->add_option("path", *path, "file or COLMAP model folder")->required();
  registry->Add(command, [path] {
    PrintInfo(*path);
    return 0;
  });
}

}  // namespace

const CommandGroup kInfoCommand("00-info", RegisterInfoCommand);

}  // namespace scanmerge::app
