#include "pipeline/synth_stage.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <stdexcept>
#include <system_error>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "geom/colmap_io.h"
#include "geom/error.h"
#include "geom/ply.h"
#include "geom/progress.h"
#include "render/cube_map.h"
#include "render/hole_fill.h"

namespace scanmerge::pipeline {
namespace {

namespace fs = std::filesystem;

// A chunk of a scan's points in file order; rgb and intensity are empty when the file has none.
struct PointChunk {
  std::span<const Eigen::Vector3f> xyz;
  std::span<const geom::Rgb8> rgb;
  std::span<const float> intensity;
  int64_t first = 0;  // index of xyz[0] in the scan
};

// The points of a scan, read chunk by chunk as often as asked: a PLY file is streamed afresh on
// every pass, a PTX file (text, one scan read whole by PtxReader anyway) is loaded once.
class ScanPoints {
 public:
  explicit ScanPoints(const ScanEntry& entry) : file_(entry.points_path.string()) {
    if (entry.points_path.extension() == ".ptx") {
      loaded_ = LoadScan(entry);
      count_ = loaded_->points.size();
      has_rgb_ = loaded_->points.HasColors();
      has_intensity_ = loaded_->points.HasIntensity();
    } else {
      const geom::PlyVertexStream stream(file_);
      count_ = stream.remaining();
      const geom::PlyElement* vertex = stream.header().Find("vertex");
      for (const geom::PlyProperty& property : vertex->properties) {
        if (property.name == "red") has_rgb_ = true;
        if (property.name == "intensity" || property.name == "scalar_intensity") {
          has_intensity_ = true;
        }
      }
    }
    if (count_ == 0) throw Error(file_, "", "the scan holds no point");
    constexpr uint64_t kMaxPoints = uint64_t{1} << 31;  // the index maps hold int32 + 1
    if (count_ >= kMaxPoints) {
      throw Error(file_, "", "holds more than 2^31 - 1 points: split the scan");
    }
  }

  uint64_t size() const { return count_; }
  bool has_rgb() const { return has_rgb_; }
  bool has_intensity() const { return has_intensity_; }
  const std::string& file() const { return file_; }

  // fn(const PointChunk&) for every chunk in order. The readers reject non-finite coordinates
  // (naming the point), so every point handed on is finite.
  template <typename Fn>
  void ForEachChunk(size_t chunk_points, const Fn& fn) const {
    if (loaded_) {
      const geom::PointCloud& cloud = loaded_->points;
      for (size_t first = 0; first < cloud.size(); first += chunk_points) {
        const size_t n = std::min(chunk_points, cloud.size() - first);
        PointChunk chunk;
        chunk.xyz = std::span(cloud.xyz).subspan(first, n);
        if (cloud.HasColors()) chunk.rgb = std::span(cloud.rgb).subspan(first, n);
        if (cloud.HasIntensity()) chunk.intensity = std::span(cloud.intensity).subspan(first, n);
        chunk.first = static_cast<int64_t>(first);
        fn(chunk);
      }
      return;
    }
    geom::PlyVertexStream stream(file_);
    geom::PointCloud cloud;
    int64_t first = 0;
    while (stream.Next(chunk_points, &cloud) > 0) {
      fn(PointChunk{cloud.xyz, cloud.rgb, cloud.intensity, first});
      first += static_cast<int64_t>(cloud.size());
    }
    if (static_cast<uint64_t>(first) != count_) {
      throw Error(file_, "", "changed while it was read");
    }
  }

 private:
  std::string file_;
  std::optional<geom::Scan> loaded_;
  uint64_t count_ = 0;
  bool has_rgb_ = false;
  bool has_intensity_ = false;
};

// Grey from laser intensity. PTX intensities are 0..1, so a scan whose intensities all lie there
// is mapped as 0..1; any other range (raw scanner counts) is stretched from its min to its max.
struct GreyScale {
  float low = 0.0f;
  float high = 1.0f;

