#include "sim/temple.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <initializer_list>
#include <iterator>
#include <set>
#include <sstream>
#include <utility>

#include <nlohmann/json.hpp>

#include "geom/error.h"
#include "geom/json.h"
#include "geom/mix64.h"

namespace scanmerge::sim {
namespace {

using Box2 = Eigen::AlignedBox2d;
using Eigen::Vector2d;
using Eigen::Vector3d;
using nlohmann::json;

constexpr double kPi = 3.14159265358979323846;

// Proportions that the recipe does not vary (metres), after the Tang-dynasty halls.
constexpr double kColumnGap = 0.02;  // between a perimeter column and the wall behind it
constexpr double kArchitraveHeight = 0.32, kArchitraveOverhang = 0.04;
constexpr double kLudouHeight = 0.22;  // the bearing block at the foot of a bracket set
constexpr double kArmWidth = 0.12, kArmHeight = 0.18, kArmLength = 0.9;
constexpr double kBlockSize = 0.16, kBlockHeight = 0.10;
constexpr double kTierHeight = kArmHeight + kBlockHeight;
constexpr double kTierStep = 0.32;  // how far each tier reaches beyond the one below
constexpr double kPurlinWidth = 0.2, kPurlinHeight = 0.24;
// The bracket layer is closed by a thin plastered board on the inner side of the wall line; the
// bracket sets stand in front of it on the architrave.
constexpr double kBoardThickness = 0.12;
constexpr double kBeamWidth = 0.3, kBeamHeight = 0.42;
constexpr double kFramePost = 0.12, kFrameHead = 0.2, kFrameProud = 0.02;
constexpr double kLeafThickness = 0.06;
constexpr double kStepRun = 0.32, kStepMaxRise = 0.17, kStepMargin = 0.6;
constexpr double kAltarHeight = 0.8;
constexpr double kRafterSize = 0.1;
constexpr double kCompoundDado = 0.6, kCopingOverhang = 0.12, kCopingHeight = 0.35;
constexpr double kSteleHalfX = 0.75, kSteleHalfY = 1.15;  // turtle and head, bumps included

std::string Format(double x) {
  std::ostringstream out;
  out << x;
  return out.str();
}

Box2 Rect(double x0, double y0, double x1, double y1) {
  return Box2(Vector2d(std::min(x0, x1), std::min(y0, y1)),
              Vector2d(std::max(x0, x1), std::max(y0, y1)));
}

Box2 Grow(const Box2& box, double margin) {
  return Box2(box.min() - Vector2d::Constant(margin), box.max() + Vector2d::Constant(margin));
}

bool Overlap(const Box2& a, const Box2& b) {
  return a.min().x() < b.max().x() && b.min().x() < a.max().x() && a.min().y() < b.max().y() &&
         b.min().y() < a.max().y();
}

Eigen::Matrix3d FacingRotation(Facing facing) {
  Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
  switch (facing) {
    case Facing::kSouth:
      break;
    case Facing::kNorth:
      r.diagonal() << -1, -1, 1;
      break;
    case Facing::kEast:  // the local front (-y) turns to +x
      r << 0, -1, 0, 1, 0, 0, 0, 0, 1;
      break;
    case Facing::kWest:
      r << 0, 1, 0, -1, 0, 0, 0, 0, 1;
      break;
  }
  return r;
}

// Everything a hall's geometry derives from its recipe, in the hall's own frame (origin: platform
// centre on the ground; x across the front; the front faces -y), with the map to the world.
struct HallLayout {
  const HallRecipe* recipe = nullptr;
  double ix = 0, iy = 0;  // inner wall faces at +-ix, +-iy
  double ox = 0, oy = 0;  // outer wall faces
  double px = 0, py = 0;  // platform edges
  double z0 = 0;          // floor
  double z_wall = 0, z_arch = 0, z_brackets = 0;
  double slope = 0;
  double set_offset = 0;  // bracket sets' line, from the inner wall face
  double reach = 0;       // outer end of the bracket sets, from the outer wall face
  double z_base = 0, z_eave = 0, z_ridge = 0;
  double z_board = 0;     // top of the boards: the roof underside over their outer face
  double ex = 0, ey = 0;  // eave edges
  double hole_half = 0;   // half width of a door's hole in the wall: clear width plus frame
  int steps = 0;
  double step_rise = 0;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Vector3d translation = Vector3d::Zero();

  double X(int i) const {
    return -0.5 * recipe->bays_x * recipe->bay_width + i * recipe->bay_width;
  }
  double Y(int j) const {
    return -0.5 * recipe->bays_y * recipe->bay_depth + j * recipe->bay_depth;
  }
  bool HasDoor(int side) const { return side < 0 ? recipe->door_front : recipe->door_back; }
  // Roof underside height over a local point inside the walls.
  double UndersideZ(double x, double y) const {
    const double dy = oy - std::abs(y);
    return z_base + slope * (recipe->roof == RoofKind::kHip ? std::min(ox - std::abs(x), dy) : dy);
  }
  Box2 StepsRect(int side) const {
    const double half = 0.5 * recipe->door_width + kStepMargin, run = steps * kStepRun;
    return side < 0 ? Rect(-half, -py - run, half, -py) : Rect(-half, py, half, py + run);
  }
  Vector2d WorldXY(const Vector2d& p) const {
    return (rotation.topLeftCorner<2, 2>() * p + translation.head<2>()).eval();
  }
  Box2 World(const Box2& local) const {
    Box2 world(WorldXY(local.min()));
    world.extend(WorldXY(local.max()));
    return world;
  }
  // Platform and steps: what stands on the courtyard.
  std::vector<Box2> WorldObstacles() const {
    std::vector<Box2> boxes = {World(Rect(-px, -py, px, py))};
    for (int side : {-1, 1}) {
      if (HasDoor(side)) boxes.push_back(World(StepsRect(side)));
    }
    return boxes;
  }
  // Everything the hall covers: eaves, platform, steps.
  std::vector<Box2> WorldFootprint() const {
    std::vector<Box2> all = WorldObstacles();
    all.push_back(World(Rect(-ex, -ey, ex, ey)));
    return all;
  }
};

HallLayout MakeLayout(const HallRecipe& h) {
  HallLayout l;
  l.recipe = &h;
  l.ix = 0.5 * h.bays_x * h.bay_width + h.column_radius + kColumnGap;
  l.iy = 0.5 * h.bays_y * h.bay_depth + h.column_radius + kColumnGap;
  l.ox = l.ix + h.wall_thickness;
  l.oy = l.iy + h.wall_thickness;
  l.px = l.ox + h.platform_margin;
  l.py = l.oy + h.platform_margin;
  l.z0 = h.platform_height;
  l.z_wall = l.z0 + h.column_height;
  l.z_arch = l.z_wall + kArchitraveHeight;
  l.z_brackets = l.z_arch + kLudouHeight + h.bracket_tiers * kTierHeight;
  l.slope = std::tan(h.roof_pitch);
  l.set_offset = std::max(0.5 * h.wall_thickness, kBoardThickness + 0.2);
  l.reach = l.set_offset + h.bracket_tiers * kTierStep - h.wall_thickness;
  // The soffit clears the eave purlin on the outermost blocks by 5 mm.
  l.z_base = l.z_brackets + kPurlinHeight + l.slope * l.reach + 0.005;
  l.z_eave = l.z_base - l.slope * h.eave_overhang;
  l.ex = l.ox + h.eave_overhang;
  l.ey = l.oy + h.eave_overhang;
  l.z_ridge = l.z_eave + l.slope * l.ey;
  l.z_board = l.z_base + l.slope * (h.wall_thickness - kBoardThickness);
  l.hole_half = 0.5 * h.door_width + kFramePost;
  l.steps = std::max(2, static_cast<int>(std::ceil(h.platform_height / kStepMaxRise)));
  l.step_rise = h.platform_height / l.steps;
  l.rotation = FacingRotation(h.facing);
  l.translation = Vector3d(h.center.x(), h.center.y(), 0.0);
  return l;
}

// The compound's fixed rectangles, in the world.
Box2 CompoundInner(const CompoundRecipe& c) {
  const Vector2d half = 0.5 * c.size - Vector2d::Constant(0.5 * c.wall_thickness);
  return Box2(-half, half);
}

Box2 Paving(const CompoundRecipe& c) {
  return Box2(c.paving_center - 0.5 * c.paving_size, c.paving_center + 0.5 * c.paving_size);
}

// A hall standing in the front wall of the compound: its gateway.
bool IsGate(const HallLayout& layout, const CompoundRecipe& c) {
  const Box2 platform = layout.World(Rect(-layout.px, -layout.py, layout.px, layout.py));
  return platform.min().y() < -0.5 * c.size.y() && platform.max().y() > -0.5 * c.size.y();
}

// Recipe file.

class RecipeReader {
 public:
  explicit RecipeReader(std::string file) : file_(std::move(file)) {}

  [[noreturn]] void Fail(const std::string& where, const std::string& what) const {
    throw Error(file_, where, what);
  }

