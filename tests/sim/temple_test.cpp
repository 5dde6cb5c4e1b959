#include "sim/temple.h"

#include <cmath>
#include <cstring>
#include <optional>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "geom/error.h"
#include "test_util.h"

namespace scanmerge::sim {
namespace {

const Scene& Tiny() {
  static const Scene scene =
      GenerateTemple(LoadTempleRecipe(TempleRecipePath(testing::AssetsDir()), "tiny"), 1);
  return scene;
}

const Scene& Small() {
  static const Scene scene =
      GenerateTemple(LoadTempleRecipe(TempleRecipePath(testing::AssetsDir()), "small"), 1);
  return scene;
}

// ---- A brute-force ray caster, independent of the renderer.

struct Hit {
  double t;
  int face;
};

class BruteForceCaster {
 public:
  // Only faces whose bounds meet `region` (all faces when empty).
  explicit BruteForceCaster(const Scene& scene, const Eigen::AlignedBox3d& region = {})
      : scene_(scene) {
    for (size_t f = 0; f < scene.mesh.NumFaces(); ++f) {
      Eigen::AlignedBox3d bounds;
      for (int k = 0; k < 3; ++k) {
        bounds.extend(scene.mesh.vertices[scene.mesh.triangles[f][k]].cast<double>());
      }
      if (region.isEmpty() || region.intersects(bounds)) faces_.push_back(static_cast<int>(f));
    }
  }

  // Nearest hit beyond 1e-6 m (Moeller-Trumbore, double precision), or nothing.
  std::optional<Hit> Cast(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir) const {
    std::optional<Hit> best;
    for (int f : faces_) {
      const Eigen::Vector3i& t = scene_.mesh.triangles[f];
      const Eigen::Vector3d a = scene_.mesh.vertices[t[0]].cast<double>();
      const Eigen::Vector3d e1 = scene_.mesh.vertices[t[1]].cast<double>() - a;
      const Eigen::Vector3d e2 = scene_.mesh.vertices[t[2]].cast<double>() - a;
      const Eigen::Vector3d p = dir.cross(e2);
      const double det = e1.dot(p);
      if (std::abs(det) < 1e-14) continue;
      const Eigen::Vector3d s = origin - a;
      const double u = s.dot(p) / det;
      if (u < 0.0 || u > 1.0) continue;
      const Eigen::Vector3d q = s.cross(e1);
      const double v = dir.dot(q) / det;
      if (v < 0.0 || u + v > 1.0) continue;
      const double dist = e2.dot(q) / det;
      if (dist > 1e-6 && (!best || dist < best->t)) best = Hit{dist, f};
    }
    return best;
  }

 private:
  const Scene& scene_;
  std::vector<int> faces_;
};

std::vector<Eigen::Vector3d> SphereDirections(int n) {
  std::vector<Eigen::Vector3d> dirs;
  const double golden = 3.14159265358979 * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / n, r = std::sqrt(1.0 - z * z);
    dirs.emplace_back(r * std::cos(golden * i), r * std::sin(golden * i), z);
  }
  return dirs;
}

bool MaterialIs(const Scene& scene, int face, const std::string& prefix) {
  return scene.materials[scene.mesh.material_ids[face]].name.rfind(prefix, 0) == 0;
}

// ---- Recipe

// A one-hall recipe for the error tests: each test breaks one thing.
constexpr const char* kHall = R"(
        {
          "name": "h", "center": [0, 3.5], "facing": "south", "bays": [3, 2], "bay_size": [3.0, 3.0],
          "platform_height": 0.5, "platform_margin": 1.0, "column_height": 3.5, "column_radius": 0.25,
          "wall_thickness": 0.5, "dado_height": 0.9, "door_width": 1.6, "door_height": 2.6, "doors": ["front"],
          "roof": "hip", "roof_pitch_deg": 28, "roof_thickness": 0.35, "eave_overhang": 1.6,
          "bracket_tiers": 2, "brackets_per_bay": 1, "rafter_spacing": 0.35,
          "statues": 1, "statue_height": 1.6, "statue_detail": 2
        })";

std::string Recipe(const std::string& halls) {
  return R"({
  "format": "scanmerge temple recipe 1",
  "scales": {
    "t": {
      "compound": {"size": [20, 20], "wall_height": 2.6, "wall_thickness": 0.5, "entrance_width": 3.0, "surround": 5.0},
      "paving": {"center": [0, -3], "size": [17, 12]},
      "station_clearance": 0.4,
      "steles": 0,
      "lighting": {"sun_elevation_deg": 90, "sun_azimuth_deg": 0, "sun_intensity": 1.0, "sky_intensity": 0.3, "interior_level": 0.1},
      "hall_defaults": {"column_sides": 8, "interior_columns": true},
      "halls": [)" +
         halls + R"(
      ]
    }
  }
})";
}

const std::string kRecipe = Recipe(kHall);

