#include "pipeline/match_stage.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <chrono>
#include <cmath>
#include <deque>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <stdexcept>

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <Eigen/Eigenvalues>

#include "geom/colmap_io.h"
#include "geom/error.h"
#include "geom/ply.h"
#include "geom/progress.h"
#include "geom/reconstruction.h"
#include "pipeline/correspondences.h"
#include "pipeline/match_figures.h"
#include "pipeline/scan_set.h"
#include "pipeline/synth_meta.h"
#include "render/image_io.h"
#include "render/ray_caster.h"

namespace scanmerge::pipeline {
namespace {

namespace fs = std::filesystem;

constexpr double kDeg = M_PI / 180.0;

// SIFT of captured images, computed once per image within a run, oldest dropped first.
class CapturedFeatureCache {
 public:
  CapturedFeatureCache(fs::path images, const SiftOptions& sift, int capacity)
      : images_(std::move(images)), sift_(sift), capacity_(static_cast<size_t>(capacity)) {}

  // The image's features at `scale` (see DetectSift).
  const FeatureSet& Get(const geom::Image& image, const geom::Camera& camera, double scale) {
    const Key key{image.image_id, scale};
    auto it = cache_.find(key);
    if (it != cache_.end()) return *it->second;
    const fs::path path = images_ / image.name;
    if (!fs::exists(path)) {
      throw Error(path.string(), "",
                  fmt::format("missing: the SfM model lists it as image {}", image.image_id));
    }
    const render::Image<geom::Rgb8> pixels = render::ReadColorImage(path.string());
    if (pixels.width != static_cast<int>(camera.width) ||
        pixels.height != static_cast<int>(camera.height)) {
      throw Error(
          path.string(), "",
          fmt::format("{} x {} pixels, but image {} of the SfM model has camera {} of {} x {}",
                      pixels.width, pixels.height, image.image_id, camera.camera_id, camera.width,
                      camera.height));
    }
    auto features = std::make_shared<FeatureSet>(DetectSift(pixels, sift_, scale));
    if (order_.size() >= capacity_) {
      cache_.erase(order_.front());
      order_.pop_front();
    }
    order_.push_back(key);
    return *cache_.emplace(key, std::move(features)).first->second;
  }