  const json& Member(const json& object, const std::string& where, const char* key) const {
    const auto it = object.find(key);
    if (it == object.end()) Fail(where, std::string("missing \"") + key + "\"");
    return *it;
  }
  const json& Object(const json& object, const std::string& where, const char* key) const {
    const json& value = Member(object, where, key);
    if (!value.is_object()) Fail(where + "/" + key, "expected an object");
    return value;
  }
  // Every key of `object` must be one of `keys`: a misspelt key is an error, not a silent default.
  void OnlyKeys(const json& object, const std::string& where,
                std::initializer_list<const char*> keys) const {
    for (const auto& [key, value] : object.items()) {
      if (std::none_of(keys.begin(), keys.end(), [&](const char* k) { return key == k; })) {
        Fail(where + "/" + key, "unknown key \"" + key + "\"");
      }
    }
  }
  double Number(const json& object, const std::string& where, const char* key, double min,
                double max) const {
    const json& value = Member(object, where, key);
    const std::string at = where + "/" + key;
    if (!value.is_number()) Fail(at, "expected a number");
    const double x = value.get<double>();
    if (!(x >= min && x <= max)) {
      Fail(at, "expected a number in [" + Format(min) + ", " + Format(max) + "], got " + Format(x));
    }
    return x;
  }
  int Integer(const json& object, const std::string& where, const char* key, int min,
              int max) const {
    const json& value = Member(object, where, key);
    const std::string at = where + "/" + key;
    if (!value.is_number_integer()) Fail(at, "expected an integer");
    const int64_t x = value.get<int64_t>();
    if (x < min || x > max) {
      Fail(at, "expected an integer in [" + std::to_string(min) + ", " + std::to_string(max) +
                   "], got " + std::to_string(x));
    }
    return static_cast<int>(x);
  }
  bool Boolean(const json& object, const std::string& where, const char* key) const {
    const json& value = Member(object, where, key);
    if (!value.is_boolean()) Fail(where + "/" + key, "expected true or false");
    return value.get<bool>();
  }
  // One of `choices`; returns its index.
  int Choice(const json& object, const std::string& where, const char* key,
             std::initializer_list<const char*> choices) const {
    const json& value = Member(object, where, key);
    std::string list;
    for (const char* c : choices) list += std::string(list.empty() ? "" : ", ") + c;
    if (value.is_string()) {
      const std::string text = value.get<std::string>();
      int index = 0;
      for (const char* c : choices) {
        if (text == c) return index;
        ++index;
      }
    }
    Fail(where + "/" + key, "expected one of: " + list);
  }
  std::string Text(const json& object, const std::string& where, const char* key) const {
    const json& value = Member(object, where, key);
    if (!value.is_string() || value.get<std::string>().empty()) {
      Fail(where + "/" + key, "expected a non-empty string");
    }
    return value.get<std::string>();
  }
  // An array of two numbers, each in [min, max].
  Vector2d Pair(const json& object, const std::string& where, const char* key, double min,
                double max) const {
    const json& value = Member(object, where, key);
    const std::string at = where + "/" + key;
    if (!value.is_array() || value.size() != 2) Fail(at, "expected an array of two numbers");
    Vector2d out;
    for (int i = 0; i < 2; ++i) {
      const json& element = value[i];
      const std::string element_at = at + "/" + std::to_string(i);
      if (!element.is_number()) Fail(element_at, "expected a number");
      out[i] = element.get<double>();
      if (!(out[i] >= min && out[i] <= max)) {
        Fail(element_at, "expected a number in [" + Format(min) + ", " + Format(max) + "], got " +
                             Format(out[i]));
      }
    }
    return out;
  }
  std::array<int, 2> IntegerPair(const json& object, const std::string& where, const char* key,
                                 int min, int max) const {
    const json& value = Member(object, where, key);
    const std::string at = where + "/" + key;
    if (!value.is_array() || value.size() != 2) Fail(at, "expected an array of two integers");
    std::array<int, 2> out{};
    for (int i = 0; i < 2; ++i) {
      const std::string element_at = at + "/" + std::to_string(i);
      if (!value[i].is_number_integer()) Fail(element_at, "expected an integer");
      const int64_t x = value[i].get<int64_t>();
      if (x < min || x > max) {
        Fail(element_at, "expected an integer in [" + std::to_string(min) + ", " +
                             std::to_string(max) + "], got " + std::to_string(x));
      }
      out[i] = static_cast<int>(x);
    }
    return out;
  }

 private:
  std::string file_;
};

HallRecipe ReadHall(const RecipeReader& reader, const json& object, const std::string& where) {
  reader.OnlyKeys(object, where,
                  {"name",          "center",           "facing",           "bays",
                   "bay_size",      "platform_height",  "platform_margin",  "column_height",
                   "column_radius", "column_sides",     "interior_columns", "wall_thickness",
                   "dado_height",   "door_width",       "door_height",      "doors",
                   "roof",          "roof_pitch_deg",   "roof_thickness",   "eave_overhang",
                   "bracket_tiers", "brackets_per_bay", "rafter_spacing",   "statues",
                   "statue_height", "statue_detail"});
  HallRecipe h;
  h.name = reader.Text(object, where, "name");
  h.center = reader.Pair(object, where, "center", -1e4, 1e4);
  h.facing = static_cast<Facing>(
      reader.Choice(object, where, "facing", {"south", "north", "east", "west"}));
  const std::array<int, 2> bays = reader.IntegerPair(object, where, "bays", 1, 15);
  h.bays_x = bays[0];
  h.bays_y = bays[1];
  const Vector2d bay = reader.Pair(object, where, "bay_size", 1.5, 10.0);
  h.bay_width = bay.x();
  h.bay_depth = bay.y();
  h.platform_height = reader.Number(object, where, "platform_height", 0.1, 3.0);
  h.platform_margin = reader.Number(object, where, "platform_margin", 0.3, 6.0);
  h.column_height = reader.Number(object, where, "column_height", 2.0, 12.0);
  h.column_radius = reader.Number(object, where, "column_radius", 0.08, 0.6);
  h.column_sides = reader.Integer(object, where, "column_sides", 4, 64);
  h.interior_columns = reader.Boolean(object, where, "interior_columns");
  h.wall_thickness = reader.Number(object, where, "wall_thickness", 0.35, 2.0);
  h.dado_height = reader.Number(object, where, "dado_height", 0.0, 3.0);
  h.door_width = reader.Number(object, where, "door_width", 0.6, 6.0);
  h.door_height = reader.Number(object, where, "door_height", 1.8, 8.0);
  const json& doors = reader.Member(object, where, "doors");
  if (!doors.is_array())
    reader.Fail(where + "/doors", "expected an array of \"front\" and \"back\"");
  h.door_front = h.door_back = false;
  for (size_t i = 0; i < doors.size(); ++i) {
    const std::string at = where + "/doors/" + std::to_string(i);
    const std::string side = doors[i].is_string() ? doors[i].get<std::string>() : "";
    bool& flag = side == "front" ? h.door_front : h.door_back;
    if ((side != "front" && side != "back") || flag)
      reader.Fail(at, "expected \"front\" or \"back\", once each");
    flag = true;
  }
  h.roof = static_cast<RoofKind>(reader.Choice(object, where, "roof", {"hip", "gable"}));
  h.roof_pitch = reader.Number(object, where, "roof_pitch_deg", 10.0, 50.0) * kPi / 180.0;
  h.roof_thickness = reader.Number(object, where, "roof_thickness", 0.1, 1.0);
  h.eave_overhang = reader.Number(object, where, "eave_overhang", 0.5, 5.0);
  h.bracket_tiers = reader.Integer(object, where, "bracket_tiers", 1, 5);
  h.brackets_per_bay = reader.Integer(object, where, "brackets_per_bay", 0, 4);
  h.rafter_spacing = reader.Number(object, where, "rafter_spacing", 0.2, 2.0);
  h.statues = reader.Integer(object, where, "statues", 0, 30);
  h.statue_height = reader.Number(object, where, "statue_height", 0.5, 5.0);
  h.statue_detail = reader.Integer(object, where, "statue_detail", 1, 5);
  return h;
}

// Generation.

// SplitMix64: small, fast and the same on every platform (std distributions are not).
class Rng {
 public:
  explicit Rng(uint64_t seed) : state_(seed) {}
  uint64_t Next() { return geom::Mix64(state_ += 0x9e3779b97f4a7c15ull); }
  uint32_t Next32() { return static_cast<uint32_t>(Next() >> 32); }
  double Uniform(double a, double b) {
    return a + (b - a) * static_cast<double>(Next() >> 11) * 0x1.0p-53;
  }

 private:
  uint64_t state_;
};

struct Materials {
  int plaster, brick, platform_stone, paving, floor_tiles, column_wood, roof_wood, beam_paint,
      bracket_paint, door_paint, roof_tile, statue_paint, statue_gold, soil, grass, stele_stone,
      lamp;
};

class TempleGenerator {
 public:
  TempleGenerator(const TempleRecipe& recipe, uint64_t seed)
      : recipe_(recipe), rng_(seed), builder_(&scene_) {}

  Scene Run() {
    AddMaterials();
    for (const HallRecipe& hall : recipe_.halls) layouts_.push_back(MakeLayout(hall));
    for (size_t i = 0; i < layouts_.size(); ++i) AddHall(static_cast<int>(i));
    for (const HallLayout& layout : layouts_) {
      for (const Box2& box : layout.WorldObstacles()) courtyard_obstacles_.push_back(box);
    }
    const std::vector<Box2> platforms = courtyard_obstacles_;
    AddSteles();
    AddCompound(platforms);
    scene_.lighting = recipe_.lighting;
    builder_.Finish();
    return std::move(scene_);
  }

