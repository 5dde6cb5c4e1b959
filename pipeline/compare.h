// Render-and-compare, for debugging an alignment by eye: the laser points of every scan, placed by
// the best transform the workspace has (merged, else coarse, else prior: PlaceScans), splatted
// (render/splatter_factory.h) into one captured camera of the SfM model (merged/sparse, else
// sparse/) made an undistorted pinhole with the same focal lengths and principal point, beside the
// captured image undistorted the same way. Small holes between splatted points are filled
// (render/hole_fill.h) so that the rendering reads as a picture. Written under `out`
// (export/compare/ by default), with <stem> the image name with '/' turned into '_':
//   <stem>.captured.png        the captured image, undistorted
//   <stem>.rendered.png        the laser points seen from the camera
//   <stem>.rendered.depth.exr  their depth (metres; +inf where none)
//   <stem>.side_by_side.png    captured | rendered
//   <stem>.overlay.png         50/50 blend where the laser saw something, the captured image
//   elsewhere <stem>.residual.png        HeatColor of the largest channel difference (full scale
//                              max_residual levels) where the laser saw something; black elsewhere
//   <stem>.json                the figures below
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "pipeline/export_stage.h"
#include "pipeline/workspace.h"
#include "render/image.h"
#include "render/splatter_factory.h"

namespace scanmerge::pipeline {

struct CompareOptions {
  std::string image;  // the captured image's name in the SfM model
  render::SplatBackend backend = render::SplatBackend::kCpu;
  std::filesystem::path out;   // empty: <workspace>/export/compare
  float fill_radius = 3.0f;    // pixels
  double max_residual = 96.0;  // colour levels at the top of the residual heat map
  // Throws scanmerge::Error (where "--image", "--fill-radius", ...) for an empty image name, a
  // negative or non-finite radius or a max_residual <= 0.
  void Check() const;
};

struct CompareSummary {
  std::string image;
  std::string backend;  // the one that ran
  int width = 0;
  int height = 0;
  int64_t laser_points = 0;
  int64_t covered = 0;  // pixels a laser point landed on
  int64_t filled = 0;   // pixels filled from a near one
  // Over covered and filled pixels: mean absolute colour difference (levels, all channels).
  double mae = 0.0;
  std::vector<ScanPlacement> placements;
  std::vector<std::string> files;  // written, absolute
};

// Throws scanmerge::Error for an image not in the model, a missing or unreadable captured image, an
// image whose size is not the camera's, and for bad scans (ListScans, LoadScan).
CompareSummary RunCompare(const Workspace& workspace, const CompareOptions& options);

// The captured image resampled into `pinhole` (same size): each pixel centre's ray, distorted by
// `camera`, sampled bilinearly (edge pixels clamped). Identity when `camera` has no distortion.
render::Image<geom::Rgb8> Undistort(const render::Image<geom::Rgb8>& image,
                                    const geom::Camera& camera, const geom::Camera& pinhole);

}  // namespace scanmerge::pipeline