 private:
  fs::path images_;
  SiftOptions sift_;
  using Key = std::pair<uint32_t, double>;
  size_t capacity_;
  std::map<Key, std::shared_ptr<FeatureSet>> cache_;
  std::deque<Key> order_;
};

// The viewing direction (camera +z) of a pose, in the world frame.
Eigen::Vector3d ViewingDirection(const geom::Rigid3& cam_from_world) {
  return cam_from_world.rotation.inverse() * Eigen::Vector3d::UnitZ();
}

struct PairTask {
  const SynthView* view = nullptr;
  const geom::Image* image = nullptr;
};

// The captured images each synthetic view is matched with (see match_stage.h).
std::vector<PairTask> SelectPairs(const SynthMeta& meta, const ScanEntry& entry,
                                  const geom::Reconstruction& model,
                                  const std::map<std::string, const geom::Image*>& by_name,
                                  const MatchStageOptions& options, const std::string& meta_file) {
  std::vector<PairTask> tasks;
  std::vector<const geom::Image*> aerial_images;
  for (size_t i = 0; i < meta.views.size(); ++i) {
    const SynthView& view = meta.views[i];
    if (view.kind != SynthViewKind::kAerial) continue;
    const auto it = by_name.find(*view.image);
    if (it == by_name.end()) {
      throw Error(meta_file, "views[" + std::to_string(i) + "].image",
                  "image \"" + *view.image + "\" is not in the SfM model");
    }
    aerial_images.push_back(it->second);
    tasks.push_back({&view, it->second});
  }
  if (!entry.sfm_from_scan_prior) {
    spdlog::warn("match: scan {} has no prior pose (scans/{}.json): no ground-view pairs",
                 entry.name, entry.name);
    return tasks;
  }
  const geom::Rigid3& sfm_from_scan = *entry.sfm_from_scan_prior;
  const double cos_max = std::cos(options.max_angle_deg * kDeg);
  for (const SynthView& view : meta.views) {
    if (view.kind != SynthViewKind::kCube) continue;
    // The face camera's centre and viewing direction, in the scan frame and then the SfM frame.
    const geom::Rigid3 scan_from_cam = view.cam_from_scan.Inverse();
    const Eigen::Vector3d centre = sfm_from_scan * scan_from_cam.translation;
    const Eigen::Vector3d direction =
        sfm_from_scan.rotation * (scan_from_cam.rotation * Eigen::Vector3d::UnitZ());
    for (const geom::Image& image : model.images) {
      if (std::find(aerial_images.begin(), aerial_images.end(), &image) != aerial_images.end()) {
        continue;
      }
      if ((image.cam_from_world.Origin() - centre).norm() > options.max_distance) continue;
      if (ViewingDirection(image.cam_from_world).dot(direction) < cos_max) continue;
      tasks.push_back({&view, &image});
    }
  }
  // A scan whose prior is far from every ground image (a wrong sidecar, another site) gets no
  // pairs; register then leaves it out, and the warning says why here.
  double nearest = std::numeric_limits<double>::infinity();
  for (const geom::Image& image : model.images) {
    if (std::find(aerial_images.begin(), aerial_images.end(), &image) != aerial_images.end()) {
      continue;
    }
    nearest = std::min(nearest, (image.cam_from_world.Origin() - sfm_from_scan.translation).norm());
  }
  if (nearest > options.max_distance) {
    spdlog::warn(
        "match: scan {}: no captured ground image within {} m of its prior origin "
        "(nearest {:.1f} m): no ground-view pairs",
        entry.name, options.max_distance, nearest);
  }
  return tasks;
}

// The nearest observed track point within `radius` pixels of xy, or nullopt.
std::optional<uint64_t> NearestTrackPoint(const geom::Image& image, const Eigen::Vector2d& xy,
                                          double radius) {
  double best = radius * radius;
  std::optional<uint64_t> found;
  for (const geom::Point2D& p : image.points2D) {
    if (!p.HasPoint3D()) continue;
    const double d2 = (p.xy - xy).squaredNorm();
    if (d2 <= best) {
      best = d2;
      found = p.point3D_id;
    }
  }
  return found;
}

struct PairResult {
  ViewImagePair pair;
  std::vector<Correspondence> correspondences;
};

// Matches one pair and lifts its verified matches; appends nothing it cannot lift.
PairResult MatchPair(const PairTask& task, const FeatureSet& synthetic,
                     const render::SplatOutput& view_images, const FeatureSet& captured,
                     const geom::Reconstruction& model, const geom::Camera& camera,
                     const geom::Scan& scan, const render::RayCaster* mesh,
                     const MatchStageOptions& options) {
  PairResult result;
  ViewImagePair& pair = result.pair;
  pair.view = task.view->name;
  pair.image = task.image->name;
  pair.image_id = task.image->image_id;
  pair.keypoints_synthetic = static_cast<int>(synthetic.size());
  pair.keypoints_captured = static_cast<int>(captured.size());
  MatchSummary summary;
  const std::vector<FeatureMatch> matches =
      MatchAndVerify(synthetic, captured, options.matching, &summary);
  pair.raw = summary.raw;
  pair.verified = summary.verified;

  const CorrespondenceKind kind = task.view->kind == SynthViewKind::kAerial
                                      ? CorrespondenceKind::kAerial
                                      : CorrespondenceKind::kGround;
  const geom::Rigid3 world_from_cam = task.image->cam_from_world.Inverse();
  std::vector<Correspondence> lifted;
  std::vector<render::Ray> rays;
  std::vector<size_t> ray_owner;
  for (const FeatureMatch& m : matches) {
    const Eigen::Vector2d& xy_s = synthetic.xy[static_cast<size_t>(m.index_a)];
    const Eigen::Vector2d& xy_c = captured.xy[static_cast<size_t>(m.index_b)];
    const int px = static_cast<int>(std::floor(xy_s.x()));
    const int py = static_cast<int>(std::floor(xy_s.y()));
    const int32_t index = view_images.index(px, py);
    if (index < 0 || static_cast<size_t>(index) >= scan.size()) continue;
    Correspondence c;
    c.kind = kind;
    c.view = task.view->name;
    c.image_id = task.image->image_id;
    c.xy_synthetic = xy_s;
    c.xy_captured = xy_c;
    c.laser_index = index;
    c.point_in_scan = SurfaceAtFeature(*task.view, view_images, scan.points.xyz, xy_s);
    c.range = (c.point_in_scan - scan.origin_in_scan).norm();
    const geom::Camera& view_camera = task.view->camera;
    c.footprint = std::max(0.0, (task.view->cam_from_scan * c.point_in_scan).z()) /
                  (0.5 * (view_camera.FocalX() + view_camera.FocalY()));
    const std::optional<uint64_t> track =
        NearestTrackPoint(*task.image, xy_c, options.track_radius);
    if (track) {
      const geom::Point3D* point = model.points3D.Find(*track);
      if (point == nullptr) continue;  // IsConsistent models never get here
      c.source = SfmPointSource::kTrack;
      c.point3D_id = static_cast<int64_t>(*track);
      c.point_in_sfm = point->xyz;
      lifted.push_back(c);
    } else if (mesh != nullptr) {
      c.source = SfmPointSource::kMesh;
      c.point3D_id = -1;
      render::Ray ray;
      ray.origin = world_from_cam.translation.cast<float>();
      ray.direction = (world_from_cam.rotation * camera.RayFromImg(xy_c)).cast<float>();
      rays.push_back(ray);
      ray_owner.push_back(lifted.size());
      lifted.push_back(c);
    }
  }
  std::vector<bool> keep(lifted.size(), true);
  if (!rays.empty()) {
    std::vector<render::Hit> hits(rays.size());
    mesh->Intersect(rays, hits);
    for (size_t r = 0; r < rays.size(); ++r) {
      Correspondence& c = lifted[ray_owner[r]];
      if (!hits[r].valid()) {
        keep[ray_owner[r]] = false;
        continue;
      }
      c.point_in_sfm = (rays[r].origin + hits[r].t * rays[r].direction).cast<double>();
    }
  }
  for (size_t i = 0; i < lifted.size(); ++i) {
    if (keep[i]) result.correspondences.push_back(std::move(lifted[i]));
  }
  pair.kept = static_cast<int>(result.correspondences.size());
  return result;
}

std::string FigureName(const std::string& scan, const std::string& view, const std::string& image) {
  std::string stem = fs::path(image).stem().string();
  for (char& ch : stem) {
    if (!std::isalnum(static_cast<unsigned char>(ch)) && ch != '-' && ch != '_') ch = '_';
  }
  return scan + "_" + view + "_" + stem + ".png";
}

}  // namespace

Eigen::Vector3d SurfaceAtFeature(const SynthView& view, const render::SplatOutput& images,
                                 std::span<const Eigen::Vector3f> points_in_scan,
                                 const Eigen::Vector2d& xy) {
  const int px = static_cast<int>(std::floor(xy.x()));
  const int py = static_cast<int>(std::floor(xy.y()));
  const double pixel_depth = images.depth(px, py);

  // The winning laser points of the 3 x 3 real pixels around xy that lie within 2 % of its pixel's
  // depth (one surface), and how far each lies from its pixel's centre in the image.
  std::array<Eigen::Vector3d, 9> in_view;
  Eigen::Vector2d offset_sum = Eigen::Vector2d::Zero();
  int n = 0;
  for (int y = py - 1; y <= py + 1; ++y) {
    for (int x = px - 1; x <= px + 1; ++x) {
      if (x < 0 || y < 0 || x >= images.depth.width || y >= images.depth.height) continue;
      if (!images.mask(x, y) || std::abs(images.depth(x, y) - pixel_depth) > 0.02 * pixel_depth) {
        continue;
      }
      const int32_t index = images.index(x, y);
      if (index < 0 || static_cast<size_t>(index) >= points_in_scan.size()) continue;
      in_view[n] = view.cam_from_scan * points_in_scan[index].cast<double>();
      offset_sum += view.camera.ImgFromCam(in_view[n]) - Eigen::Vector2d(x + 0.5, y + 0.5);
      ++n;
    }
  }
  if (n >= 5) {
    // Each pixel shows its winner's colour at the pixel's centre, so the surface's pattern is
    // displaced in the image by the winners' offsets from their centres: on a slant all of them
    // sit towards the near edge, and a keypoint found at xy sees the surface at xy + that offset.
    const Eigen::Vector3d ray = view.camera.CamFromImg(xy + offset_sum / n).homogeneous();
    // The plane of the winners, met by that ray.
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    for (int i = 0; i < n; ++i) centroid += in_view[i];
    centroid /= n;
    Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
    for (int i = 0; i < n; ++i) {
      covariance += (in_view[i] - centroid) * (in_view[i] - centroid).transpose();
    }
    const Eigen::Vector3d normal =
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(covariance).eigenvectors().col(0);
    // A plane seen edge-on meets the ray anywhere (or nowhere: NaN), which the test rejects.
    const double depth = normal.dot(centroid) / normal.dot(ray);
    if (std::abs(depth - pixel_depth) <= 0.02 * pixel_depth) {
      return view.cam_from_scan.Inverse() * (depth * ray);
    }
  }
  return view.cam_from_scan.Inverse() * (pixel_depth * view.camera.CamFromImg(xy).homogeneous());
}

void MatchStageOptions::Check() const {
  if (!(max_distance > 0.0) || !std::isfinite(max_distance)) {
    throw std::invalid_argument("MatchStageOptions: max_distance must be finite and > 0");
  }
  if (!(max_angle_deg > 0.0 && max_angle_deg <= 180.0)) {
    throw std::invalid_argument("MatchStageOptions: max_angle_deg must be in (0, 180]");
  }
  if (!(track_radius >= 0.0) || !std::isfinite(track_radius)) {
    throw std::invalid_argument("MatchStageOptions: track_radius must be finite and >= 0");
  }
  if (figures_per_scan < 0) {
    throw std::invalid_argument("MatchStageOptions: figures_per_scan must be >= 0");
  }
  if (cache_images < 1) throw std::invalid_argument("MatchStageOptions: cache_images must be >= 1");
  sift.Check();
  depth_edges.Check();
  matching.Check();
}

nlohmann::json MatchStageOptions::ToJson() const {
  return {{"max_distance", max_distance},
          {"max_angle_deg", max_angle_deg},
          {"track_radius", track_radius},
          {"use_mesh", use_mesh},
          {"figures_per_scan", figures_per_scan},
          {"match_resolution", match_resolution},
          {"sift",
           {{"max_features", sift.max_features},
            {"octave_layers", sift.octave_layers},
            {"contrast_threshold", sift.contrast_threshold},
            {"edge_threshold", sift.edge_threshold},
            {"sigma", sift.sigma},
            {"root_sift", sift.root_sift}}},
          {"depth_edges",
           {{"canny_low", depth_edges.canny_low},
            {"canny_high", depth_edges.canny_high},
            {"dilation_radius", depth_edges.dilation_radius}}},
          {"matching",
           {{"ratio", matching.ratio},
            {"mutual", matching.mutual},
            {"max_epipolar_error", matching.max_epipolar_error},
            {"confidence", matching.confidence},
            {"max_iterations", matching.max_iterations},
            {"min_matches", matching.min_matches}}}};
}

std::string MatchStageSummary::Summary() const {
  std::ostringstream out;
  if (outcome == StageOutcome::kSkipped) return "match: up to date, skipped";
  for (const ScanMatchSummary& s : scans) {
    out << fmt::format(
        "{}: {} pairs, {} raw / {} verified matches, {} correspondences ({} ground, {} aerial; {} "
        "track, {} mesh), {:.1f} s\n",
        s.scan, s.pairs, s.raw, s.verified, s.ground + s.aerial, s.ground, s.aerial, s.track,
        s.mesh, s.seconds);
  }
  return out.str();
}

MatchStageSummary RunMatchStage(const Workspace& workspace, const MatchStageOptions& options,
                                bool force) {
  options.Check();
  StageSpec spec;
  spec.name = "match";
  spec.parameters = options.ToJson();
  spec.inputs = {"scans", "synth", "sparse", "images", "mesh"};
  spec.output = "matches";
  MatchStageSummary summary;
  summary.outcome = RunStage(workspace, spec, force, [&](const fs::path& staging) {
    const std::vector<ScanEntry> scans = ListScans(workspace);
    const geom::Reconstruction model = geom::ReadColmapModel(workspace.sparse().string());
    std::map<std::string, const geom::Image*> by_name;
    for (const geom::Image& image : model.images) by_name.emplace(image.name, &image);

    std::unique_ptr<render::RayCaster> mesh;
    const fs::path mesh_path = workspace.mesh() / "mesh.ply";
    if (options.use_mesh && fs::exists(mesh_path)) {
      mesh = std::make_unique<render::RayCaster>();
      const geom::Mesh sfm_mesh = geom::ReadPlyMesh(mesh_path.string());
      try {
        mesh->AddMesh(sfm_mesh);
      } catch (const std::invalid_argument& e) {
        throw Error(mesh_path.string(), "", e.what());
      }
      mesh->Commit();
    } else if (options.use_mesh) {
      spdlog::warn("match: no {}: captured keypoints lift to track points only",
                   mesh_path.string());
    }

    CapturedFeatureCache cache(workspace.images(), options.sift, options.cache_images);
    fs::create_directories(staging / "figures");
    for (const ScanEntry& entry : scans) {
      const auto start = std::chrono::steady_clock::now();
      const fs::path folder = workspace.synth() / entry.name;
      const fs::path meta_path = folder / "meta.json";
      if (!fs::exists(meta_path)) {
        throw Error(meta_path.string(), "",
                    "no synth output for scan " + entry.name + " (run `scanmerge synth` first)");
      }
      const SynthMeta meta = ReadSynthMeta(meta_path);
      const geom::Scan scan = LoadScan(entry);
      if (static_cast<int64_t>(scan.size()) != meta.points) {
        throw Error(meta_path.string(), "points",
                    fmt::format("{} points, but the scan has {}", meta.points, scan.size()));
      }
      const std::vector<PairTask> tasks =
          SelectPairs(meta, entry, model, by_name, options, meta_path.string());

      ScanMatches out;
      out.scan = entry.name;
      ScanMatchSummary scan_summary;
      scan_summary.scan = entry.name;
      scan_summary.pairs = static_cast<int>(tasks.size());
      std::vector<size_t> pair_first;  // first correspondence of each pair
      geom::Progress progress("match " + entry.name, tasks.size());
      // Tasks are grouped by view (SelectPairs lists each view's images together), so each view's
      // images and features are made once.
      const SynthView* loaded_view = nullptr;
      render::SplatOutput view_images;
      FeatureSet synthetic;
      for (const PairTask& task : tasks) {
        if (task.view != loaded_view) {
          view_images = LoadSynthView(folder, meta, *task.view);
          synthetic = FilterFeatures(DetectSift(view_images.rgb, options.sift),
                                     SyntheticKeypointMask(view_images, options.depth_edges));
          loaded_view = task.view;
        }
        const geom::Camera* camera = model.cameras.Find(task.image->camera_id);
        // Bring the captured image to the synthetic view's focal length when it is longer.
        const double scale = options.match_resolution
                                 ? std::min(1.0, task.view->camera.FocalX() / camera->FocalX())
                                 : 1.0;
        const FeatureSet& captured = cache.Get(*task.image, *camera, scale);
        PairResult result = MatchPair(task, synthetic, view_images, captured, model, *camera, scan,
                                      mesh.get(), options);
        scan_summary.raw += result.pair.raw;
        scan_summary.verified += result.pair.verified;
        pair_first.push_back(out.correspondences.size());
        for (Correspondence& c : result.correspondences) {
          (c.kind == CorrespondenceKind::kGround ? scan_summary.ground : scan_summary.aerial)++;
          (c.source == SfmPointSource::kTrack ? scan_summary.track : scan_summary.mesh)++;
          out.correspondences.push_back(std::move(c));
        }
        out.pairs.push_back(std::move(result.pair));
        progress.Add();
      }
      progress.Finish();
      WriteScanMatches(staging / (entry.name + ".json"), out);

      // Figures of the pairs with the most correspondences.
      std::vector<size_t> order(out.pairs.size());
      for (size_t i = 0; i < order.size(); ++i) order[i] = i;
      std::stable_sort(order.begin(), order.end(),
                       [&](size_t a, size_t b) { return out.pairs[a].kept > out.pairs[b].kept; });
      for (size_t k = 0; k < order.size() && k < static_cast<size_t>(options.figures_per_scan);
           ++k) {
        const ViewImagePair& pair = out.pairs[order[k]];
        if (pair.kept == 0) break;
        const SynthView* view = meta.Find(pair.view);
        const render::SplatOutput images = LoadSynthView(folder, meta, *view);
        const render::Image<geom::Rgb8> captured =
            render::ReadColorImage((workspace.images() / pair.image).string());
        std::vector<Eigen::Vector2d> xy_s, xy_c;
        for (int i = 0; i < pair.kept; ++i) {
          const Correspondence& c = out.correspondences[pair_first[order[k]] + i];
          xy_s.push_back(c.xy_synthetic);
          xy_c.push_back(c.xy_captured);
        }
        render::WriteImage(
            (staging / "figures" / FigureName(entry.name, pair.view, pair.image)).string(),
            DrawMatches(images.rgb, captured, xy_s, xy_c));
      }
      scan_summary.seconds =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      summary.scans.push_back(scan_summary);
    }
  });
  return summary;
}

}  // namespace scanmerge::pipeline