 private:
  // -- helpers
  void AddAligned(const Vector3d& min, const Vector3d& max, int material, uint8_t labels,
                  uint8_t faces = kAllFaces) {
    builder_.AddBox(Box::Aligned(min.cwiseMin(max), min.cwiseMax(max)), material, labels, faces);
  }
  // A polygon turned to face `toward`.
  void AddFacing(std::vector<Vector3d> corners, const Vector3d& toward, const Vector3d& u_axis,
                 int material, uint8_t labels) {
    Vector3d normal = Vector3d::Zero();
    for (size_t i = 0; i < corners.size(); ++i)
      normal += corners[i].cross(corners[(i + 1) % corners.size()]);
    if (normal.dot(toward) < 0.0) std::reverse(corners.begin(), corners.end());
    builder_.AddPolygon(corners, u_axis, material, labels);
  }
  // A horizontal rectangle facing up.
  void AddFloor(const Box2& r, double z, int material) {
    builder_.AddPolygon(
        {Vector3d(r.min().x(), r.min().y(), z), Vector3d(r.max().x(), r.min().y(), z),
         Vector3d(r.max().x(), r.max().y(), z), Vector3d(r.min().x(), r.max().y(), z)},
        Vector3d::UnitX(), material, 0);
  }
  // A box centred on (c.x, c.y) with half extents `along` on axis `o` (a unit x or y vector) and
  // `across` on the other.
  void AddOriented(const Vector2d& c, const Vector2d& o, double along, double across, double z0,
                   double z1, int material, uint8_t labels) {
    const bool x_axis = std::abs(o.x()) > 0.5;
    const Vector2d half = x_axis ? Vector2d(along, across) : Vector2d(across, along);
    AddAligned(Vector3d(c.x() - half.x(), c.y() - half.y(), z0),
               Vector3d(c.x() + half.x(), c.y() + half.y(), z1), material, labels);
  }
  void AddColumn(double x, double y, double z0, double z1) {
    const HallRecipe& h = *layout_->recipe;
    std::vector<Vector3d> base;
    for (int k = 0; k < h.column_sides; ++k) {
      const double a = 2.0 * kPi * (k + 0.5) / h.column_sides;
      base.emplace_back(x + h.column_radius * std::cos(a), y + h.column_radius * std::sin(a), z0);
    }
    builder_.AddPrism(base, Vector3d(0, 0, z1 - z0), materials_.column_wood, 0, /*caps=*/false);
  }

  void AddMaterials() {
    auto add = [&](const char* name, MaterialKind kind, Rgb base, Rgb accent, Rgb detail,
                   float feature, float aspect, float contrast, float noise) {
      Material m;
      m.name = name;
      m.kind = kind;
      m.base = base;
      m.accent = accent;
      m.detail = detail;
      m.feature_size = feature;
      m.aspect = aspect;
      m.contrast = contrast;
      m.noise = noise;
      m.seed = rng_.Next32();
      return builder_.AddMaterial(m);
    };
    using K = MaterialKind;
    Materials& m = materials_;
    m.plaster = add("plaster", K::kPlaster, {0.62f, 0.38f, 0.28f}, {0.56f, 0.34f, 0.26f}, {0, 0, 0},
                    2.5f, 1.0f, 0.3f, 0.004f);
    m.brick = add("brick", K::kBrick, {0.30f, 0.29f, 0.28f}, {0.55f, 0.54f, 0.50f},
                  {0.16f, 0.15f, 0.15f}, 0.24f, 0.25f, 0.12f, 0.12f);
    m.platform_stone = add("platform_stone", K::kStone, {0.42f, 0.40f, 0.36f},
                           {0.20f, 0.19f, 0.18f}, {0.60f, 0.58f, 0.54f}, 1.1f, 0.35f, 0.15f, 0.15f);
    m.paving = add("paving", K::kStone, {0.38f, 0.37f, 0.35f}, {0.18f, 0.17f, 0.16f},
                   {0.55f, 0.54f, 0.52f}, 0.7f, 0.7f, 0.18f, 0.15f);
    m.floor_tiles = add("floor_tiles", K::kStone, {0.22f, 0.22f, 0.22f}, {0.10f, 0.10f, 0.10f},
                        {0.32f, 0.32f, 0.31f}, 0.4f, 1.0f, 0.12f, 0.10f);
    m.column_wood = add("column_wood", K::kWood, {0.36f, 0.17f, 0.09f}, {0.22f, 0.09f, 0.05f},
                        {0, 0, 0}, 0.015f, 1.0f, 0.6f, 0.10f);
    m.roof_wood = add("roof_wood", K::kWood, {0.30f, 0.20f, 0.12f}, {0.18f, 0.11f, 0.06f},
                      {0, 0, 0}, 0.012f, 1.0f, 0.5f, 0.12f);
    m.beam_paint = add("beam_paint", K::kPaint, {0.05f, 0.25f, 0.35f}, {0.08f, 0.35f, 0.12f},
                       {0.60f, 0.45f, 0.10f}, 0.35f, 1.0f, 0.8f, 0.10f);
    m.bracket_paint = add("bracket_paint", K::kPaint, {0.08f, 0.28f, 0.22f}, {0.05f, 0.12f, 0.35f},
                          {0.55f, 0.10f, 0.06f}, 0.12f, 1.0f, 0.7f, 0.10f);
    m.door_paint = add("door_paint", K::kPaint, {0.45f, 0.05f, 0.03f}, {0.38f, 0.06f, 0.04f},
                       {0.70f, 0.50f, 0.10f}, 0.2f, 1.0f, 0.9f, 0.08f);
    m.roof_tile = add("roof_tile", K::kRoofTile, {0.20f, 0.20f, 0.21f}, {0.08f, 0.08f, 0.09f},
                      {0.15f, 0.20f, 0.08f}, 0.25f, 1.2f, 0.08f, 0.10f);
    m.statue_paint = add("statue_paint", K::kPaint, {0.60f, 0.35f, 0.10f}, {0.50f, 0.10f, 0.06f},
                         {0.10f, 0.30f, 0.35f}, 0.08f, 1.0f, 0.8f, 0.15f);
    m.statue_gold = add("statue_gold", K::kPaint, {0.70f, 0.50f, 0.15f}, {0.55f, 0.38f, 0.10f},
                        {0.35f, 0.20f, 0.05f}, 0.05f, 1.0f, 0.6f, 0.20f);
    m.soil = add("soil", K::kGround, {0.30f, 0.24f, 0.16f}, {0.22f, 0.19f, 0.14f},
                 {0.50f, 0.48f, 0.44f}, 0.8f, 1.0f, 0.7f, 0.20f);
    m.grass = add("grass", K::kGround, {0.12f, 0.20f, 0.06f}, {0.20f, 0.22f, 0.10f},
                  {0.30f, 0.28f, 0.20f}, 1.2f, 1.0f, 0.8f, 0.30f);
    m.stele_stone = add("stele_stone", K::kStone, {0.25f, 0.25f, 0.26f}, {0.15f, 0.15f, 0.16f},
                        {0.40f, 0.40f, 0.41f}, 1.5f, 1.0f, 0.10f, 0.25f);
    m.lamp = add("lamp", K::kUniform, {1.0f, 0.75f, 0.35f}, {1.0f, 0.75f, 0.35f},
                 {1.0f, 0.75f, 0.35f}, 1.0f, 1.0f, 0.0f, 0.0f);
    scene_.materials[m.lamp].emissive = true;
  }

  // -- a hall
  void AddHall(int index) {
    layout_ = &layouts_[index];
    const HallLayout& l = *layout_;
    const HallRecipe& h = *l.recipe;
    builder_.SetTransform(l.rotation, l.translation);
    hall_holes_.clear();
    AddPlatform();
    AddColumnsAndWalls();
    AddBracketLayer();
    AddRoof();
    AddFraming();
    Rng statue_rng(rng_.Next());
    AddAltar(&statue_rng);
    builder_.ResetTransform();

    Hall hall;
    hall.name = h.name;
    hall.platform = l.World(Rect(-l.px, -l.py, l.px, l.py));
    hall.walls_outer = l.World(Rect(-l.ox, -l.oy, l.ox, l.oy));
    hall.interior = l.World(Rect(-l.ix, -l.iy, l.ix, l.iy));
    hall.floor_z = l.z0;
    hall.roof_base_z = l.z_base;
    hall.roof_slope = l.slope;
    hall.hip = h.roof == RoofKind::kHip;
    hall.slope_axis = std::abs(l.rotation(0, 1)) > 0.5 ? 0 : 1;  // where local y went
    scene_.halls.push_back(hall);

    for (int side : {-1, 1}) {
      if (!l.HasDoor(side)) continue;
      Door door;
      door.hall = index;
      door.bottom_center =
          l.rotation * Vector3d(0, side * (l.iy + 0.5 * h.wall_thickness), l.z0) + l.translation;
      door.outward = l.rotation * Vector3d(0, side, 0);
      door.width = h.door_width;
      door.height = h.door_height;
      door.depth = h.wall_thickness;
      scene_.doors.push_back(door);
    }

    GroundRegion region;
    region.name = h.name;
    region.indoor = true;
    region.hall = index;
    region.z = l.z0;
    region.outer = Grow(hall.interior, -recipe_.station_clearance);
    for (const Box2& hole : hall_holes_)
      region.holes.push_back(Grow(l.World(hole), recipe_.station_clearance));
    scene_.ground.push_back(region);
  }

