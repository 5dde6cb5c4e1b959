#include "sim/world.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <random>
#include <set>
#include <string>

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <Eigen/Eigenvalues>
#include <nlohmann/json.hpp>

#include "geom/atomic_file.h"
#include "geom/colmap_io.h"
#include "geom/error.h"
#include "geom/json.h"
#include "geom/kdtree.h"
#include "geom/ply.h"
#include "geom/progress.h"
#include "geom/ptx.h"
#include "geom/surface_sampler.h"
#include "render/image_io.h"
#include "render/parallel.h"
#include "render/ray_caster.h"
#include "sim/temple.h"

namespace scanmerge::sim {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

json ToJson(const geom::Rigid3& pose) {
  const auto& q = pose.rotation;
  const auto& t = pose.translation;
  return {{"rotation_wxyz", {q.w(), q.x(), q.y(), q.z()}}, {"translation", {t.x(), t.y(), t.z()}}};
}

json ToJson(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

struct CaptureRecipe {
  int ground_width = 0, ground_height = 0, aerial_width = 0, aerial_height = 0;
  double aerial_altitude = 40, forward_overlap = 0.7, side_overlap = 0.6;
  int max_features = 2000;
  double gt_spacing = 0.0025, gt_preview_spacing = 0.05, reference_radius = 0.06;
  double scanner_step_deg = 0.2;
};

CaptureRecipe LoadCaptureRecipe(const fs::path& assets_dir, const std::string& scale) {
  const fs::path path = assets_dir / "scenes" / "capture.json";
  const json root = geom::ReadJsonFile(path);
  CaptureRecipe r;
  try {
    const json& s = root.at("scales").at(scale);
    r.ground_width = s.at("ground_image").at(0).get<int>();
    r.ground_height = s.at("ground_image").at(1).get<int>();
    r.aerial_width = s.at("aerial_image").at(0).get<int>();
    r.aerial_height = s.at("aerial_image").at(1).get<int>();
    r.aerial_altitude = s.at("aerial_altitude").get<double>();
    r.forward_overlap = s.at("aerial_forward_overlap").get<double>();
    r.side_overlap = s.at("aerial_side_overlap").get<double>();
    r.max_features = s.at("max_features").get<int>();
    r.gt_spacing = s.at("gt_spacing").get<double>();
    r.gt_preview_spacing = s.at("gt_preview_spacing").get<double>();
    r.reference_radius = s.at("reference_radius").get<double>();
    r.scanner_step_deg = s.at("scanner_step_deg").get<double>();
  } catch (const json::exception& e) {
    throw Error(path.string(), "scale \"" + scale + "\"", e.what());
  }
  for (const auto& [key, value] : {std::pair{"gt_spacing", r.gt_spacing},
                                   std::pair{"gt_preview_spacing", r.gt_preview_spacing},
                                   std::pair{"reference_radius", r.reference_radius}}) {
    if (!(value > 0.0) || !std::isfinite(value)) {
      throw Error(path.string(), "scales." + scale + "." + key, "expected a number > 0");
    }
  }
  return r;
}

// Ground stations on the paper's grid over each walkable region, cell centres inside the region.
std::vector<GroundStation> GridStations(const Scene& scene, double spacing) {
  std::vector<GroundStation> stations;
  for (size_t r = 0; r < scene.ground.size(); ++r) {
    const GroundRegion& region = scene.ground[r];
    // Cells of the grid laid from the region's corner; their centres are the stations.
    const Eigen::Vector2d lo = region.outer.min(), hi = region.outer.max();
    for (double y = lo.y() + 0.5 * spacing; y < hi.y(); y += spacing) {
      for (double x = lo.x() + 0.5 * spacing; x < hi.x(); x += spacing) {
        const Eigen::Vector2d xy(x, y);
        if (!region.Contains(xy)) continue;
        GroundStation station;
        station.id = static_cast<int>(stations.size());
        station.floor_point = Eigen::Vector3d(xy.x(), xy.y(), region.z);
        station.indoor = region.indoor;
        station.region = static_cast<int>(r);
        stations.push_back(station);
      }
    }
  }
  return stations;
}

// Keeps n stations for small test worlds: a third indoor (at least one), the rest outdoor, the
// first of each.
std::vector<GroundStation> KeepStations(const std::vector<GroundStation>& all, int n) {
  if (n <= 0 || n >= static_cast<int>(all.size())) return all;
  std::vector<GroundStation> indoor, outdoor;
  for (const GroundStation& s : all) (s.indoor ? indoor : outdoor).push_back(s);
  const int n_in = std::min<int>(indoor.size(), std::max(1, n / 3));
  const int n_out = std::min<int>(outdoor.size(), n - n_in);
  std::vector<GroundStation> kept(outdoor.begin(), outdoor.begin() + n_out);
  kept.insert(kept.end(), indoor.begin(), indoor.begin() + n_in);
  std::sort(kept.begin(), kept.end(), [](const auto& a, const auto& b) { return a.id < b.id; });
  return kept;
}

// Farthest-point sampling of up to n candidates, starting from the one nearest their centroid.
std::vector<size_t> FarthestPoints(const std::vector<Eigen::Vector3d>& points, int n) {
  std::vector<size_t> chosen;
  if (points.empty() || n <= 0) return chosen;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& p : points) centroid += p;
  centroid /= static_cast<double>(points.size());
  std::vector<double> dist(points.size(), std::numeric_limits<double>::infinity());
  size_t next = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    if ((points[i] - centroid).squaredNorm() < (points[next] - centroid).squaredNorm()) next = i;
  }
  while (static_cast<int>(chosen.size()) < std::min<int>(n, points.size())) {
    chosen.push_back(next);
    for (size_t i = 0; i < points.size(); ++i)
      dist[i] = std::min(dist[i], (points[i] - points[next]).squaredNorm());
    next = static_cast<size_t>(std::max_element(dist.begin(), dist.end()) - dist.begin());
  }
  return chosen;
}

