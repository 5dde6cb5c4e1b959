#include "pipeline/plan_evaluation.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <stdexcept>

#include <fmt/format.h>

#include "geom/error.h"
#include "geom/ply.h"
#include "optimize/scan_planner.h"
#include "pipeline/json_io.h"
#include "pipeline/surface_visibility.h"
#include "pipeline/truth_csv.h"
#include "render/ray_caster.h"

namespace scanmerge::pipeline {
namespace {

namespace fs = std::filesystem;

struct TruthCameras {
  std::map<std::string, int> station_of_image;    // ground images only
  std::map<int, Eigen::Vector3d> station_center;  // mean true camera centre, world frame
};

TruthCameras ReadTruthCameras(const fs::path& path) {
  const nlohmann::json cameras = ReadJsonFile(path);
  const std::string file = path.string();
  if (!cameras.is_array()) throw Error(file, "", "a list of cameras expected");
  TruthCameras truth;
  std::map<int, std::pair<Eigen::Vector3d, int>> sums;
  for (size_t i = 0; i < cameras.size(); ++i) {
    const std::string where = fmt::format("[{}]", i);
    const nlohmann::json& camera = cameras[i];
    const nlohmann::json& name = JsonMember(camera, "name", file, where);
    const nlohmann::json& station = JsonMember(camera, "station", file, where);
    if (!name.is_string() || !station.is_number_integer())
      throw Error(file, where, "a string name and an integer station expected");
    if (camera.value("aerial", false) || station.get<int>() < 0) continue;
    const geom::Rigid3 cam_from_world = RigidFromJson(
        JsonMember(camera, "cam_from_world", file, where), file, where + ".cam_from_world");
    truth.station_of_image[name.get<std::string>()] = station.get<int>();
    auto& [sum, count] = sums[station.get<int>()];
    if (count == 0) sum.setZero();
    sum += cam_from_world.Origin();
    ++count;
  }
  for (const auto& [station, sum_count] : sums)
    truth.station_center[station] = sum_count.first / sum_count.second;
  return truth;
}

// Per face: 1 when it is low-texture or complex (truth/faces.csv).
std::vector<uint8_t> ReadHardFaces(const fs::path& path, size_t num_faces) {
  std::vector<uint8_t> hard(num_faces, 0);
  std::vector<uint8_t> listed(num_faces, 0);
  ForEachCsvRow(
      path, "face,material,low_texture,complex", "face,material,low_texture,complex,...",
      [&](int64_t line_number, const std::vector<std::string>& fields) {
        long face = -1;
        try {
          if (fields.size() < 4) throw std::invalid_argument("fields");
          face = std::stol(fields[0]);
        } catch (const std::exception&) {
          face = -1;
        }
        if (face < 0 || size_t(face) >= num_faces || (fields[2] != "0" && fields[2] != "1") ||
            (fields[3] != "0" && fields[3] != "1")) {
          throw Error::AtLine(path.string(), line_number,
                              fmt::format("face id < {} and 0/1 labels expected", num_faces));
        }
        hard[face] = fields[2] == "1" || fields[3] == "1";
        listed[face] = 1;
      });
  if (std::find(listed.begin(), listed.end(), 0) != listed.end())
    throw Error(path.string(), "",
                fmt::format("not every one of the {} faces is listed", num_faces));
  return hard;
}

// Per face: the consistent SfM points whose true surface point lies on it (truth/points.csv:
// point3D_id,x,y,z,face,consistent; face -1 for none).
std::vector<int64_t> ReadSfmPointsPerFace(const fs::path& path, size_t num_faces) {
  std::vector<int64_t> counts(num_faces, 0);
  for (const TruePoint& point : ReadTruePoints(path, int64_t(num_faces))) {
    if (point.face >= 0 && point.consistent) ++counts[point.face];
  }
  return counts;
}

std::vector<int> StationsOf(const TruthCameras& truth, const fs::path& truth_cameras,
                            const std::vector<std::vector<std::string>>& groups) {
  std::vector<int> stations;
  for (size_t g = 0; g < groups.size(); ++g) {
    std::map<int, int> votes;
    for (const std::string& name : groups[g]) {
      const auto it = truth.station_of_image.find(name);
      if (it != truth.station_of_image.end()) ++votes[it->second];
    }
    if (votes.empty()) {
      throw Error(truth_cameras.string(), "",
                  fmt::format("no ground image of station group {} is listed", g));
    }
    // The most votes; ties to the lower id.
    const auto best =
        std::max_element(votes.begin(), votes.end(),
                         [](const auto& a, const auto& b) { return a.second < b.second; });
    stations.push_back(best->first);
  }
  return stations;
}

}  // namespace

void PlanEvaluationOptions::Check() const {
  scanner.Check();
  if (random_trials < 1)
    throw std::invalid_argument("PlanEvaluationOptions: random_trials must be >= 1");
  if (!(std::isfinite(photo_poor_density) && photo_poor_density > 0))
    throw std::invalid_argument("PlanEvaluationOptions: photo_poor_density must be finite and > 0");
  if (!(std::isfinite(piece_size) && piece_size > 0))
    throw std::invalid_argument("PlanEvaluationOptions: piece_size must be finite and > 0");
}

std::string PlanEvaluation::Table() const {
  std::string text = fmt::format(
      "coverage of the true mesh ({} faces, {} hard: low texture or complex; {:.0f} m2, {:.0f} m2 "
      "hard; {:.0f} m2 photo-poor: under {:g} SfM points per m2)\n"
      "  {:<13} {:>5} {:>11} {:>10} {:>14} {:>10} {:>10} {:>11}\n",
      num_faces, num_hard_faces, area, hard_area, photo_poor_area, photo_poor_density, "method",
      "scans", "hard faces", "all faces", "hard per scan", "hard area", "all area", "photo-poor");
  for (const PlanEvaluationRow& row : rows) {
    text += fmt::format(
        "  {:<13} {:>5} {:>10.1f}% {:>9.1f}% {:>13.1f}% {:>9.1f}% {:>9.1f}% {:>10.1f}%\n",
        row.method, row.num_scans, 100 * row.hard_share, 100 * row.all_share,
        row.num_scans == 0 ? 0.0 : 100 * row.hard_share / row.num_scans, 100 * row.hard_area_share,
        100 * row.all_area_share, 100 * row.photo_poor_area_share);
  }
  text.pop_back();
  return text;
}

nlohmann::json PlanEvaluation::ToJson() const {
  nlohmann::json table = nlohmann::json::array();
  for (const PlanEvaluationRow& row : rows) {
    table.push_back({{"method", row.method},
                     {"scans", row.num_scans},
                     {"hard_share", row.hard_share},
                     {"all_share", row.all_share},
                     {"hard_area_share", row.hard_area_share},
                     {"all_area_share", row.all_area_share},
                     {"photo_poor_area_share", row.photo_poor_area_share},
                     {"world_stations", row.world_stations}});
  }
  return {{"format", "scanmerge-plan-baselines-1"},
          {"faces", num_faces},
          {"hard_faces", num_hard_faces},
          {"area", area},
          {"hard_area", hard_area},
          {"photo_poor_area", photo_poor_area},
          {"photo_poor_density", photo_poor_density},
          {"rows", table}};
}

std::map<int, Eigen::Vector3d> TrueStationCenters(const fs::path& truth_cameras) {
  return ReadTruthCameras(truth_cameras).station_center;
}

std::vector<int> WorldStationsOfImages(const fs::path& truth_cameras,
                                       const std::vector<std::vector<std::string>>& groups) {
  return StationsOf(ReadTruthCameras(truth_cameras), truth_cameras, groups);
}

std::vector<int> PlannedWorldStations(const Workspace& workspace) {
  const fs::path path = workspace.plan() / "stations.json";
  const std::string file = path.string();
  const nlohmann::json plan = ReadJsonFile(path);
  const nlohmann::json& selected = JsonMember(plan, "selected", file, "");
  if (!selected.is_array() || selected.empty())
    throw Error(file, "selected", "a non-empty list of stations expected");
  std::vector<std::vector<std::string>> groups;
  for (size_t k = 0; k < selected.size(); ++k) {
    const std::string where = fmt::format("selected[{}]", k);
    const nlohmann::json& images = JsonMember(selected[k], "images", file, where);
    if (!images.is_array() || images.empty())
      throw Error(file, where + ".images", "a non-empty list of image names expected");
    std::vector<std::string>& group = groups.emplace_back();
    for (const nlohmann::json& name : images) {
      if (!name.is_string()) throw Error(file, where + ".images", "image names expected");
      group.push_back(name.get<std::string>());
    }
  }
  return WorldStationsOfImages(workspace.truth() / "cameras.json", groups);
}

PlanEvaluation EvaluatePlan(const Workspace& workspace,
                            std::span<const Eigen::Vector3d> potential_positions,
                            const std::vector<std::vector<std::string>>& potential_images,
                            std::span<const std::vector<int32_t>> facet_sets,
                            std::span<const double> facet_areas, std::span<const int> planned,
                            const PlanEvaluationOptions& options) {
  options.Check();
  const int num_potential = int(potential_positions.size());
  if (int(potential_images.size()) != num_potential || int(facet_sets.size()) != num_potential)
    throw std::invalid_argument("EvaluatePlan: one image list and facet set per station expected");
  const fs::path truth = workspace.truth();
  const TruthCameras cameras = ReadTruthCameras(truth / "cameras.json");
  const std::vector<int> world_of = StationsOf(cameras, truth / "cameras.json", potential_images);
  const geom::Mesh mesh = geom::ReadPlyMesh((truth / "mesh.ply").string());
  const std::vector<uint8_t> hard = ReadHardFaces(truth / "faces.csv", mesh.NumFaces());

  PlanEvaluation evaluation;
  evaluation.num_faces = int64_t(mesh.NumFaces());
  evaluation.num_hard_faces = std::count(hard.begin(), hard.end(), 1);
  const std::vector<int64_t> sfm_points =
      ReadSfmPointsPerFace(truth / "points.csv", mesh.NumFaces());
  const std::vector<double> face_areas = mesh.FaceAreas();
  std::vector<uint8_t> photo_poor(mesh.NumFaces(), 0);
  evaluation.photo_poor_density = options.photo_poor_density;
  for (size_t f = 0; f < face_areas.size(); ++f) {
    evaluation.area += face_areas[f];
    if (hard[f]) evaluation.hard_area += face_areas[f];
    photo_poor[f] = double(sfm_points[f]) < options.photo_poor_density * face_areas[f];
    if (photo_poor[f]) evaluation.photo_poor_area += face_areas[f];
  }

  // What each potential station's scan would see of the true mesh, piece by piece.
  const SurfacePieces pieces(mesh, options.piece_size);
  const render::RayCaster caster(std::span<const geom::Mesh>(&mesh, 1));
  std::vector<std::vector<int32_t>> seen(num_potential);
  for (int i = 0; i < num_potential; ++i) {
    seen[i] = SeenPieces(caster, pieces, cameras.station_center.at(world_of[i]).cast<float>(),
                         options.scanner);
  }
  auto evaluate = [&](const std::string& method, const std::vector<int>& picks) {
    PlanEvaluationRow row;
    row.method = method;
    row.num_scans = int(picks.size());
    std::vector<uint8_t> covered(pieces.size(), 0);
    for (int i : picks) {
      row.world_stations.push_back(world_of[i]);
      for (int32_t k : seen[i]) covered[k] = 1;
    }
    // A face counts by the share of it that is seen.
    std::vector<double> seen_area(mesh.NumFaces(), 0.0);
    for (size_t k = 0; k < pieces.size(); ++k) {
      if (covered[k]) seen_area[pieces.face(k)] += pieces.area(k);
    }
    double all = 0.0, hard_seen = 0.0, area = 0.0, hard_area = 0.0, photo_poor_area = 0.0;
    for (size_t f = 0; f < seen_area.size(); ++f) {
      if (seen_area[f] == 0.0) continue;
      const double fraction = face_areas[f] > 0 ? std::min(1.0, seen_area[f] / face_areas[f]) : 1.0;
      all += fraction;
      area += seen_area[f];
      if (hard[f]) {
        hard_seen += fraction;
        hard_area += seen_area[f];
      }
      if (photo_poor[f]) photo_poor_area += seen_area[f];
    }
    row.photo_poor_area_share =
        evaluation.photo_poor_area > 0 ? photo_poor_area / evaluation.photo_poor_area : 0.0;
    row.all_area_share = evaluation.area > 0 ? area / evaluation.area : 0.0;
    row.hard_area_share = evaluation.hard_area > 0 ? hard_area / evaluation.hard_area : 0.0;
    row.all_share = evaluation.num_faces == 0 ? 0.0 : all / evaluation.num_faces;
    row.hard_share = evaluation.num_hard_faces == 0 ? 0.0 : hard_seen / evaluation.num_hard_faces;
    return row;
  };

  const int count = int(planned.size());
  evaluation.rows.push_back(evaluate("planned", {planned.begin(), planned.end()}));
  PlanEvaluationRow random;
  for (int trial = 0; trial < options.random_trials; ++trial) {
    const PlanEvaluationRow draw = evaluate(
        "random", optimize::RandomSelection(num_potential, count, options.seed + uint64_t(trial)));
    if (trial == 0) random = draw;
    if (trial > 0) {
      random.hard_share += draw.hard_share;
      random.all_share += draw.all_share;
      random.hard_area_share += draw.hard_area_share;
      random.all_area_share += draw.all_area_share;
      random.photo_poor_area_share += draw.photo_poor_area_share;
    }
  }
  random.hard_share /= options.random_trials;
  random.all_share /= options.random_trials;
  random.hard_area_share /= options.random_trials;
  random.all_area_share /= options.random_trials;
  random.photo_poor_area_share /= options.random_trials;
  evaluation.rows.push_back(random);
  evaluation.rows.push_back(
      evaluate("uniform", optimize::UniformSelection(potential_positions, count)));
  evaluation.rows.push_back(
      evaluate("max-coverage", optimize::MaxCoverageSelection(facet_sets, facet_areas, count)));
  return evaluation;
}

}  // namespace scanmerge::pipeline