  void AddPlatform() {
    const HallLayout& l = *layout_;
    AddAligned(Vector3d(-l.px, -l.py, 0), Vector3d(l.px, l.py, l.z0), materials_.platform_stone, 0,
               kMinX | kMaxX | kMinY | kMaxY);
    // The top, cut along the walls: the floor inside, the terrace outside, nothing under the walls
    // but the thresholds of the doors.
    std::vector<double> xs = {-l.px, -l.ox, -l.ix, l.ix, l.ox, l.px, -l.hole_half, l.hole_half};
    std::vector<double> ys = {-l.py, -l.oy, -l.iy, l.iy, l.oy, l.py};
    std::sort(xs.begin(), xs.end());
    for (size_t i = 0; i + 1 < xs.size(); ++i) {
      for (size_t j = 0; j + 1 < ys.size(); ++j) {
        const Box2 cell = Rect(xs[i], ys[j], xs[i + 1], ys[j + 1]);
        const Vector2d c = cell.center();
        const bool inside = std::abs(c.x()) < l.ix && std::abs(c.y()) < l.iy;
        const bool under_wall = !inside && std::abs(c.x()) < l.ox && std::abs(c.y()) < l.oy;
        const bool threshold = under_wall && std::abs(c.x()) < l.hole_half &&
                               std::abs(c.y()) > l.iy && l.HasDoor(c.y() < 0 ? -1 : 1);
        if (under_wall && !threshold) continue;
        AddFloor(cell, l.z0, inside ? materials_.floor_tiles : materials_.paving);
      }
    }
    for (int side : {-1, 1}) {
      if (!l.HasDoor(side)) continue;
      const Box2 r = l.StepsRect(side);
      for (int k = 0; k < l.steps; ++k) {
        // Step k counts from the outermost, lowest one; each stands on the ground.
        const double y_far = side < 0 ? r.min().y() + k * kStepRun : r.max().y() - k * kStepRun;
        const double y_near = y_far - side * kStepRun;
        AddAligned(Vector3d(r.min().x(), y_far, 0),
                   Vector3d(r.max().x(), y_near, (k + 1) * l.step_rise), materials_.platform_stone,
                   0, kAllFaces ^ (kMinZ | (side < 0 ? kMaxY : kMinY)));
      }
    }
  }

  void AddColumnsAndWalls() {
    const HallLayout& l = *layout_;
    const HallRecipe& h = *l.recipe;
    const double r = h.column_radius;
    const double column_top_inner = l.z_brackets - kBeamHeight;
    for (int i = 0; i <= h.bays_x; ++i) {
      for (int j = 0; j <= h.bays_y; ++j) {
        const bool perimeter = i == 0 || j == 0 || i == h.bays_x || j == h.bays_y;
        if (!perimeter && !h.interior_columns) continue;
        AddColumn(l.X(i), l.Y(j), l.z0, perimeter ? l.z_wall : column_top_inner);
        hall_holes_.push_back(Rect(l.X(i) - r, l.Y(j) - r, l.X(i) + r, l.Y(j) + r));
      }
    }
    const double z_dado = l.z0 + h.dado_height;
    auto wall = [&](double x0, double x1, double y0, double y1, double z_bottom, double z_top,
                    uint8_t omit) {
      if (z_top <= z_bottom + 1e-6) return;
      const bool dado = z_bottom < z_dado - 1e-6;
      const double split = std::min(z_dado, z_top);
      if (dado) {
        AddAligned(Vector3d(x0, y0, z_bottom), Vector3d(x1, y1, split), materials_.brick, 0,
                   kAllFaces ^ (omit | kMinZ | (split < z_top ? kMaxZ : 0)));
      }
      if (split < z_top || !dado) {
        const double zb = dado ? split : z_bottom;
        AddAligned(Vector3d(x0, y0, zb), Vector3d(x1, y1, z_top), materials_.plaster, 0,
                   kAllFaces ^ (omit | kMinZ | kMaxZ));
      }
    };
    // Front and back walls run the full width; the side walls fit between them.
    for (int side : {-1, 1}) {
      const double y0 = side * l.iy, y1 = side * l.oy;
      if (!l.HasDoor(side)) {
        wall(-l.ox, l.ox, y0, y1, l.z0, l.z_wall, 0);
        continue;
      }
      const double hh = l.hole_half, head_top = l.z0 + h.door_height + kFrameHead;
      wall(-l.ox, -hh, y0, y1, l.z0, l.z_wall, kMaxX);
      wall(hh, l.ox, y0, y1, l.z0, l.z_wall, kMinX);
      AddAligned(Vector3d(-hh, y0, head_top), Vector3d(hh, y1, l.z_wall), materials_.plaster, 0,
                 kAllFaces ^ (kMinX | kMaxX | kMinZ | kMaxZ));
      // Frame: posts through the wall, slightly proud, and a head beam between them.
      const double f0 = y0 - side * kFrameProud, f1 = y1 + side * kFrameProud;
      for (double s : {-1.0, 1.0}) {
        AddAligned(Vector3d(s * 0.5 * h.door_width, f0, l.z0), Vector3d(s * hh, f1, head_top),
                   materials_.column_wood, 0, kAllFaces ^ kMinZ);
        hall_holes_.push_back(Rect(s * 0.5 * h.door_width, f0, s * hh, y0));  // proud of the wall
        // The leaf, swung fully open into the hall, beside the opening.
        const double leaf_y0 = y0 - side * (kFrameProud + 0.01);
        const double leaf_y1 = leaf_y0 - side * 0.5 * h.door_width;
        AddAligned(Vector3d(s * (hh - kLeafThickness), leaf_y0, l.z0 + 0.01),
                   Vector3d(s * hh, leaf_y1, l.z0 + h.door_height), materials_.door_paint, 0);
        hall_holes_.push_back(Rect(s * (hh - kLeafThickness), leaf_y0, s * hh, leaf_y1));
      }
      AddAligned(Vector3d(-0.5 * h.door_width, f0, l.z0 + h.door_height),
                 Vector3d(0.5 * h.door_width, f1, head_top), materials_.column_wood, 0,
                 kAllFaces ^ (kMinX | kMaxX));
    }
    for (int side : {-1, 1}) {
      wall(side * l.ix, side * l.ox, -l.iy, l.iy, l.z0, l.z_wall, kMinY | kMaxY);
    }
  }

  // Architrave ring, the plastered boards that close the bracket layer, the bracket sets and the
  // eave purlins on them.
  void AddBracketLayer() {
    const HallLayout& l = *layout_;
    const HallRecipe& h = *l.recipe;
    const bool hip = h.roof == RoofKind::kHip;
    const double ao = kArchitraveOverhang;
    for (int side : {-1, 1}) {
      AddAligned(Vector3d(-(l.ox + ao), side * (l.iy - ao), l.z_wall),
                 Vector3d(l.ox + ao, side * (l.oy + ao), l.z_arch), materials_.beam_paint, 0);
      AddAligned(Vector3d(side * (l.ix - ao), -(l.iy - ao), l.z_wall),
                 Vector3d(side * (l.ox + ao), l.iy - ao, l.z_arch), materials_.beam_paint, 0,
                 kAllFaces ^ (kMinY | kMaxY));
      // Boards up to the roof underside over their outer face, so that the interior is closed: the
      // wedge between a board's top and the rising underside ends where the two meet.
      const double tb = kBoardThickness;
      AddAligned(Vector3d(-(l.ix + tb), side * l.iy, l.z_arch),
                 Vector3d(l.ix + tb, side * (l.iy + tb), l.z_board), materials_.plaster, 0,
                 kAllFaces ^ kMinZ);
      if (hip) {
        AddAligned(Vector3d(side * l.ix, -l.iy, l.z_arch),
                   Vector3d(side * (l.ix + tb), l.iy, l.z_board), materials_.plaster, 0,
                   kAllFaces ^ (kMinZ | kMinY | kMaxY));
      } else {
        // Gable: the end board rises under the two slopes to the ridge.
        const double e = l.iy + tb;
        builder_.AddPrism({Vector3d(side * l.ix, -e, l.z_arch), Vector3d(side * l.ix, e, l.z_arch),
                           Vector3d(side * l.ix, e, l.z_board),
                           Vector3d(side * l.ix, 0, l.z_base + l.slope * l.oy),
                           Vector3d(side * l.ix, -e, l.z_board)},
                          Vector3d(side * tb, 0, 0), materials_.plaster, 0, /*caps=*/true);
      }
    }

    // Bracket sets on a line just outside the boards, over the columns and between them; the corner
    // sets reach out both ways.
    const double cx = l.ix + l.set_offset, cy = l.iy + l.set_offset;
    const int per_bay = h.brackets_per_bay + 1;
    for (int side : {-1, 1}) {
      const Vector2d out(0, side);
      for (int i = 0; i < h.bays_x; ++i) {
        for (int k = 0; k < per_bay; ++k) {
          if (i == 0 && k == 0) continue;  // the corner
          const double x = l.X(i) + k * h.bay_width / per_bay;
          AddBracketSet(Vector2d(x, side * cy), {out}, /*inward=*/k != 0);
        }
      }
      if (!hip) continue;
      const Vector2d side_out(side, 0);
      for (int j = 0; j < h.bays_y; ++j) {
        for (int k = 0; k < per_bay; ++k) {
          if (j == 0 && k == 0) continue;
          const double y = l.Y(j) + k * h.bay_depth / per_bay;
          AddBracketSet(Vector2d(side * cx, y), {side_out}, k != 0);
        }
      }
    }
    for (int sx : {-1, 1}) {
      for (int sy : {-1, 1}) {
        std::vector<Vector2d> outs = {Vector2d(0, sy)};
        if (hip) outs.emplace_back(sx, 0);
        AddBracketSet(Vector2d(sx * cx, sy * cy), outs, false);
      }
    }

    // Eave purlins on the outermost blocks, just under the soffit.
    const double o_out = l.reach, o_in = l.reach - kPurlinWidth;
    const double z0 = l.z_brackets, z1 = l.z_brackets + kPurlinHeight;
    const double x_end = hip ? l.ox + o_out : l.ox + 0.3;
    for (int side : {-1, 1}) {
      AddAligned(Vector3d(-x_end, side * (l.oy + o_in), z0),
                 Vector3d(x_end, side * (l.oy + o_out), z1), materials_.beam_paint, 0);
      if (hip) {
        AddAligned(Vector3d(side * (l.ox + o_in), -(l.oy + o_in), z0),
                   Vector3d(side * (l.ox + o_out), l.oy + o_in, z1), materials_.beam_paint, 0,
                   kAllFaces ^ (kMinY | kMaxY));
      }
    }
  }

