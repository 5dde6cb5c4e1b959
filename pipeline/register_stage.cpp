#include "pipeline/register_stage.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <map>
#include <sstream>
#include <stdexcept>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "geom/colmap_io.h"
#include "geom/error.h"
#include "geom/reconstruction.h"
#include "pipeline/match_figures.h"
#include "pipeline/scan_set.h"
#include "render/image_io.h"

namespace scanmerge::pipeline {
namespace {

namespace fs = std::filesystem;

std::string FigureStem(const std::string& image) {
  std::string stem = fs::path(image).stem().string();
  for (char& ch : stem) {
    if (!std::isalnum(static_cast<unsigned char>(ch)) && ch != '-' && ch != '_') ch = '_';
  }
  return stem;
}

// The captured images ordered by how many inliers they hold, most first (ties: lower id).
std::vector<int64_t> ImagesByInliers(const ScanMatches& matches, const CoarseRegistration& coarse) {
  std::map<int64_t, int> count;
  for (const std::vector<int>* list : {&coarse.inliers_ground, &coarse.inliers_aerial}) {
    for (int i : *list) ++count[matches.correspondences[static_cast<size_t>(i)].image_id];
  }
  std::vector<std::pair<int, int64_t>> order;
  for (const auto& [id, n] : count) order.emplace_back(-n, id);
  std::sort(order.begin(), order.end());
  std::vector<int64_t> ids;
  for (const auto& [n, id] : order) ids.push_back(id);
  return ids;
}

}  // namespace

optimize::Sim3RansacOptions RegisterStageOptions::DefaultRansacOptions() {
  optimize::Sim3RansacOptions ransac;
  ransac.num_samples = 100;
  ransac.inlier_threshold = 0.1;
  ransac.min_inliers = 6;
  ransac.seed = 0;
  return ransac;
}

void RegisterStageOptions::Check() const {
  ransac.Check();
  if (!use_ground && !use_aerial) {
    throw std::invalid_argument("RegisterStageOptions: use ground or aerial correspondences");
  }
  if (figures_per_scan < 0) {
    throw std::invalid_argument("RegisterStageOptions: figures_per_scan must be >= 0");
  }
  if (!std::isfinite(max_prior_angle_deg) || !std::isfinite(max_prior_distance)) {
    throw std::invalid_argument("RegisterStageOptions: prior limits must be finite");
  }
  if (!(figure_opacity >= 0.0 && figure_opacity <= 1.0)) {
    throw std::invalid_argument("RegisterStageOptions: figure_opacity must be in [0, 1]");
  }
}

nlohmann::json RegisterStageOptions::ToJson() const {
  return {{"num_samples", ransac.num_samples},
          {"inlier_threshold", ransac.inlier_threshold},
          {"min_inliers", ransac.min_inliers},
          {"min_sample_spread", ransac.min_sample_spread},
          {"with_scale", ransac.with_scale},
          {"max_refit_iterations", ransac.max_refit_iterations},
          {"adaptive_stopping", ransac.adaptive_stopping},
          {"confidence", ransac.confidence},
          {"seed", ransac.seed},
          {"use_ground", use_ground},
          {"use_aerial", use_aerial},
          {"max_prior_angle_deg", max_prior_angle_deg},
          {"max_prior_distance", max_prior_distance},
          {"figures_per_scan", figures_per_scan},
          {"figure_opacity", figure_opacity}};
}

CoarseRegistration RegisterScan(const ScanMatches& matches, const RegisterStageOptions& options,
                                const std::optional<geom::Rigid3>& sfm_from_scan_prior) {
  options.Check();
  CoarseRegistration coarse;
  coarse.scan = matches.scan;
  coarse.correspondences = static_cast<int>(matches.correspondences.size());
  std::vector<int> used;
  std::vector<Eigen::Vector3d> source, target;
  for (size_t i = 0; i < matches.correspondences.size(); ++i) {
    const Correspondence& c = matches.correspondences[i];
    const bool wanted =
        c.kind == CorrespondenceKind::kGround ? options.use_ground : options.use_aerial;
    if (!wanted) continue;
    used.push_back(static_cast<int>(i));
    source.push_back(c.point_in_scan);
    target.push_back(c.point_in_sfm);
  }
  const optimize::Sim3RansacResult result =
      optimize::EstimateSim3Ransac(source, target, options.ransac);
  coarse.sfm_from_scan = result.sim3;
  for (int k : result.inliers) {
    const int i = used[static_cast<size_t>(k)];
    (matches.correspondences[static_cast<size_t>(i)].kind == CorrespondenceKind::kGround
         ? coarse.inliers_ground
         : coarse.inliers_aerial)
        .push_back(i);
  }
  coarse.residuals = {result.residual_rms, result.residual_median, result.residual_max};
  if (result.success()) {
    coarse.status = CoarseStatus::kRegistered;
    if (sfm_from_scan_prior) {
      const double angle =
          geom::AngleBetween(result.sim3.rotation, sfm_from_scan_prior->rotation) * 180.0 / M_PI;
      const double distance = (result.sim3.translation - sfm_from_scan_prior->translation).norm();
      if ((options.max_prior_angle_deg > 0.0 && angle > options.max_prior_angle_deg) ||
          (options.max_prior_distance > 0.0 && distance > options.max_prior_distance)) {
        coarse.status = CoarseStatus::kLeftOut;
        coarse.reason = fmt::format(
            "the best model ({} inliers) is {:.1f} deg and {:.2f} m from the prior (at most {} deg "
            "and {} m)",
            result.num_inliers, angle, distance, options.max_prior_angle_deg,
            options.max_prior_distance);
      }
    }
  } else {
    coarse.status = CoarseStatus::kLeftOut;
    coarse.reason = fmt::format("{}: {} inliers of {} correspondences used (at least {} needed)",
                                optimize::ToString(result.status), result.num_inliers,
                                source.size(), options.ransac.min_inliers);
  }
  return coarse;
}

std::string RegisterStageSummary::Summary() const {
  if (outcome == StageOutcome::kSkipped) return "register: up to date, skipped";
  std::ostringstream out;
  for (const CoarseRegistration& c : scans) {
    const size_t inliers = c.inliers_ground.size() + c.inliers_aerial.size();
    if (c.status == CoarseStatus::kRegistered) {
      out << fmt::format(
          "{}: registered, {} inliers ({} ground, {} aerial) of {}, scale {:.5f}, residual rms "
          "{:.4f} m, median {:.4f} m, max {:.4f} m\n",
          c.scan, inliers, c.inliers_ground.size(), c.inliers_aerial.size(), c.correspondences,
          c.sfm_from_scan.scale, c.residuals.rms, c.residuals.median, c.residuals.max);
    } else {
      out << fmt::format("{}: left out ({})\n", c.scan, c.reason);
    }
  }
  return out.str();
}

RegisterStageSummary RunRegisterStage(const Workspace& workspace,
                                      const RegisterStageOptions& options, bool force) {
  options.Check();
  StageSpec spec;
  spec.name = "register";
  spec.parameters = options.ToJson();
  spec.inputs = {"matches", "scans", "sparse"};
  spec.output = "coarse";
  RegisterStageSummary summary;
  summary.outcome = RunStage(workspace, spec, force, [&](const fs::path& staging) {
    const std::vector<ScanEntry> scans = ListScans(workspace);
    std::optional<geom::Reconstruction> model;  // read for the first figure
    std::vector<CoarseSummaryEntry> entries;
    fs::create_directories(staging / "figures");
    for (const ScanEntry& entry : scans) {
      const fs::path path = workspace.matches() / (entry.name + ".json");
      if (!fs::exists(path)) {
        throw Error(path.string(), "",
                    "no matches for scan " + entry.name + " (run `scanmerge match` first)");
      }
      const ScanMatches matches = ReadScanMatches(path);
      if (matches.scan != entry.name) {
        throw Error(path.string(), "scan", "expected \"" + entry.name + "\"");
      }
      CoarseRegistration coarse = RegisterScan(matches, options, entry.sfm_from_scan_prior);
      WriteCoarseRegistration(staging / (entry.name + ".json"), coarse);
      const int inliers =
          static_cast<int>(coarse.inliers_ground.size() + coarse.inliers_aerial.size());
      entries.push_back({coarse.scan, coarse.status, coarse.reason, inliers});
      if (coarse.status == CoarseStatus::kLeftOut) {
        spdlog::warn("register: scan {} left out: {}", entry.name, coarse.reason);
      }

      if (coarse.status == CoarseStatus::kRegistered && options.figures_per_scan > 0) {
        if (!model) model = geom::ReadColmapModel(workspace.sparse().string());
        const geom::Scan scan = LoadScan(entry);
        const std::vector<int64_t> images = ImagesByInliers(matches, coarse);
        for (size_t k = 0; k < images.size() && k < static_cast<size_t>(options.figures_per_scan);
             ++k) {
          const geom::Image* image = model->images.Find(static_cast<uint32_t>(images[k]));
          if (image == nullptr) {
            throw Error(path.string(), "correspondences",
                        fmt::format("image_id {} is not in the SfM model", images[k]));
          }
          const geom::Camera* camera = model->cameras.Find(image->camera_id);
          const render::Image<geom::Rgb8> captured =
              render::ReadColorImage((workspace.images() / image->name).string());
          if (captured.width != static_cast<int>(camera->width) ||
              captured.height != static_cast<int>(camera->height)) {
            throw Error((workspace.images() / image->name).string(), "",
                        "image size differs from its camera's");
          }
          render::WriteImage(
              (staging / "figures" / (entry.name + "_" + FigureStem(image->name) + ".png"))
                  .string(),
              OverlayScan(captured, *camera, image->cam_from_world, coarse.sfm_from_scan,
                          scan.points, options.figure_opacity));
        }
      }
      summary.scans.push_back(std::move(coarse));
    }
    WriteCoarseSummary(staging / "summary.json", entries);
  });
  return summary;
}

}  // namespace scanmerge::pipeline