  uint8_t operator()(float intensity) const {
    const float t = (intensity - low) / (high - low);
    if (!(t > 0.0f)) return 0;  // NaN too
    if (t >= 1.0f) return 255;
    return static_cast<uint8_t>(std::lround(255.0f * t));
  }
};

// What a first pass over a scan finds: a strided sample of its points and its intensity range.
struct ScanSample {
  std::vector<Eigen::Vector3f> points;
  float intensity_min = std::numeric_limits<float>::infinity();
  float intensity_max = -std::numeric_limits<float>::infinity();
};

ScanSample SampleScan(const ScanPoints& points, const std::string& label, int sample_points,
                      size_t chunk_points) {
  ScanSample sample;
  const uint64_t stride = std::max<uint64_t>(
      1, (points.size() + sample_points - 1) / static_cast<uint64_t>(sample_points));
  sample.points.reserve(points.size() / stride + 1);
  geom::Progress progress(label + ": sampling", points.size());
  points.ForEachChunk(chunk_points, [&](const PointChunk& chunk) {
    const uint64_t first = static_cast<uint64_t>(chunk.first);
    for (uint64_t i = (stride - first % stride) % stride; i < chunk.xyz.size(); i += stride) {
      sample.points.push_back(chunk.xyz[i]);
    }
    for (const float value : chunk.intensity) {
      if (!std::isfinite(value)) continue;
      sample.intensity_min = std::min(sample.intensity_min, value);
      sample.intensity_max = std::max(sample.intensity_max, value);
    }
    progress.Add(chunk.xyz.size());
  });
  progress.Finish();
  return sample;
}

GreyScale GreyScaleFor(const ScanSample& sample) {
  GreyScale grey;
  if (!(sample.intensity_min <= sample.intensity_max)) return grey;  // no finite intensity
  if (sample.intensity_min >= 0.0f && sample.intensity_max <= 1.0f) return grey;
  if (sample.intensity_max > sample.intensity_min) {
    grey.low = sample.intensity_min;
    grey.high = sample.intensity_max;
  } else {  // one value: mid grey
    grey.low = sample.intensity_min - 1.0f;
    grey.high = sample.intensity_min + 1.0f;
  }
  return grey;
}

double Median(std::vector<double> values) {
  const size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + mid, values.end());
  return values[mid];
}

std::string Percent(int64_t part, int64_t whole) {
  return fmt::format("{:.1f} %", whole > 0 ? 100.0 * part / whole : 0.0);
}

}  // namespace

void SynthOptions::Check() const {
  if (face_size < 0 || face_size > (1 << 14)) {
    throw std::invalid_argument("SynthOptions: face_size must be 0 (auto) or 1 to 16384");
  }
  if (num_aerial < 0 || num_aerial > 64) {
    throw std::invalid_argument("SynthOptions: num_aerial must be 0 to 64");
  }
  if (!(aerial_min_height >= 0.0 && std::isfinite(aerial_min_height))) {
    throw std::invalid_argument("SynthOptions: aerial_min_height must be finite and >= 0");
  }
  if (!(min_aerial_coverage > 0.0 && min_aerial_coverage <= 1.0)) {
    throw std::invalid_argument("SynthOptions: min_aerial_coverage must be in (0, 1]");
  }
  if (aerial_sample_points < 1 || aerial_sample_points > 10'000'000) {
    throw std::invalid_argument("SynthOptions: aerial_sample_points must be 1 to 10^7");
  }
  if (!(hole_fill_radius >= 0.0f)) {
    throw std::invalid_argument("SynthOptions: hole_fill_radius must be >= 0");
  }
  if (chunk_points < 1) throw std::invalid_argument("SynthOptions: chunk_points must be >= 1");
  if (threads < 0) throw std::invalid_argument("SynthOptions: threads must be >= 0");
}