  // A dougong-like stack: bearing block, then per tier a crosswise arm with three small blocks, a
  // projecting arm reaching one step further out and a block at its end.
  void AddBracketSet(const Vector2d& p, const std::vector<Vector2d>& outs, bool inward) {
    const HallLayout& l = *layout_;
    const HallRecipe& h = *l.recipe;
    const int mat = materials_.bracket_paint;
    const uint8_t lab = kComplex;
    AddAligned(Vector3d(p.x() - 0.13, p.y() - 0.13, l.z_arch),
               Vector3d(p.x() + 0.13, p.y() + 0.13, l.z_arch + 0.08), mat, lab, kAllFaces ^ kMinZ);
    AddAligned(Vector3d(p.x() - 0.19, p.y() - 0.19, l.z_arch + 0.08),
               Vector3d(p.x() + 0.19, p.y() + 0.19, l.z_arch + kLudouHeight), mat, lab);
    for (const Vector2d& o : outs) {
      const Vector2d w(-o.y(), o.x());
      for (int k = 1; k <= h.bracket_tiers; ++k) {
        const double z = l.z_arch + kLudouHeight + (k - 1) * kTierHeight;
        const double za = z + kArmHeight, zb = z + kTierHeight;
        const Vector2d cross_center = p + o * ((k - 1) * kTierStep);
        AddOriented(cross_center, w, 0.5 * kArmLength, 0.5 * kArmWidth, z, za, mat, lab);
        for (double t : {-0.38, 0.0, 0.38}) {
          AddOriented(cross_center + w * t, w, 0.5 * kBlockSize, 0.5 * kBlockSize, za, zb, mat,
                      lab);
        }
        // The projecting arm starts at the board, or pierces it and reaches one step into the hall.
        const double start =
            (inward && k == 1) ? -(l.set_offset + kTierStep) : -(l.set_offset - kBoardThickness);
        const double end = k * kTierStep;
        AddOriented(p + o * (0.5 * (start + end)), o, 0.5 * (end - start), 0.5 * kArmWidth, z, za,
                    mat, lab);
        AddOriented(p + o * (end - 0.5 * kBlockSize + 0.02), o, 0.5 * kBlockSize, 0.5 * kBlockSize,
                    za, zb, mat, lab);
        if (inward && k == 1) {
          AddOriented(p + o * (start + 0.5 * kBlockSize - 0.02), o, 0.5 * kBlockSize,
                      0.5 * kBlockSize, za, zb, mat, lab);
        }
      }
    }
  }

  void AddRoof() {
    const HallLayout& l = *layout_;
    const HallRecipe& h = *l.recipe;
    const bool hip = h.roof == RoofKind::kHip;
    const double tr = h.roof_thickness, s = l.slope;
    const Vector3d up = Vector3d::UnitZ(), down = -Vector3d::UnitZ();
    const int tile = materials_.roof_tile, wood = materials_.roof_wood;
    // Sides: outward direction o and the half lengths along it / across it of the eave, wall and
    // ridge.
    struct Side {
      Vector3d o, w;
      double eave_o, eave_w, wall_o, wall_w;
    };
    std::vector<Side> sides = {{Vector3d(0, -1, 0), Vector3d(1, 0, 0), l.ey, l.ex, l.oy, l.ox},
                               {Vector3d(0, 1, 0), Vector3d(-1, 0, 0), l.ey, l.ex, l.oy, l.ox}};
    if (hip) {
      sides.push_back({Vector3d(1, 0, 0), Vector3d(0, 1, 0), l.ex, l.ey, l.ox, l.oy});
      sides.push_back({Vector3d(-1, 0, 0), Vector3d(0, -1, 0), l.ex, l.ey, l.ox, l.oy});
    }
    const double rx = hip ? l.ex - l.ey : l.ex;  // ridge half length
    for (const Side& sd : sides) {
      auto at = [&](double a_o, double a_w, double z) {
        return Vector3d(sd.o * a_o + sd.w * a_w + up * z);
      };
      const bool long_side = std::abs(sd.o.y()) > 0.5;
      // Ridge points of this slope: a line for the long sides, the ridge end for a hip's short
      // side.
      std::vector<std::pair<double, double>> ridge =
          long_side ? std::vector<std::pair<double, double>>{{0.0, rx}, {0.0, -rx}}
                    : std::vector<std::pair<double, double>>{{rx, 0.0}};
      if (hip) {
        AddFacing({at(sd.eave_o, -sd.eave_w, l.z_eave), at(sd.eave_o, sd.eave_w, l.z_eave),
                   at(sd.wall_o, sd.wall_w, l.z_base), at(sd.wall_o, -sd.wall_w, l.z_base)},
                  down, sd.w, wood, 0);
        std::vector<Vector3d> inner = {at(sd.wall_o, -sd.wall_w, l.z_base),
                                       at(sd.wall_o, sd.wall_w, l.z_base)};
        for (const auto& [a_o, a_w] : ridge) inner.push_back(at(a_o, a_w, l.z_ridge));
        AddFacing(inner, down, sd.w, wood, 0);
      } else {
        // Gable slope: cut at the wall lines so that the part over the hall is its own faces.
        const double cuts_w[] = {-l.ex, -l.ox, l.ox, l.ex};
        const double cuts_o[] = {0.0, l.oy, l.ey};
        for (int i = 0; i < 3; ++i) {
          for (int j = 0; j < 2; ++j) {
            const double z0 = l.z_eave + s * (l.ey - cuts_o[j]),
                         z1 = l.z_eave + s * (l.ey - cuts_o[j + 1]);
            AddFacing({at(cuts_o[j], cuts_w[i], z0), at(cuts_o[j], cuts_w[i + 1], z0),
                       at(cuts_o[j + 1], cuts_w[i + 1], z1), at(cuts_o[j + 1], cuts_w[i], z1)},
                      down, sd.w, wood, 0);
          }
        }
      }
      std::vector<Vector3d> top = {at(sd.eave_o, -sd.eave_w, l.z_eave + tr),
                                   at(sd.eave_o, sd.eave_w, l.z_eave + tr)};
      for (const auto& [a_o, a_w] : ridge) top.push_back(at(a_o, a_w, l.z_ridge + tr));
      AddFacing(top, up, sd.w, tile, 0);
      AddFacing({at(sd.eave_o, -sd.eave_w, l.z_eave), at(sd.eave_o, sd.eave_w, l.z_eave),
                 at(sd.eave_o, sd.eave_w, l.z_eave + tr), at(sd.eave_o, -sd.eave_w, l.z_eave + tr)},
                sd.o, sd.w, wood, 0);
      // Rafters from the boards (inside the wall line) to the eave, over the boards' length.
      const double board_o = (long_side ? l.iy : l.ix) + kBoardThickness;
      const double board_w = (long_side ? l.ix : l.iy) + kBoardThickness;
      AddRafters(sd.o, sd.w, board_o, board_w, sd.eave_o - board_o - 0.05);
    }
    if (!hip) {
      for (double sx : {-1.0, 1.0}) {
        for (double sy : {-1.0, 1.0}) {
          AddFacing({Vector3d(sx * l.ex, sy * l.ey, l.z_eave),
                     Vector3d(sx * l.ex, sy * l.ey, l.z_eave + tr),
                     Vector3d(sx * l.ex, 0, l.z_ridge + tr), Vector3d(sx * l.ex, 0, l.z_ridge)},
                    Vector3d(sx, 0, 0), Vector3d::UnitY(), wood, 0);
        }
      }
    }
    // Ridge, hip ridges and the ornaments at the ridge ends.
    const double zt = l.z_ridge + tr;
    AddAligned(Vector3d(-(rx + 0.2), -0.18, zt - 0.2), Vector3d(rx + 0.2, 0.18, zt + 0.25), tile,
               0);
    if (hip) {
      for (double sx : {-1.0, 1.0}) {
        for (double sy : {-1.0, 1.0}) {
          const Vector3d a(sx * l.ex, sy * l.ey, l.z_eave + tr), b(sx * rx, 0, zt);
          Box box;
          const Vector3d dir = (b - a).normalized();
          const Vector3d across = Vector3d::UnitZ().cross(dir).normalized();
          box.axes.col(0) = dir;
          box.axes.col(1) = across;
          box.axes.col(2) = dir.cross(across);
          box.center = 0.5 * (a + b);
          box.half_size = Vector3d(0.5 * (b - a).norm(), 0.14, 0.14);
          builder_.AddBox(box, tile, 0);
        }
      }
    }
    const double k = std::clamp(l.ey / 5.0, 0.6, 1.4);
    for (double sx : {-1.0, 1.0}) {
      Ellipsoid e;
      e.center = Vector3d(sx * rx, 0, zt + 0.2 + 0.45 * k);
      e.radii = Vector3d(0.22, 0.12, 0.45) * k;
      e.subdivisions = 2;
      e.bump = 0.25;
      e.bump_frequency = 4.0;
      e.seed = rng_.Next32();
      builder_.AddEllipsoid(e, tile, kComplex);
    }
  }

