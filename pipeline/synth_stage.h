// `scanmerge synth`: images synthesized from the laser points (Sec. III-B of the paper, "Image
// Synthesis and Matching", first half). Per scan, under synth/<scan>/ (docs/workspace.md):
//  - the ground view: the six faces of a virtual cube at the scan origin, in the scan's own frame
//    (render/cube_map.h), as wide and high as the captured ground images are high;
//  - the aerial view: up to five captured aerial images chosen to cover the scan with an even
//  spread
//    (after [GaoPR18]), each rendered from the scan's points placed by its prior pose,
//    cam_from_scan = cam_from_sfm * sfm_from_scan_prior, with the image's pinhole intrinsics;
// each with colour (laser RGB, or grey from intensity), depth, the index of the laser point that
// won each pixel, holes filled from the nearest real pixel and a mask telling real pixels from
// filled.
//
// All views of a scan are rendered in one pass over its points, chunk by chunk (PLY is streamed;
// no double is held per point), so scans of any size go through; only when aerial views are wanted
// (or grey must be scaled from an unknown intensity range) is the file read once more before, for a
// sample of its points.
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "geom/reconstruction.h"
#include "geom/rigid3.h"
#include "pipeline/scan_set.h"
#include "pipeline/stage.h"
#include "pipeline/synth_meta.h"
#include "pipeline/workspace.h"
#include "render/splat.h"
#include "render/splatter_factory.h"

namespace scanmerge::pipeline {

struct SynthOptions {
  render::SplatBackend backend = render::SplatBackend::kAuto;
  // Side of the cube faces in pixels; 0 takes the height of the captured ground images (the
  // paper's choice), from the COLMAP camera most ground images use.
  int face_size = 0;
  // Aerial views per scan (the paper uses 5); 0 renders the cube only.
  int num_aerial = 5;
  // Which captured images are aerial. With a prefix, those whose name starts with it. Without, an
  // image whose centre lies more than aerial_min_height above the ground stations (the scan priors'
  // median height, along the priors' mean up axis; the priors are levelled). Real workspaces have
  // no naming rule, and drone flights are tens of metres above any laser station.
  std::string aerial_prefix;
  double aerial_min_height = 10.0;  // metres in the SfM frame (metric: it is geo-referenced)
  // An aerial image is a candidate for a scan when at least this share of a sample of the scan's
  // points (placed by the prior) projects into it.
  double min_aerial_coverage = 0.2;
  // Indoor scans (sidecar "indoor": true) lie under a roof that aerial images see and the scan does
  // not: their aerial views would show the room from above. Off unless asked for.
  bool aerial_for_indoor = false;
  // Points sampled from a scan to choose its aerial images.
  int aerial_sample_points = 20000;
  // Nearest-neighbour filling radius in pixels (render/hole_fill.h).
  float hole_fill_radius = 16.0f;
  // Points per chunk read from the scan file.
  int chunk_points = 1 << 22;
  // Threads for splatting and filling; 0 uses every hardware thread. Outputs do not depend on it.
  int threads = 0;

  // Throws std::invalid_argument for a negative or absurd setting.
  void Check() const;
};

// Which captured images are aerial, and how that was decided (for the log and meta.json).
struct ImageRoles {
  std::vector<uint32_t> aerial;  // image ids, ascending
  std::vector<uint32_t> ground;  // image ids, ascending
  std::string rule;              // one line
};

// Classifies the images of the SfM model by options.aerial_prefix, else by their centres' height
// above the scan priors (see SynthOptions). Without any prior (and without a prefix) every image
// counts as ground: no aerial view can be placed then anyway.
ImageRoles ClassifyImages(const geom::Reconstruction& model, std::span<const ScanEntry> scans,
                          const SynthOptions& options);

// The height of the COLMAP camera used by the most ground images (ties: the lower camera id).
// Throws scanmerge::Error naming `sparse_folder` when there is no ground image.
int GroundImageHeight(const geom::Reconstruction& model, const ImageRoles& roles,
                      const std::string& sparse_folder);

// The view of a captured image for splatting a scan placed by sfm_from_scan: cam_from_scan =
// cam_from_sfm * sfm_from_scan, and a PINHOLE camera of the image's size with its camera's fx, fy,
// cx, cy. Distortion is dropped (the splat rule is pinhole); *distorted (when given) says whether
// there was any.
render::SplatView CapturedImageView(const geom::Reconstruction& model, uint32_t image_id,
                                    const geom::Rigid3& sfm_from_scan, bool* distorted = nullptr);

struct AerialCandidate {
  uint32_t image_id = 0;
  double coverage = 0.0;  // share of the sampled scan points inside the image, in front of it
  // Mean of the covered sample points in the SfM frame: the centre of the image's footprint on
  // the scan.
  Eigen::Vector3d footprint_in_sfm = Eigen::Vector3d::Zero();
  // Unit vector from the footprint centre to the camera centre.
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();
};

struct AerialSelection {
  std::vector<AerialCandidate> chosen;  // in the order picked
  int candidates = 0;                   // images with coverage >= min_aerial_coverage
  double best_coverage = 0.0;           // over every aerial image
};

// Chooses up to options.num_aerial of `aerial_ids` for a scan whose sample points are given in its
// own frame and placed by sfm_from_scan (after [GaoPR18]: cover the scan, spread evenly; the
// criterion is described at the definition).
AerialSelection SelectAerialImages(const geom::Reconstruction& model,
                                   std::span<const uint32_t> aerial_ids,
                                   std::span<const Eigen::Vector3f> sample_in_scan,
                                   const geom::Rigid3& sfm_from_scan, const SynthOptions& options);

struct SynthScanSummary {
  std::string scan;
  int64_t points = 0;
  double seconds = 0.0;
  SynthMeta meta;  // what meta.json holds
};

// Synthesizes one scan's views into `folder` (created if needed): the images of every view and
// meta.json. Aerial views need the model, the roles and the scan's prior; without a prior they are
// skipped with a note (and a warning). Throws scanmerge::Error for an unreadable or empty scan and
// for a non-finite coordinate (naming the file and the point).
SynthScanSummary SynthesizeScan(const ScanEntry& scan, const geom::Reconstruction& model,
                                const ImageRoles& roles, int face_size, const SynthOptions& options,
                                render::Splatter* splatter, std::string_view backend_name,
                                const std::filesystem::path& folder);

struct SynthSummary {
  StageOutcome outcome = StageOutcome::kRan;
  std::string backend;  // the splatter used ("cpu", ...); empty when skipped
  int face_size = 0;
  ImageRoles roles;
  std::vector<SynthScanSummary> scans;
};

// The stage: reads sparse/ and scans/, writes synth/ through RunStage (nothing partial is ever
// left), skipping when the manifest says synth/ is up to date unless `force`. Throws
// scanmerge::Error for bad input (missing sparse/ or scans/, a bad scan) and std::runtime_error
// when the backend asked for cannot start.
SynthSummary RunSynth(const Workspace& workspace, const SynthOptions& options, bool force = false);

}  // namespace scanmerge::pipeline