ImageRoles ClassifyImages(const geom::Reconstruction& model, std::span<const ScanEntry> scans,
                          const SynthOptions& options) {
  ImageRoles roles;
  std::vector<uint32_t> ids;
  for (const geom::Image& image : model.images) ids.push_back(image.image_id);
  std::sort(ids.begin(), ids.end());
  if (!options.aerial_prefix.empty()) {
    for (const uint32_t id : ids) {
      const bool aerial = model.images.Find(id)->name.starts_with(options.aerial_prefix);
      (aerial ? roles.aerial : roles.ground).push_back(id);
    }
    roles.rule = "aerial: image name starts with \"" + options.aerial_prefix + "\"";
    return roles;
  }
  Eigen::Vector3d up = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> stations;
  for (const ScanEntry& scan : scans) {
    if (!scan.sfm_from_scan_prior) continue;
    up += scan.sfm_from_scan_prior->rotation * Eigen::Vector3d::UnitZ();
    stations.push_back(scan.sfm_from_scan_prior->translation);
  }
  if (stations.empty() || up.norm() < 1e-9) {
    roles.ground = ids;
    roles.rule = "no scan has a prior pose: every image counts as ground";
    return roles;
  }
  up.normalize();
  std::vector<double> heights;
  for (const Eigen::Vector3d& station : stations) heights.push_back(up.dot(station));
  const double station_height = Median(heights);
  for (const uint32_t id : ids) {
    const double height = up.dot(model.images.Find(id)->cam_from_world.Origin()) - station_height;
    (height > options.aerial_min_height ? roles.aerial : roles.ground).push_back(id);
  }
  roles.rule = fmt::format(
      "aerial: camera centre more than {:g} m above the scan stations (median height {:.2f} m "
      "along "
      "the priors' up axis)",
      options.aerial_min_height, station_height);
  return roles;
}

int GroundImageHeight(const geom::Reconstruction& model, const ImageRoles& roles,
                      const std::string& sparse_folder) {
  std::map<uint32_t, int> uses;  // by camera id, ascending
  for (const uint32_t id : roles.ground) ++uses[model.images.Find(id)->camera_id];
  if (uses.empty()) {
    throw Error(sparse_folder, "",
                "has no ground image to take the cube face size from (" + roles.rule +
                    "): give the face size");
  }
  uint32_t best = uses.begin()->first;
  for (const auto& [camera_id, count] : uses) {
    if (count > uses[best]) best = camera_id;
  }
  return static_cast<int>(model.cameras.Find(best)->height);
}

render::SplatView CapturedImageView(const geom::Reconstruction& model, uint32_t image_id,
                                    const geom::Rigid3& sfm_from_scan, bool* distorted) {
  const geom::Image& image = *model.images.Find(image_id);
  const geom::Camera& camera = *model.cameras.Find(image.camera_id);
  if (distorted != nullptr) *distorted = camera.HasDistortion();
  render::SplatView view;
  view.camera =
      geom::Camera::Pinhole(camera.camera_id, camera.width, camera.height, camera.FocalX(),
                            camera.FocalY(), camera.PrincipalX(), camera.PrincipalY());
  view.cam_from_scan = image.cam_from_world * sfm_from_scan;
  return view;
}