  // Rafters under one side's roof, starting `start_o` out from the centre, spread over +-half_w
  // along the side and running `run` metres (horizontally) outwards.
  void AddRafters(const Vector3d& o, const Vector3d& w, double start_o, double half_w, double run) {
    const HallLayout& l = *layout_;
    const double spacing = l.recipe->rafter_spacing;
    const int count = static_cast<int>(std::floor(2.0 * half_w / spacing));
    if (count < 1) return;
    const Vector3d dir = (o - l.slope * Vector3d::UnitZ()).normalized();
    const double length = run * std::sqrt(1.0 + l.slope * l.slope);
    Vector3d normal = dir.cross(w).normalized();
    if (normal.z() > 0.0) normal = -normal;  // pointing away from the soffit, downwards
    for (int k = 0; k < count; ++k) {
      const double a_w = -half_w + spacing * (k + 0.5) + 0.5 * (2.0 * half_w - spacing * count);
      const Vector3d start = o * start_o + w * a_w + Vector3d(0, 0, l.z_board);
      Box box;
      box.axes.col(0) = dir;
      box.axes.col(1) = w;
      box.axes.col(2) = dir.cross(w);
      box.center = start + dir * (0.5 * length) + normal * (0.5 * kRafterSize + 0.002);
      box.half_size = Vector3d(0.5 * length, 0.5 * kRafterSize, 0.5 * kRafterSize);
      builder_.AddBox(box, materials_.roof_wood, kComplex);
    }
  }

  // Beams across the hall on every column line, tie beams along the inner rows, and on the inner
  // beams a truss (struts, a second beam, a king post) carrying purlins under the roof.
  void AddFraming() {
    const HallLayout& l = *layout_;
    const HallRecipe& h = *l.recipe;
    const double r = h.column_radius;
    const double z_top = l.z_brackets, z_bottom = l.z_brackets - kBeamHeight;
    for (int i = 0; i <= h.bays_x; ++i) {
      AddAligned(Vector3d(l.X(i) - 0.5 * kBeamWidth, -l.iy, z_bottom),
                 Vector3d(l.X(i) + 0.5 * kBeamWidth, l.iy, z_top), materials_.beam_paint, 0,
                 kAllFaces ^ (kMinY | kMaxY));
    }
    if (h.interior_columns) {
      for (int j = 1; j < h.bays_y; ++j) {
        double start = -l.ix;
        for (int i = 1; i <= h.bays_x; ++i) {
          const double end = i < h.bays_x ? l.X(i) - r : l.ix;
          AddAligned(Vector3d(start, l.Y(j) - 0.12, z_bottom - 0.32),
                     Vector3d(end, l.Y(j) + 0.12, z_bottom), materials_.beam_paint, 0);
          start = l.X(i) + r;
        }
      }
    }
    if (h.bays_x < 2) return;
    const double q = 0.5 * l.iy;
    const double x_end = std::max(std::abs(l.X(1)), std::abs(l.X(h.bays_x - 1))) + 0.3;
    const double purlin = 0.22, beam2 = 0.32;
    const double strut_top = l.UndersideZ(x_end, q) - 0.05 - purlin - beam2;
    if (strut_top - z_top < 0.3) return;
    const double beam2_top = strut_top + beam2;
    const double ridge_top = l.UndersideZ(x_end, 0.0) - 0.05;
    for (int i = 1; i < h.bays_x; ++i) {
      const double x = l.X(i);
      for (double sy : {-1.0, 1.0}) {
        AddAligned(Vector3d(x - 0.11, sy * q - 0.11, z_top),
                   Vector3d(x + 0.11, sy * q + 0.11, strut_top), materials_.column_wood, 0,
                   kAllFaces ^ (kMinZ | kMaxZ));
      }
      AddAligned(Vector3d(x - 0.13, -q - 0.25, strut_top), Vector3d(x + 0.13, q + 0.25, beam2_top),
                 materials_.beam_paint, 0);
      if (ridge_top - purlin - beam2_top > 0.1) {
        AddAligned(Vector3d(x - 0.1, -0.1, beam2_top), Vector3d(x + 0.1, 0.1, ridge_top - purlin),
                   materials_.column_wood, 0, kAllFaces ^ (kMinZ | kMaxZ));
      }
    }
    for (double sy : {-1.0, 1.0}) {
      AddAligned(Vector3d(-x_end, sy * q - 0.1, beam2_top),
                 Vector3d(x_end, sy * q + 0.1, beam2_top + purlin), materials_.beam_paint, 0);
    }
    if (ridge_top - purlin - beam2_top > 0.1) {
      AddAligned(Vector3d(-x_end, -0.1, ridge_top - purlin), Vector3d(x_end, 0.1, ridge_top),
                 materials_.beam_paint, 0);
    }
  }

  // The altar in the back bay, statues on it and two lamp stands before it.
  void AddAltar(Rng* rng) {
    const HallLayout& l = *layout_;
    const HallRecipe& h = *l.recipe;
    if (h.statues == 0) return;
    const double r = h.column_radius;
    const Box2 altar = Rect(l.X(0) + r + 0.4, l.Y(h.bays_y - 1) + r + 0.4, l.X(h.bays_x) - r - 0.4,
                            l.Y(h.bays_y) - r - 0.3);
    const double z_top = l.z0 + kAltarHeight;
    AddAligned(Vector3d(altar.min().x(), altar.min().y(), l.z0),
               Vector3d(altar.max().x(), altar.max().y(), z_top), materials_.brick, 0,
               kAllFaces ^ kMinZ);
    hall_holes_.push_back(altar);
    const double width = altar.sizes().x() / h.statues;
    for (int k = 0; k < h.statues; ++k) {
      const bool main = h.statues % 2 == 1 && k == h.statues / 2;
      const double height = h.statue_height * (main ? 1.0 : 0.8);
      AddStatue(Vector3d(altar.min().x() + (k + 0.5) * width, altar.center().y(), z_top), height,
                rng);
    }
    for (double x : {altar.min().x() + 0.2, altar.max().x() - 0.2}) {
      const double y = altar.min().y() - 0.25;
      AddAligned(Vector3d(x - 0.04, y - 0.04, l.z0), Vector3d(x + 0.04, y + 0.04, l.z0 + 1.0),
                 materials_.column_wood, 0, kAllFaces ^ (kMinZ | kMaxZ));
      AddAligned(Vector3d(x - 0.08, y - 0.08, l.z0 + 1.0),
                 Vector3d(x + 0.08, y + 0.08, l.z0 + 1.14), materials_.lamp, 0);
      hall_holes_.push_back(Rect(x - 0.08, y - 0.08, x + 0.08, y + 0.08));
    }
  }

  // A seated figure of bumpy blobs: throne, body, head, halo, a ring of lotus petals and a few
  // ornaments.
  void AddStatue(const Vector3d& base, double hgt, Rng* rng) {
    const HallRecipe& h = *layout_->recipe;
    auto blob = [&](const Vector3d& center, const Vector3d& radii, int detail, double bump,
                    double frequency, int material) {
      Ellipsoid e;
      e.center = base + center * hgt;
      e.radii = radii * hgt;
      e.subdivisions = std::max(detail, 1);
      e.bump = bump;
      e.bump_frequency = frequency;
      e.seed = rng->Next32();
      builder_.AddEllipsoid(e, material, kComplex);
    };
    const int d = h.statue_detail;
    blob(Vector3d(0, 0, 0.12), Vector3d(0.30, 0.25, 0.12), d, 0.12, 5.0, materials_.statue_paint);
    blob(Vector3d(0, 0.02, 0.45), Vector3d(0.20, 0.15, 0.24), d, 0.15, 4.0,
         materials_.statue_paint);
    blob(Vector3d(0, 0, 0.78), Vector3d(0.085, 0.085, 0.10), d, 0.10, 4.0, materials_.statue_gold);
    blob(Vector3d(0, 0.17, 0.72), Vector3d(0.30, 0.025, 0.28), d, 0.08, 6.0,
         materials_.statue_gold);
    for (int k = 0; k < 10; ++k) {
      const double a = 2.0 * kPi * k / 10.0;
      blob(Vector3d(0.30 * std::cos(a), 0.25 * std::sin(a), 0.20), Vector3d(0.06, 0.06, 0.036),
           d - 1, 0.2, 3.0, materials_.statue_paint);
    }
    const int ornaments = 3 + static_cast<int>(rng->Next() % 4);
    for (int k = 0; k < ornaments; ++k) {
      const Vector3d c(rng->Uniform(-0.15, 0.15), -0.13, rng->Uniform(0.30, 0.60));
      blob(c, Vector3d::Constant(rng->Uniform(0.04, 0.07)), d - 1, 0.2, 3.0,
           materials_.statue_gold);
    }
  }

  // -- the courtyard
  void AddSteles() {
    const Box2 paving = Paving(recipe_.compound);
    const Box2 area = Grow(paving, -1.5 - kSteleHalfY);
    if (area.isEmpty()) return;
    for (int n = 0; n < recipe_.steles; ++n) {
      for (int attempt = 0; attempt < 200; ++attempt) {
        const Vector2d c(rng_.Uniform(area.min().x(), area.max().x()),
                         rng_.Uniform(area.min().y(), area.max().y()));
        const Box2 footprint = Rect(c.x() - kSteleHalfX, c.y() - kSteleHalfY, c.x() + kSteleHalfX,
                                    c.y() + kSteleHalfY);
        const bool clear =
            std::none_of(courtyard_obstacles_.begin(), courtyard_obstacles_.end(),
                         [&](const Box2& b) { return Overlap(Grow(b, 2.0), footprint); });
        if (!clear) continue;
        AddStele(c);
        courtyard_obstacles_.push_back(footprint);
        break;
      }
    }
  }