std::string Replace(std::string text, const std::string& from, const std::string& to) {
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

// Loading `text` throws an Error naming the file and `where`, with `what` in the message.
void ExpectRecipeError(const std::string& text, const std::string& where, const std::string& what,
                       const std::string& scale = "t") {
  testing::ScopedTempDir dir;
  const std::string file = dir.File("recipe.json");
  testing::WriteText(file, text);
  try {
    LoadTempleRecipe(file, scale);
    ADD_FAILURE() << "no error for " << where;
  } catch (const Error& e) {
    EXPECT_EQ(e.file(), file);
    EXPECT_NE(e.where().find(where), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
  }
}

TEST(TempleRecipe, LoadsEveryScale) {
  const auto path = TempleRecipePath(testing::AssetsDir());
  const TempleRecipe tiny = LoadTempleRecipe(path, "tiny");
  EXPECT_EQ(tiny.scale, "tiny");
  EXPECT_EQ(tiny.source, path.string());
  ASSERT_EQ(tiny.halls.size(), 1u);
  EXPECT_EQ(tiny.halls[0].bays_x, 3);
  EXPECT_EQ(tiny.halls[0].bays_y, 2);
  EXPECT_DOUBLE_EQ(tiny.halls[0].roof_pitch, 28.0 * 3.14159265358979323846 / 180.0);
  EXPECT_TRUE(tiny.halls[0].door_front);
  EXPECT_FALSE(tiny.halls[0].door_back);
  EXPECT_NEAR(tiny.lighting.sun_direction.norm(), 1.0, 1e-12);
  EXPECT_NEAR(tiny.lighting.sun_direction.z(), std::sin(50.0 * 3.14159265358979323846 / 180.0),
              1e-12);

  const TempleRecipe small = LoadTempleRecipe(path, "small");
  ASSERT_EQ(small.halls.size(), 2u);
  EXPECT_EQ(small.halls[1].roof, RoofKind::kGable);
  EXPECT_EQ(small.halls[1].facing, Facing::kEast);
  EXPECT_EQ(small.halls[1].column_sides, 12);  // from hall_defaults

  const TempleRecipe paper = LoadTempleRecipe(path, "paper");
  ASSERT_EQ(paper.halls.size(), 4u);
  EXPECT_TRUE(paper.halls[3].door_front && paper.halls[3].door_back);  // the gate
  EXPECT_NEAR(paper.compound.size.prod(), 3100.0, 100.0);              // Nan-chan's covering area
}

TEST(TempleRecipe, SunAzimuthIsACompassBearing) {
  testing::ScopedTempDir dir;
  const std::string file = dir.File("recipe.json");
  testing::WriteText(
      file, Replace(Replace(kRecipe, "\"sun_elevation_deg\": 90", "\"sun_elevation_deg\": 30"),
                    "\"sun_azimuth_deg\": 0", "\"sun_azimuth_deg\": 90"));
  const Eigen::Vector3d sun = LoadTempleRecipe(file, "t").lighting.sun_direction;
  EXPECT_NEAR((sun - Eigen::Vector3d(std::sqrt(0.75), 0.0, 0.5)).norm(), 0.0, 1e-12);  // due east
}

TEST(TempleRecipe, BadFilesThrowNamingThePlace) {
  ExpectRecipeError(Replace(kRecipe, "\"steles\": 0,", "\"steles\": 0"), "byte", "malformed JSON");
  ExpectRecipeError(Replace(kRecipe, "\"steles\": 0,", "\"steles\": 1e999,"), "byte",
                    "beyond the range of a double");
  ExpectRecipeError(kRecipe, "/scales", "no scale \"huge\"; the file has: t", "huge");
  ExpectRecipeError(Replace(kRecipe, "scanmerge temple recipe 1", "something else"), "/format",
                    "expected");
  ExpectRecipeError(Replace(kRecipe, "\"door_width\": 1.6, ", ""), "/scales/t/halls/0",
                    "missing \"door_width\"");
  ExpectRecipeError(Replace(kRecipe, "\"dado_height\"", "\"dado_heigth\""),
                    "/scales/t/halls/0/dado_heigth", "unknown key");
  ExpectRecipeError(Replace(kRecipe, "\"bays\": [3, 2]", "\"bays\": \"3x2\""),
                    "/scales/t/halls/0/bays", "expected an array of two integers");
  ExpectRecipeError(Replace(kRecipe, "\"bays\": [3, 2]", "\"bays\": [3, 2.5]"),
                    "/scales/t/halls/0/bays/1", "expected an integer");
  ExpectRecipeError(Replace(kRecipe, "\"column_radius\": 0.25", "\"column_radius\": 5"),
                    "/scales/t/halls/0/column_radius", "in [0.08, 0.6], got 5");
  ExpectRecipeError(Replace(kRecipe, "\"facing\": \"south\"", "\"facing\": \"up\""),
                    "/scales/t/halls/0/facing", "expected one of: south, north, east, west");
  ExpectRecipeError(Replace(kRecipe, "\"doors\": [\"front\"]", "\"doors\": [\"front\", \"front\"]"),
                    "/scales/t/halls/0/doors/1", "once each");
  ExpectRecipeError(Replace(kRecipe, "\"interior_columns\": true", "\"interior_columns\": 1"),
                    "/scales/t/halls/0/interior_columns", "expected true or false");
  ExpectRecipeError(Replace(kRecipe, "\"sky_intensity\": 0.3", "\"sky_intensity\": -1"),
                    "/scales/t/lighting/sky_intensity", "got -1");
  // Values in range that do not fit together.
  ExpectRecipeError(Replace(kRecipe, "\"door_width\": 1.6", "\"door_width\": 2.5"),
                    "/scales/t/halls/0/door_width", "to fit between the columns");
  ExpectRecipeError(Replace(kRecipe, "\"bays\": [3, 2]", "\"bays\": [4, 2]"),
                    "/scales/t/halls/0/bays", "odd number of bays");
  ExpectRecipeError(Replace(kRecipe, "\"bays\": [3, 2]", "\"bays\": [1, 3]"),
                    "/scales/t/halls/0/bays", "at least as wide");
  ExpectRecipeError(Replace(kRecipe, "\"eave_overhang\": 1.6", "\"eave_overhang\": 0.6"),
                    "/scales/t/halls/0/eave_overhang", "beyond the bracket sets");
  ExpectRecipeError(Replace(kRecipe, "\"statue_height\": 1.6", "\"statue_height\": 4.5"),
                    "/scales/t/halls/0/statue_height", "fit the altar");
  ExpectRecipeError(Replace(kRecipe, "\"center\": [0, 3.5]", "\"center\": [0, 7]"),
                    "/scales/t/halls/0/center", "inside the compound wall");
  ExpectRecipeError(Replace(kRecipe, "\"size\": [17, 12]", "\"size\": [30, 12]"),
                    "/scales/t/paving", "inside the compound wall");
  ExpectRecipeError(Recipe(std::string(kHall) + "," + kHall), "/scales/t/halls/1/center",
                    "apart from hall 0");
}

TEST(TempleRecipe, MissingFileThrows) {
  testing::ScopedTempDir dir;
  EXPECT_THROW(LoadTempleRecipe(dir.File("absent.json"), "tiny"), Error);
}

// ---- Scene builder

// Every face's normal points away from `inside`.
void ExpectOutwardFaces(const Scene& scene, const Eigen::Vector3d& inside) {
  for (size_t f = 0; f < scene.mesh.NumFaces(); ++f) {
    EXPECT_GT(scene.mesh.FaceNormal(f).dot(scene.mesh.FaceCenter(f) - inside), 0.0) << f;
  }
}

TEST(SceneBuilder, BoxFacesOutwardWithMetricUvs) {
  Scene scene;
  SceneBuilder builder(&scene);
  Material m;
  const int id = builder.AddMaterial(m);
  Box box = Box::Aligned(Eigen::Vector3d(1, 2, 3), Eigen::Vector3d(3, 3, 4));  // 2 x 1 x 1
  builder.AddBox(box, id, kComplex);
  builder.Finish();
  ASSERT_TRUE(scene.IsConsistent());
  EXPECT_EQ(scene.mesh.NumFaces(), 12u);
  EXPECT_NEAR(scene.mesh.SurfaceArea(), 10.0, 1e-9);
  ExpectOutwardFaces(scene, box.center);
  // u follows the 2 m axis on the four long faces: their uv spans 2 m by 1 m.
  for (size_t f = 0; f < scene.mesh.NumFaces(); ++f) {
    EXPECT_EQ(scene.face_labels[f], kComplex | kLowTexture);  // the default material is uniform
    if (std::abs(scene.mesh.FaceNormal(f).x()) > 0.5) continue;
    Eigen::AlignedBox2f uv;
    for (int k = 0; k < 3; ++k) uv.extend(scene.mesh.uvs[scene.mesh.triangles[f][k]]);
    EXPECT_NEAR(uv.sizes().x(), 2.0, 1e-6);
    EXPECT_NEAR(uv.sizes().y(), 1.0, 1e-6);
  }
  EXPECT_TRUE(scene.bounds.isApprox(
      Eigen::AlignedBox3d(Eigen::Vector3d(1, 2, 3), Eigen::Vector3d(3, 3, 4))));

  Scene fewer;
  SceneBuilder fewer_builder(&fewer);
  fewer_builder.AddMaterial(m);
  fewer_builder.AddBox(box, 0, 0, kAllFaces ^ (kMinZ | kMaxX));
  EXPECT_EQ(fewer.mesh.NumFaces(), 8u);
}

TEST(SceneBuilder, TransformAndPrismAndPolygonUvs) {
  Scene scene;
  SceneBuilder builder(&scene);
  const int id = builder.AddMaterial(Material());
  Eigen::Matrix3d quarter;
  quarter << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  builder.SetTransform(quarter, Eigen::Vector3d(10, 0, 0));
  // A triangle prism 1 m tall; rotated a quarter turn and moved 10 m along x.
  builder.AddPrism({Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 1, 0)},
                   Eigen::Vector3d(0, 0, 1), id, 0, /*caps=*/true);
  builder.ResetTransform();
  builder.Finish();
  ASSERT_TRUE(scene.IsConsistent());
  EXPECT_EQ(scene.mesh.NumFaces(), 3u * 2u + 2u);
  EXPECT_NEAR(scene.mesh.SurfaceArea(), 1.0 + 2.0 + std::sqrt(2.0), 1e-9);
  ExpectOutwardFaces(scene, Eigen::Vector3d(10 - 1.0 / 3, 1.0 / 3, 0.5));
  EXPECT_TRUE(scene.bounds.isApprox(
      Eigen::AlignedBox3d(Eigen::Vector3d(9, 0, 0), Eigen::Vector3d(10, 1, 1))));

  // A horizontal polygon's uvs are its world XY along the given axis.
  Scene plane;
  SceneBuilder plane_builder(&plane);
  plane_builder.AddMaterial(Material());
  plane_builder.AddPolygon({Eigen::Vector3d(2, 3, 1), Eigen::Vector3d(4, 3, 1),
                            Eigen::Vector3d(4, 5, 1), Eigen::Vector3d(2, 5, 1)},
                           Eigen::Vector3d::UnitX(), 0, 0);
  ASSERT_EQ(plane.mesh.NumFaces(), 2u);
  for (size_t v = 0; v < plane.mesh.NumVertices(); ++v) {
    EXPECT_NEAR((plane.mesh.uvs[v] - plane.mesh.vertices[v].head<2>()).norm(), 0.0, 1e-6);
  }
}

TEST(SceneBuilder, EllipsoidIsClosedAndOutward) {
  Scene scene;
  SceneBuilder builder(&scene);
  builder.AddMaterial(Material());
  Ellipsoid sphere;
  sphere.center = Eigen::Vector3d(1, -2, 3);
  sphere.subdivisions = 4;
  builder.AddEllipsoid(sphere, 0, 0);
  ASSERT_EQ(scene.mesh.NumFaces(), 20u * 256u);
  ExpectOutwardFaces(scene, sphere.center);
  for (const Eigen::Vector3f& v : scene.mesh.vertices) {
    EXPECT_NEAR((v.cast<double>() - sphere.center).norm(), 1.0, 1e-6);
  }
  EXPECT_NEAR(scene.mesh.SurfaceArea(), 4.0 * 3.14159265358979, 0.02 * 4.0 * 3.14159265358979);

  Scene bumpy;
  SceneBuilder bumpy_builder(&bumpy);
  bumpy_builder.AddMaterial(Material());
  sphere.bump = 0.2;
  bumpy_builder.AddEllipsoid(sphere, 0, 0);
  double lo = 10, hi = 0;
  for (const Eigen::Vector3f& v : bumpy.mesh.vertices) {
    const double r = (v.cast<double>() - sphere.center).norm();
    lo = std::min(lo, r);
    hi = std::max(hi, r);
  }
  EXPECT_GE(lo, 0.8 - 1e-6);
  EXPECT_LE(hi, 1.2 + 1e-6);
  EXPECT_GT(hi - lo, 0.15);
}

TEST(GroundRegion, AreaAndContains) {
  GroundRegion region;
  region.outer = Eigen::AlignedBox2d(Eigen::Vector2d(0, 0), Eigen::Vector2d(10, 10));
  region.holes = {
      Eigen::AlignedBox2d(Eigen::Vector2d(1, 1), Eigen::Vector2d(3, 3)),
      Eigen::AlignedBox2d(Eigen::Vector2d(2, 2), Eigen::Vector2d(4, 4)),     // overlaps the first
      Eigen::AlignedBox2d(Eigen::Vector2d(9, 9), Eigen::Vector2d(12, 12))};  // half outside
  EXPECT_NEAR(region.Area(), 100.0 - 7.0 - 1.0, 1e-12);
  EXPECT_TRUE(region.Contains(Eigen::Vector2d(5, 5)));
  EXPECT_FALSE(region.Contains(Eigen::Vector2d(2.5, 2.5)));
  EXPECT_FALSE(region.Contains(Eigen::Vector2d(11, 5)));
}

TEST(Hall, UndersideRisesFromTheWalls) {
  Hall hall;
  hall.walls_outer = Eigen::AlignedBox2d(Eigen::Vector2d(-5, -3), Eigen::Vector2d(5, 3));
  hall.interior = Eigen::AlignedBox2d(Eigen::Vector2d(-4.5, -2.5), Eigen::Vector2d(4.5, 2.5));
  hall.floor_z = 1.0;
  hall.roof_base_z = 5.0;
  hall.roof_slope = 0.5;
  EXPECT_DOUBLE_EQ(hall.UndersideZ(Eigen::Vector2d(0, 0)), 6.5);   // hip: 3 m from the long walls
  EXPECT_DOUBLE_EQ(hall.UndersideZ(Eigen::Vector2d(-4, 0)), 5.5);  // 1 m from the end wall
  hall.hip = false;
  hall.slope_axis = 1;
  EXPECT_DOUBLE_EQ(hall.UndersideZ(Eigen::Vector2d(-4, 0)),
                   6.5);  // gable: only the long walls count
  EXPECT_TRUE(hall.InteriorContains(Eigen::Vector3d(-4, 0, 6.4), 0.0));
  EXPECT_FALSE(hall.InteriorContains(Eigen::Vector3d(-4, 0, 6.6), 0.0));
  EXPECT_FALSE(hall.InteriorContains(Eigen::Vector3d(-4.8, 0, 3.0), 0.1));  // in the wall
  EXPECT_FALSE(hall.InteriorContains(Eigen::Vector3d(0, 0, 0.5), 0.1));     // under the floor
}

// ---- The temple

TEST(Temple, DeterministicForASeed) {
  const TempleRecipe recipe = LoadTempleRecipe(TempleRecipePath(testing::AssetsDir()), "tiny");
  const Scene a = GenerateTemple(recipe, 5), b = GenerateTemple(recipe, 5),
              c = GenerateTemple(recipe, 6);
  ASSERT_EQ(a.mesh.NumVertices(), b.mesh.NumVertices());
  ASSERT_EQ(a.mesh.NumFaces(), b.mesh.NumFaces());
  const size_t nv = a.mesh.NumVertices(), nf = a.mesh.NumFaces();
  EXPECT_EQ(
      std::memcmp(a.mesh.vertices.data(), b.mesh.vertices.data(), nv * sizeof(Eigen::Vector3f)), 0);
  EXPECT_EQ(std::memcmp(a.mesh.uvs.data(), b.mesh.uvs.data(), nv * sizeof(Eigen::Vector2f)), 0);
  EXPECT_EQ(
      std::memcmp(a.mesh.triangles.data(), b.mesh.triangles.data(), nf * sizeof(Eigen::Vector3i)),
      0);
  EXPECT_EQ(a.mesh.material_ids, b.mesh.material_ids);
  EXPECT_EQ(a.face_labels, b.face_labels);
  ASSERT_EQ(a.materials.size(), b.materials.size());
  for (size_t m = 0; m < a.materials.size(); ++m)
    EXPECT_EQ(a.materials[m].seed, b.materials[m].seed);
  // Another seed: other statues and textures on the same buildings.
  EXPECT_FALSE(a.mesh.NumVertices() == c.mesh.NumVertices() &&
               std::memcmp(a.mesh.vertices.data(), c.mesh.vertices.data(),
                           nv * sizeof(Eigen::Vector3f)) == 0);
  EXPECT_NE(a.materials[0].seed, c.materials[0].seed);
}

TEST(Temple, MeshIsConsistentWithUvsAndNoDegenerateFaces) {
  for (const Scene* scene : {&Tiny(), &Small()}) {
    ASSERT_TRUE(scene->IsConsistent());
    EXPECT_EQ(scene->mesh.uvs.size(), scene->mesh.NumVertices());
    for (size_t f = 0; f < scene->mesh.NumFaces(); ++f) {
      ASSERT_GT(scene->mesh.FaceArea(f), 1e-9) << f;
    }
    for (size_t v = 0; v < scene->mesh.NumVertices(); ++v) {
      ASSERT_TRUE(scene->mesh.vertices[v].allFinite() && scene->mesh.uvs[v].allFinite());
    }
    EXPECT_TRUE(scene->bounds.contains(Eigen::Vector3d::Zero()));
  }
  // A test scene: thousands to tens of thousands of faces.
  EXPECT_GT(Tiny().mesh.NumFaces(), 3000u);
  EXPECT_LT(Tiny().mesh.NumFaces(), 60000u);
  EXPECT_GT(Small().mesh.NumFaces(), Tiny().mesh.NumFaces());
}

TEST(Temple, UvsAreMetresOfSurface) {
  // On every face the uv distances equal the 3-D edge lengths (an isometric, in-plane map).
  const Scene& s = Tiny();
  for (size_t f = 0; f < s.mesh.NumFaces(); f += 7) {
    const Eigen::Vector3i& t = s.mesh.triangles[f];
    for (int k = 0; k < 3; ++k) {
      const int a = t[k], b = t[(k + 1) % 3];
      const double edge = (s.mesh.vertices[a] - s.mesh.vertices[b]).norm();
      const double uv = (s.mesh.uvs[a] - s.mesh.uvs[b]).norm();
      if (MaterialIs(s, static_cast<int>(f), "statue") || s.face_labels[f] & kComplex) {
        EXPECT_LE(uv, edge * (1.0 + 1e-4) + 1e-5);  // projected: never stretched
      } else {
        ASSERT_NEAR(uv, edge, 1e-4 * (1.0 + edge)) << s.materials[s.mesh.material_ids[f]].name;
      }
    }
  }
}

TEST(Temple, LabelsFollowMaterialsAndPlaces) {
  const Scene& s = Tiny();
  int plaster = 0, brackets = 0, statues = 0;
  std::vector<bool> low_texture;
  for (const Material& m : s.materials) {
    low_texture.push_back(TextureRichness(m, kRichnessSpacing) < kLowTextureRichness);
  }
  for (size_t f = 0; f < s.mesh.NumFaces(); ++f) {
    const int face = static_cast<int>(f);
    const uint8_t l = s.face_labels[f];
    const Material& m = s.materials[s.mesh.material_ids[f]];
    ASSERT_EQ((l & kLowTexture) != 0, low_texture[s.mesh.material_ids[f]]) << m.name;
    if (m.name == "plaster") {
      ++plaster;
      EXPECT_TRUE(l & kLowTexture);
    }
    if (m.name == "bracket_paint") {
      ++brackets;
      EXPECT_TRUE(l & kComplex);
    }
    if (MaterialIs(s, face, "statue")) {
      ++statues;
      EXPECT_TRUE(l & kComplex);
      EXPECT_TRUE(l & kIndoor);
    }
    if (m.name == "floor_tiles") {
      EXPECT_TRUE(l & kIndoor);
    }
    if (m.name == "roof_tile" || m.name == "grass" || m.name == "paving" || m.name == "soil") {
      EXPECT_FALSE(l & kIndoor) << m.name;
    }
    if (m.name == "plaster" || m.name == "brick" || m.name == "floor_tiles") {
      EXPECT_FALSE(l & kComplex);
    }
  }
  EXPECT_GT(plaster, 0);
  EXPECT_GT(brackets, 500);
  EXPECT_GT(statues, 1000);
  // Plaster indoors and outdoors, statues only indoors.
  EXPECT_GT(s.LabelledArea(kLowTexture | kIndoor), 20.0);
  EXPECT_GT(s.LabelledArea(kLowTexture) - s.LabelledArea(kLowTexture | kIndoor), 20.0);
  const double indoor_share = s.LabelledArea(kIndoor) / s.LabelledArea(0);
  RecordProperty("indoor_share", std::to_string(indoor_share));
  EXPECT_GT(indoor_share, 0.08);
  EXPECT_LT(indoor_share, 0.5);
}

TEST(Temple, BracketSetsAreFarDenserThanPlainWalls) {
  for (const Scene* s : {&Tiny(), &Small()}) {
    double bracket_area = 0, plaster_area = 0;
    int bracket_faces = 0, plaster_faces = 0;
    for (size_t f = 0; f < s->mesh.NumFaces(); ++f) {
      const std::string& name = s->materials[s->mesh.material_ids[f]].name;
      if (name == "bracket_paint") {
        bracket_area += s->mesh.FaceArea(f);
        ++bracket_faces;
      } else if (name == "plaster") {
        plaster_area += s->mesh.FaceArea(f);
        ++plaster_faces;
      }
    }
    const double bracket_density = bracket_faces / bracket_area,
                 plaster_density = plaster_faces / plaster_area;
    RecordProperty("bracket_faces_per_m2", std::to_string(bracket_density));
    EXPECT_GT(bracket_density, 20.0);
    EXPECT_GT(bracket_density, 50.0 * plaster_density);
  }
}

TEST(Temple, RecordsHallsDoorsAndLight) {
  const Scene& s = Tiny();
  ASSERT_EQ(s.halls.size(), 1u);
  ASSERT_EQ(s.doors.size(), 1u);
  const Hall& hall = s.halls[0];
  const Door& door = s.doors[0];
  EXPECT_EQ(door.hall, 0);
  EXPECT_NEAR((door.outward - Eigen::Vector3d(0, -1, 0)).norm(), 0.0,
              1e-12);  // the hall faces south
  EXPECT_DOUBLE_EQ(door.width, 1.6);
  EXPECT_DOUBLE_EQ(door.height, 2.6);
  EXPECT_DOUBLE_EQ(door.bottom_center.z(), hall.floor_z);
  EXPECT_NEAR(door.bottom_center.y(), hall.walls_outer.min().y() + 0.5 * door.depth, 1e-9);
  EXPECT_TRUE(hall.walls_outer.contains(hall.interior));
  EXPECT_TRUE(hall.platform.contains(hall.walls_outer));
  EXPECT_GT(hall.roof_base_z, hall.floor_z + 3.5);
  EXPECT_GT(s.lighting.interior_level, 0.04f);
  EXPECT_LT(s.lighting.interior_level, 0.16f);
  EXPECT_GE(s.FindMaterial("lamp"), 0);
  EXPECT_TRUE(s.materials[s.FindMaterial("lamp")].emissive);

  // The small scene's side hall faces east: its door looks along +x, its gable slopes rise along x.
  ASSERT_EQ(Small().doors.size(), 2u);
  EXPECT_NEAR((Small().doors[1].outward - Eigen::Vector3d(1, 0, 0)).norm(), 0.0, 1e-12);
  EXPECT_FALSE(Small().halls[1].hip);
  EXPECT_EQ(Small().halls[1].slope_axis, 0);
}

TEST(Temple, GroundRegionsHoldStationsOnA3mGrid) {
  for (const Scene* s : {&Tiny(), &Small()}) {
    ASSERT_EQ(s->ground.size(), 1u + s->halls.size());
    EXPECT_FALSE(s->ground[0].indoor);
    const BruteForceCaster caster(*s);
    int outdoor = 0, indoor = 0;
    for (const GroundRegion& region : s->ground) {
      EXPECT_GT(region.Area(), 10.0) << region.name;
      EXPECT_EQ(region.indoor, region.hall >= 0);
      // A 3 m grid, as the capture rigs lay it; indoors a roof overhead.
      int stations = 0;
      for (double x = region.outer.min().x() + 1.5; x < region.outer.max().x(); x += 3.0) {
        for (double y = region.outer.min().y() + 1.5; y < region.outer.max().y(); y += 3.0) {
          if (!region.Contains(Eigen::Vector2d(x, y))) continue;
          ++stations;
          EXPECT_GE(s->FindGroundRegion(Eigen::Vector2d(x, y)), 0);
          const auto up =
              caster.Cast(Eigen::Vector3d(x, y, region.z + 1.5), Eigen::Vector3d::UnitZ());
          if (region.indoor) {
            ASSERT_TRUE(up.has_value());
            EXPECT_TRUE(s->face_labels[up->face] & kIndoor);
          }
        }
      }
      EXPECT_GE(stations, 1) << region.name;
      (region.indoor ? indoor : outdoor) += stations;
    }
    EXPECT_GT(outdoor, indoor);
    EXPECT_GE(indoor, 2);
  }
}

TEST(Temple, GroundRegionsAreFreeGroundWithClearance) {
  const auto path = TempleRecipePath(testing::AssetsDir());
  const double clearance = LoadTempleRecipe(path, "tiny").station_clearance;
  ASSERT_EQ(clearance, LoadTempleRecipe(path, "small").station_clearance);
  const std::vector<Eigen::Vector3d> around = {Eigen::Vector3d::UnitX(), -Eigen::Vector3d::UnitX(),
                                               Eigen::Vector3d::UnitY(), -Eigen::Vector3d::UnitY()};
  for (const auto& [s, step] : {std::pair{&Tiny(), 0.25}, std::pair{&Small(), 0.5}}) {
    for (const GroundRegion& region : s->ground) {
      // The faces low enough to stand in the way, near the region.
      const Eigen::Vector3d lo(region.outer.min().x() - 1, region.outer.min().y() - 1,
                               region.z - 0.01);
      const Eigen::Vector3d hi(region.outer.max().x() + 1, region.outer.max().y() + 1,
                               region.z + 1.2);
      const BruteForceCaster caster(*s, Eigen::AlignedBox3d(lo, hi));
      for (double x = region.outer.min().x(); x <= region.outer.max().x(); x += step) {
        for (double y = region.outer.min().y(); y <= region.outer.max().y(); y += step) {
          if (!region.Contains(Eigen::Vector2d(x, y))) continue;
          const auto down =
              caster.Cast(Eigen::Vector3d(x, y, region.z + 1.0), -Eigen::Vector3d::UnitZ());
          ASSERT_TRUE(down.has_value()) << region.name << " " << x << " " << y;
          EXPECT_NEAR(down->t, 1.0, 1e-4) << region.name << " " << x << " " << y;
          // Nothing within the clearance, and not inside a solid (a ray from inside meets a back
          // face).
          for (double h : {0.1, 1.0}) {
            for (const Eigen::Vector3d& dir : around) {
              const auto hit = caster.Cast(Eigen::Vector3d(x, y, region.z + h), dir);
              if (!hit) continue;
              ASSERT_GE(hit->t, clearance - 1e-3)
                  << region.name << " " << x << " " << y << " " << h;
              ASSERT_LT(s->mesh.FaceNormal(hit->face).dot(dir), 0.0)
                  << region.name << " " << x << " " << y;
            }
          }
        }
      }
    }
  }
}

// Rays from inside a hall leave it only through its doors.
// With `door_in_view`, some rays must get out.
void ExpectClosedExceptDoors(const Scene& s, int hall_index, const Eigen::Vector3d& origin,
                             int rays, bool door_in_view) {
  const Hall& hall = s.halls[hall_index];
  const Eigen::AlignedBox2d near_hall(hall.walls_outer.min() - Eigen::Vector2d::Constant(0.1),
                                      hall.walls_outer.max() + Eigen::Vector2d::Constant(0.1));
  const BruteForceCaster caster(
      s, Eigen::AlignedBox3d(Eigen::Vector3d(near_hall.min().x(), near_hall.min().y(), -1e9),
                             Eigen::Vector3d(near_hall.max().x(), near_hall.max().y(), 1e9)));
  int escaped = 0;
  for (const Eigen::Vector3d& dir : SphereDirections(rays)) {
    const auto hit = caster.Cast(origin, dir);
    if (hit && near_hall.contains((origin + hit->t * dir).head<2>())) continue;
    ++escaped;
    bool through_door = false;
    for (const Door& door : s.doors) {
      if (door.hall != hall_index) continue;
      const double along = dir.dot(door.outward);
      if (along <= 0.0) continue;
      const Eigen::Vector3d q =
          origin + dir * ((door.bottom_center - origin).dot(door.outward) / along);
      const Eigen::Vector3d lateral = Eigen::Vector3d::UnitZ().cross(door.outward);
      through_door = through_door ||
                     (std::abs((q - door.bottom_center).dot(lateral)) <= 0.5 * door.width + 1e-6 &&
                      q.z() >= door.bottom_center.z() - 1e-6 &&
                      q.z() <= door.bottom_center.z() + door.height + 1e-6);
    }
    EXPECT_TRUE(through_door) << hall.name << " leaks towards " << dir.transpose() << " from "
                              << origin.transpose();
  }
  if (door_in_view) {
    EXPECT_GT(escaped, 0) << hall.name;
  }
}

TEST(Temple, HallsAreClosedExceptAtTheDoors) {
  for (const Scene* s : {&Tiny(), &Small()}) {
    for (size_t h = 0; h < s->halls.size(); ++h) {
      const Hall& hall = s->halls[h];
      const Eigen::Vector2d c = hall.interior.center();
      ExpectClosedExceptDoors(*s, static_cast<int>(h),
                              Eigen::Vector3d(c.x(), c.y(), hall.floor_z + 1.5), 1500, true);
      // High in a corner, where boards, roof and walls meet.
      const Eigen::Vector2d corner = hall.interior.min() + Eigen::Vector2d(0.3, 0.3);
      ExpectClosedExceptDoors(
          *s, static_cast<int>(h),
          Eigen::Vector3d(corner.x(), corner.y(), hall.UndersideZ(corner) - 0.3), 600, false);
    }
  }
}

TEST(Temple, WallsSeparateInsideFromOutsideButTheDoorPasses) {
  const Scene& s = Tiny();
  const Hall& hall = s.halls[0];
  const Door& door = s.doors[0];
  const BruteForceCaster caster(s);
  const Eigen::Vector2d c = hall.interior.center();
  const Eigen::Vector3d origin(c.x(), c.y(), hall.floor_z + 1.3);
  // Towards the courtyard through the front wall between two columns, off the door: the wall stops
  // it.
  const Eigen::Vector3d beside =
      Eigen::Vector3d(3.0, -(c.y() - hall.interior.min().y()), 0.0).normalized();
  const auto wall = caster.Cast(origin, beside);
  ASSERT_TRUE(wall.has_value());
  const Eigen::Vector3d p = origin + wall->t * beside;
  EXPECT_TRUE(MaterialIs(s, wall->face, "plaster") || MaterialIs(s, wall->face, "brick"));
  EXPECT_NEAR(p.y(), hall.interior.min().y(), 1e-4);
  EXPECT_TRUE(s.face_labels[wall->face] & kIndoor);
  // Through the middle of the door: out past the threshold to the courtyard.
  const Eigen::Vector3d door_middle = door.bottom_center + Eigen::Vector3d(0, 0, 1.3);
  const Eigen::Vector3d through = (door_middle - origin).normalized();
  const auto out = caster.Cast(origin, through);
  const double to_door = (door_middle - origin).norm();
  EXPECT_TRUE(!out || out->t > to_door + 1.0);
  if (out) {
    EXPECT_FALSE(s.face_labels[out->face] & kIndoor);
  }
}

TEST(Temple, PaperScaleIsTheNanChanCompound) {
  const Scene s =
      GenerateTemple(LoadTempleRecipe(TempleRecipePath(testing::AssetsDir()), "paper"), 1);
  ASSERT_TRUE(s.IsConsistent());
  EXPECT_EQ(s.halls.size(), 4u);
  EXPECT_EQ(s.doors.size(), 5u);  // the gate has two
  int stations = 0, indoor = 0;
  for (const GroundRegion& region : s.ground) {
    for (double x = region.outer.min().x() + 1.5; x < region.outer.max().x(); x += 3.0) {
      for (double y = region.outer.min().y() + 1.5; y < region.outer.max().y(); y += 3.0) {
        const bool in = region.Contains(Eigen::Vector2d(x, y));
        stations += in;
        indoor += in && region.indoor;
      }
    }
  }
  RecordProperty("stations", stations);
  EXPECT_GT(stations, 40);  // tens, as in the paper (62 outdoor + 19 indoor)
  EXPECT_LT(stations, 150);
  EXPECT_GT(indoor, 8);
  EXPECT_GT(s.LabelledArea(kComplex), 200.0);
}

}  // namespace
}  // namespace scanmerge::sim