// The selection, after [GaoPR18] ("select aerial images to properly cover the laser scan with
// relatively even distribution"). Each aerial image's footprint on the scan is measured on a
// sample of its points placed by the prior: the share of them in front of the camera and inside
// the image (its coverage; occlusion is left to the z-buffer) and their mean (the footprint
// centre). Images covering at least min_aerial_coverage are candidates. The first pick is the one
// covering most; every further pick maximizes coverage x spread, where spread is the least
// distance to an image already picked, measured as the angle between the viewing directions
// (footprint centre to camera centre, radians) plus the distance between the footprint centres
// in units of the scan sample's RMS radius. So the picks cover the scan well and come from
// different sides and look at different parts of it, rather than five neighbours of one flight
// line. Ties go to the lower image id.
AerialSelection SelectAerialImages(const geom::Reconstruction& model,
                                   std::span<const uint32_t> aerial_ids,
                                   std::span<const Eigen::Vector3f> sample_in_scan,
                                   const geom::Rigid3& sfm_from_scan, const SynthOptions& options) {
  AerialSelection selection;
  if (sample_in_scan.empty() || options.num_aerial == 0) return selection;
  std::vector<Eigen::Vector3d> sample_in_sfm;
  sample_in_sfm.reserve(sample_in_scan.size());
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3f& p : sample_in_scan) {
    sample_in_sfm.push_back(sfm_from_scan * p.cast<double>());
    centroid += sample_in_sfm.back();
  }
  centroid /= static_cast<double>(sample_in_sfm.size());
  double radius2 = 0.0;
  for (const Eigen::Vector3d& p : sample_in_sfm) radius2 += (p - centroid).squaredNorm();
  const double radius = std::max(std::sqrt(radius2 / sample_in_sfm.size()), 1e-6);

  std::vector<uint32_t> ids(aerial_ids.begin(), aerial_ids.end());
  std::sort(ids.begin(), ids.end());
  std::vector<AerialCandidate> candidates;
  for (const uint32_t id : ids) {
    const geom::Image& image = *model.images.Find(id);
    const geom::Camera& camera = *model.cameras.Find(image.camera_id);
    const double fx = camera.FocalX(), fy = camera.FocalY();
    const double cx = camera.PrincipalX(), cy = camera.PrincipalY();
    const double w = static_cast<double>(camera.width), h = static_cast<double>(camera.height);
    int64_t inside = 0;
    Eigen::Vector3d footprint = Eigen::Vector3d::Zero();
    for (const Eigen::Vector3d& p : sample_in_sfm) {
      const Eigen::Vector3d q = image.cam_from_world * p;
      if (!(q.z() > 0.0)) continue;
      const double u = fx * q.x() / q.z() + cx, v = fy * q.y() / q.z() + cy;
      if (u >= 0.0 && u <= w && v >= 0.0 && v <= h) {
        ++inside;
        footprint += p;
      }
    }
    const double coverage = static_cast<double>(inside) / sample_in_sfm.size();
    selection.best_coverage = std::max(selection.best_coverage, coverage);
    if (inside == 0 || coverage < options.min_aerial_coverage) continue;
    AerialCandidate candidate;
    candidate.image_id = id;
    candidate.coverage = coverage;
    candidate.footprint_in_sfm = footprint / static_cast<double>(inside);
    const Eigen::Vector3d to_camera = image.cam_from_world.Origin() - candidate.footprint_in_sfm;
    if (to_camera.norm() > 0.0) candidate.direction = to_camera.normalized();
    candidates.push_back(candidate);
  }
  selection.candidates = static_cast<int>(candidates.size());

  std::vector<bool> taken(candidates.size(), false);
  while (static_cast<int>(selection.chosen.size()) < options.num_aerial) {
    int best = -1;
    double best_score = 0.0;
    for (size_t i = 0; i < candidates.size(); ++i) {
      if (taken[i]) continue;
      double spread = std::numeric_limits<double>::infinity();
      for (const AerialCandidate& picked : selection.chosen) {
        const double angle =
            std::acos(std::clamp(candidates[i].direction.dot(picked.direction), -1.0, 1.0));
        const double offset =
            (candidates[i].footprint_in_sfm - picked.footprint_in_sfm).norm() / radius;
        spread = std::min(spread, angle + offset);
      }
      const double score =
          selection.chosen.empty() ? candidates[i].coverage : candidates[i].coverage * spread;
      if (score > best_score) {
        best = static_cast<int>(i);
        best_score = score;
      }
    }
    if (best < 0) break;  // none left, or only duplicates of picked views
    taken[best] = true;
    selection.chosen.push_back(candidates[best]);
  }
  return selection;
}

