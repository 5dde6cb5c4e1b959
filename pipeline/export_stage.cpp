#include "pipeline/export_stage.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <optional>
#include <sstream>

#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>

#include "geom/atomic_file.h"
#include "geom/colmap_io.h"
#include "geom/error.h"
#include "geom/ply.h"
#include "geom/progress.h"
#include "pipeline/correspondences.h"
#include "pipeline/json_io.h"
#include "pipeline/report_html.h"
#include "render/gltf_writer.h"

namespace scanmerge::pipeline {
namespace {

namespace fs = std::filesystem;

constexpr geom::Rgb8 kMeshColor = {190, 190, 185};
constexpr geom::Rgb8 kFrustumColor = {40, 90, 230};
constexpr geom::Rgb8 kPotentialColor = {150, 150, 150};
constexpr geom::Rgb8 kPlannedColor = {255, 120, 0};
constexpr geom::Rgb8 kGrey = {128, 128, 128};

bool HasModel(const fs::path& dir) {
  for (const char* ext : {".bin", ".txt"}) {
    bool all = true;
    for (const char* name : {"cameras", "images", "points3D"}) {
      all = all && fs::exists(dir / (std::string(name) + ext));
    }
    if (all) return true;
  }
  return false;
}

// A scan's placement from merged/scans.json, by name.
std::map<std::string, geom::Sim3> ReadMergedScans(const fs::path& path) {
  const std::string file = path.string();
  const nlohmann::json json = ReadJsonFile(path);
  const nlohmann::json& format = JsonMember(json, "format", file, "");
  if (!format.is_string() || format.get<std::string>() != "scanmerge-merged-1") {
    throw Error(file, "format", "expected \"scanmerge-merged-1\"");
  }
  const nlohmann::json& scans = JsonMember(json, "scans", file, "");
  if (!scans.is_array()) throw Error(file, "scans", "expected an array");
  std::map<std::string, geom::Sim3> placements;
  for (size_t i = 0; i < scans.size(); ++i) {
    const std::string where = "scans[" + std::to_string(i) + "]";
    const nlohmann::json& name = JsonMember(scans[i], "name", file, where);
    if (!name.is_string()) throw Error(file, where + ".name", "expected a string");
    placements[name.get<std::string>()] = Sim3FromJson(
        JsonMember(scans[i], "sfm_from_scan", file, where), file, where + ".sfm_from_scan");
  }
  return placements;
}

// Evenly spread indices: floor(j * n / m) for j < m (all of them when m >= n); n * m fits in 64
// bits for any scan and budget a GLB can hold.
std::vector<size_t> Decimate(size_t n, size_t m) {
  std::vector<size_t> indices;
  if (m >= n) {
    indices.resize(n);
    for (size_t i = 0; i < n; ++i) indices[i] = i;
    return indices;
  }
  indices.reserve(m);
  for (size_t j = 0; j < m; ++j) {
    indices.push_back(static_cast<size_t>(static_cast<uint64_t>(j) * n / m));
  }
  return indices;
}

Eigen::Vector3f Transform(const geom::Sim3& sim, const Eigen::Vector3f& p) {
  return (sim * p.cast<double>()).cast<float>();
}

// Grey from intensity (any range) when a scan has no colour.
std::vector<geom::Rgb8> ScanColors(const geom::PointCloud& cloud) {
  if (cloud.HasColors()) return cloud.rgb;
  std::vector<geom::Rgb8> colors(cloud.size(), kGrey);
  if (!cloud.HasIntensity() || cloud.empty()) return colors;
  const auto [lo, hi] = std::minmax_element(cloud.intensity.begin(), cloud.intensity.end());
  const float range = *hi - *lo;
  if (!(range > 0.0f)) return colors;
  for (size_t i = 0; i < cloud.size(); ++i) {
    const auto g = static_cast<uint8_t>(std::lround(255.0f * (cloud.intensity[i] - *lo) / range));
    colors[i] = {g, g, g};
  }
  return colors;
}

struct Station {
  std::string name;
  Eigen::Vector3d position;
  nlohmann::json extras;
};

// plan/potential.json ({"stations": [...]}) or plan/stations.json ({"selected": [...]}), as
// pipeline/plan_stage writes them, or any array of objects (at the top, or under "stations",
// "selected", "potential" or "locations") each with a position in the SfM frame under "position",
// "position_in_sfm" or "center" and optionally a "potential_id", "id" or "name" (so that a planned
// station and its potential location share a number); the other scalar members go into the
// marker's extras.
std::vector<Station> ReadStations(const fs::path& path, const std::string& prefix) {
  const std::string file = path.string();
  const nlohmann::json json = ReadJsonFile(path);
  const nlohmann::json* list = json.is_array() ? &json : nullptr;
  std::string where;
  for (const char* key : {"stations", "selected", "potential", "locations"}) {
    if (list == nullptr && json.is_object() && json.contains(key) && json[key].is_array()) {
      list = &json[key];
      where = key;
    }
  }
  if (list == nullptr) {
    throw Error(file, "", "expected an array of stations (or one under \"stations\")");
  }
  std::vector<Station> stations;
  for (size_t i = 0; i < list->size(); ++i) {
    const nlohmann::json& item = (*list)[i];
    const std::string item_where = where + "[" + std::to_string(i) + "]";
    if (!item.is_object()) throw Error(file, item_where, "expected an object");
    const nlohmann::json* position = nullptr;
    for (const char* key : {"position", "position_in_sfm", "center"}) {
      if (position == nullptr && item.contains(key)) position = &item[key];
    }
    if (position == nullptr || !position->is_array() || position->size() != 3) {
      throw Error(file, item_where + ".position", "expected [x, y, z]");
    }
    Station station;
    for (int k = 0; k < 3; ++k) {
      if (!(*position)[k].is_number() || !std::isfinite((*position)[k].get<double>())) {
        throw Error(file, item_where + ".position[" + std::to_string(k) + "]",
                    "expected a finite number");
      }
      station.position[k] = (*position)[k].get<double>();
    }
    char number[32];
    std::snprintf(number, sizeof(number), "%02zu", i);
    station.name = prefix + "_" + number;
    if (item.contains("name") && item["name"].is_string()) {
      station.name = prefix + "_" + item["name"].get<std::string>();
    }
    for (const char* key : {"id", "potential_id"}) {
      if (item.contains(key) && item[key].is_number_integer()) {
        std::snprintf(number, sizeof(number), "%02lld",
                      static_cast<long long>(item[key].get<int64_t>()));
        station.name = prefix + "_" + number;
      }
    }
    station.extras = nlohmann::json::object();
    station.extras["order"] = i;
    for (auto it = item.begin(); it != item.end(); ++it) {
      if (it.value().is_primitive() && !it.value().is_null()) station.extras[it.key()] = it.value();
    }
    stations.push_back(std::move(station));
  }
  return stations;
}

std::string MlpMatrix(const Eigen::Matrix4d& m) {
  std::ostringstream text;
  text.precision(17);
  text << "\n";
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) text << m(r, c) << " ";
    text << "\n";
  }
  return text.str();
}