// The options of the dense ground truth of a world: eval draws the same samples from truth/mesh.ply
// and truth/world.json.
geom::SurfaceSamplerOptions GroundTruthSampling(double spacing, uint64_t world_seed) {
  geom::SurfaceSamplerOptions options;
  options.spacing = spacing;
  options.seed = world_seed + 29;
  return options;
}

// Area-uniform samples of the true surface at `spacing`, coloured by albedo.
geom::PointCloud SampleSurface(const Scene& scene, double spacing, uint64_t world_seed) {
  const geom::SurfaceSampler sampler(scene.mesh, GroundTruthSampling(spacing, world_seed));
  geom::PointCloud cloud;
  cloud.xyz.reserve(sampler.NumSamples());
  cloud.rgb.reserve(sampler.NumSamples());
  const geom::Mesh& mesh = scene.mesh;
  sampler.StreamAll(1 << 20, render::ResolveThreads(0), [&](const geom::SurfaceSamples& chunk) {
    for (size_t k = 0; k < chunk.size(); ++k) {
      const Eigen::Vector3i& t = mesh.triangles[chunk.face[k]];
      const Material& material = scene.materials[mesh.material_ids[chunk.face[k]]];
      const float u = chunk.barycentric[k].x(), v = chunk.barycentric[k].y();
      const Eigen::Vector2f uv =
          (1 - u - v) * mesh.uvs[t[0]] + u * mesh.uvs[t[1]] + v * mesh.uvs[t[2]];
      cloud.xyz.push_back(chunk.xyz[k]);
      cloud.rgb.push_back(ViewRenderer::ToSrgb8(Evaluate(material, uv)));
    }
  });
  return cloud;
}

void WriteText(const fs::path& path, const std::string& text) {
  geom::WriteFileAtomic(path.string(), text);
}

}  // namespace

std::vector<uint8_t> OnSfmSurface(const geom::Reconstruction& model, double max_distance) {
  constexpr size_t kNeighbours = 10;
  constexpr float kRadius = 0.5f;
  std::vector<Eigen::Vector3f> xyz;
  xyz.reserve(model.points3D.size());
  for (const geom::Point3D& point : model.points3D) xyz.push_back(point.xyz.cast<float>());
  const geom::KdTree tree(xyz);
  std::vector<uint8_t> on(xyz.size(), 0);
  for (size_t i = 0; i < xyz.size(); ++i) {
    const std::vector<geom::Neighbor> near = tree.Knn(xyz[i], kNeighbours + 1);
    if (near.size() < kNeighbours + 1 || near.back().distance_squared > kRadius * kRadius) continue;
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (size_t k = 1; k < near.size(); ++k) mean += xyz[near[k].index].cast<double>();
    mean /= static_cast<double>(kNeighbours);
    Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
    for (size_t k = 1; k < near.size(); ++k) {
      const Eigen::Vector3d d = xyz[near[k].index].cast<double>() - mean;
      covariance += d * d.transpose();
    }
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(covariance);
    const Eigen::Vector3d normal = solver.eigenvectors().col(0);
    on[i] = std::abs(normal.dot(xyz[i].cast<double>() - mean)) < max_distance;
  }
  return on;
}