SynthScanSummary SynthesizeScan(const ScanEntry& scan, const geom::Reconstruction& model,
                                const ImageRoles& roles, int face_size, const SynthOptions& options,
                                render::Splatter* splatter, std::string_view backend_name,
                                const fs::path& folder) {
  options.Check();
  const auto start = std::chrono::steady_clock::now();
  const ScanPoints points(scan);
  const size_t chunk_points = static_cast<size_t>(options.chunk_points);
  SynthScanSummary summary;
  summary.scan = scan.name;
  summary.points = static_cast<int64_t>(points.size());
  SynthMeta& meta = summary.meta;
  meta.scan = scan.name;
  meta.backend = std::string(backend_name);
  meta.points = summary.points;
  auto note = [&](const std::string& text) {
    spdlog::warn("synth {}: {}", scan.name, text);
    meta.notes.push_back(text);
  };

  bool aerial_wanted = options.num_aerial > 0;
  if (aerial_wanted && !scan.sfm_from_scan_prior) {
    note("no sfm_from_scan_prior (scans/" + scan.name + ".json): aerial views skipped");
    aerial_wanted = false;
  }
  if (aerial_wanted && scan.indoor && !options.aerial_for_indoor) {
    note("indoor scan: aerial views skipped (aerial images see the roof above its points)");
    aerial_wanted = false;
  }
  if (aerial_wanted && roles.aerial.empty()) {
    note("the SfM model has no aerial image (" + roles.rule + "): aerial views skipped");
    aerial_wanted = false;
  }
  const bool need_grey_range = !points.has_rgb() && points.has_intensity();
  ScanSample sample;
  if (aerial_wanted || need_grey_range) {
    sample = SampleScan(points, "synth " + scan.name, options.aerial_sample_points, chunk_points);
  }
  const GreyScale grey = GreyScaleFor(sample);
  // A scan without laser colour is still usable (its geometry registers); the views say how they
  // were coloured, since SIFT finds little on them.
  if (!points.has_rgb() && points.has_intensity()) {
    note(
        fmt::format("no laser colour: the views are grey from the intensity ({:g} to {:g} as "
                    "black to white)",
                    grey.low, grey.high));
  } else if (!points.has_rgb()) {
    note(
        "no laser colour or intensity: the views are uniform grey 128, with little for SIFT to "
        "match");
  }

  std::vector<render::SplatView> views = render::CubeMapViews(face_size);
  for (const render::CubeFace face : render::kCubeFaces) {
    SynthView view;
    view.name = "face_" + std::string(render::CubeFaceName(face));
    view.kind = SynthViewKind::kCube;
    view.camera = views[static_cast<int>(face)].camera;
    view.cam_from_scan = views[static_cast<int>(face)].cam_from_scan;
    meta.views.push_back(view);
  }
  if (aerial_wanted) {
    const AerialSelection selection =
        SelectAerialImages(model, roles.aerial, sample.points, *scan.sfm_from_scan_prior, options);
    if (selection.chosen.empty()) {
      note(fmt::format(
          "no aerial image covers the scan (best: {:.1f} % of its points, {:.1f} % needed): aerial "
          "views skipped",
          100.0 * selection.best_coverage, 100.0 * options.min_aerial_coverage));
    } else if (static_cast<int>(selection.chosen.size()) < options.num_aerial) {
      note(fmt::format("only {} aerial image(s) cover the scan ({} asked for)",
                       selection.chosen.size(), options.num_aerial));
    }
    for (size_t k = 0; k < selection.chosen.size(); ++k) {
      bool distorted = false;
      const uint32_t image_id = selection.chosen[k].image_id;
      views.push_back(CapturedImageView(model, image_id, *scan.sfm_from_scan_prior, &distorted));
      SynthView view;
      view.name = "aerial_" + std::to_string(k);
      view.kind = SynthViewKind::kAerial;
      view.image = model.images.Find(image_id)->name;
      view.camera = views.back().camera;
      view.cam_from_scan = views.back().cam_from_scan;
      meta.views.push_back(view);
      if (distorted) {
        note(view.name + ": camera " + std::to_string(view.camera.camera_id) +
             " has lens distortion; the view is its undistorted pinhole (fx, fy, cx, cy)");
      }
    }
  }

  std::vector<render::SplatOutput> outputs;
  splatter->Begin(views, &outputs);
  {
    geom::Progress progress("synth " + scan.name + ": " + std::to_string(views.size()) + " views",
                            points.size());
    std::vector<geom::Rgb8> colors;
    points.ForEachChunk(chunk_points, [&](const PointChunk& chunk) {
      std::span<const geom::Rgb8> rgb = chunk.rgb;
      if (rgb.empty()) {
        colors.resize(chunk.xyz.size());
        for (size_t i = 0; i < colors.size(); ++i) {
          const uint8_t g = chunk.intensity.empty() ? 128 : grey(chunk.intensity[i]);
          colors[i] = {g, g, g};
        }
        rgb = colors;
      }
      splatter->Add(chunk.xyz, rgb, chunk.first);
      progress.Add(chunk.xyz.size());
    });
    progress.Finish();
  }
  splatter->Finish();

  std::error_code error;
  fs::create_directories(folder, error);
  if (error) throw Error(folder.string(), "", "cannot create: " + error.message());
  render::HoleFillOptions fill;
  fill.max_radius = options.hole_fill_radius;
  fill.threads = options.threads;
  for (size_t i = 0; i < views.size(); ++i) {
    const render::HoleFillSummary filled = render::FillHoles(fill, &outputs[i]);
    meta.views[i].covered = filled.real;
    meta.views[i].filled = filled.filled;
    WriteSynthViewImages(folder, meta.views[i].name, outputs[i]);
  }
  WriteSynthMeta(folder / "meta.json", meta);
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  for (const SynthView& view : meta.views) {
    const int64_t pixels = static_cast<int64_t>(view.camera.width * view.camera.height);
    spdlog::info("synth {}: {}{} covered {}, filled {}", scan.name, view.name,
                 view.image ? " (" + *view.image + ")" : std::string(),
                 Percent(view.covered, pixels), Percent(view.filled, pixels));
  }
  spdlog::info("synth {}: {} points, {} views in {:.2f} s ({:.1f} Mpts/s)", scan.name,
               summary.points, meta.views.size(), summary.seconds,
               summary.points / std::max(summary.seconds, 1e-9) * 1e-6);
  return summary;
}