std::string XmlEscape(const std::string& text) { return HtmlEscape(text); }

double Diagonal(const std::vector<Eigen::Vector3d>& points) {
  if (points.empty()) return 0.0;
  Eigen::Vector3d lo = points[0], hi = points[0];
  for (const Eigen::Vector3d& p : points) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  return (hi - lo).norm();
}

}  // namespace

const char* PlacementSourceName(PlacementSource source) {
  switch (source) {
    case PlacementSource::kMerged:
      return "merged";
    case PlacementSource::kCoarse:
      return "coarse";
    case PlacementSource::kPrior:
      return "prior";
    case PlacementSource::kNone:
      return "none";
  }
  return "none";
}

std::vector<ScanPlacement> PlaceScans(const Workspace& workspace,
                                      const std::vector<ScanEntry>& scans) {
  const fs::path merged_path = workspace.merged() / "scans.json";
  std::map<std::string, geom::Sim3> merged;
  if (fs::exists(merged_path)) merged = ReadMergedScans(merged_path);
  std::vector<ScanPlacement> placements;
  for (const ScanEntry& entry : scans) {
    ScanPlacement placement;
    placement.scan = entry.name;
    const fs::path coarse_path = workspace.coarse() / (entry.name + ".json");
    if (auto it = merged.find(entry.name); it != merged.end()) {
      placement.source = PlacementSource::kMerged;
      placement.sfm_from_scan = it->second;
    } else if (std::optional<CoarseRegistration> coarse =
                   fs::exists(coarse_path) ? std::optional(ReadCoarseRegistration(coarse_path))
                                           : std::nullopt;
               coarse && coarse->status == CoarseStatus::kRegistered) {
      placement.source = PlacementSource::kCoarse;
      placement.sfm_from_scan = coarse->sfm_from_scan;
    } else if (entry.sfm_from_scan_prior) {
      placement.source = PlacementSource::kPrior;
      placement.sfm_from_scan = geom::Sim3(*entry.sfm_from_scan_prior);
    }
    placements.push_back(placement);
  }
  return placements;
}

