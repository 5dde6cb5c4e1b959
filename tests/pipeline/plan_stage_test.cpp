#include "pipeline/plan_stage.h"

#include <cmath>
#include <filesystem>
#include <fstream>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "geom/colmap_io.h"
#include "geom/error.h"
#include "geom/ply.h"
#include "pipeline/json_io.h"
#include "pipeline/mesh_stage.h"
#include "pipeline/plan_evaluation.h"
#include "render/image_io.h"
#include "tests/test_util.h"

namespace scanmerge::pipeline {
namespace {

namespace fs = std::filesystem;
using testing::ScopedTempDir;
using testing::WriteText;

// An axis-aligned box as 12 triangles wound outwards (or inwards: `inward`).
void AddBox(geom::Mesh* mesh, const Eigen::Vector3f& lo, const Eigen::Vector3f& hi, bool inward) {
  const int base = int(mesh->vertices.size());
  for (int k = 0; k < 8; ++k) {
    mesh->vertices.emplace_back(k & 1 ? hi.x() : lo.x(), k & 2 ? hi.y() : lo.y(),
                                k & 4 ? hi.z() : lo.z());
  }
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                           {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : quads) {
    Eigen::Vector3i a(base + q[0], base + q[1], base + q[2]),
        b(base + q[0], base + q[2], base + q[3]);
    if (inward) {
      std::swap(a[1], a[2]);
      std::swap(b[1], b[2]);
    }
    mesh->triangles.push_back(a);
    mesh->triangles.push_back(b);
  }
}

// The scene: a ground square (2 large triangles, 40 x 40 m at z = 0) and a closed hall (a 6 x 6 x
// 4 m box, 12 triangles) with its floor just above the ground.
geom::Mesh SceneMesh() {
  geom::Mesh mesh;
  mesh.vertices = {{-20, -20, 0}, {20, -20, 0}, {20, 20, 0}, {-20, 20, 0}};
  mesh.triangles = {{0, 1, 2}, {0, 2, 3}};
  AddBox(&mesh, {-3, -3, 0.01f}, {3, 3, 4}, false);
  return mesh;
}

// Ground stations of 9 images each (centres within 1 cm), at the centres given, and `aerial`
// single aerial images high above; a few points so the model is not empty.
geom::Reconstruction StationModel(const std::vector<Eigen::Vector3d>& stations, int aerial) {
  geom::Reconstruction model;
  geom::Camera camera;
  camera.camera_id = 1;
  camera.width = 64;
  camera.height = 48;
  camera.params = {50, 50, 32, 24};
  model.cameras.Add(1, camera);
  uint32_t id = 1;
  auto add = [&](const std::string& name, const Eigen::Vector3d& center, double yaw) {
    geom::Image image;
    image.image_id = id++;
    image.camera_id = 1;
    image.name = name;
    const Eigen::Quaterniond cam_from_world(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitY()) *
                                            Eigen::AngleAxisd(-M_PI / 2, Eigen::Vector3d::UnitX()));
    image.cam_from_world = geom::Rigid3(cam_from_world, -(cam_from_world * center));
    model.images.Add(image.image_id, image);
  };
  for (size_t s = 0; s < stations.size(); ++s) {
    for (int k = 0; k < 9; ++k) {
      const Eigen::Vector3d jitter(0.004 * std::sin(k), 0.004 * std::cos(3 * k), 0.003 * (k % 3));
      add(fmt::format("g{}_{}.png", s, k), stations[s] + jitter, k * 2 * M_PI / 9);
    }
  }
  for (int a = 0; a < aerial; ++a) add(fmt::format("a_{}.png", a), {4.0 * a, 0, 30}, 0);
  for (uint64_t p = 1; p <= 4; ++p) {
    geom::Point3D point;
    point.point3D_id = p;
    point.xyz = Eigen::Vector3d(double(p), -double(p), 0.0);
    model.points3D.Add(p, point);
  }
  return model;
}

const std::vector<Eigen::Vector3d> kStations = {
    {-10, -10, 1.5}, {10, -10, 1.5}, {0, 10, 1.5}, {0, 0, 1.5}};  // the last inside the hall

TEST(PlanStage, GroundStationsAreClustersAndAerialImagesAreNot) {
  const geom::Reconstruction model = StationModel(kStations, 5);
  const std::vector<PotentialStation> stations = FindGroundStations(model, {});
  ASSERT_EQ(stations.size(), 4u);
  for (size_t s = 0; s < 4; ++s) {
    EXPECT_LT((stations[s].position - kStations[s]).norm(), 0.01) << s;
    ASSERT_EQ(stations[s].images.size(), 9u);
    EXPECT_EQ(stations[s].images[0], fmt::format("g{}_0.png", s));
  }
  // A larger radius joins nothing more here; a threshold above 9 images leaves no station.
  PlanStageOptions options;
  options.min_station_images = 10;
  EXPECT_TRUE(FindGroundStations(model, options).empty());
}

TEST(PlanStage, IndoorWhenTheRaysUpHitARoof) {
  std::vector<PotentialStation> stations = FindGroundStations(StationModel(kStations, 0), {});
  CastStationRays(SceneMesh(), {}, stations);
  for (int s = 0; s < 3; ++s) {
    EXPECT_FALSE(stations[s].indoor) << s;
    EXPECT_EQ(stations[s].roof_fraction, 0.0) << s;
  }
  EXPECT_TRUE(stations[3].indoor);
  EXPECT_EQ(stations[3].roof_fraction, 1.0);
  // Inside the closed hall every ray hits one of its 12 faces, and none of the ground's.
  EXPECT_EQ(stations[3].facets.size(), 12u);
  EXPECT_EQ(stations[3].facets.front(), 2);
  for (const PotentialStation& s : stations) {
    EXPECT_TRUE(std::is_sorted(s.facets.begin(), s.facets.end()));
    EXPECT_EQ(std::adjacent_find(s.facets.begin(), s.facets.end()), s.facets.end());
  }
  // Outside, both ground triangles and some of the hall's walls.
  EXPECT_EQ(stations[0].facets[0], 0);
  EXPECT_EQ(stations[0].facets[1], 1);
  EXPECT_GT(stations[0].facets.size(), 3u);
}

// A workspace with the model and the scene as the user's mesh.
void MakeWorkspace(const Workspace& ws, const fs::path& dir) {
  geom::WriteColmapBinary(StationModel(kStations, 3), ws.sparse().string());
  geom::WritePly((dir / "scene.ply").string(), SceneMesh());
  MeshStageOptions mesh;
  mesh.user_mesh = dir / "scene.ply";
  RunMeshStage(ws, mesh);
}

TEST(PlanStage, WritesThePlanAndMatchesThePlanner) {
  ScopedTempDir dir;
  const Workspace ws(dir.path() / "ws");
  MakeWorkspace(ws, dir.path());
  PlanStageOptions options;
  options.coverage_threshold = 0.5;
  const PlanStageSummary summary = RunPlanStage(ws, options);
  EXPECT_EQ(summary.outcome, StageOutcome::kRan);
  EXPECT_EQ(summary.num_potential, 4);
  EXPECT_EQ(summary.num_potential_indoor, 1);
  EXPECT_FALSE(summary.evaluation.has_value());  // no truth/
  ASSERT_FALSE(summary.selected.empty());

  // Cross-check: the planner on the same facet sets.
  std::vector<PotentialStation> stations = FindGroundStations(StationModel(kStations, 3), {});
  const optimize::ScanPlan plan = PlanStations(SceneMesh(), options, stations);
  EXPECT_EQ(summary.selected, plan.Selected());
  EXPECT_GE(summary.coverage, 0.5);

  const nlohmann::json json = ReadJsonFile(ws.plan() / "stations.json");
  EXPECT_EQ(json["format"], "scanmerge-plan-1");
  ASSERT_EQ(json["selected"].size(), summary.selected.size());
  for (size_t k = 0; k < summary.selected.size(); ++k) {
    const nlohmann::json& s = json["selected"][k];
    const int id = summary.selected[k];
    EXPECT_EQ(s["order"], k + 1);
    EXPECT_EQ(s["potential_id"], id);
    EXPECT_EQ(s["indoor"], stations[id].indoor);
    EXPECT_DOUBLE_EQ(s["score"].get<double>(), stations[id].score);
    EXPECT_DOUBLE_EQ(s["coverage"].get<double>(), plan.steps[k].coverage);
    EXPECT_EQ(s["images"].size(), 9u);
    EXPECT_NEAR(s["position"][0].get<double>(), kStations[id].x(), 0.01);
  }
  const nlohmann::json potential = ReadJsonFile(ws.plan() / "potential.json");
  EXPECT_EQ(potential["stations"].size(), 4u);
  EXPECT_EQ(potential["stations"][3]["indoor"], true);

  std::ifstream csv(ws.plan() / "coverage.csv");
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "coverage_threshold,scans");
  int rows = 0, last = 0;
  while (std::getline(csv, line)) {
    const int scans = std::stoi(line.substr(line.find(',') + 1));
    EXPECT_GE(scans, last);
    last = scans;
    ++rows;
  }
  EXPECT_EQ(rows, 5);
  int width = 0, height = 0;
  render::ReadImageSize((ws.plan() / "plan.png").string(), &width, &height);
  EXPECT_GT(width, 500);
  EXPECT_GT(height, 500);
  // plan.glb: a binary glTF whose JSON chunk names the points, the mesh and every station.
  const std::string glb = testing::ReadBytes((ws.plan() / "plan.glb").string());
  ASSERT_GT(glb.size(), 20u);
  EXPECT_EQ(glb.substr(0, 4), "glTF");
  for (const std::string& name :
       {std::string("sfm_points"), std::string("sfm_mesh"), std::string("potential_0"),
        fmt::format("planned_1_potential_{}", summary.selected.front())}) {
    EXPECT_NE(glb.find("\"" + name + "\""), std::string::npos) << name;
  }

