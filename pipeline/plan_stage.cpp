#include "pipeline/plan_stage.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <fstream>
#include <numeric>
#include <stdexcept>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "geom/atomic_file.h"
#include "geom/colmap_io.h"
#include "geom/error.h"
#include "geom/kdtree.h"
#include "geom/ply.h"
#include "pipeline/json_io.h"
#include "render/camera_rays.h"
#include "render/gltf_writer.h"
#include "render/image_diff.h"
#include "render/image_io.h"
#include "render/ray_caster.h"

namespace scanmerge::pipeline {
namespace {

namespace fs = std::filesystem;

int FindRoot(std::vector<int>* parent, int i) {
  while ((*parent)[i] != i) {
    (*parent)[i] = (*parent)[(*parent)[i]];
    i = (*parent)[i];
  }
  return i;
}

nlohmann::json Vec3Json(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

// ---- plan.png: a top-down map --------------------------------------------------------------

// Digits 0-9 in a 3 x 5 bitmap, one row per 3 bits (the high bit is the left column).
constexpr std::array<std::array<uint8_t, 5>, 10> kDigits = {{
    {7, 5, 5, 5, 7},  // 0
    {2, 6, 2, 2, 7},  // 1
    {7, 1, 7, 4, 7},  // 2
    {7, 1, 7, 1, 7},  // 3
    {5, 5, 7, 1, 1},  // 4
    {7, 4, 7, 1, 7},  // 5
    {7, 4, 7, 5, 7},  // 6
    {7, 1, 1, 1, 1},  // 7
    {7, 5, 7, 5, 7},  // 8
    {7, 5, 7, 1, 7},  // 9
}};

class Canvas {
 public:
  Canvas(int width, int height) : image_(width, height, geom::Rgb8{255, 255, 255}) {}

  void Set(int x, int y, const geom::Rgb8& c) {
    if (x >= 0 && y >= 0 && x < image_.width && y < image_.height) image_(x, y) = c;
  }
  void Darken(int x, int y, int amount) {
    if (x < 0 || y < 0 || x >= image_.width || y >= image_.height) return;
    for (uint8_t& channel : image_(x, y)) channel = uint8_t(std::max(0, channel - amount));
  }
  void Disc(double cx, double cy, double r, const geom::Rgb8& c) {
    for (int y = int(cy - r) - 1; y <= int(cy + r) + 1; ++y) {
      for (int x = int(cx - r) - 1; x <= int(cx + r) + 1; ++x) {
        if ((x + 0.5 - cx) * (x + 0.5 - cx) + (y + 0.5 - cy) * (y + 0.5 - cy) <= r * r)
          Set(x, y, c);
      }
    }
  }
  void Square(double cx, double cy, double r, const geom::Rgb8& c) {
    for (int y = int(cy - r); y <= int(cy + r); ++y) {
      for (int x = int(cx - r); x <= int(cx + r); ++x) Set(x, y, c);
    }
  }
  // Digits of `number`, `scale` pixels per bitmap cell, top-left at (x, y).
  void Number(int number, int x, int y, int scale, const geom::Rgb8& c) {
    const std::string text = std::to_string(number);
    for (char ch : text) {
      const auto& glyph = kDigits[ch - '0'];
      for (int row = 0; row < 5; ++row) {
        for (int col = 0; col < 3; ++col) {
          if ((glyph[row] >> (2 - col)) & 1) {
            for (int dy = 0; dy < scale; ++dy) {
              for (int dx = 0; dx < scale; ++dx) Set(x + col * scale + dx, y + row * scale + dy, c);
            }
          }
        }
      }
      x += 4 * scale;
    }
  }
  const render::Image<geom::Rgb8>& image() const { return image_; }

 private:
  render::Image<geom::Rgb8> image_;
};

// Blue (low) to red (high) through yellow.
geom::Rgb8 ScoreColor(double t) {
  t = std::clamp(t, 0.0, 1.0);
  const double r = std::clamp(2.0 * t, 0.0, 1.0), g = 1.0 - std::abs(2.0 * t - 1.0) * 0.6,
               b = std::clamp(2.0 - 2.0 * t, 0.0, 1.0) * (1.0 - t);
  return {uint8_t(40 + 215 * r), uint8_t(40 + 200 * g * (t < 0.5 ? 2 * t : 1)),
          uint8_t(40 + 215 * b)};
}

void DrawPlanMap(const fs::path& path, const geom::Reconstruction& model,
                 const std::vector<PotentialStation>& stations, const std::vector<int>& selected) {
  // The view: the 5th..95th percentile of the points widened by a quarter of that span on each
  // side (stray SfM points would shrink the map), and every station.
  std::vector<double> xs, ys;
  for (const geom::Point3D& p : model.points3D) {
    xs.push_back(p.xyz.x());
    ys.push_back(p.xyz.y());
  }
  auto percentile = [](std::vector<double> v, double q) {
    const size_t k = std::min(v.size() - 1, size_t(q * (v.size() - 1)));
    std::nth_element(v.begin(), v.begin() + k, v.end());
    return v[k];
  };
  double x0 = percentile(xs, 0.05), x1 = percentile(xs, 0.95);
  double y0 = percentile(ys, 0.05), y1 = percentile(ys, 0.95);
  const double wx = 0.25 * (x1 - x0), wy = 0.25 * (y1 - y0);
  x0 -= wx;
  x1 += wx;
  y0 -= wy;
  y1 += wy;
  for (const PotentialStation& s : stations) {
    x0 = std::min(x0, s.position.x());
    x1 = std::max(x1, s.position.x());
    y0 = std::min(y0, s.position.y());
    y1 = std::max(y1, s.position.y());
  }
  const double span = std::max({x1 - x0, y1 - y0, 1e-3});
  const int size = 1024, margin = 40;
  const double scale = (size - 2 * margin) / span;
  const int width = int((x1 - x0) * scale) + 2 * margin,
            height = int((y1 - y0) * scale) + 2 * margin;
  Canvas canvas(width, height);
  // Image y grows down, the map's y (north) up.
  auto px = [&](const Eigen::Vector3d& p) { return margin + (p.x() - x0) * scale; };
  auto py = [&](const Eigen::Vector3d& p) { return height - margin - (p.y() - y0) * scale; };
  // Each point a 2 x 2 dot, darker where points pile up (walls seen from above).
  for (const geom::Point3D& p : model.points3D) {
    const int x = int(px(p.xyz)), y = int(py(p.xyz));
    for (int k = 0; k < 4; ++k) canvas.Darken(x + (k & 1), y + (k >> 1), 50);
  }

  double lo = INFINITY, hi = -INFINITY;
  for (const PotentialStation& s : stations) {
    lo = std::min(lo, s.score);
    hi = std::max(hi, s.score);
  }
  auto color = [&](double score) { return ScoreColor(hi > lo ? (score - lo) / (hi - lo) : 0.5); };
  const geom::Rgb8 black = {0, 0, 0}, gray = {110, 110, 110};
  // Potential stations: a small mark in the colour of A_i (square indoor, disc outdoor), with its
  // id in gray.
  for (size_t i = 0; i < stations.size(); ++i) {
    const PotentialStation& s = stations[i];
    const double x = px(s.position), y = py(s.position);
    if (s.indoor) {
      canvas.Square(x, y, 5, black);
      canvas.Square(x, y, 4, color(s.score));
    } else {
      canvas.Disc(x, y, 6, black);
      canvas.Disc(x, y, 5, color(s.score));
    }
    canvas.Number(int(i), int(x) + 8, int(y) + 4, 1, gray);
  }
  // Selected stations: a large ringed mark and the selection order (1 = first) in black.
  for (size_t k = 0; k < selected.size(); ++k) {
    const PotentialStation& s = stations[selected[k]];
    const double x = px(s.position), y = py(s.position);
    if (s.indoor) {
      canvas.Square(x, y, 11, black);
      canvas.Square(x, y, 8, color(s.score));
    } else {
      canvas.Disc(x, y, 12, black);
      canvas.Disc(x, y, 9, color(s.score));
    }
    canvas.Number(int(k + 1), int(x) + 14, int(y) - 16, 2, black);
  }
  render::WriteImage(path.string(), canvas.image());
}

// plan.glb: the SfM points and mesh with every potential station as a marker coloured by A_i
// (blue low, red high) and the selected ones as larger white markers named by their order, for
// Blender or any glTF viewer. Node extras carry what stations.json says of each.
void WritePlanScene(const fs::path& path, const geom::Mesh& mesh, const geom::Reconstruction& model,
                    const std::vector<PotentialStation>& stations,
                    const std::vector<int>& selected) {
  render::GltfSceneBuilder scene;
  std::vector<Eigen::Vector3f> points;
  std::vector<geom::Rgb8> colors;
  for (const geom::Point3D& p : model.points3D) {
    points.push_back(p.xyz.cast<float>());
    colors.push_back(p.rgb);
  }
  if (!points.empty()) scene.AddPoints({"sfm_points"}, points, colors);
  scene.AddMesh({"sfm_mesh"}, mesh, {180, 180, 180});
  double max_score = 0.0;
  for (const PotentialStation& s : stations) max_score = std::max(max_score, s.score);
  const int potential = scene.AddGroup({"potential_stations"});
  for (size_t i = 0; i < stations.size(); ++i) {
    const PotentialStation& s = stations[i];
    const render::GltfMarker marker{
        fmt::format("potential_{}", i), s.position,
        nlohmann::json{{"score", s.score}, {"indoor", s.indoor}, {"images", s.images.size()}}
            .dump()};
    scene.AddMarkers({marker.name, potential}, std::span(&marker, 1),
                     render::HeatColor(max_score > 0.0 ? s.score / max_score : 0.0), 0.3);
  }
  std::vector<render::GltfMarker> planned;
  for (size_t k = 0; k < selected.size(); ++k) {
    const PotentialStation& s = stations[selected[k]];
    planned.push_back({fmt::format("planned_{}_potential_{}", k + 1, selected[k]), s.position,
                       nlohmann::json{{"order", k + 1}, {"indoor", s.indoor}}.dump()});
  }
  if (!planned.empty()) scene.AddMarkers({"planned_stations"}, planned, {255, 255, 255}, 0.6);
  scene.WriteGlb(path.string());
}

}  // namespace

void PlanStageOptions::Check() const {
  optimize::ScanPlannerOptions planner;
  planner.coverage_threshold = coverage_threshold;
  planner.facet_radius = facet_radius;
  planner.threads = threads;
  planner.Check();
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  if (rays < 1) throw std::invalid_argument("PlanStageOptions: rays must be >= 1");
  if (!positive(station_radius))
    throw std::invalid_argument("PlanStageOptions: station_radius must be finite and > 0");
  if (min_station_images < 1)
    throw std::invalid_argument("PlanStageOptions: min_station_images must be >= 1");
  if (!positive(roof_cone_deg) || roof_cone_deg > 90)
    throw std::invalid_argument("PlanStageOptions: roof_cone_deg must be in (0, 90]");
  if (!positive(roof_distance))
    throw std::invalid_argument("PlanStageOptions: roof_distance must be finite and > 0");
  if (!(roof_fraction > 0 && roof_fraction <= 1))
    throw std::invalid_argument("PlanStageOptions: roof_fraction must be in (0, 1]");
  evaluation.Check();
}

std::vector<PotentialStation> FindGroundStations(const geom::Reconstruction& model,
                                                 const PlanStageOptions& options) {
  options.Check();
  std::vector<const geom::Image*> images;
  for (const geom::Image& image : model.images) images.push_back(&image);
  std::sort(images.begin(), images.end(),
            [](const geom::Image* a, const geom::Image* b) { return a->name < b->name; });
  std::vector<Eigen::Vector3d> centers(images.size());
  std::vector<Eigen::Vector3f> centers_f(images.size());
  for (size_t i = 0; i < images.size(); ++i) {
    centers[i] = images[i]->cam_from_world.Origin();
    centers_f[i] = centers[i].cast<float>();
  }
  // Single linkage: union every pair closer than station_radius.
  std::vector<int> parent(images.size());
  std::iota(parent.begin(), parent.end(), 0);
  const geom::KdTree tree(centers_f);
  for (size_t i = 0; i < images.size(); ++i) {
    for (const geom::Neighbor& n : tree.Radius(centers_f[i], float(options.station_radius))) {
      const int a = FindRoot(&parent, int(i)), b = FindRoot(&parent, int(n.index));
      if (a != b) parent[std::max(a, b)] = std::min(a, b);
    }
  }
  // Clusters in the order of their first image name (the roots are their lowest members).
  std::vector<std::vector<int>> members(images.size());
  for (size_t i = 0; i < images.size(); ++i) members[FindRoot(&parent, int(i))].push_back(int(i));
  std::vector<PotentialStation> stations;
  for (const std::vector<int>& cluster : members) {
    if (int(cluster.size()) < options.min_station_images) continue;
    PotentialStation& s = stations.emplace_back();
    for (int i : cluster) {
      s.position += centers[i];
      s.images.push_back(images[i]->name);
    }
    s.position /= double(cluster.size());
  }
  return stations;
}

void CastStationRays(const geom::Mesh& mesh, const PlanStageOptions& options,
                     std::span<PotentialStation> stations) {
  options.Check();
  render::RayCasterOptions caster_options;
  caster_options.threads = options.threads;
  const render::RayCaster caster(std::span<const geom::Mesh>(&mesh, 1), caster_options);
  const std::vector<Eigen::Vector3f> directions = render::DesernoSphereDirections(options.rays);
  const size_t n = directions.size();
  const float cos_roof = float(std::cos(options.roof_cone_deg * M_PI / 180.0));
  std::vector<int32_t> facet_of_ray(stations.size() * n, -1);
  std::vector<float> distance(stations.size() * n, INFINITY);
  std::vector<Eigen::Vector3f> origins(stations.size());
  for (size_t i = 0; i < stations.size(); ++i) origins[i] = stations[i].position.cast<float>();
  caster.IntersectStream(
      facet_of_ray.size(),
      [&](size_t first, std::span<render::Ray> rays) {
        for (size_t k = 0; k < rays.size(); ++k) {
          rays[k].origin = origins[(first + k) / n];
          rays[k].direction = directions[(first + k) % n];
        }
      },
      [&](size_t first, std::span<const render::Ray>, std::span<const render::Hit> hits) {
        for (size_t k = 0; k < hits.size(); ++k) {
          if (!hits[k].valid()) continue;
          facet_of_ray[first + k] = int32_t(hits[k].prim_id);
          distance[first + k] = hits[k].t;
        }
      },
      render::RayCoherence::kCoherent);
  for (size_t i = 0; i < stations.size(); ++i) {
    PotentialStation& s = stations[i];
    s.facets.clear();
    int up = 0, roof = 0;
    for (size_t k = 0; k < n; ++k) {
      const int32_t f = facet_of_ray[i * n + k];
      if (f >= 0) s.facets.push_back(f);
      if (directions[k].z() >= cos_roof) {
        ++up;
        if (f >= 0 && distance[i * n + k] <= options.roof_distance) ++roof;
      }
    }
    std::sort(s.facets.begin(), s.facets.end());
    s.facets.erase(std::unique(s.facets.begin(), s.facets.end()), s.facets.end());
    s.roof_fraction = up == 0 ? 0.0 : double(roof) / up;
    s.indoor = up > 0 && s.roof_fraction >= options.roof_fraction;
  }
}

optimize::ScanPlan PlanStations(const geom::Mesh& mesh, const PlanStageOptions& options,
                                std::span<PotentialStation> stations,
                                std::vector<double>* facet_values) {
  CastStationRays(mesh, options, stations);
  std::vector<double> support =
      optimize::FacetSupportAreas(mesh, options.facet_radius, options.threads);
  std::vector<std::vector<int32_t>> sets(stations.size());
  for (size_t i = 0; i < stations.size(); ++i) sets[i] = stations[i].facets;
  optimize::ScanPlannerOptions planner;
  planner.coverage_threshold = options.coverage_threshold;
  planner.facet_radius = options.facet_radius;
  planner.threads = options.threads;
  optimize::ScanPlan plan = optimize::PlanScanLocations(sets, support, planner);
  for (size_t i = 0; i < stations.size(); ++i) stations[i].score = plan.location_scores[i];
  if (facet_values != nullptr) *facet_values = std::move(support);
  return plan;
}

std::string PlanStageSummary::Summary() const {
  if (outcome == StageOutcome::kSkipped) return "plan: up to date, skipped";
  std::string text = fmt::format(
      "plan: {} of {} potential stations selected ({} of {} indoor), coverage {:.3f}, {:.2f} s\n"
      "  scans per t_c:",
      selected.size(), num_potential, num_selected_indoor, num_potential_indoor, coverage, seconds);
  for (const optimize::CoverageCurvePoint& p : curve)
    text += fmt::format(" {:g}: {}", p.coverage_threshold, p.num_scans);
  if (evaluation) text += "\n" + evaluation->Table();
  return text;
}

PlanStageSummary RunPlanStage(const Workspace& workspace, const PlanStageOptions& options) {
  options.Check();
  const auto start = std::chrono::steady_clock::now();
  const fs::path mesh_path = workspace.mesh() / "mesh.ply";
  if (!fs::is_directory(workspace.sparse()))
    throw Error(workspace.sparse().string(), "", "no SfM model (sparse/ is missing)");
  if (!fs::is_regular_file(mesh_path))
    throw Error(mesh_path.string(), "", "no mesh: run `scanmerge mesh` first");
  const bool has_truth = fs::is_directory(workspace.truth());

  StageSpec spec;
  spec.name = "plan";
  spec.output = "plan";
  spec.inputs = {"sparse", "mesh/mesh.ply"};
  if (has_truth) {
    for (const char* file :
         {"truth/mesh.ply", "truth/faces.csv", "truth/cameras.json", "truth/points.csv"})
      spec.inputs.push_back(file);
  }
  spec.parameters = {{"coverage_threshold", options.coverage_threshold},
                     {"rays", options.rays},
                     {"facet_radius", options.facet_radius},
                     {"station_radius", options.station_radius},
                     {"min_station_images", options.min_station_images},
                     {"roof_cone_deg", options.roof_cone_deg},
                     {"roof_distance", options.roof_distance},
                     {"roof_fraction", options.roof_fraction},
                     {"evaluation",
                      {{"scanner", options.evaluation.scanner.ToJson()},
                       {"piece_size", options.evaluation.piece_size},
                       {"random_trials", options.evaluation.random_trials},
                       {"photo_poor_density", options.evaluation.photo_poor_density},
                       {"seed", options.evaluation.seed}}}};

  PlanStageSummary summary;
  summary.outcome = RunStage(workspace, spec, options.force, [&](const fs::path& out) {
    const std::string sparse = workspace.sparse().string();
    const geom::Reconstruction model = geom::ReadColmapModel(sparse);
    if (model.points3D.empty()) throw Error(sparse, "points3D", "the model has no 3D points");
    const geom::Mesh mesh = geom::ReadPlyMesh(mesh_path.string());
    if (mesh.NumFaces() == 0) throw Error(mesh_path.string(), "", "the mesh has no triangles");
    std::vector<PotentialStation> stations = FindGroundStations(model, options);
    if (stations.empty()) {
      throw Error(sparse, "images",
                  fmt::format("no ground image station: no {} or more images share a centre "
                              "(within {} m)",
                              options.min_station_images, options.station_radius));
    }
    spdlog::info("plan: {} potential stations, {} rays each, mesh of {} faces", stations.size(),
                 options.rays, mesh.NumFaces());
    std::vector<double> support;
    const optimize::ScanPlan plan = PlanStations(mesh, options, stations, &support);
    if (plan.steps.empty()) {
      throw Error(mesh_path.string(), "",
                  "no ray from any station hits the mesh: is it in the SfM model's frame?");
    }
    std::vector<std::vector<int32_t>> sets(stations.size());
    for (size_t i = 0; i < stations.size(); ++i) sets[i] = stations[i].facets;
    const std::vector<double> areas = mesh.FaceAreas();
    summary.curve = optimize::CoverageCurve(sets, support);
    summary.selected = plan.Selected();
    summary.coverage = plan.steps.back().coverage;
    summary.num_potential = int(stations.size());
    for (const PotentialStation& s : stations) summary.num_potential_indoor += s.indoor;
    for (int i : summary.selected) summary.num_selected_indoor += stations[i].indoor;

    nlohmann::json potential = nlohmann::json::array();
    for (size_t i = 0; i < stations.size(); ++i) {
      const PotentialStation& s = stations[i];
      potential.push_back({{"id", i},
                           {"position", Vec3Json(s.position)},
                           {"indoor", s.indoor},
                           {"roof_fraction", s.roof_fraction},
                           {"facets", s.facets.size()},
                           {"score", s.score},
                           {"images", s.images}});
    }
    WriteJsonFile(out / "potential.json", {{"format", "scanmerge-potential-1"},
                                           {"up", {0, 0, 1}},
                                           {"station_radius", options.station_radius},
                                           {"min_station_images", options.min_station_images},
                                           {"stations", potential}});
    nlohmann::json selected = nlohmann::json::array();
    for (size_t k = 0; k < plan.steps.size(); ++k) {
      const optimize::ScanPlanStep& step = plan.steps[k];
      const PotentialStation& s = stations[step.location];
      selected.push_back({{"order", k + 1},
                          {"potential_id", step.location},
                          {"position", Vec3Json(s.position)},
                          {"indoor", s.indoor},
                          {"score", step.location_score},
                          {"coverage", step.coverage},
                          {"covered_facets", step.num_covered_facets},
                          {"images", s.images}});
    }
    WriteJsonFile(out / "stations.json", {{"format", "scanmerge-plan-1"},
                                          {"coverage_threshold", options.coverage_threshold},
                                          {"rays", options.rays},
                                          {"facet_radius", options.facet_radius},
                                          {"potential", stations.size()},
                                          {"facets_seen", plan.num_facets_seen},
                                          {"selected", selected}});
    std::string csv = "coverage_threshold,scans\n";
    for (const optimize::CoverageCurvePoint& p : summary.curve)
      csv += fmt::format("{},{}\n", p.coverage_threshold, p.num_scans);
    geom::WriteFileAtomic((out / "coverage.csv").string(), csv);
    DrawPlanMap(out / "plan.png", model, stations, summary.selected);
    WritePlanScene(out / "plan.glb", mesh, model, stations, summary.selected);

    if (has_truth) {
      std::vector<Eigen::Vector3d> positions;
      std::vector<std::vector<std::string>> images;
      for (const PotentialStation& s : stations) {
        positions.push_back(s.position);
        images.push_back(s.images);
      }
      summary.evaluation = EvaluatePlan(workspace, positions, images, sets, areas, summary.selected,
                                        options.evaluation);
      WriteJsonFile(out / "baselines.json", summary.evaluation->ToJson());
    }
  });
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace scanmerge::pipeline
