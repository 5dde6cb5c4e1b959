// The procedural temple compound: a walled, paved courtyard with halls in the manner of
// Tang-dynasty timber architecture (Nan-chan, Fo-guang): stone platforms, columns, plaster walls
// with brick dados and doors, painted beams and bracket sets under tiled hip or gable roofs,
// statues on an altar in a dim interior. One generator for every scale; the sizes and counts come
// from a recipe file, assets/scenes/temple.json, with one entry per scale (tiny, small, paper).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "sim/scene.h"

namespace scanmerge::sim {

// The direction a hall's front (its doors) faces; halls on a courtyard face into it.
enum class Facing { kSouth, kNorth, kEast, kWest };
enum class RoofKind { kHip, kGable };

// A hall, described in its own frame: x across the front, y from the front (-y) to the back.
struct HallRecipe {
  std::string name;
  Eigen::Vector2d center = Eigen::Vector2d::Zero();  // centre of the platform in the world, XY
  Facing facing = Facing::kSouth;
  int bays_x = 3, bays_y = 2;  // column bays across and deep; bays_x odd when there is a front door
  double bay_width = 3.0, bay_depth = 3.0;
  double platform_height = 0.5;
  double platform_margin = 1.0;  // terrace between the walls and the platform edge
  double column_height = 3.5, column_radius = 0.25;
  int column_sides = 12;
  bool interior_columns = true;  // columns inside the wall ring, at the grid's inner points
  double wall_thickness = 0.5;
  double dado_height = 0.9;  // brick base of the walls
  double door_width = 1.6, door_height = 2.6;
  bool door_front = true, door_back = false;  // doors in the middle bay of the front / back wall
  RoofKind roof = RoofKind::kHip;
  double roof_pitch = 0.5;  // radians
  double roof_thickness = 0.35;
  double eave_overhang = 1.6;  // from the outer wall face to the eave edge
  int bracket_tiers = 2;       // cantilevered tiers per bracket set
  int brackets_per_bay = 1;    // intermediate sets between two columns
  double rafter_spacing = 0.35;
  int statues = 1;  // on an altar in the back bay; 0: no altar
  double statue_height = 1.6;
  int statue_detail = 3;  // icosphere subdivisions of each statue part
};

struct CompoundRecipe {
  Eigen::Vector2d size =
      Eigen::Vector2d(20.0, 20.0);  // centre line of the enclosing wall, centred at 0
  double wall_height = 2.6, wall_thickness = 0.5;
  double entrance_width = 3.0;  // gap in the front (south) wall when no hall stands in it
  Eigen::Vector2d paving_center = Eigen::Vector2d::Zero();  // the paved, walkable courtyard
  Eigen::Vector2d paving_size = Eigen::Vector2d(16.0, 12.0);
  double surround = 5.0;  // ground beyond the enclosing wall
};

struct TempleRecipe {
  std::string source = "<recipe>";  // the file it came from, named in errors
  std::string scale;
  CompoundRecipe compound;
  double station_clearance = 0.4;  // free space kept around obstacles in the ground regions
  int steles = 0;  // stone steles on turtle bases scattered over the paving (as many as fit)
  Lighting lighting;
  std::vector<HallRecipe> halls;

  // Throws scanmerge::Error (naming `source` and the recipe entry) unless every value is in range
  // and the buildings fit: doors between columns, eaves over the brackets, halls apart and inside
  // the compound (or, for a gate, across its front wall).
  void Check() const;
};

// assets/scenes/temple.json under the assets folder.
std::filesystem::path TempleRecipePath(const std::filesystem::path& assets_dir);

// Reads one scale of a recipe file. Throws scanmerge::Error naming the file and the byte offset
// (syntax) or the JSON pointer of the entry (a missing, unknown, mistyped or out-of-range value, an
// unknown scale).
TempleRecipe LoadTempleRecipe(const std::filesystem::path& file, const std::string& scale);

// The compound, the same bytes for the same recipe and seed. The seed drives the texture patterns,
// the statues' shapes and the placement of the steles; the recipe drives everything else.
Scene GenerateTemple(const TempleRecipe& recipe, uint64_t seed);

}  // namespace scanmerge::sim
