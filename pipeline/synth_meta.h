// What `scanmerge synth` leaves per scan under synth/<scan>/ (docs/workspace.md): meta.json, which
// names every synthetic view with its camera and cam_from_scan, and per view four images: colour
// (<view>.png), depth (<view>.depth.exr), laser point index (<view>.index.exr) and the mask telling
// real from filled pixels (<view>.mask.png). Later stages (match) read them through this header
// only, so the file names and the checks live in one place.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "geom/camera.h"
#include "geom/rigid3.h"
#include "render/splat.h"

namespace scanmerge::pipeline {

inline constexpr std::string_view kSynthMetaFormat = "scanmerge-synth-1";

enum class SynthViewKind { kCube, kAerial };

// "cube", "aerial".
std::string_view SynthViewKindName(SynthViewKind kind);

struct SynthView {
  std::string name;  // "face_px" .. "face_nz", "aerial_0" .. "aerial_4"
  SynthViewKind kind = SynthViewKind::kCube;
  // The captured image an aerial view was synthesized for (its COLMAP name); none for cube faces.
  std::optional<std::string> image;
  geom::Camera camera;  // PINHOLE
  geom::Rigid3 cam_from_scan;
  int64_t covered = 0;  // real pixels: a laser point landed there
  int64_t filled = 0;   // pixels filled from the nearest real pixel
};

struct SynthMeta {
  std::string scan;
  std::string backend;  // the splatter that rendered the views: "cpu", "osmesa", "egl"
  int64_t points = 0;   // laser points of the scan
  std::vector<SynthView> views;
  // Why views are missing (no prior, no aerial image covers the scan, ...), one line each; an
  // extension of docs/workspace.md's format, optional on reading.
  std::vector<std::string> notes;

  // nullptr when there is no view of that name.
  const SynthView* Find(std::string_view name) const;
};

// synth/<scan>/meta.json, atomically. Throws scanmerge::Error for NaN or infinity anywhere.
void WriteSynthMeta(const std::filesystem::path& path, const SynthMeta& meta);

// Reads and checks meta.json: the format tag, every key's type, cameras (valid, without
// distortion), unit quaternions, unique view names, image names for aerial views and none for cube
// faces, 0 <= covered + filled <= width * height. Throws scanmerge::Error naming the file and the
// key (for example "views[2].camera.params").
SynthMeta ReadSynthMeta(const std::filesystem::path& path);

// The four files of a view in a scan's synth folder.
struct SynthViewFiles {
  std::filesystem::path rgb;    // <view>.png
  std::filesystem::path depth;  // <view>.depth.exr
  std::filesystem::path index;  // <view>.index.exr
  std::filesystem::path mask;   // <view>.mask.png
};
SynthViewFiles SynthViewPaths(const std::filesystem::path& scan_folder, std::string_view view);

// Writes a view's images: colour as PNG, depth as float EXR (+inf where no point), index as EXR
// UINT (index + 1, 0 where no point), mask as PNG (255 where output.mask is 1, else 0).
void WriteSynthViewImages(const std::filesystem::path& scan_folder, std::string_view view,
                          const render::SplatOutput& output);

// Loads a view's four images back as a SplatOutput (mask 1 real, 0 filled or empty) and checks them
// against the view and the scan: every image view.camera's size, mask values 0 or 255, index -1
// exactly where depth is +inf, real pixels with an index, other depths finite and > 0, indices
// below meta.points, and the counts of real and filled pixels equal to covered and filled. Throws
// scanmerge::Error naming the file (and the pixel) that is missing or wrong.
render::SplatOutput LoadSynthView(const std::filesystem::path& scan_folder, const SynthMeta& meta,
                                  const SynthView& view);

}  // namespace scanmerge::pipeline
