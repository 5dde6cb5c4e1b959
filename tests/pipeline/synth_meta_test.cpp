#include "pipeline/synth_meta.h"

#include <cmath>
#include <functional>
#include <limits>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "geom/error.h"
#include "pipeline/json_io.h"
#include "render/image_io.h"
#include "test_util.h"

namespace scanmerge::pipeline {
namespace {

using scanmerge::testing::ScopedTempDir;
using scanmerge::testing::WriteText;

SynthMeta ExampleMeta() {
  SynthMeta meta;
  meta.scan = "scan_0003";
  meta.backend = "cpu";
  meta.points = 1000;
  SynthView face;
  face.name = "face_px";
  face.kind = SynthViewKind::kCube;
  face.camera = geom::Camera::Pinhole(0, 4, 4, 2, 2, 2, 2);
  face.cam_from_scan = geom::Rigid3(
      Eigen::Quaterniond(Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitY())), {0.0, 0.0, 0.0});
  face.covered = 3;
  face.filled = 1;
  SynthView aerial;
  aerial.name = "aerial_0";
  aerial.kind = SynthViewKind::kAerial;
  aerial.image = "a0_0001.png";
  aerial.camera = geom::Camera::Pinhole(2, 5, 3, 4.5, 4.25, 2.5, 1.5);
  aerial.cam_from_scan = geom::Rigid3(
      Eigen::Quaterniond(Eigen::AngleAxisd(2.0, Eigen::Vector3d(1, 2, 3).normalized())),
      {1.25, -3.0, 40.5});
  meta.views = {face, aerial};
  meta.notes = {"scan_0003: only 1 aerial image covers the scan"};
  return meta;
}

// A 4 x 4 view: three real pixels, one filled, twelve empty.
render::SplatOutput ExampleImages() {
  render::SplatOutput output;
  output.rgb = render::Image<geom::Rgb8>(4, 4, {0, 0, 0});
  output.depth = render::Image<float>(4, 4, std::numeric_limits<float>::infinity());
  output.index = render::Image<int32_t>(4, 4, -1);
  output.mask = render::Image<uint8_t>(4, 4, 0);
  const int xs[] = {0, 3, 1, 2}, ys[] = {0, 1, 3, 3};
  for (int k = 0; k < 4; ++k) {
    output.rgb(xs[k], ys[k]) = {uint8_t(10 * k + 5), uint8_t(200 - k), 7};
    output.depth(xs[k], ys[k]) = 1.5f + 0.25f * k;
    output.index(xs[k], ys[k]) = 17 * k + 2;
    output.mask(xs[k], ys[k]) = k < 3 ? 1 : 0;  // the last one is filled
  }
  return output;
}

void ExpectErrorAt(const std::string& path, const std::string& where) {
  try {
    ReadSynthMeta(path);
    FAIL() << "no error for " << where;
  } catch (const Error& e) {
    EXPECT_EQ(e.file(), path);
    EXPECT_EQ(e.where(), where) << e.what();
  }
}

TEST(SynthMetaTest, RoundTrip) {
  ScopedTempDir dir;
  const std::string path = dir.File("meta.json");
  const SynthMeta meta = ExampleMeta();
  WriteSynthMeta(path, meta);
  const SynthMeta back = ReadSynthMeta(path);
  EXPECT_EQ(back.scan, meta.scan);
  EXPECT_EQ(back.backend, "cpu");
  EXPECT_EQ(back.points, 1000);
  EXPECT_EQ(back.notes, meta.notes);
  ASSERT_EQ(back.views.size(), 2u);
  for (size_t i = 0; i < 2; ++i) {
    const SynthView& a = meta.views[i];
    const SynthView& b = back.views[i];
    EXPECT_EQ(b.name, a.name);
    EXPECT_EQ(b.kind, a.kind);
    EXPECT_EQ(b.image, a.image);
    EXPECT_EQ(b.camera.model, a.camera.model);
    EXPECT_EQ(b.camera.width, a.camera.width);
    EXPECT_EQ(b.camera.height, a.camera.height);
    EXPECT_EQ(b.camera.params, a.camera.params);
    EXPECT_LT(geom::AngleBetween(b.cam_from_scan.rotation, a.cam_from_scan.rotation), 1e-12);
    EXPECT_LT((b.cam_from_scan.translation - a.cam_from_scan.translation).norm(), 1e-12);
    EXPECT_EQ(b.covered, a.covered);
    EXPECT_EQ(b.filled, a.filled);
  }
  EXPECT_EQ(back.Find("aerial_0")->image, "a0_0001.png");
  EXPECT_EQ(back.Find("face_nx"), nullptr);
  // The file says what docs/workspace.md says.
  const nlohmann::json json = ReadJsonFile(path);
  EXPECT_EQ(json["format"], "scanmerge-synth-1");
  EXPECT_TRUE(json["views"][0]["image"].is_null());
  EXPECT_EQ(json["views"][1]["kind"], "aerial");
  EXPECT_EQ(json["views"][1]["camera"]["model"], "PINHOLE");
}

TEST(SynthMetaTest, NotesAreOptional) {
  ScopedTempDir dir;
  const std::string path = dir.File("meta.json");
  WriteSynthMeta(path, ExampleMeta());
  nlohmann::json json = ReadJsonFile(path);
  json.erase("notes");
  WriteJsonFile(path, json);
  EXPECT_TRUE(ReadSynthMeta(path).notes.empty());
}

TEST(SynthMetaTest, RefusesToWriteNaN) {
  ScopedTempDir dir;
  SynthMeta meta = ExampleMeta();
  meta.views[1].cam_from_scan.translation.x() = std::nan("");
  EXPECT_THROW(WriteSynthMeta(dir.File("meta.json"), meta), Error);
}

TEST(SynthMetaTest, ErrorsNameTheKey) {
  ScopedTempDir dir;
  const std::string path = dir.File("meta.json");
  WriteSynthMeta(path, ExampleMeta());
  const nlohmann::json good = ReadJsonFile(path);
  struct Case {
    std::string where;
    std::function<void(nlohmann::json&)> spoil;
  };
  const Case cases[] = {
      {"format", [](nlohmann::json& j) { j["format"] = "scanmerge-synth-0"; }},
      {"scan", [](nlohmann::json& j) { j.erase("scan"); }},
      {"points", [](nlohmann::json& j) { j["points"] = -3; }},
      {"views", [](nlohmann::json& j) { j["views"] = 7; }},
      {"views[0].kind", [](nlohmann::json& j) { j["views"][0]["kind"] = "sphere"; }},
      {"views[0].image", [](nlohmann::json& j) { j["views"][0]["image"] = "g.png"; }},
      {"views[1].image", [](nlohmann::json& j) { j["views"][1]["image"] = nullptr; }},
      {"views[1].camera.model",
       [](nlohmann::json& j) {
         j["views"][1]["camera"] = {
             {"model", "SIMPLE_RADIAL"}, {"width", 5}, {"height", 3}, {"params", {4, 2, 1, 0.1}}};
       }},
      {"views[1].camera.params",
       [](nlohmann::json& j) { j["views"][1]["camera"]["params"][0] = -4.0; }},
      {"views[1].cam_from_scan.rotation_wxyz",
       [](nlohmann::json& j) {
         j["views"][1]["cam_from_scan"]["rotation_wxyz"] = {2, 0, 0, 0};
       }},
      {"views[0].covered", [](nlohmann::json& j) { j["views"][0]["covered"] = 1.5; }},
      {"views[0]", [](nlohmann::json& j) { j["views"][0]["filled"] = 14; }},
      {"views[1].name", [](nlohmann::json& j) { j["views"][1]["name"] = "face_px"; }},
      {"notes[0]", [](nlohmann::json& j) { j["notes"][0] = 3; }},
  };
  for (const Case& c : cases) {
    nlohmann::json bad = good;
    c.spoil(bad);
    WriteJsonFile(path, bad);
    ExpectErrorAt(path, c.where);
  }
  EXPECT_THROW(ReadSynthMeta(dir.File("absent.json")), Error);
}

TEST(SynthMetaTest, ViewImagesRoundTrip) {
  ScopedTempDir dir;
  const SynthMeta meta = ExampleMeta();
  const render::SplatOutput images = ExampleImages();
  WriteSynthViewImages(dir.path(), "face_px", images);
  const SynthViewFiles files = SynthViewPaths(dir.path(), "face_px");
  EXPECT_EQ(files.rgb.filename(), "face_px.png");
  EXPECT_EQ(files.depth.filename(), "face_px.depth.exr");
  EXPECT_EQ(files.index.filename(), "face_px.index.exr");
  EXPECT_EQ(files.mask.filename(), "face_px.mask.png");
  // The mask file holds 255 for real pixels.
  EXPECT_EQ(render::ReadColorImage(files.mask.string())(3, 1)[0], 255);
  EXPECT_EQ(render::ReadColorImage(files.mask.string())(2, 3)[0], 0);

  const render::SplatOutput back = LoadSynthView(dir.path(), meta, meta.views[0]);
  EXPECT_EQ(back.rgb.pixels, images.rgb.pixels);
  EXPECT_EQ(back.depth.pixels, images.depth.pixels);
  EXPECT_EQ(back.index.pixels, images.index.pixels);
  EXPECT_EQ(back.mask.pixels, images.mask.pixels);
}

TEST(SynthMetaTest, ViewImagesAreChecked) {
  ScopedTempDir dir;
  const SynthMeta meta = ExampleMeta();
  const SynthViewFiles files = SynthViewPaths(dir.path(), "face_px");
  auto expect_error = [&](const std::filesystem::path& file, const std::string& where) {
    try {
      LoadSynthView(dir.path(), meta, meta.views[0]);
      FAIL() << "no error for " << file;
    } catch (const Error& e) {
      EXPECT_EQ(e.file(), file.string()) << e.what();
      EXPECT_EQ(e.where(), where) << e.what();
    }
  };

  // Missing files.
  expect_error(files.rgb, "");

  // Counts that differ from meta.json's.
  render::SplatOutput images = ExampleImages();
  images.mask(2, 3) = 1;
  WriteSynthViewImages(dir.path(), "face_px", images);
  expect_error(files.mask, "");

  // A point index beyond the scan.
  images = ExampleImages();
  images.index(3, 1) = 1000;
  WriteSynthViewImages(dir.path(), "face_px", images);
  expect_error(files.index, "pixel (3, 1)");

  // A depth without a point.
  images = ExampleImages();
  images.depth(1, 1) = 4.0f;
  WriteSynthViewImages(dir.path(), "face_px", images);
  expect_error(files.index, "pixel (1, 1)");

  // A negative depth.
  images = ExampleImages();
  images.depth(0, 0) = -1.0f;
  WriteSynthViewImages(dir.path(), "face_px", images);
  expect_error(files.depth, "pixel (0, 0)");

  // A mask that is not 0/255.
  WriteSynthViewImages(dir.path(), "face_px", ExampleImages());
  render::Image<uint8_t> grey(4, 4, 0);
  grey(1, 2) = 128;
  render::WriteImage(files.mask.string(), grey);
  expect_error(files.mask, "pixel (1, 2)");

  // An image of another size than the camera's.
  WriteSynthViewImages(dir.path(), "face_px", ExampleImages());
  render::WriteImage(files.depth.string(), render::Image<float>(4, 5, 1.0f));
  expect_error(files.depth, "");
}

}  // namespace
}  // namespace scanmerge::pipeline