fs::path ModelFolder(const Workspace& workspace) {
  const fs::path refined = workspace.merged() / "sparse";
  return HasModel(refined) ? refined : workspace.sparse();
}

void ExportOptions::Check() const {
  if (max_points < 1) throw Error("", "--max-points", "expected a point budget >= 1");
  if (!(sfm || scans || mesh || cameras || stations)) {
    throw Error("", "--what", "nothing selected to export");
  }
}

void ExportOptions::SetWhat(const std::string& list) {
  sfm = scans = mesh = cameras = stations = false;
  std::stringstream stream(list);
  std::string item;
  while (std::getline(stream, item, ',')) {
    if (item == "sfm") {
      sfm = true;
    } else if (item == "scans") {
      scans = true;
    } else if (item == "mesh") {
      mesh = true;
    } else if (item == "cameras") {
      cameras = true;
    } else if (item == "stations") {
      stations = true;
    } else {
      throw Error("", "--what",
                  "unknown item \"" + item + "\": expected sfm, scans, mesh, cameras, stations");
    }
  }
}

std::vector<std::string> ExportOptions::What() const {
  std::vector<std::string> what;
  if (sfm) what.push_back("sfm");
  if (scans) what.push_back("scans");
  if (mesh) what.push_back("mesh");
  if (cameras) what.push_back("cameras");
  if (stations) what.push_back("stations");
  return what;
}