void WorldOptions::Check() const {
  if (scene != "temple")
    throw Error("", "--scene", "unknown scene \"" + scene + "\" (only \"temple\")");
  if (scale != "tiny" && scale != "small" && scale != "paper") {
    throw Error("", "--scale", "expected tiny, small or paper, got \"" + scale + "\"");
  }
  if (max_stations < 0) throw Error("", "--max-stations", "must be >= 0");
  if (reference_candidates < 0) throw Error("", "reference_candidates", "must be >= 0");
  if (!(reference_max_plane_distance > 0.0)) {
    throw Error("", "reference_max_plane_distance", "must be > 0");
  }
  if (render.texture_samples < 1 ||
      render.texture_samples > ViewRenderOptions::kMaxTextureSamples) {
    throw Error("", "--texture-samples",
                fmt::format("must be in 1..{}, got {}", ViewRenderOptions::kMaxTextureSamples,
                            render.texture_samples));
  }
  error.Check();
  render.Check();
}

World BuildWorld(const WorldOptions& options) {
  options.Check();
  World world;
  const TempleRecipe recipe = LoadTempleRecipe(TempleRecipePath(options.assets_dir), options.scale);
  world.scene = GenerateTemple(recipe, options.seed);
  const CaptureRecipe capture = LoadCaptureRecipe(options.assets_dir, options.scale);
  world.gt_spacing = capture.gt_spacing;
  world.gt_preview_spacing = capture.gt_preview_spacing;
  world.reference_radius = capture.reference_radius;
  world.scanner_step_deg = capture.scanner_step_deg;
  world.max_features = capture.max_features;

  GroundRigOptions ground;
  ground.width = capture.ground_width;
  ground.height = capture.ground_height;
  world.stations =
      KeepStations(GridStations(world.scene, ground.grid_spacing), options.max_stations);
  const geom::Camera ground_camera =
      CameraFromLens(1, ground.width, ground.height, ground.focal_mm, ground.sensor_width_mm);
  for (const GroundStation& station : world.stations) {
    const auto views = GroundStationViews(station, ground_camera, ground);
    world.views.insert(world.views.end(), views.begin(), views.end());
  }
  if (options.aerial) {
    AerialRigOptions aerial;
    aerial.width = capture.aerial_width;
    aerial.height = capture.aerial_height;
    aerial.altitude = capture.aerial_altitude;
    aerial.forward_overlap = capture.forward_overlap;
    aerial.side_overlap = capture.side_overlap;
    // Fly over the walkable compound and the halls, not over the ground plane's margins.
    Eigen::AlignedBox2d site;
    for (const GroundRegion& region : world.scene.ground) site.extend(region.outer);
    for (const Hall& hall : world.scene.halls) site.extend(hall.platform);
    const geom::Camera aerial_camera =
        CameraFromLens(2, aerial.width, aerial.height, aerial.focal_mm, aerial.sensor_width_mm);
    const double ground_z = world.scene.ground.empty() ? 0.0 : world.scene.ground.front().z;
    const auto views = AerialViews(site.min(), site.max(), ground_z, aerial_camera, aerial);
    world.views.insert(world.views.end(), views.begin(), views.end());
  }
  return world;
}