  void AddStele(const Vector2d& c) {
    const int stone = materials_.stele_stone;
    Ellipsoid turtle;
    turtle.center = Vector3d(c.x(), c.y() + 0.1, 0.25);
    turtle.radii = Vector3d(0.6, 0.85, 0.4);
    turtle.subdivisions = 3;
    turtle.bump = 0.15;
    turtle.bump_frequency = 4.0;
    turtle.seed = rng_.Next32();
    builder_.AddEllipsoid(turtle, stone, kComplex);
    Ellipsoid head = turtle;
    head.center = Vector3d(c.x(), c.y() - 0.8, 0.35);
    head.radii = Vector3d(0.18, 0.24, 0.16);
    head.subdivisions = 2;
    head.seed = rng_.Next32();
    builder_.AddEllipsoid(head, stone, kComplex);
    AddAligned(Vector3d(c.x() - 0.45, c.y() - 0.14, 0.45),
               Vector3d(c.x() + 0.45, c.y() + 0.14, 2.6), stone, 0, kAllFaces ^ kMinZ);
    builder_.AddPrism(
        {Vector3d(c.x() - 0.55, c.y() - 0.22, 2.6), Vector3d(c.x() - 0.55, c.y() + 0.22, 2.6),
         Vector3d(c.x() - 0.55, c.y(), 2.9)},
        Vector3d(1.1, 0, 0), materials_.roof_tile, 0, /*caps=*/true);
  }

  // Ground (paving, soil inside the wall, grass beyond), the enclosing wall and the courtyard
  // region.
  void AddCompound(const std::vector<Box2>& platforms) {
    const CompoundRecipe& c = recipe_.compound;
    const double hx = 0.5 * c.size.x(), hy = 0.5 * c.size.y(), ht = 0.5 * c.wall_thickness;
    // Wall pieces along the centre line; the front (south) wall is cut for the gates or the
    // entrance.
    std::vector<std::pair<double, double>> gaps;
    for (const HallLayout& l : layouts_) {
      if (!IsGate(l, c)) continue;
      const Box2 walls = l.World(Rect(-l.ox, -l.oy, l.ox, l.oy));
      gaps.emplace_back(walls.min().x(), walls.max().x());
    }
    if (gaps.empty()) gaps.emplace_back(-0.5 * c.entrance_width, 0.5 * c.entrance_width);
    std::sort(gaps.begin(), gaps.end());
    std::vector<Box2> pieces = {Rect(-hx - ht, hy - ht, hx + ht, hy + ht),
                                Rect(-hx - ht, -hy + ht, -hx + ht, hy - ht),
                                Rect(hx - ht, -hy + ht, hx + ht, hy - ht)};
    double start = -hx - ht;
    for (const auto& [g0, g1] : gaps) {
      if (g0 > start) pieces.push_back(Rect(start, -hy - ht, g0, -hy + ht));
      start = std::max(start, g1);
    }
    if (start < hx + ht) pieces.push_back(Rect(start, -hy - ht, hx + ht, -hy + ht));
    for (size_t k = 0; k < pieces.size(); ++k) {
      const Box2& p = pieces[k];
      const bool along_x = p.sizes().x() >= p.sizes().y();
      const uint8_t ends =
          (k == 1 || k == 2) ? (kMinY | kMaxY) : 0;  // side walls butt into front and back
      AddAligned(Vector3d(p.min().x(), p.min().y(), 0),
                 Vector3d(p.max().x(), p.max().y(), kCompoundDado), materials_.brick, 0,
                 kAllFaces ^ (kMinZ | kMaxZ | ends));
      AddAligned(Vector3d(p.min().x(), p.min().y(), kCompoundDado),
                 Vector3d(p.max().x(), p.max().y(), c.wall_height), materials_.plaster, 0,
                 kAllFaces ^ (kMinZ | ends));
      const double z = c.wall_height, o = kCopingOverhang;
      if (along_x) {
        const double yc = p.center().y();
        builder_.AddPrism(
            {Vector3d(p.min().x(), yc - ht - o, z), Vector3d(p.min().x(), yc + ht + o, z),
             Vector3d(p.min().x(), yc, z + kCopingHeight)},
            Vector3d(p.sizes().x(), 0, 0), materials_.roof_tile, 0, true);
      } else {
        const double xc = p.center().x();
        builder_.AddPrism(
            {Vector3d(xc - ht - o, p.min().y(), z), Vector3d(xc + ht + o, p.min().y(), z),
             Vector3d(xc, p.min().y(), z + kCopingHeight)},
            Vector3d(0, p.sizes().y(), 0), materials_.roof_tile, 0, true);
      }
    }

    // Ground cells, cut along every edge so that none lies under a platform, a step or the wall.
    const Box2 paving = Paving(c), inner = CompoundInner(c);
    const Box2 all = Rect(-hx - ht - c.surround, -hy - ht - c.surround, hx + ht + c.surround,
                          hy + ht + c.surround);
    std::vector<Box2> solid = platforms;
    solid.insert(solid.end(), pieces.begin(), pieces.end());
    std::set<double> xs = {all.min().x(), all.max().x(), paving.min().x(), paving.max().x()};
    std::set<double> ys = {all.min().y(), all.max().y(), paving.min().y(), paving.max().y()};
    for (const Box2& b : solid) {
      xs.insert({b.min().x(), b.max().x()});
      ys.insert({b.min().y(), b.max().y()});
    }
    const std::vector<double> xv(xs.begin(), xs.end()), yv(ys.begin(), ys.end());
    for (size_t i = 0; i + 1 < xv.size(); ++i) {
      for (size_t j = 0; j + 1 < yv.size(); ++j) {
        const Box2 cell = Rect(xv[i], yv[j], xv[i + 1], yv[j + 1]);
        const Vector2d m = cell.center();
        if (std::any_of(solid.begin(), solid.end(), [&](const Box2& b) { return b.contains(m); }))
          continue;
        const int material = paving.contains(m)
                                 ? materials_.paving
                                 : (inner.contains(m) ? materials_.soil : materials_.grass);
        AddFloor(cell, 0.0, material);
      }
    }

    GroundRegion courtyard;
    courtyard.name = "courtyard";
    courtyard.outer = Grow(paving, -recipe_.station_clearance);
    for (const Box2& b : courtyard_obstacles_)
      courtyard.holes.push_back(Grow(b, recipe_.station_clearance));
    scene_.ground.insert(scene_.ground.begin(), courtyard);
  }

