#include "sim/texture.h"

#include <cmath>
#include <limits>
#include <vector>

#include <gtest/gtest.h>

#include "sim/temple.h"
#include "test_util.h"

namespace scanmerge::sim {
namespace {

std::vector<Material> OneOfEachKind(float contrast, float noise) {
  std::vector<Material> materials;
  for (MaterialKind kind : {MaterialKind::kUniform, MaterialKind::kPlaster, MaterialKind::kStone,
                            MaterialKind::kBrick, MaterialKind::kWood, MaterialKind::kPaint,
                            MaterialKind::kRoofTile, MaterialKind::kGround}) {
    Material m;
    m.kind = kind;
    m.base = Rgb(0.9f, 0.5f, 0.1f);
    m.accent = Rgb(0.0f, 1.0f, 0.3f);
    m.detail = Rgb(1.0f, 1.0f, 1.0f);
    m.feature_size = 0.3f;
    m.contrast = contrast;
    m.noise = noise;
    m.seed = 17;
    materials.push_back(m);
  }
  return materials;
}

TEST(Hash, KnownValues) {
  // Pinned so that a change of the hash (and so of every texture and scene) cannot go unnoticed.
  EXPECT_EQ(Hash(0u), 0u);
  EXPECT_EQ(Hash(1u), 1753845952u);
  EXPECT_EQ(Hash(12345u), 2435775735u);
  EXPECT_EQ(Hash(0xdeadbeefu), 3861431939u);
  EXPECT_NE(Hash(1, 2, 3u), Hash(2, 1, 3u));
  EXPECT_NE(Hash(1, 2, 3u), Hash(1, 2, 4u));
}

TEST(ValueNoise, LatticeValuesRangeAndContinuity) {
  // At a lattice point the noise is that point's hash value.
  const uint32_t s = Hash(9u);
  const float at_lattice =
      HashToUnit(Hash(static_cast<uint32_t>(3) ^ Hash(static_cast<uint32_t>(-2) ^ s)));
  EXPECT_FLOAT_EQ(ValueNoise(3.0f, -2.0f, 9u), at_lattice);
  float lo = 1.0f, hi = 0.0f;
  for (int i = 0; i < 2000; ++i) {
    const float x = -50.0f + 0.0517f * i, y = 20.0f - 0.0311f * i;
    const float n = ValueNoise(x, y, 4u);
    lo = std::min(lo, n);
    hi = std::max(hi, n);
    EXPECT_LT(std::abs(ValueNoise(x + 1e-3f, y, 4u) - n), 0.01f) << x << " " << y;
    const float n3 = ValueNoise(x, y, 0.37f * i, 4u);
    EXPECT_GE(n3, 0.0f);
    EXPECT_LE(n3, 1.0f);
  }
  EXPECT_GE(lo, 0.0f);
  EXPECT_LE(hi, 1.0f);
  EXPECT_LT(lo, 0.2f);  // it does vary
  EXPECT_GT(hi, 0.8f);
}

TEST(Evaluate, InUnitRangeAndFiniteForEveryKind) {
  for (float strength : {0.0f, 0.5f, 1.0f}) {
    for (const Material& m : OneOfEachKind(strength, strength)) {
      for (int j = -40; j <= 40; ++j) {
        for (int i = -40; i <= 40; ++i) {
          const Eigen::Vector2f uv(0.137f * i, 0.291f * j + 1000.0f * (i % 3));
          const Rgb c = Evaluate(m, uv);
          for (int k = 0; k < 3; ++k) {
            ASSERT_TRUE(std::isfinite(c[k]));
            ASSERT_GE(c[k], 0.0f);
            ASSERT_LE(c[k], 1.0f);
          }
        }
      }
      const float nan = std::numeric_limits<float>::quiet_NaN();
      EXPECT_EQ(Evaluate(m, Eigen::Vector2f(nan, 0.0f)), m.base.cwiseMin(1.0f).cwiseMax(0.0f));
      EXPECT_EQ(Evaluate(m, Eigen::Vector2f(3e7f, 0.0f)), m.base.cwiseMin(1.0f).cwiseMax(0.0f));
    }
  }
}

TEST(Evaluate, FlatMaterialsGiveTheirBaseColour) {
  Material uniform;
  uniform.base = Rgb(0.2f, 0.4f, 0.6f);
  Material plaster = uniform;
  plaster.kind = MaterialKind::kPlaster;
  plaster.contrast = 0.0f;
  plaster.noise = 0.0f;
  for (const Eigen::Vector2f& uv : {Eigen::Vector2f(0, 0), Eigen::Vector2f(-7.3f, 12.9f)}) {
    EXPECT_EQ(Evaluate(uniform, uv), uniform.base);
    EXPECT_EQ(Evaluate(plaster, uv), plaster.base);
  }
  EXPECT_EQ(TextureRichness(uniform, 0.01f), 0.0f);
  EXPECT_EQ(TextureRichness(plaster, 0.01f), 0.0f);
}

TEST(Evaluate, DeterministicAndSeeded) {
  for (const Material& m : OneOfEachKind(0.6f, 0.3f)) {
    if (m.kind == MaterialKind::kUniform) continue;
    Material reseeded = m;
    reseeded.seed = m.seed + 1;
    int differing = 0;
    for (int i = 0; i < 200; ++i) {
      const Eigen::Vector2f uv(0.173f * i, 0.0917f * i);
      EXPECT_EQ(Evaluate(m, uv), Evaluate(m, uv));
      differing += Evaluate(m, uv) != Evaluate(reseeded, uv);
    }
    EXPECT_GT(differing, 50) << static_cast<int>(m.kind);
  }
}

TEST(TextureRichness, ScalesWithPixelSpacingForSmoothPatterns) {
  // Per-pixel gradient of a pattern much coarser than the pixels grows linearly with the spacing.
  Material plaster;
  plaster.kind = MaterialKind::kPlaster;
  plaster.feature_size = 2.0f;
  plaster.contrast = 0.5f;
  plaster.noise = 0.0f;
  const float r1 = TextureRichness(plaster, 0.005f), r2 = TextureRichness(plaster, 0.01f);
  EXPECT_GT(r1, 0.0f);
  EXPECT_NEAR(r2 / r1, 2.0, 0.2);
}

TEST(TextureRichness, TempleMaterialsOrdered) {
  const Scene scene =
      GenerateTemple(LoadTempleRecipe(TempleRecipePath(testing::AssetsDir()), "tiny"), 1);
  const int plaster = scene.FindMaterial("plaster");
  ASSERT_GE(plaster, 0);
  const float plain = TextureRichness(scene.materials[plaster], kRichnessSpacing);
  EXPECT_GT(plain, 0.0f);  // faint, not flat
  EXPECT_LT(plain, kLowTextureRichness);
  int textured = 0;
  for (const Material& m : scene.materials) {
    if (m.kind == MaterialKind::kPlaster || m.kind == MaterialKind::kUniform) continue;
    const float r = TextureRichness(m, kRichnessSpacing);
    RecordProperty("richness_" + m.name, std::to_string(r));
    EXPECT_GT(r, 2.0f * kLowTextureRichness) << m.name;
    EXPECT_GT(r, 20.0f * plain) << m.name;
    ++textured;
  }
  EXPECT_GE(textured, 10);
}

}  // namespace
}  // namespace scanmerge::sim