  EXPECT_EQ(RunPlanStage(ws, options).outcome, StageOutcome::kSkipped);
}

TEST(PlanStage, BadInputIsAnError) {
  ScopedTempDir dir;
  const Workspace ws(dir.path() / "ws");
  EXPECT_THROW(RunPlanStage(ws, {}), Error);  // no sparse/
  geom::WriteColmapBinary(StationModel(kStations, 0), ws.sparse().string());
  EXPECT_THROW(RunPlanStage(ws, {}), Error);  // no mesh
  // Only aerial images: no ground station.
  geom::WriteColmapBinary(StationModel({}, 4), ws.sparse().string());
  geom::WritePly(dir.File("scene.ply"), SceneMesh());
  MeshStageOptions mesh;
  mesh.user_mesh = dir.File("scene.ply");
  RunMeshStage(ws, mesh);
  try {
    RunPlanStage(ws, {});
    ADD_FAILURE() << "no error without ground stations";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no ground image station"), std::string::npos);
  }
  EXPECT_FALSE(fs::exists(ws.plan()));
  PlanStageOptions options;
  options.rays = 0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options.rays = 1000;
  options.roof_cone_deg = 120;
  EXPECT_THROW(options.Check(), std::invalid_argument);
}

// truth/ for the scene, in a world frame equal to the SfM frame: the hall's faces are hard.
void WriteTruth(const Workspace& ws) {
  fs::create_directories(ws.truth());
  const geom::Mesh mesh = SceneMesh();
  geom::WritePly((ws.truth() / "mesh.ply").string(), mesh);
  std::string csv = "face,material,low_texture,complex,indoor,area\n";
  for (size_t f = 0; f < mesh.NumFaces(); ++f) {
    csv += std::to_string(f) + (f < 2 ? ",ground,0,0,0,1\n" : ",hall,1,0,1,1\n");
  }
  WriteText((ws.truth() / "faces.csv").string(), csv);
  // SfM points on the two ground faces only: 2 on face 0, 1 on face 1 (and one inconsistent
  // point, which does not count), none in the hall.
  WriteText((ws.truth() / "points.csv").string(),
            "point3D_id,x,y,z,face,consistent\n1,0,0,0,0,1\n2,0,0,0,0,1\n3,0,0,0,1,1\n"
            "4,0,0,0,1,0\n5,9,9,9,-1,1\n");
  nlohmann::json cameras = nlohmann::json::array();
  const geom::Reconstruction model = StationModel(kStations, 3);
  for (const geom::Image& image : model.images) {
    const bool aerial = image.name[0] == 'a';
    cameras.push_back({{"name", image.name},
                       {"aerial", aerial},
                       // World station ids 10 + the SfM order, so the mapping shows.
                       {"station", aerial ? -1 : 10 + (image.name[1] - '0')},
                       {"cam_from_world", RigidToJson(image.cam_from_world)}});
  }
  WriteJsonFile(ws.truth() / "cameras.json", cameras);
}

