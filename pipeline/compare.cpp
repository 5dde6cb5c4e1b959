#include "pipeline/compare.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>

#include "geom/colmap_io.h"
#include "geom/error.h"
#include "pipeline/json_io.h"
#include "pipeline/scan_set.h"
#include "render/hole_fill.h"
#include "render/image_diff.h"
#include "render/image_io.h"

namespace scanmerge::pipeline {
namespace {

namespace fs = std::filesystem;

geom::Camera PinholeOf(const geom::Camera& camera) {
  return geom::Camera::Pinhole(camera.camera_id, camera.width, camera.height, camera.FocalX(),
                               camera.FocalY(), camera.PrincipalX(), camera.PrincipalY());
}

std::string Stem(const std::string& image_name) {
  std::string stem = fs::path(image_name).replace_extension().string();
  std::replace(stem.begin(), stem.end(), '/', '_');
  return stem;
}

}  // namespace

void CompareOptions::Check() const {
  if (image.empty()) throw Error("", "--image", "expected an image name of the SfM model");
  if (!(fill_radius >= 0.0f && std::isfinite(fill_radius))) {
    throw Error("", "--fill-radius", "expected a finite number >= 0");
  }
  if (!(max_residual > 0.0 && std::isfinite(max_residual))) {
    throw Error("", "--max-residual", "expected a finite number > 0");
  }
}

render::Image<geom::Rgb8> Undistort(const render::Image<geom::Rgb8>& image,
                                    const geom::Camera& camera, const geom::Camera& pinhole) {
  if (!camera.HasDistortion()) return image;
  render::Image<geom::Rgb8> out(image.width, image.height, {0, 0, 0});
  for (int y = 0; y < out.height; ++y) {
    for (int x = 0; x < out.width; ++x) {
      const Eigen::Vector2d xy = pinhole.CamFromImg(Eigen::Vector2d(x + 0.5, y + 0.5));
      const Eigen::Vector2d source = camera.ImgFromCam(Eigen::Vector3d(xy.x(), xy.y(), 1.0));
      // Bilinear between the pixel centres around the source point.
      const double sx = std::clamp(source.x() - 0.5, 0.0, image.width - 1.0);
      const double sy = std::clamp(source.y() - 0.5, 0.0, image.height - 1.0);
      if (!std::isfinite(sx) || !std::isfinite(sy)) continue;
      const int x0 = std::min(static_cast<int>(sx), image.width - 1);
      const int y0 = std::min(static_cast<int>(sy), image.height - 1);
      const int x1 = std::min(x0 + 1, image.width - 1), y1 = std::min(y0 + 1, image.height - 1);
      const double fx = sx - x0, fy = sy - y0;
      geom::Rgb8 pixel;
      for (int c = 0; c < 3; ++c) {
        const double top = image(x0, y0)[c] * (1 - fx) + image(x1, y0)[c] * fx;
        const double bottom = image(x0, y1)[c] * (1 - fx) + image(x1, y1)[c] * fx;
        pixel[c] = static_cast<uint8_t>(std::lround(top * (1 - fy) + bottom * fy));
      }
      out(x, y) = pixel;
    }
  }
  return out;
}

CompareSummary RunCompare(const Workspace& workspace, const CompareOptions& options) {
  options.Check();
  CompareSummary summary;
  summary.image = options.image;
  const fs::path model_dir = ModelFolder(workspace);
  const geom::Reconstruction model = geom::ReadColmapModel(model_dir.string());
  const geom::Image* image = nullptr;
  for (const geom::Image& candidate : model.images) {
    if (candidate.name == options.image) image = &candidate;
  }
  if (image == nullptr) {
    throw Error(model_dir.string(), "--image", "no image named \"" + options.image + "\"");
  }
  const geom::Camera* camera = model.cameras.Find(image->camera_id);
  if (camera == nullptr) {
    throw Error(model_dir.string(), "image " + std::to_string(image->image_id), "camera missing");
  }
  const fs::path image_path = workspace.images() / image->name;
  const render::Image<geom::Rgb8> captured_raw = render::ReadColorImage(image_path.string());
  if (static_cast<uint64_t>(captured_raw.width) != camera->width ||
      static_cast<uint64_t>(captured_raw.height) != camera->height) {
    throw Error(image_path.string(), "",
                "image is " + std::to_string(captured_raw.width) + "x" +
                    std::to_string(captured_raw.height) + ", its camera " +
                    std::to_string(camera->width) + "x" + std::to_string(camera->height));
  }
  const geom::Camera pinhole = PinholeOf(*camera);
  const render::Image<geom::Rgb8> captured = Undistort(captured_raw, *camera, pinhole);
  summary.width = captured.width;
  summary.height = captured.height;

  // Every scan's points in the SfM frame, splatted into the one view.
  const std::vector<ScanEntry> entries = ListScans(workspace);
  summary.placements = PlaceScans(workspace, entries);
  render::SplatOptions splat_options;
  render::SplatBackend chosen = options.backend;
  std::unique_ptr<render::Splatter> splatter;
  try {
    splatter = render::CreateSplatter(options.backend, splat_options, &chosen);
  } catch (const std::runtime_error& e) {
    throw Error("", "--backend", e.what());
  }
  summary.backend = std::string(render::SplatBackendName(chosen));
  const std::vector<render::SplatView> views = {{pinhole, image->cam_from_world}};
  std::vector<render::SplatOutput> outputs;
  splatter->Begin(views, &outputs);
  int64_t first_index = 0;
  for (size_t s = 0; s < entries.size(); ++s) {
    const geom::Scan scan = LoadScan(entries[s]);
    const geom::Sim3& sfm_from_scan = summary.placements[s].sfm_from_scan;
    std::vector<Eigen::Vector3f> points(scan.size());
    for (size_t i = 0; i < scan.size(); ++i) {
      points[i] = (sfm_from_scan * scan.points.xyz[i].cast<double>()).cast<float>();
    }
    std::vector<geom::Rgb8> colors =
        scan.points.HasColors() ? scan.points.rgb
                                : std::vector<geom::Rgb8>(scan.size(), geom::Rgb8{160, 160, 160});
    splatter->Add(points, colors, first_index);
    first_index += static_cast<int64_t>(scan.size());
  }
  const render::SplatSummary splat = splatter->Finish();
  summary.laser_points = splat.points;
  summary.covered = splat.covered;
  render::SplatOutput& rendered = outputs[0];
  render::HoleFillOptions fill_options;
  fill_options.max_radius = options.fill_radius;
  summary.filled = render::FillHoles(fill_options, &rendered).filled;

  // The pictures.
  const int w = captured.width, h = captured.height;
  render::Image<geom::Rgb8> side(2 * w, h, {0, 0, 0}), overlay = captured,
                                                       residual(w, h, {0, 0, 0});
  double sum = 0.0;
  int64_t seen = 0;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      side(x, y) = captured(x, y);
      side(w + x, y) = rendered.rgb(x, y);
      if (!std::isfinite(rendered.depth(x, y))) continue;
      int largest = 0;
      for (int c = 0; c < 3; ++c) {
        const int a = captured(x, y)[c], b = rendered.rgb(x, y)[c];
        overlay(x, y)[c] = static_cast<uint8_t>((a + b + 1) / 2);
        largest = std::max(largest, std::abs(a - b));
        sum += std::abs(a - b);
      }
      residual(x, y) = render::HeatColor(largest / options.max_residual);
      ++seen;
    }
  }
  summary.mae = seen > 0 ? sum / (3.0 * seen) : 0.0;

  const fs::path out = options.out.empty() ? workspace.exports() / "compare" : options.out;
  fs::create_directories(out);
  const std::string stem = (out / Stem(image->name)).string();
  auto write = [&](const std::string& path, const auto& picture) {
    render::WriteImage(path, picture);
    summary.files.push_back(fs::absolute(path).string());
  };
  write(stem + ".captured.png", captured);
  write(stem + ".rendered.png", rendered.rgb);
  write(stem + ".rendered.depth.exr", rendered.depth);
  write(stem + ".side_by_side.png", side);
  write(stem + ".overlay.png", overlay);
  write(stem + ".residual.png", residual);
  nlohmann::json placements = nlohmann::json::array();
  for (const ScanPlacement& placement : summary.placements) {
    placements.push_back({{"scan", placement.scan},
                          {"transform_source", PlacementSourceName(placement.source)},
                          {"sfm_from_scan", Sim3ToJson(placement.sfm_from_scan)}});
  }
  WriteJsonFile(stem + ".json", {{"format", "scanmerge-compare-1"},
                                 {"image", image->name},
                                 {"image_id", image->image_id},
                                 {"model", model_dir.lexically_relative(workspace.root()).string()},
                                 {"backend", summary.backend},
                                 {"camera", CameraToJson(pinhole)},
                                 {"distorted", camera->HasDistortion()},
                                 {"laser_points", summary.laser_points},
                                 {"covered_pixels", summary.covered},
                                 {"filled_pixels", summary.filled},
                                 {"mae_levels", summary.mae},
                                 {"placements", placements}});
  summary.files.push_back(fs::absolute(stem + ".json").string());
  return summary;
}

}  // namespace scanmerge::pipeline