WorldSummary SimulateWorkspace(const WorldOptions& options, const fs::path& workspace) {
  std::error_code ec;
  if (fs::exists(workspace) && !fs::is_empty(workspace, ec)) {
    throw Error(workspace.string(), "", "workspace exists and is not empty; give a new folder");
  }
  const World world = BuildWorld(options);
  const Scene& scene = world.scene;
  WorldSummary summary;
  summary.num_triangles = scene.mesh.NumFaces();
  summary.num_ground_stations = static_cast<int>(world.stations.size());
  for (const GroundStation& s : world.stations) summary.num_indoor_stations += s.indoor;
  summary.num_images = static_cast<int>(world.views.size());
  spdlog::info("sim: {} {} (seed {}): {} triangles, {} ground stations ({} indoor), {} images",
               options.scene, options.scale, options.seed, summary.num_triangles,
               summary.num_ground_stations, summary.num_indoor_stations, summary.num_images);

  // Everything is written under a hidden folder first and moved into place at the end, so an
  // interrupted run leaves no half workspace that later stages would take for a finished one.
  const fs::path partial = workspace / ".sim-partial";
  fs::remove_all(partial, ec);
  fs::create_directories(partial / "images");
  fs::create_directories(partial / "sparse");
  fs::create_directories(partial / "truth");

  // One thread per image, images in parallel: the caster's own threads would leave the shading,
  // the PNG encoding and SIFT (most of the time) on one core.
  render::RayCasterOptions caster_options;
  caster_options.threads = 1;
  render::RayCaster caster(std::span<const geom::Mesh>(&scene.mesh, 1), caster_options);
  const ViewRenderer renderer(scene, caster, options.render);
  SfmSimulatorOptions sfm_options;
  sfm_options.max_features = world.max_features;
  SfmSimulator sfm(sfm_options);
  sfm.ResizeImages(world.views.size());
  {
    geom::Progress progress("render + SIFT", world.views.size());
    render::ParallelFor(world.views.size(), render::ResolveThreads(0), [&](size_t i) {
      const RenderedView rendered = renderer.Render(world.views[i], options.seed * 1000003 + i);
      render::WriteImage((partial / "images" / world.views[i].name).string(), rendered.rgb);
      sfm.SetImage(i, world.views[i], rendered);
      progress.Add();
    });
  }
  const Eigen::AlignedBox3d& bounds = scene.bounds;
  const Eigen::Vector3d anchor =
      world.views.empty() ? Eigen::Vector3d::Zero() : world.views.front().cam_from_world.Origin();
  const SfmError error(options.error, anchor, 0.5 * (bounds.max() - bounds.min()).head<2>().norm(),
                       options.seed + 17);
  spdlog::info("sim: matching and triangulating {} images", world.views.size());
  const SfmResult sfm_result = sfm.Reconstruct(error);
  summary.sfm = sfm_result.summary;
  geom::WriteColmapBinary(sfm_result.model, (partial / "sparse").string());

  // truth/
  const fs::path truth = partial / "truth";
  geom::WritePly((truth / "mesh.ply").string(), scene.mesh);
  {
    std::string csv = "face,material,low_texture,complex,indoor,area\n";
    for (size_t f = 0; f < scene.mesh.NumFaces(); ++f) {
      const uint8_t l = scene.face_labels[f];
      csv +=
          fmt::format("{},{},{},{},{},{:.6g}\n", f,
                      scene.materials[scene.mesh.material_ids[f]].name, (l & kLowTexture) ? 1 : 0,
                      (l & kComplex) ? 1 : 0, (l & kIndoor) ? 1 : 0, scene.mesh.FaceArea(f));
    }
    WriteText(truth / "faces.csv", csv);
  }
  {
    json cameras = json::array();
    for (const CapturedView& view : world.views) {
      cameras.push_back({{"name", view.name},
                         {"station", view.station},
                         {"aerial", view.aerial},
                         {"indoor", view.indoor},
                         {"flight_path", view.flight_path},
                         {"cam_from_world", ToJson(view.cam_from_world)}});
    }
    WriteText(truth / "cameras.json", cameras.dump(1) + "\n");
    json stations = json::array();
    for (const GroundStation& s : world.stations) {
      stations.push_back({{"id", s.id},
                          {"floor_point", ToJson(s.floor_point)},
                          {"indoor", s.indoor},
                          {"region", scene.ground[s.region].name}});
    }
    WriteText(truth / "stations.json", stations.dump(1) + "\n");
    WriteText(truth / "sfm_error.json", error.ToJson().dump(2) + "\n");
  }
  {
    std::string csv = "point3D_id,x,y,z,face,consistent\n";
    std::vector<Eigen::Vector3d> indoor, outdoor;
    std::vector<const SfmPointTruth*> indoor_ids, outdoor_ids;
    const std::vector<uint8_t> on_surface =
        OnSfmSurface(sfm_result.model, options.reference_max_plane_distance);
    size_t k = 0;
    for (const geom::Point3D& point : sfm_result.model.points3D) {
      const SfmPointTruth& t = sfm_result.truth[k];
      const bool pickable = on_surface[k++] != 0;
      csv += fmt::format("{},{:.9g},{:.9g},{:.9g},{},{}\n", t.point3D_id, t.world.x(), t.world.y(),
                         t.world.z(), t.face, t.consistent ? 1 : 0);
      if (!t.consistent || point.track.size() < 3 || t.face < 0 || !pickable) continue;
      const bool in = (scene.face_labels[t.face] & kIndoor) != 0;
      (in ? indoor : outdoor).push_back(t.world);
      (in ? indoor_ids : outdoor_ids).push_back(&t);
    }
    WriteText(truth / "points.csv", csv);
    json pairs = json::array();
    auto add = [&](const std::vector<Eigen::Vector3d>& pts,
                   const std::vector<const SfmPointTruth*>& ids, bool in, int n) {
      for (size_t i : FarthestPoints(pts, n)) {
        pairs.push_back(
            {{"point3D_id", ids[i]->point3D_id}, {"world", ToJson(ids[i]->world)}, {"indoor", in}});
      }
    };
    add(outdoor, outdoor_ids, false,
        options.reference_candidates - options.reference_candidates / 2);
    add(indoor, indoor_ids, true, options.reference_candidates / 2);
    WriteText(truth / "reference_pairs.json", pairs.dump(1) + "\n");
  }
  const geom::SurfaceSamplerOptions gt_sampling =
      GroundTruthSampling(world.gt_spacing, options.seed);
  {
    // The dense ground truth is only counted here: eval streams it from the mesh.
    summary.num_gt_points = geom::SurfaceSampler(scene.mesh, gt_sampling).NumSamples();
    const geom::PointCloud preview = SampleSurface(scene, world.gt_preview_spacing, options.seed);
    summary.num_gt_preview_points = preview.size();
    geom::PlyWriteOptions ply;
    ply.comments.push_back(
        fmt::format("scanmerge ground truth preview: the true surface sampled at {} m (eval "
                    "samples it at {} m)",
                    world.gt_preview_spacing, world.gt_spacing));
    geom::WritePly((truth / "gt_preview.ply").string(), preview, {}, ply);
  }
  const SfmSummary& s = summary.sfm;
  const json world_json = {{"format", "scanmerge-world-1"},
                           {"scene", options.scene},
                           {"scale", options.scale},
                           {"seed", options.seed},
                           {"max_stations", options.max_stations},
                           {"aerial", options.aerial},
                           {"texture_samples", options.render.texture_samples},
                           {"triangles", summary.num_triangles},
                           {"ground_stations", summary.num_ground_stations},
                           {"indoor_stations", summary.num_indoor_stations},
                           {"images", summary.num_images},
                           {"gt_spacing", world.gt_spacing},
                           {"gt_seed", gt_sampling.seed},
                           {"gt_patch_size", gt_sampling.patch_size},
                           {"gt_points", summary.num_gt_points},
                           {"gt_preview",
                            {{"file", "gt_preview.ply"},
                             {"spacing", world.gt_preview_spacing},
                             {"points", summary.num_gt_preview_points}}},
                           {"reference_radius", world.reference_radius},
                           {"sfm",
                            {{"features", s.num_features},
                             {"pairs", s.num_pairs},
                             {"matches", s.num_matches},
                             {"verified", s.num_verified},
                             {"wrong_verified", s.num_wrong_verified},
                             {"points", s.num_points},
                             {"observations", s.num_observations},
                             {"mean_track_length", s.mean_track_length},
                             {"noise_estimate_px", s.noise_estimate}}}};
  WriteText(truth / "world.json", world_json.dump(2) + "\n");

  for (const char* folder : {"images", "sparse", "truth"})
    fs::rename(partial / folder, workspace / folder);
  fs::remove_all(partial, ec);
  return summary;
}