SynthSummary RunSynth(const Workspace& workspace, const SynthOptions& options, bool force) {
  options.Check();
  const fs::path sparse = workspace.sparse();
  if (!fs::is_directory(sparse)) {
    throw Error(sparse.string(), "",
                "missing: synth needs the SfM model (the captured images' cameras and poses)");
  }
  const std::vector<ScanEntry> scans = ListScans(workspace);
  const geom::Reconstruction model = geom::ReadColmapModel(sparse.string());
  SynthSummary summary;
  summary.roles = ClassifyImages(model, scans, options);
  summary.face_size = options.face_size > 0
                          ? options.face_size
                          : GroundImageHeight(model, summary.roles, sparse.string());
  spdlog::info("synth: {} scan(s), cube faces {} px, {} aerial / {} ground images ({})",
               scans.size(), summary.face_size, summary.roles.aerial.size(),
               summary.roles.ground.size(), summary.roles.rule);

  StageSpec spec;
  spec.name = "synth";
  spec.parameters = {{"backend", render::SplatBackendName(options.backend)},
                     {"face_size", summary.face_size},
                     {"num_aerial", options.num_aerial},
                     {"aerial_prefix", options.aerial_prefix},
                     {"aerial_min_height", options.aerial_min_height},
                     {"min_aerial_coverage", options.min_aerial_coverage},
                     {"aerial_for_indoor", options.aerial_for_indoor},
                     {"aerial_sample_points", options.aerial_sample_points},
                     {"hole_fill_radius", std::isfinite(options.hole_fill_radius)
                                              ? nlohmann::json(options.hole_fill_radius)
                                              : nlohmann::json("inf")}};
  spec.inputs = {"scans", "sparse"};
  spec.output = "synth";
  summary.outcome = RunStage(workspace, spec, force, [&](const fs::path& staging) {
    render::SplatOptions splat;
    splat.threads = options.threads;
    render::SplatBackend chosen = options.backend;
    const std::unique_ptr<render::Splatter> splatter =
        render::CreateSplatter(options.backend, splat, &chosen);
    summary.backend = std::string(render::SplatBackendName(chosen));
    for (const ScanEntry& scan : scans) {
      summary.scans.push_back(SynthesizeScan(scan, model, summary.roles, summary.face_size, options,
                                             splatter.get(), summary.backend, staging / scan.name));
    }
  });
  return summary;
}

}  // namespace scanmerge::pipeline
