#include "sim/texture.h"

#include <algorithm>

namespace scanmerge::sim {
namespace {

constexpr float kTwoPi = 6.28318530718f;

float Smoothstep(float edge0, float edge1, float x) {
  const float t = std::clamp((x - edge0) / (edge1 - edge0), 0.0f, 1.0f);
  return t * t * (3.0f - 2.0f * t);
}

Rgb Mix(const Rgb& a, const Rgb& b, float t) { return a + (b - a) * t; }

// Signed noise in [-1, 1].
float Signed(float x, float y, uint32_t seed) { return 2.0f * ValueNoise(x, y, seed) - 1.0f; }

Rgb Plaster(const Material& m, float u, float v) {
  const float s = 1.0f / m.feature_size;
  const float blotch =
      0.65f * Signed(u * s, v * s, m.seed) + 0.35f * Signed(2.1f * u * s, 2.1f * v * s, m.seed + 1);
  const float grain = Signed(u * 20.0f, v * 20.0f, m.seed + 2);  // 5 cm: trowel marks, kept faint
  const Rgb body = Mix(m.base, m.accent, m.contrast * std::max(blotch, 0.0f));
  return body * (1.0f + m.noise * grain);
}

// Running bond of units `length` x `height` with joints `joint` wide. Returns the unit colour
// blended with the joint colour; `row_shift` < 0 gives each row a random offset instead of half a
// unit.
Rgb Masonry(const Material& m, float u, float v, float joint, float row_shift) {
  const float length = m.feature_size, height = m.feature_size * m.aspect;
  const float row = std::floor(v / height);
  const int32_t irow = static_cast<int32_t>(row);
  const float shift =
      row_shift >= 0.0f ? (irow & 1) * row_shift : HashToUnit(Hash(irow, 7, m.seed + 3));
  const float x = u / length + shift;
  const float col = std::floor(x);
  const int32_t icol = static_cast<int32_t>(col);
  const float du = (x - col) * length, dv = v - row * height;
  const float edge = std::min(std::min(du, length - du), std::min(dv, height - dv));
  const float in_unit = Smoothstep(0.5f * joint - 0.0015f, 0.5f * joint + 0.0015f, edge);
  const uint32_t h = Hash(icol, irow, m.seed);
  Rgb unit = m.base * (1.0f + m.contrast * (2.0f * HashToUnit(h) - 1.0f));
  if (m.kind == MaterialKind::kBrick && (h & 0xff) < 38)
    unit = m.detail;  // ~15 % over-fired bricks
  const float speckle = 0.6f * Signed(u * 70.0f, v * 70.0f, m.seed + 4) +
                        0.4f * Signed(u * 16.0f, v * 16.0f, m.seed + 5);
  unit *= 1.0f + m.noise * speckle;
  if (m.kind == MaterialKind::kStone && speckle > 0.55f) unit = Mix(unit, m.detail, 0.6f);
  return Mix(m.accent, unit, in_unit);
}

Rgb Wood(const Material& m, float u, float v) {
  const float s = 1.0f / m.feature_size;
  const float warp = ValueNoise(u * s / 40.0f, v * s / 6.0f, m.seed);
  const float ring = 0.5f + 0.5f * std::sin(kTwoPi * (v * s + 3.0f * warp));
  const float late = ring * ring * ring;
  const float fibre =
      Signed(u * 20.0f, v * 500.0f, m.seed + 1);  // 5 cm along, 2 mm across the grain
  return Mix(m.base, m.accent, m.contrast * late) * (1.0f + m.noise * fibre);
}

Rgb Paint(const Material& m, float u, float v) {
  const float x = u / m.feature_size, y = v / m.feature_size;
  const float cx = std::floor(x), cy = std::floor(y);
  const uint32_t h = Hash(static_cast<int32_t>(cx), static_cast<int32_t>(cy), m.seed);
  const float fx = x - cx - 0.5f, fy = y - cy - 0.5f;
  // Circles and diamonds alternate by cell; four rings each, colours cycling through the palette.
  const float r =
      (h & 1) ? 2.0f * std::sqrt(fx * fx + fy * fy) : 1.4f * (std::abs(fx) + std::abs(fy));
  const float rings = 4.0f * r;
  const float k = std::floor(rings);
  const int index = (static_cast<int>(k) + static_cast<int>((h >> 1) % 3)) % 3;
  const Rgb& chosen = index == 0 ? m.base : (index == 1 ? m.accent : m.detail);
  const Rgb mean = (m.base + m.accent + m.detail) / 3.0f;
  Rgb c = Mix(mean, chosen, m.contrast);
  const float outline = Smoothstep(0.06f, 0.12f, rings - k);
  c *= 0.15f + 0.85f * outline;
  return c * (1.0f + m.noise * Signed(u * 50.0f, v * 50.0f, m.seed + 1));  // flaking, 2 cm
}

Rgb RoofTile(const Material& m, float u, float v) {
  const float x = u / m.feature_size;
  const float col = std::floor(x);
  const int32_t icol = static_cast<int32_t>(col);
  const float across = x - col;
  const float course_length = m.feature_size * m.aspect;
  const float y = v / course_length + 0.5f * (icol & 1);
  const float course = std::floor(y);
  const float along = y - course;
  const float crown = std::sin(3.14159265f * across);  // 0 in the channels, 1 on the crowns
  Rgb c = Mix(m.accent, m.base, std::sqrt(crown));
  const float lap = Smoothstep(0.0f, 0.1f, along);  // the shadow of the overlapping tile above
  c *= 0.55f + 0.45f * lap;
  const uint32_t h = Hash(icol, static_cast<int32_t>(course), m.seed);
  c *= 1.0f + m.contrast * (2.0f * HashToUnit(h) - 1.0f);
  const float moss = Smoothstep(0.62f, 0.8f, ValueNoise(u * 0.7f, v * 0.7f, m.seed + 1));
  c = Mix(c, m.detail, 0.7f * moss * (1.0f - crown));
  return c * (1.0f + m.noise * Signed(u * 60.0f, v * 60.0f, m.seed + 2));
}

Rgb Ground(const Material& m, float u, float v) {
  const float s = 1.0f / m.feature_size;
  const float coarse = ValueNoise(u * s, v * s, m.seed);
  const float medium = ValueNoise(u * 12.0f, v * 12.0f, m.seed + 1);
  const float fine = ValueNoise(u * 55.0f, v * 55.0f, m.seed + 2);
  Rgb c = Mix(m.base, m.accent,
              std::clamp(m.contrast * (0.6f * coarse + 0.4f * medium) * 1.6f, 0.0f, 1.0f));
  c *= 1.0f + m.noise * (2.0f * fine - 1.0f);
  const float pebble = Smoothstep(0.72f, 0.78f, ValueNoise(u * 30.0f, v * 30.0f, m.seed + 3));
  return Mix(c, m.detail, pebble);
}

Rgb Clamp01(const Rgb& c) { return c.cwiseMax(0.0f).cwiseMin(1.0f); }

}  // namespace

float ValueNoise(float x, float y, float z, uint32_t seed) {
  const float fz = std::floor(z);
  float tz = z - fz;
  tz = tz * tz * (3.0f - 2.0f * tz);
  const int32_t iz = static_cast<int32_t>(fz);
  const float a = ValueNoise(x, y, Hash(static_cast<uint32_t>(iz) ^ seed));
  const float b = ValueNoise(x, y, Hash(static_cast<uint32_t>(iz + 1) ^ seed));
  return a + (b - a) * tz;
}

Rgb Evaluate(const Material& m, const Eigen::Vector2f& uv) {
  const float u = uv.x(), v = uv.y();
  // Also catches NaN: the comparisons are false.
  if (!(std::abs(u) < 1e5f && std::abs(v) < 1e5f)) return Clamp01(m.base);
  switch (m.kind) {
    case MaterialKind::kUniform:
      return Clamp01(m.base);
    case MaterialKind::kPlaster:
      return Clamp01(Plaster(m, u, v));
    case MaterialKind::kStone:
      return Clamp01(Masonry(m, u, v, 0.008f, -1.0f));
    case MaterialKind::kBrick:
      return Clamp01(Masonry(m, u, v, 0.010f, 0.5f));
    case MaterialKind::kWood:
      return Clamp01(Wood(m, u, v));
    case MaterialKind::kPaint:
      return Clamp01(Paint(m, u, v));
    case MaterialKind::kRoofTile:
      return Clamp01(RoofTile(m, u, v));
    case MaterialKind::kGround:
      return Clamp01(Ground(m, u, v));
  }
  return Clamp01(m.base);
}

float TextureRichness(const Material& material, float spacing, float patch, int n) {
  n = std::max(n, 1);
  // Start off the lattice so that no grid of the pattern lines up with the samples.
  const Eigen::Vector2f origin(0.3711f, 0.5477f);
  const float stride = patch / static_cast<float>(n);
  double sum = 0.0;
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector2f p = origin + stride * Eigen::Vector2f(i + 0.5f, j + 0.5f);
      const float l = Luminance(Evaluate(material, p));
      const float du = Luminance(Evaluate(material, p + Eigen::Vector2f(spacing, 0.0f))) - l;
      const float dv = Luminance(Evaluate(material, p + Eigen::Vector2f(0.0f, spacing))) - l;
      sum += std::sqrt(du * du + dv * dv);
    }
  }
  return static_cast<float>(sum / (static_cast<double>(n) * n));
}

}  // namespace scanmerge::sim