void SimulateScans(const fs::path& workspace, const fs::path& assets_dir,
                   const ScanSimulationOptions& options) {
  const json world_json = geom::ReadJsonFile(workspace / "truth" / "world.json");
  WorldOptions world_options;
  world_options.assets_dir = assets_dir;
  try {
    world_options.scene = world_json.at("scene").get<std::string>();
    world_options.scale = world_json.at("scale").get<std::string>();
    world_options.seed = world_json.at("seed").get<uint64_t>();
    world_options.max_stations = world_json.at("max_stations").get<int>();
    world_options.aerial = world_json.at("aerial").get<bool>();
  } catch (const json::exception& e) {
    throw Error((workspace / "truth" / "world.json").string(), "", e.what());
  }
  const World world = BuildWorld(world_options);
  std::map<int, const GroundStation*> by_id;
  for (const GroundStation& s : world.stations) by_id[s.id] = &s;

  // The planned station's position in the SfM frame: the mean centre of its images in the SfM
  // model.
  const geom::Reconstruction model = geom::ReadColmapModel((workspace / "sparse").string());
  std::map<int, std::pair<Eigen::Vector3d, int>> sfm_centres;
  std::map<std::string, int> station_of;
  for (const CapturedView& view : world.views) station_of[view.name] = view.station;
  for (const geom::Image& image : model.images) {
    auto it = station_of.find(image.name);
    if (it == station_of.end() || it->second < 0) continue;
    auto& [sum, count] = sfm_centres[it->second];
    if (count == 0) sum.setZero();
    sum += image.cam_from_world.Origin();
    ++count;
  }

  LaserScannerOptions scanner;
  scanner.angular_step_deg =
      options.angular_step_deg > 0 ? options.angular_step_deg : world.scanner_step_deg;
  render::RayCaster caster(std::span<const geom::Mesh>(&world.scene.mesh, 1));
  const ViewRenderer renderer(world.scene, caster);
  const fs::path truth_path = workspace / "truth" / "scans.json";
  json truth = fs::exists(truth_path) ? geom::ReadJsonFile(truth_path) : json::object();
  geom::Progress progress("laser scans", options.stations.size());
  for (int id : options.stations) {
    auto it = by_id.find(id);
    if (it == by_id.end())
      throw Error(workspace.string(), "station " + std::to_string(id), "no such ground station");
    const GroundStation& station = *it->second;
    const uint64_t seed = world_options.seed * 7919 + static_cast<uint64_t>(id);
    std::mt19937_64 rng(seed);
    // The instrument's zero azimuth points wherever it was set up.
    const double heading = std::uniform_real_distribution<double>(-M_PI, M_PI)(rng);
    const geom::Rigid3 world_from_scan(
        Eigen::Quaterniond(Eigen::AngleAxisd(heading, Eigen::Vector3d::UnitZ())),
        station.floor_point + Eigen::Vector3d(0, 0, scanner.instrument_height));
    geom::Scan scan = SimulateScan(renderer, world_from_scan, station.indoor, scanner, seed);
    scan.name = fmt::format("scan_{:04d}", id);
    geom::WritePtx((workspace / "scans" / (scan.name + ".ptx")).string(), {scan});
    geom::WritePly((workspace / "scans" / (scan.name + ".ply")).string(), scan.points);

    // The prior in the SfM frame: the station as the SfM placed it, a level instrument, the compass
    // heading.
    auto centre = sfm_centres.find(id);
    if (centre == sfm_centres.end()) {
      throw Error((workspace / "sparse").string(), "station " + std::to_string(id),
                  "has no images in the model");
    }
    geom::Rigid3 planned;
    planned.rotation = world_from_scan.rotation;
    planned.translation = centre->second.first / centre->second.second;
    const geom::Rigid3 prior = PerturbPrior(planned, options.prior, seed + 1);
    const json sidecar = {{"format", "scanmerge-scan-1"},
                          {"name", scan.name},
                          {"station", id},
                          {"indoor", station.indoor},
                          {"points", scan.size()},
                          {"grid", {scan.grid_cols, scan.grid_rows}},
                          {"sfm_from_scan_prior", ToJson(prior)}};
    // The sidecar last: a scan whose sidecar exists is complete, truth included (a killed run is
    // redone from the first scan without one).
    truth[scan.name] = {{"station", id}, {"world_from_scan", ToJson(world_from_scan)}};
    WriteText(truth_path, truth.dump(2) + "\n");
    WriteText(workspace / "scans" / (scan.name + ".json"), sidecar.dump(2) + "\n");
    spdlog::info("scan: {} at station {} ({}): {} points", scan.name, id,
                 station.indoor ? "indoor" : "outdoor", scan.size());
    progress.Add();
  }
}

}  // namespace scanmerge::sim
