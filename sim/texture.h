// Procedural surface materials: a colour pattern evaluated at a surface point given in metres of
// surface (uv), so a texture has the same physical frequency at any mesh resolution. No images and
// no state: cheap enough (tens of ns) to run for every pixel of every render, and the same seed
// gives the same colours.
#pragma once

#include <cmath>
#include <cstdint>
#include <string>

#include <Eigen/Core>

namespace scanmerge::sim {

using Rgb = Eigen::Vector3f;  // linear RGB, each channel in [0, 1]

enum class MaterialKind : int32_t {
  kUniform,   // one colour (lamps, test planes)
  kPlaster,   // nearly uniform: faint blotches about feature_size across
  kStone,     // slabs or blocks in running bond: grout lines, a tint per slab, speckle
  kBrick,     // small units in running bond with mortar joints, some dark units
  kWood,      // growth rings along u, fibres
  kPaint,     // polychrome medallions with dark outlines (Chinese caihua)
  kRoofTile,  // barrel tiles: crowns and channels across u, courses along v
  kGround,    // soil or gravel: noise at several scales, pebbles
};

struct Material {
  std::string name;
  MaterialKind kind = MaterialKind::kUniform;
  // What the three colours mean depends on the kind: body / joint / third colour.
  // plaster: body, blotch, -; stone and brick: unit, grout, speckle (brick: dark unit); wood: early
  // wood, late wood, -; paint: the three paint colours; roof tile: crown, channel, moss; ground:
  // soil, gravel, pebble.
  Rgb base{0.5f, 0.5f, 0.5f};
  Rgb accent{0.3f, 0.3f, 0.3f};
  Rgb detail{0.7f, 0.7f, 0.7f};
  float feature_size =
      0.5f;             // metres: unit length, ring spacing, motif period, tile width, blotch size
  float aspect = 0.5f;  // unit height / unit length (stone, brick); course length / width (tile)
  float contrast = 0.5f;  // strength of the pattern, 0 = flat
  float noise = 0.1f;     // strength of the fine grain laid over the pattern
  uint32_t seed = 0;
  bool emissive = false;  // a light source: shows Evaluate() unlit (altar lamps)
};

// The colour at surface point `uv` (metres). Finite for any input; |uv| beyond 1e5 m gives `base`.
Rgb Evaluate(const Material& material, const Eigen::Vector2f& uv);

// Rec. 709 luminance of a linear colour.
inline float Luminance(const Rgb& c) { return 0.2126f * c.x() + 0.7152f * c.y() + 0.0722f * c.z(); }

// Texture richness: what a feature detector sees of a material in an image whose pixels are
// `spacing` metres apart on the surface. Defined as the mean, over an n x n grid of points spread
// over a square of side `patch` metres, of the luminance gradient per pixel |(L(p + h u) - L(p),
// L(p + h v) - L(p))| with h = `spacing`. Dimensionless: one 8-bit grey level per pixel is 1/255 =
// 0.0039.
float TextureRichness(const Material& material, float spacing, float patch = 4.0f, int n = 128);

// Pixel spacing at which the scene's kLowTexture label is decided: a ground camera's pixel at a few
// metres.
constexpr float kRichnessSpacing = 0.01f;
// Below this richness (at kRichnessSpacing) a surface counts as low texture: less than about one
// grey level per pixel, so sensor noise, not the surface, makes the features.
constexpr float kLowTextureRichness = 0.004f;

// Hash-based noise shared by the textures and the generator: integer hashing, deterministic
// everywhere.
inline uint32_t Hash(uint32_t x) {
  x ^= x >> 16;
  x *= 0x7feb352du;
  x ^= x >> 15;
  x *= 0x846ca68bu;
  x ^= x >> 16;
  return x;
}
inline uint32_t Hash(int32_t x, int32_t y, uint32_t seed) {
  return Hash(static_cast<uint32_t>(x) ^ Hash(static_cast<uint32_t>(y) ^ Hash(seed)));
}
inline uint32_t Hash(int32_t x, int32_t y, int32_t z, uint32_t seed) {
  return Hash(static_cast<uint32_t>(x) ^
              Hash(static_cast<uint32_t>(y) ^ Hash(static_cast<uint32_t>(z) ^ Hash(seed))));
}
// The top 24 bits of a hash as a float in [0, 1).
inline float HashToUnit(uint32_t h) { return static_cast<float>(h >> 8) * (1.0f / 16777216.0f); }

// Smooth value noise in [0, 1], one independent value per integer lattice point. Arguments must be
// below 2^31 in magnitude.
inline float ValueNoise(float x, float y, uint32_t seed) {
  const float fx = std::floor(x), fy = std::floor(y);
  const int32_t ix = static_cast<int32_t>(fx), iy = static_cast<int32_t>(fy);
  float tx = x - fx, ty = y - fy;
  tx = tx * tx * (3.0f - 2.0f * tx);
  ty = ty * ty * (3.0f - 2.0f * ty);
  const uint32_t s = Hash(seed);
  const uint32_t row0 = Hash(static_cast<uint32_t>(iy) ^ s);
  const uint32_t row1 = Hash(static_cast<uint32_t>(iy + 1) ^ s);
  const float a = HashToUnit(Hash(static_cast<uint32_t>(ix) ^ row0));
  const float b = HashToUnit(Hash(static_cast<uint32_t>(ix + 1) ^ row0));
  const float c = HashToUnit(Hash(static_cast<uint32_t>(ix) ^ row1));
  const float d = HashToUnit(Hash(static_cast<uint32_t>(ix + 1) ^ row1));
  return a + (b - a) * tx + (c - a) * ty + (a - b - c + d) * tx * ty;
}
float ValueNoise(float x, float y, float z, uint32_t seed);

}  // namespace scanmerge::sim