  const TempleRecipe& recipe_;
  Rng rng_;
  Scene scene_;
  SceneBuilder builder_;
  Materials materials_{};
  std::vector<HallLayout> layouts_;
  const HallLayout* layout_ = nullptr;  // the hall being built
  std::vector<Box2> hall_holes_;        // its obstacles, local frame
  std::vector<Box2> courtyard_obstacles_;
};

}  // namespace

std::filesystem::path TempleRecipePath(const std::filesystem::path& assets_dir) {
  return assets_dir / "scenes" / "temple.json";
}

TempleRecipe LoadTempleRecipe(const std::filesystem::path& file, const std::string& scale) {
  const std::string name = file.string();
  std::ifstream in(file, std::ios::binary);
  if (!in) throw Error(name, "", "cannot open the recipe file");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw Error(name, "", "cannot read the recipe file");
  const json root = geom::ParseJson(text, name);
  const RecipeReader reader(name);
  if (!root.is_object()) reader.Fail("", "expected a JSON object at the top");
  reader.OnlyKeys(root, "", {"format", "scales"});
  if (reader.Text(root, "", "format") != "scanmerge temple recipe 1") {
    reader.Fail("/format", "expected \"scanmerge temple recipe 1\"");
  }
  const json& scales = reader.Object(root, "", "scales");
  const auto it = scales.find(scale);
  if (it == scales.end()) {
    std::string names;
    for (const auto& [key, value] : scales.items()) names += (names.empty() ? "" : ", ") + key;
    reader.Fail("/scales", "no scale \"" + scale + "\"; the file has: " + names);
  }
  const std::string where = "/scales/" + scale;
  const json& s = *it;
  if (!s.is_object()) reader.Fail(where, "expected an object");
  reader.OnlyKeys(
      s, where,
      {"compound", "paving", "station_clearance", "steles", "lighting", "hall_defaults", "halls"});

  TempleRecipe recipe;
  recipe.source = name;
  recipe.scale = scale;
  const json& compound = reader.Object(s, where, "compound");
  const std::string cw = where + "/compound";
  reader.OnlyKeys(compound, cw,
                  {"size", "wall_height", "wall_thickness", "entrance_width", "surround"});
  recipe.compound.size = reader.Pair(compound, cw, "size", 5.0, 1000.0);
  recipe.compound.wall_height = reader.Number(compound, cw, "wall_height", 1.0, 10.0);
  recipe.compound.wall_thickness = reader.Number(compound, cw, "wall_thickness", 0.2, 3.0);
  recipe.compound.entrance_width = reader.Number(compound, cw, "entrance_width", 1.0, 50.0);
  recipe.compound.surround = reader.Number(compound, cw, "surround", 0.5, 200.0);
  const json& paving = reader.Object(s, where, "paving");
  const std::string pw = where + "/paving";
  reader.OnlyKeys(paving, pw, {"center", "size"});
  recipe.compound.paving_center = reader.Pair(paving, pw, "center", -1e4, 1e4);
  recipe.compound.paving_size = reader.Pair(paving, pw, "size", 1.0, 1000.0);
  recipe.station_clearance = reader.Number(s, where, "station_clearance", 0.05, 3.0);
  recipe.steles = reader.Integer(s, where, "steles", 0, 50);

  const json& light = reader.Object(s, where, "lighting");
  const std::string lw = where + "/lighting";
  reader.OnlyKeys(
      light, lw,
      {"sun_elevation_deg", "sun_azimuth_deg", "sun_intensity", "sky_intensity", "interior_level"});
  const double elevation = reader.Number(light, lw, "sun_elevation_deg", 1.0, 90.0) * kPi / 180.0;
  const double azimuth = reader.Number(light, lw, "sun_azimuth_deg", 0.0, 360.0) * kPi / 180.0;
  // Azimuth clockwise from north (+y), as a compass reads it.
  recipe.lighting.sun_direction =
      Vector3d(std::sin(azimuth) * std::cos(elevation), std::cos(azimuth) * std::cos(elevation),
               std::sin(elevation));
  recipe.lighting.sun_intensity =
      static_cast<float>(reader.Number(light, lw, "sun_intensity", 0.0, 100.0));
  recipe.lighting.sky_intensity =
      static_cast<float>(reader.Number(light, lw, "sky_intensity", 0.0, 100.0));
  recipe.lighting.interior_level =
      static_cast<float>(reader.Number(light, lw, "interior_level", 0.0, 1.0));

  json defaults = json::object();
  if (s.contains("hall_defaults")) {
    defaults = s["hall_defaults"];
    if (!defaults.is_object()) reader.Fail(where + "/hall_defaults", "expected an object");
  }
  const json& halls = reader.Member(s, where, "halls");
  if (!halls.is_array() || halls.empty())
    reader.Fail(where + "/halls", "expected a non-empty array of halls");
  for (size_t i = 0; i < halls.size(); ++i) {
    const std::string hw = where + "/halls/" + std::to_string(i);
    if (!halls[i].is_object()) reader.Fail(hw, "expected an object");
    json merged = defaults;
    merged.merge_patch(halls[i]);  // a hall's own values override hall_defaults
    recipe.halls.push_back(ReadHall(reader, merged, hw));
  }
  recipe.Check();
  return recipe;
}

void TempleRecipe::Check() const {
  const std::string where = "/scales/" + scale;
  auto fail = [&](const std::string& at, const std::string& what) {
    throw Error(source, where + at, what);
  };
  const CompoundRecipe& c = compound;
  if (!(c.size.minCoeff() > 2.0 * c.wall_thickness + 2.0) || !(c.wall_thickness > 0.0) ||
      !(c.wall_height > 0.0) || !(c.surround > 0.0)) {
    fail("/compound", "expected a compound larger than its wall, with positive sizes");
  }
  const Box2 inner = CompoundInner(c), paving = Paving(c);
  if (!(c.paving_size.minCoeff() > 2.0 * station_clearance) || !inner.contains(paving)) {
    fail("/paving",
         "expected the paving inside the compound wall and wider than twice the station clearance");
  }
  if (!(c.entrance_width > 0.5 && c.entrance_width < c.size.x() - c.wall_thickness - 1.0)) {
    fail("/compound/entrance_width", "expected an entrance narrower than the front wall");
  }
  if (!(station_clearance > 0.0) || steles < 0)
    fail("", "expected a positive station clearance and stele count");
  const Lighting& l = lighting;
  if (!(std::abs(l.sun_direction.norm() - 1.0) < 1e-6) || !(l.sun_direction.z() > 0.0) ||
      !(l.sun_intensity >= 0) || !(l.sky_intensity >= 0) ||
      !(l.interior_level >= 0 && l.interior_level <= 1)) {
    fail("/lighting",
         "expected a unit sun direction above the horizon and intensities >= 0, interior <= 1");
  }
  if (halls.empty()) fail("/halls", "expected at least one hall");

  std::vector<HallLayout> layouts;
  for (size_t i = 0; i < halls.size(); ++i) {
    const HallRecipe& h = halls[i];
    const std::string hw = "/halls/" + std::to_string(i);
    const HallLayout layout = MakeLayout(h);
    auto positive = [](std::initializer_list<double> values) {
      return std::all_of(values.begin(), values.end(),
                         [](double v) { return v > 0.0 && std::isfinite(v); });
    };
    if (h.name.empty() || h.bays_x < 1 || h.bays_y < 1 || h.column_sides < 4 ||
        h.bracket_tiers < 1 || h.brackets_per_bay < 0 || h.statues < 0 || h.statue_detail < 1 ||
        h.statue_detail > 5 ||
        !positive({h.bay_width, h.bay_depth, h.platform_height, h.platform_margin, h.column_height,
                   h.column_radius, h.wall_thickness, h.door_width, h.door_height, h.roof_thickness,
                   h.eave_overhang, h.rafter_spacing, h.statue_height}) ||
        !(h.dado_height >= 0.0) || !(h.roof_pitch > 0.1 && h.roof_pitch < 1.0) ||
        h.wall_thickness < 0.35) {
      fail(hw,
           "expected a name, counts of at least 1, positive sizes, walls 0.35 m thick or more and "
           "a roof "
           "pitch in (6, 57) degrees");
    }
    if (h.bays_x * h.bay_width < h.bays_y * h.bay_depth) {
      fail(hw + "/bays", "expected a hall at least as wide (bays x bay width) as it is deep");
    }
    if (2.0 * h.column_radius > std::min(h.bay_width, h.bay_depth) - 0.6) {
      fail(hw + "/column_radius", "expected columns thinner than the bays less 0.6 m");
    }
    if ((h.door_front || h.door_back) && h.bays_x % 2 == 0) {
      fail(hw + "/bays", "expected an odd number of bays across: a door takes the middle bay");
    }
    if ((h.door_front || h.door_back) &&
        2.0 * layout.hole_half > h.bay_width - 2.0 * h.column_radius - 0.1) {
      fail(hw + "/door_width", "expected the door and its frame (" +
                                   Format(2.0 * layout.hole_half) +
                                   " m) to fit between the columns of the middle bay (" +
                                   Format(h.bay_width - 2.0 * h.column_radius - 0.1) + " m)");
    }
    if (h.door_height + kFrameHead > h.column_height - 0.2) {
      fail(hw + "/door_height",
           "expected the door and its head beam below the wall top less 0.2 m");
    }
    if (h.dado_height > h.column_height - 0.3)
      fail(hw + "/dado_height", "expected the dado below the wall top");
    if (layout.reach < 0.1) {
      fail(hw + "/bracket_tiers",
           "expected the bracket sets to reach at least 0.1 m beyond the wall");
    }
    if (h.eave_overhang < layout.reach + 0.3) {
      fail(hw + "/eave_overhang", "expected the eaves to reach 0.3 m beyond the bracket sets (" +
                                      Format(layout.reach + 0.3) + " m)");
    }
    if (h.roof_thickness > 0.5 * layout.slope * layout.ey) {
      fail(hw + "/roof_thickness", "expected a roof thinner than half its rise");
    }
    if (h.statues > 0) {
      const double depth = h.bay_depth - 2.0 * h.column_radius - 0.7;
      const double width = 2.0 * (layout.ix - kColumnGap) - 4.0 * h.column_radius - 0.8;
      if (h.bays_y < 2)
        fail(hw + "/statues", "expected two bays deep or more for an altar and room before it");
      if (h.door_back) fail(hw + "/doors", "expected no back door behind the altar");
      if (depth < 0.55 * h.statue_height || width / h.statues < 0.65 * h.statue_height) {
        fail(hw + "/statue_height", "expected the statues to fit the altar in the back bay (" +
                                        Format(width) + " x " + Format(depth) + " m)");
      }
    }
    const Box2 platform = layout.World(Rect(-layout.px, -layout.py, layout.px, layout.py));
    Box2 standing = platform;
    for (const Box2& b : layout.WorldObstacles()) standing.extend(b);
    if (IsGate(layout, c)) {
      const Box2 walls = layout.World(Rect(-layout.ox, -layout.oy, layout.ox, layout.oy));
      const double y = -0.5 * c.size.y();
      if (!(walls.min().y() < y - 0.5 * c.wall_thickness &&
            walls.max().y() > y + 0.5 * c.wall_thickness) ||
          !(walls.min().x() > inner.min().x() + 0.5 && walls.max().x() < inner.max().x() - 0.5)) {
        fail(hw + "/center", "expected a gate's walls to span the front wall, within its length");
      }
    } else if (!inner.contains(standing)) {
      fail(hw + "/center", "expected the platform and its steps inside the compound wall");
    }
    for (size_t j = 0; j < layouts.size(); ++j) {
      bool overlap = false;
      for (const Box2& a : layouts[j].WorldFootprint()) {
        for (const Box2& b : layout.WorldFootprint()) overlap = overlap || Overlap(a, b);
      }
      if (overlap) {
        fail(hw + "/center",
             "expected the hall (eaves and steps included) apart from hall " + std::to_string(j));
      }
    }
    layouts.push_back(layout);
  }
}

Scene GenerateTemple(const TempleRecipe& recipe, uint64_t seed) {
  recipe.Check();
  return TempleGenerator(recipe, seed).Run();
}

}  // namespace scanmerge::sim