ExportSummary RunExportStage(const Workspace& workspace, const ExportOptions& options) {
  options.Check();
  ExportSummary summary;
  StageSpec spec;
  spec.name = "export";
  spec.parameters = {{"what", options.What()}, {"max_points", options.max_points}};
  spec.inputs = {"sparse", "scans", "mesh", "plan", "synth", "matches", "coarse", "merged", "eval"};
  spec.output = "export";

  summary.outcome = RunStage(workspace, spec, options.force, [&](const fs::path& staging) {
    render::GltfSceneBuilder scene;
    const fs::path model_dir = ModelFolder(workspace);
    const bool refined = model_dir != workspace.sparse();
    if (!refined) {
      summary.notes.push_back(
          "no refined model in merged/sparse: cameras and SfM points from sparse/, no "
          "export/sparse");
    }
    const bool need_model = options.sfm || options.cameras || refined;
    geom::Reconstruction model;
    if (need_model) model = geom::ReadColmapModel(model_dir.string());

    // SfM points.
    geom::PointCloud merged_cloud;
    std::vector<float> merged_source, merged_scan_id;
    std::vector<Eigen::Vector3d> extent;
    if (options.sfm) {
      std::vector<Eigen::Vector3f> xyz;
      std::vector<geom::Rgb8> rgb;
      for (const geom::Point3D& point : model.points3D) {
        xyz.push_back(point.xyz.cast<float>());
        rgb.push_back(point.rgb);
        extent.push_back(point.xyz);
      }
      summary.sfm_points = static_cast<int64_t>(xyz.size());
      if (!xyz.empty()) {
        scene.AddPoints({"sfm_points", render::GltfNodeInfo::kWorld,
                         nlohmann::json{{"source", refined ? "merged/sparse" : "sparse"},
                                        {"points", xyz.size()}}
                             .dump()},
                        xyz, rgb);
      } else {
        summary.notes.push_back("the SfM model has no 3D points");
      }
      merged_cloud.xyz = xyz;
      merged_cloud.rgb = rgb;
      merged_source.assign(xyz.size(), 0.0f);
      merged_scan_id.assign(xyz.size(), -1.0f);
    }

    // Laser scans.
    std::string mlp;
    if (options.scans) {
      const std::vector<ScanEntry> entries = ListScans(workspace);
      const std::vector<ScanPlacement> placements = PlaceScans(workspace, entries);
      std::vector<geom::Scan> scans;
      int64_t total = 0;
      {
        geom::Progress progress("export: loading scans", entries.size());
        for (const ScanEntry& entry : entries) {
          scans.push_back(LoadScan(entry));
          total += static_cast<int64_t>(scans.back().size());
          progress.Add();
        }
      }
      const int group = scene.AddGroup(
          {"laser_scans", render::GltfNodeInfo::kWorld,
           nlohmann::json{
               {"scans", entries.size()}, {"points", total}, {"max_points", options.max_points}}
               .dump()});
      mlp = "<!DOCTYPE MeshLabDocument>\n<MeshLabProject>\n <MeshGroup>\n";
      fs::create_directories(staging / "scans");
      for (size_t s = 0; s < scans.size(); ++s) {
        const geom::Scan& scan = scans[s];
        const ScanPlacement& placement = placements[s];
        ExportScanSummary scan_summary;
        scan_summary.scan = entries[s].name;
        scan_summary.source = placement.source;
        scan_summary.points = static_cast<int64_t>(scan.size());
        if (placement.source == PlacementSource::kNone) {
          summary.notes.push_back("scan " + entries[s].name +
                                  ": no merged, coarse or prior transform; exported as identity");
        } else if (placement.source != PlacementSource::kMerged) {
          summary.notes.push_back("scan " + entries[s].name +
                                  ": not in merged/scans.json; placed by " +
                                  PlacementSourceName(placement.source));
        }
        const std::vector<geom::Rgb8> colors = ScanColors(scan.points);

        // The scene's share: proportional to the scan's size, at least one point.
        const auto share = static_cast<size_t>(
            std::max<int64_t>(1, static_cast<int64_t>(static_cast<double>(options.max_points) *
                                                      scan.size() / std::max<int64_t>(total, 1))));
        const std::vector<size_t> keep = Decimate(scan.size(), share);
        std::vector<Eigen::Vector3f> xyz;
        std::vector<geom::Rgb8> rgb;
        xyz.reserve(keep.size());
        rgb.reserve(keep.size());
        for (size_t i : keep) {
          xyz.push_back(scan.points.xyz[i]);
          rgb.push_back(colors[i]);
        }
        scan_summary.points_in_scene = static_cast<int64_t>(xyz.size());
        nlohmann::json extras = {{"scan", entries[s].name},
                                 {"transform_source", PlacementSourceName(placement.source)},
                                 {"sfm_from_scan", Sim3ToJson(placement.sfm_from_scan)},
                                 {"points_in_file", scan.size()},
                                 {"points_in_node", xyz.size()},
                                 {"indoor", entries[s].indoor}};
        scene.AddPoints({entries[s].name, group, extras.dump()}, xyz, rgb, placement.sfm_from_scan);
        for (const Eigen::Vector3f& p : xyz)
          extent.push_back(Transform(placement.sfm_from_scan, p).cast<double>());

        // The scan in the SfM frame, alone and in merged.ply.
        geom::PointCloud transformed;
        transformed.xyz.resize(scan.size());
        for (size_t i = 0; i < scan.size(); ++i) {
          transformed.xyz[i] = Transform(placement.sfm_from_scan, scan.points.xyz[i]);
        }
        transformed.rgb = scan.points.rgb;
        transformed.intensity = scan.points.intensity;
        geom::PlyWriteOptions ply_options;
        ply_options.comments = {"scanmerge export: scan " + entries[s].name +
                                " in the SfM frame (" + PlacementSourceName(placement.source) +
                                ")"};
        geom::WritePly((staging / "scans" / (entries[s].name + ".ply")).string(), transformed, {},
                       ply_options);
        merged_cloud.xyz.insert(merged_cloud.xyz.end(), transformed.xyz.begin(),
                                transformed.xyz.end());
        merged_cloud.rgb.insert(merged_cloud.rgb.end(), colors.begin(), colors.end());
        merged_source.insert(merged_source.end(), scan.size(), 1.0f);
        merged_scan_id.insert(merged_scan_id.end(), scan.size(), static_cast<float>(s));

        // MeshLab: the scan's own PLY with its transform, where the workspace has one.
        const bool own_ply = entries[s].points_path.extension() == ".ply";
        const std::string filename = own_ply
                                         ? "../scans/" + entries[s].points_path.filename().string()
                                         : "scans/" + entries[s].name + ".ply";
        const Eigen::Matrix4d matrix =
            own_ply ? placement.sfm_from_scan.ToMatrix4() : Eigen::Matrix4d::Identity();
        mlp += "  <MLMesh label=\"" + XmlEscape(entries[s].name) + "\" filename=\"" +
               XmlEscape(filename) + "\" visible=\"1\">\n   <MLMatrix44>" + MlpMatrix(matrix) +
               "</MLMatrix44>\n  </MLMesh>\n";
        summary.scans.push_back(scan_summary);
      }
      mlp += " </MeshGroup>\n <RasterGroup/>\n</MeshLabProject>\n";
      geom::WriteFileAtomic((staging / "scans.mlp").string(), mlp);
    }

    if (!merged_cloud.empty()) {
      std::vector<geom::PlyScalarField> scalars(2);
      scalars[0] = {"source", geom::PlyType::kUint8, std::move(merged_source)};
      scalars[1] = {"scan_id", geom::PlyType::kInt32, std::move(merged_scan_id)};
      geom::PlyWriteOptions ply_options;
      ply_options.comments = {
          "scanmerge export: SfM points (source 0, scan_id -1) and laser "
          "points (source 1, scan_id = index of the scan by name) in the SfM "
          "frame"};
      geom::WritePly((staging / "merged.ply").string(), merged_cloud, scalars, ply_options);
    }

    // The SfM mesh.
    if (options.mesh) {
      const fs::path mesh_path = workspace.mesh() / "mesh.ply";
      if (fs::exists(mesh_path)) {
        const geom::Mesh mesh = geom::ReadPlyMesh(mesh_path.string());
        if (mesh.triangles.empty()) throw Error(mesh_path.string(), "", "mesh has no triangles");
        scene.AddMesh(
            {"sfm_mesh", render::GltfNodeInfo::kWorld,
             nlohmann::json{{"file", "mesh/mesh.ply"}, {"triangles", mesh.NumFaces()}}.dump()},
            mesh, kMeshColor);
        summary.mesh_triangles = static_cast<int64_t>(mesh.NumFaces());
        for (const Eigen::Vector3f& v : mesh.vertices) extent.push_back(v.cast<double>());
      } else {
        summary.notes.push_back("no mesh/mesh.ply: the scene has no mesh");
      }
    }

    // Cameras, and their frusta as one line set.
    if (options.cameras && !model.images.empty()) {
      std::vector<Eigen::Vector3d> centres;
      for (const geom::Image& image : model.images)
        centres.push_back(image.cam_from_world.Origin());
      const double depth = std::max(0.02 * Diagonal(centres), 0.05);
      const int group =
          scene.AddGroup({"cameras", render::GltfNodeInfo::kWorld,
                          nlohmann::json{{"images", model.images.size()},
                                         {"model", refined ? "merged/sparse" : "sparse"}}
                              .dump()});
      std::vector<Eigen::Vector3f> frusta;
      for (const geom::Image& image : model.images) {
        const geom::Camera* camera = model.cameras.Find(image.camera_id);
        if (camera == nullptr) {
          throw Error(model_dir.string(), "image " + std::to_string(image.image_id),
                      "camera " + std::to_string(image.camera_id) + " missing");
        }
        scene.AddCamera(
            {image.name, group,
             nlohmann::json{{"image_id", image.image_id}, {"camera_id", image.camera_id}}.dump()},
            *camera, image.cam_from_world);
        const std::vector<Eigen::Vector3f> segments =
            render::CameraFrustumSegments(*camera, image.cam_from_world, depth);
        frusta.insert(frusta.end(), segments.begin(), segments.end());
      }
      scene.AddLines({"camera_frusta", group, nlohmann::json{{"depth", depth}}.dump()}, frusta,
                     kFrustumColor);
      summary.cameras = static_cast<int>(model.images.size());
      extent.insert(extent.end(), centres.begin(), centres.end());
    }

    // Stations from the plan.
    if (options.stations) {
      const double size = std::max(0.01 * Diagonal(extent), 0.05);
      const struct {
        const char* file;
        const char* group;
        const char* prefix;
        geom::Rgb8 color;
        int* count;
      } kinds[] = {{"potential.json", "potential_stations", "potential", kPotentialColor,
                    &summary.potential_stations},
                   {"stations.json", "planned_stations", "planned", kPlannedColor,
                    &summary.planned_stations}};
      for (const auto& kind : kinds) {
        const fs::path path = workspace.plan() / kind.file;
        if (!fs::exists(path)) {
          summary.notes.push_back(std::string("no plan/") + kind.file + ": no " + kind.group);
          continue;
        }
        const std::vector<Station> stations = ReadStations(path, kind.prefix);
        if (stations.empty()) continue;
        std::vector<render::GltfMarker> markers;
        for (const Station& station : stations) {
          markers.push_back({station.name, station.position, station.extras.dump()});
        }
        scene.AddMarkers({kind.group, render::GltfNodeInfo::kWorld,
                          nlohmann::json{{"file", std::string("plan/") + kind.file}}.dump()},
                         markers, kind.color, size);
        *kind.count = static_cast<int>(stations.size());
      }
    }

    // The refined model, as COLMAP reads it.
    if (refined) {
      geom::WriteColmapBinary(model, (staging / "sparse").string());
      summary.refined_model = true;
    }

    nlohmann::json scans_json = nlohmann::json::array();
    for (const ExportScanSummary& scan : summary.scans) {
      scans_json.push_back({{"scan", scan.scan},
                            {"transform_source", PlacementSourceName(scan.source)},
                            {"points", scan.points},
                            {"points_in_scene", scan.points_in_scene}});
    }
    const nlohmann::json summary_json = {{"format", "scanmerge-export-1"},
                                         {"what", options.What()},
                                         {"max_points", options.max_points},
                                         {"model", refined ? "merged/sparse" : "sparse"},
                                         {"sfm_points", summary.sfm_points},
                                         {"cameras", summary.cameras},
                                         {"mesh_triangles", summary.mesh_triangles},
                                         {"potential_stations", summary.potential_stations},
                                         {"planned_stations", summary.planned_stations},
                                         {"refined_model", summary.refined_model},
                                         {"scans", scans_json},
                                         {"notes", summary.notes}};
    scene.SetSceneExtras(nlohmann::json{
        {"generator", "scanmerge export"},
        {"workspace_frame", "SfM (the COLMAP model's world)"},
        {"what",
         options.What()}}.dump());
    scene.WriteGlb((staging / "scene.glb").string());
    WriteJsonFile(staging / "summary.json", summary_json);

    // Compare images of earlier runs stay, and the report shows them.
    const fs::path compare = workspace.exports() / "compare";
    if (fs::is_directory(compare)) {
      fs::copy(compare, staging / "compare", fs::copy_options::recursive);
    }
    HtmlReportOptions report_options;
    report_options.export_dir = staging;
    WriteHtmlReport(workspace, staging / "report.html", report_options);
  });
  return summary;
}

}  // namespace scanmerge::pipeline