TEST(PlanEvaluation, KnownAnswerOnTheHall) {
  ScopedTempDir dir;
  const Workspace ws(dir.path() / "ws");
  MakeWorkspace(ws, dir.path());
  WriteTruth(ws);
  std::vector<PotentialStation> stations = FindGroundStations(StationModel(kStations, 3), {});
  CastStationRays(SceneMesh(), {}, stations);
  std::vector<Eigen::Vector3d> positions;
  std::vector<std::vector<std::string>> images;
  std::vector<std::vector<int32_t>> sets;
  for (const PotentialStation& s : stations) {
    positions.push_back(s.position);
    images.push_back(s.images);
    sets.push_back(s.facets);
  }
  const std::vector<double> areas = SceneMesh().FaceAreas();
  PlanEvaluationOptions options;
  // The ground faces are 800 m2 each: face 0 (2 points) is above this density, face 1 below.
  options.photo_poor_density = 2.0 / 1000;
  // A scanner that sees straight down: the station in the hall alone sees every hard face (its 12)
  // and nothing else.
  options.scanner.min_elevation_deg = -90;
  const std::vector<int> planned = {3};
  const PlanEvaluation evaluation =
      EvaluatePlan(ws, positions, images, sets, areas, planned, options);
  EXPECT_EQ(evaluation.num_faces, 14);
  EXPECT_EQ(evaluation.num_hard_faces, 12);
  ASSERT_EQ(evaluation.rows.size(), 4u);
  EXPECT_EQ(evaluation.rows[0].method, "planned");
  EXPECT_EQ(evaluation.rows[0].world_stations, std::vector<int>{13});
  EXPECT_DOUBLE_EQ(evaluation.rows[0].hard_share, 1.0);
  EXPECT_DOUBLE_EQ(evaluation.rows[0].all_share, 12.0 / 14.0);
  // Photo-poor: the hall (no SfM point) and ground face 1.
  const double hall_area = evaluation.hard_area;
  EXPECT_NEAR(evaluation.photo_poor_area, areas[1] + hall_area, 1e-9);
  EXPECT_NEAR(evaluation.rows[0].photo_poor_area_share, hall_area / (areas[1] + hall_area), 1e-12);
  // Max coverage by area takes the outdoor station seeing the most ground and walls.
  EXPECT_EQ(evaluation.rows[3].method, "max-coverage");
  EXPECT_LT(evaluation.rows[3].hard_share, 1.0);
  for (const PlanEvaluationRow& row : evaluation.rows) {
    EXPECT_EQ(row.num_scans, 1);
    EXPECT_GE(row.hard_share, 0.0);
    EXPECT_LE(row.all_share, 1.0);
  }
  EXPECT_NE(evaluation.Table().find("max-coverage"), std::string::npos);
  EXPECT_EQ(evaluation.ToJson()["rows"].size(), 4u);

  // The simulated scanner looks down to -55 degrees only: from 1.49 m above the hall's floor it
  // misses the disc within 1.49 tan(35 deg) of its foot.
  options.scanner.min_elevation_deg = -55;
  const double hole = M_PI * std::pow(1.49 * std::tan(35 * M_PI / 180), 2);  // 3.42 m2
  const PlanEvaluation limited = EvaluatePlan(ws, positions, images, sets, areas, planned, options);
  EXPECT_NEAR(limited.rows[0].hard_area_share, 1 - hole / hall_area, 0.003);

  // A face counts by how much of it a scan sees. From (-10, -10, 1.5), below the roof, the hall
  // hides the ground behind it: top-down, its footprint and the wedge between the rays through
  // its corners (-3, 3) and (3, -3), which leave the ground square at (6.15, 20) and (20, 6.15).
  // Shoelace over (-3, -3), (3, -3), (20, 80 / 13), (20, 20), (80 / 13, 20), (-3, 3).
  const double shadow = 0.5 * (36 + 2 * (3 * 80.0 / 13 + 60) + 2 * (400 - 20 * 80.0 / 13));
  // And the disc at its foot, under -55 degrees.
  const double foot = M_PI * std::pow(1.5 * std::tan(35 * M_PI / 180), 2);
  const double ground_seen = 1 - (shadow + foot) / 1600;  // 0.765
  const PlanEvaluation outdoor =
      EvaluatePlan(ws, positions, images, sets, areas, std::vector<int>{0}, options);
  EXPECT_EQ(outdoor.rows[0].world_stations, std::vector<int>{10});
  // Both walls facing it, whole (4 of the 12 hard faces), none of the rest of the hall.
  const double walls = 2 * 6 * 3.99;
  EXPECT_NEAR(outdoor.rows[0].hard_share, 4.0 / 12, 1e-9);
  EXPECT_NEAR(outdoor.rows[0].hard_area_share, walls / hall_area, 1e-6);
  EXPECT_NEAR(outdoor.rows[0].all_share, (4 + 2 * ground_seen) / 14, 0.0005);
  EXPECT_NEAR(outdoor.rows[0].all_area_share, (walls + 1600 * ground_seen) / (1600 + hall_area),
              0.002);

  // The plan stage writes the table and the mapping back to world stations.
  const PlanStageSummary summary = RunPlanStage(ws, {});
  ASSERT_TRUE(summary.evaluation.has_value());
  EXPECT_TRUE(fs::exists(ws.plan() / "baselines.json"));
  std::vector<int> expected;
  for (int i : summary.selected) expected.push_back(10 + i);
  EXPECT_EQ(PlannedWorldStations(ws), expected);

  options.photo_poor_density = 0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options.photo_poor_density = 2.0 / 1000;

  // A malformed points.csv names its line: a face beyond the mesh.
  WriteText((ws.truth() / "points.csv").string(),
            "point3D_id,x,y,z,face,consistent\n1,0,0,0,0,1\n2,0,0,0,14,1\n");
  try {
    EvaluatePlan(ws, positions, images, sets, areas, planned, options);
    ADD_FAILURE() << "no error for a malformed points.csv";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("line 3"), std::string::npos) << e.what();
  }

  // A malformed faces.csv names its line.
  WriteText((ws.truth() / "faces.csv").string(),
            "face,material,low_texture,complex,indoor,area\n0,ground,0,x,0,1\n");
  try {
    EvaluatePlan(ws, positions, images, sets, areas, planned, options);
    ADD_FAILURE() << "no error for a malformed faces.csv";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("line 2"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace scanmerge::pipeline
