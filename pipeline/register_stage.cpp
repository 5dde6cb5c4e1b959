#include "pipeline/register_stage.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <sstream>
#include <stdexcept>
#include <tuple>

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

// The correspondences of the kinds the options use, as indices into matches.correspondences.
std::vector<int> UsedCorrespondences(const ScanMatches& matches,
                                     const RegisterStageOptions& options) {
  std::vector<int> used;
  for (size_t i = 0; i < matches.correspondences.size(); ++i) {
    const bool ground = matches.correspondences[i].kind == CorrespondenceKind::kGround;
    if (ground ? options.use_ground : options.use_aerial) used.push_back(static_cast<int>(i));
  }
  return used;
}

void SetInliers(const ScanMatches& matches, const std::vector<int>& inliers,
                CoarseRegistration* coarse) {
  coarse->inliers_ground.clear();
  coarse->inliers_aerial.clear();
  for (int i : inliers) {
    (matches.correspondences[static_cast<size_t>(i)].kind == CorrespondenceKind::kGround
         ? coarse->inliers_ground
         : coarse->inliers_aerial)
        .push_back(i);
  }
}

ResidualStats Statistics(std::vector<double> values) {
  if (values.empty()) return {};
  double sum = 0.0;
  for (double v : values) sum += v * v;
  std::sort(values.begin(), values.end());
  return {std::sqrt(sum / static_cast<double>(values.size())), values[values.size() / 2],
          values.back()};
}

// A registration farther from the prior than the options allow is wrong matching: left out.
void CheckAgainstPrior(const std::optional<geom::Rigid3>& sfm_from_scan_prior,
                       const RegisterStageOptions& options, int num_inliers,
                       CoarseRegistration* coarse) {
  if (!sfm_from_scan_prior) return;
  const double angle =
      geom::AngleBetween(coarse->sfm_from_scan.rotation, sfm_from_scan_prior->rotation) * 180.0 /
      M_PI;
  const double distance =
      (coarse->sfm_from_scan.translation - sfm_from_scan_prior->translation).norm();
  if ((options.max_prior_angle_deg > 0.0 && angle > options.max_prior_angle_deg) ||
      (options.max_prior_distance > 0.0 && distance > options.max_prior_distance)) {
    coarse->status = CoarseStatus::kLeftOut;
    coarse->reason = fmt::format(
        "the best model ({} inliers) is {:.1f} deg and {:.2f} m from the prior (at most {} deg "
        "and {} m)",
        num_inliers, angle, distance, options.max_prior_angle_deg, options.max_prior_distance);
  }
}

// A scan its inliers place no better than the options allow is left out: a few matches from its
// own station, all nearly on rays through the scan origin, fit any position along them (the small
// world's dark hall: 15 inliers within 1.6 px, +- 0.11 m and 0.72 deg, 0.17 m and 1.0 deg off).
// Merged, such a scan puts its points where the images cannot check them.
void CheckPrecision(const RegisterStageOptions& options, CoarseRegistration* coarse) {
  if (coarse->status != CoarseStatus::kRegistered || !coarse->reprojection) return;
  const ReprojectionRegistration& refined = *coarse->reprojection;
  const double inf = std::numeric_limits<double>::infinity();
  const double position = refined.position_stddev.value_or(inf);
  const double rotation = refined.rotation_stddev_deg.value_or(inf);
  const bool check_position = options.max_position_stddev > 0.0;
  const bool check_rotation = options.max_rotation_stddev_deg > 0.0;
  if ((check_position && !(position <= options.max_position_stddev)) ||
      (check_rotation && !(rotation <= options.max_rotation_stddev_deg))) {
    std::string limits;
    if (check_position) limits = fmt::format("{} m", options.max_position_stddev);
    if (check_rotation) {
      limits +=
          fmt::format("{}{} deg", limits.empty() ? "" : " and ", options.max_rotation_stddev_deg);
    }
    coarse->status = CoarseStatus::kLeftOut;
    coarse->reason = fmt::format(
        "its {} inliers fix its position to +- {:.3f} m and its rotation to +- {:.2f} deg (at "
        "most {})",
        refined.inliers, position, rotation, limits);
  }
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
  if (!std::isfinite(max_position_stddev) || !std::isfinite(max_rotation_stddev_deg)) {
    throw std::invalid_argument("RegisterStageOptions: precision limits must be finite");
  }
  if (!(figure_opacity >= 0.0 && figure_opacity <= 1.0)) {
    throw std::invalid_argument("RegisterStageOptions: figure_opacity must be in [0, 1]");
  }
  reprojection.Check();
  if (!(std::isfinite(max_shared_scale_stddev) && max_shared_scale_stddev > 0.0) ||
      !(std::isfinite(max_shared_scale_deviation) && max_shared_scale_deviation > 0.0) ||
      !(std::isfinite(shared_scale_sigma) && shared_scale_sigma > 0.0)) {
    throw std::invalid_argument(
        "RegisterStageOptions: max_shared_scale_stddev, max_shared_scale_deviation and "
        "shared_scale_sigma must be > 0");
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
          {"max_position_stddev", max_position_stddev},
          {"max_rotation_stddev_deg", max_rotation_stddev_deg},
          {"figures_per_scan", figures_per_scan},
          {"figure_opacity", figure_opacity},
          {"refine_by_reprojection", refine_by_reprojection},
          {"reprojection",
           {{"inlier_thresholds_px", reprojection.inlier_thresholds_px},
            {"max_refits_per_threshold", reprojection.max_refits_per_threshold},
            {"huber_px", reprojection.huber_px},
            {"scale_prior", reprojection.scale_prior},
            {"scale_prior_sigma", reprojection.scale_prior_sigma},
            {"min_inliers", reprojection.min_inliers},
            {"max_num_iterations", reprojection.max_num_iterations}}},
          {"max_shared_scale_stddev", max_shared_scale_stddev},
          {"max_shared_scale_deviation", max_shared_scale_deviation},
          {"shared_scale_sigma", shared_scale_sigma}};
}

CoarseRegistration RegisterScan(const ScanMatches& matches, const RegisterStageOptions& options,
                                const std::optional<geom::Rigid3>& sfm_from_scan_prior) {
  options.Check();
  CoarseRegistration coarse;
  coarse.scan = matches.scan;
  coarse.correspondences = static_cast<int>(matches.correspondences.size());
  const std::vector<int> used = UsedCorrespondences(matches, options);
  std::vector<Eigen::Vector3d> source, target;
  for (int i : used) {
    source.push_back(matches.correspondences[static_cast<size_t>(i)].point_in_scan);
    target.push_back(matches.correspondences[static_cast<size_t>(i)].point_in_sfm);
  }
  const optimize::Sim3RansacResult result =
      optimize::EstimateSim3Ransac(source, target, options.ransac);
  coarse.sfm_from_scan = result.sim3;
  std::vector<int> inliers;
  for (int k : result.inliers) inliers.push_back(used[static_cast<size_t>(k)]);
  SetInliers(matches, inliers, &coarse);
  coarse.residuals = {result.residual_rms, result.residual_median, result.residual_max};
  coarse.ransac = RansacRegistration{optimize::ToString(result.status), result.sim3,
                                     result.num_inliers, coarse.residuals};
  if (result.success()) {
    coarse.status = CoarseStatus::kRegistered;
    CheckAgainstPrior(sfm_from_scan_prior, options, result.num_inliers, &coarse);
  } else {
    coarse.status = CoarseStatus::kLeftOut;
    coarse.reason = fmt::format("{}: {} inliers of {} correspondences used (at least {} needed)",
                                optimize::ToString(result.status), result.num_inliers,
                                source.size(), options.ransac.min_inliers);
  }
  if (matches.correspondences.empty()) {  // say why there is nothing: the usual cause is the prior
    coarse.reason =
        matches.pairs.empty()
            ? "no correspondences: match paired the scan with no captured image (none near its "
              "prior, no aerial view)"
            : fmt::format("no correspondences: none of its {} view-image pairs gave a lifted match",
                          matches.pairs.size());
  }
  return coarse;
}

CoarseRegistration RefineScanRegistration(const ScanMatches& matches,
                                          const geom::Reconstruction& model,
                                          const CoarseRegistration& ransac,
                                          const std::optional<geom::Rigid3>& sfm_from_scan_prior,
                                          double scale_prior, double scale_prior_sigma,
                                          const RegisterStageOptions& options) {
  options.Check();
  const std::vector<int> used = UsedCorrespondences(matches, options);
  std::vector<optimize::Sim3Observation> observations;
  for (int i : used) {
    const Correspondence& c = matches.correspondences[static_cast<size_t>(i)];
    const geom::Image* image =
        c.image_id >= 0 ? model.images.Find(static_cast<uint32_t>(c.image_id)) : nullptr;
    const geom::Camera* camera = image ? model.cameras.Find(image->camera_id) : nullptr;
    if (camera == nullptr) {
      throw std::invalid_argument(
          fmt::format("RefineScanRegistration: image {} of scan {} has no camera in the model",
                      c.image_id, matches.scan));
    }
    observations.push_back({camera, image->cam_from_world, c.xy_captured, c.point_in_scan});
  }

  if (observations.empty()) return ransac;  // no pixel to refine by: RANSAC's reason stands

  // The starts: RANSAC's best model (whenever it had one) and the prior.
  std::vector<std::pair<std::string, geom::Sim3>> starts;
  if (ransac.ransac && ransac.ransac->inliers >= 3) {
    starts.emplace_back("ransac", ransac.ransac->sfm_from_scan);
  }
  if (sfm_from_scan_prior) {
    starts.emplace_back("prior", geom::Sim3(scale_prior, sfm_from_scan_prior->rotation,
                                            sfm_from_scan_prior->translation));
  }
  if (starts.empty()) return ransac;  // nothing to refine: RANSAC's reason stands

  optimize::Sim3ReprojectionOptions refine = options.reprojection;
  refine.scale_prior = scale_prior;
  refine.scale_prior_sigma = scale_prior_sigma;
  std::optional<optimize::Sim3ReprojectionResult> best;
  std::string best_start;
  for (const auto& [start, sfm_from_scan] : starts) {
    optimize::Sim3ReprojectionResult result =
        optimize::RefineSim3ByReprojection(observations, sfm_from_scan, refine);
    const auto rank = [](const optimize::Sim3ReprojectionResult& r) {
      return std::make_tuple(r.success(), r.inliers.size(), -r.residual_rms_px);
    };
    if (!best || rank(result) > rank(*best)) {
      best = std::move(result);
      best_start = start;
    }
  }

  CoarseRegistration coarse = ransac;
  coarse.sfm_from_scan = best->sfm_from_scan;
  std::vector<int> inliers;
  std::vector<double> distances;
  for (int k : best->inliers) {
    const int i = used[static_cast<size_t>(k)];
    inliers.push_back(i);
    const Correspondence& c = matches.correspondences[static_cast<size_t>(i)];
    distances.push_back((coarse.sfm_from_scan * c.point_in_scan - c.point_in_sfm).norm());
  }
  std::sort(inliers.begin(), inliers.end());
  SetInliers(matches, inliers, &coarse);
  coarse.residuals = Statistics(distances);
  ReprojectionRegistration& refined = coarse.reprojection.emplace();
  refined.start = best_start;
  refined.status = optimize::ToString(best->status);
  refined.inliers = static_cast<int>(best->inliers.size());
  refined.rms_px = best->residual_rms_px;
  refined.median_px = best->residual_median_px;
  if (std::isfinite(best->scale_stddev)) refined.scale_stddev = best->scale_stddev;
  // The solver's translation is the scan origin in SfM units; reported in metres.
  const double position_stddev = best->translation_stddev / best->sfm_from_scan.scale;
  if (std::isfinite(position_stddev)) refined.position_stddev = position_stddev;
  if (std::isfinite(best->rotation_stddev_deg)) {
    refined.rotation_stddev_deg = best->rotation_stddev_deg;
  }
  refined.scale_prior = scale_prior;
  refined.scale_prior_sigma = scale_prior_sigma;
  coarse.reason.clear();
  if (best->success()) {
    coarse.status = CoarseStatus::kRegistered;
    CheckAgainstPrior(sfm_from_scan_prior, options, refined.inliers, &coarse);
    CheckPrecision(options, &coarse);
  } else {
    coarse.status = CoarseStatus::kLeftOut;
    coarse.reason = fmt::format(
        "refined by reprojection from the {}: {}, {} inliers within {} px (at least {} needed)",
        best_start, optimize::ToString(best->status), refined.inliers,
        refine.inlier_thresholds_px.back(), refine.min_inliers);
  }
  return coarse;
}

std::vector<CoarseRegistration> RegisterScans(
    const std::vector<ScanMatches>& matches,
    const std::vector<std::optional<geom::Rigid3>>& sfm_from_scan_priors,
    const geom::Reconstruction* model, const RegisterStageOptions& options,
    std::optional<SharedScale>* shared_scale) {
  options.Check();
  if (matches.size() != sfm_from_scan_priors.size()) {
    throw std::invalid_argument("RegisterScans: one prior (or none) per scan");
  }
  if (options.refine_by_reprojection && model == nullptr) {
    throw std::invalid_argument("RegisterScans: the refinement needs the SfM model");
  }
  std::vector<CoarseRegistration> ransac, out;
  for (size_t i = 0; i < matches.size(); ++i) {
    ransac.push_back(RegisterScan(matches[i], options, sfm_from_scan_priors[i]));
  }
  if (!options.refine_by_reprojection) return ransac;

  const auto refine_all = [&](double scale, double sigma) {
    std::vector<CoarseRegistration> refined;
    for (size_t i = 0; i < matches.size(); ++i) {
      refined.push_back(RefineScanRegistration(matches[i], *model, ransac[i],
                                               sfm_from_scan_priors[i], scale, sigma, options));
    }
    return refined;
  };
  // Pass 1 under the GPS prior.
  out = refine_all(options.reprojection.scale_prior, options.reprojection.scale_prior_sigma);

  // The shared scale: the inverse-variance mean of log s over the scans whose images fix it and
  // that agree with the others. One scan matched mostly from its own station (no baseline: the
  // scale hangs on a few matches of a neighbouring one) can come out with a formally tight but
  // wrong scale, 3.2 for 0.98 on the small world with supersampled views, which would drag the
  // mean to 1.10: a scan whose log s lies farther than max(3 sigma, max_shared_scale_deviation)
  // from the weighted median is left out of it.
  struct Candidate {
    const CoarseRegistration* scan;
    double log_scale, sigma;
  };
  std::vector<Candidate> candidates;
  for (const CoarseRegistration& c : out) {
    if (c.status != CoarseStatus::kRegistered || !c.reprojection || !c.reprojection->scale_stddev) {
      continue;
    }
    const double relative = *c.reprojection->scale_stddev / c.sfm_from_scan.scale;
    if (!(relative <= options.max_shared_scale_stddev)) continue;
    candidates.push_back({&c, std::log(c.sfm_from_scan.scale), std::max(relative, 1e-6)});
  }
  SharedScale shared;
  double weight_sum = 0.0, weighted_log = 0.0;
  if (!candidates.empty()) {
    std::vector<const Candidate*> by_scale;
    double total = 0.0;
    for (const Candidate& c : candidates) {
      by_scale.push_back(&c);
      total += 1.0 / (c.sigma * c.sigma);
    }
    std::sort(by_scale.begin(), by_scale.end(),
              [](const Candidate* a, const Candidate* b) { return a->log_scale < b->log_scale; });
    double median = by_scale.front()->log_scale, below = 0.0;
    for (const Candidate* c : by_scale) {
      below += 1.0 / (c->sigma * c->sigma);
      median = c->log_scale;
      if (below >= 0.5 * total) break;
    }
    for (const Candidate& c : candidates) {  // in scan order, so the list reads as the scans do
      if (std::abs(c.log_scale - median) >
          std::max(3.0 * c.sigma, options.max_shared_scale_deviation)) {
        continue;
      }
      const double w = 1.0 / (c.sigma * c.sigma);
      weight_sum += w;
      weighted_log += w * c.log_scale;
      shared.scans.push_back(c.scan->scan);
    }
  }
  if (shared.scans.empty()) {
    shared.value = options.reprojection.scale_prior;
    shared.stddev = options.reprojection.scale_prior_sigma * shared.value;
    *shared_scale = shared;
    return out;
  }
  shared.value = std::exp(weighted_log / weight_sum);
  shared.stddev = shared.value / std::sqrt(weight_sum);
  *shared_scale = shared;
  // Pass 2 under the shared scale.
  return refine_all(shared.value,
                    std::max(options.shared_scale_sigma, shared.stddev / shared.value));
}

std::string RegisterStageSummary::Summary() const {
  if (outcome == StageOutcome::kSkipped) return "register: up to date, skipped";
  std::ostringstream out;
  for (const CoarseRegistration& c : scans) {
    const size_t inliers = c.inliers_ground.size() + c.inliers_aerial.size();
    if (c.status == CoarseStatus::kRegistered && c.reprojection) {
      out << fmt::format(
          "{}: registered, {} inliers ({} ground, {} aerial) of {} within {:.2f} px rms (refined "
          "from the {}), scale {:.5f}, 3D residual median {:.4f} m\n",
          c.scan, inliers, c.inliers_ground.size(), c.inliers_aerial.size(), c.correspondences,
          c.reprojection->rms_px, c.reprojection->start, c.sfm_from_scan.scale, c.residuals.median);
    } else if (c.status == CoarseStatus::kRegistered) {
      out << fmt::format(
          "{}: registered, {} inliers ({} ground, {} aerial) of {}, scale {:.5f}, residual rms "
          "{:.4f} m, median {:.4f} m, max {:.4f} m\n",
          c.scan, inliers, c.inliers_ground.size(), c.inliers_aerial.size(), c.correspondences,
          c.sfm_from_scan.scale, c.residuals.rms, c.residuals.median, c.residuals.max);
    } else {
      out << fmt::format("{}: left out ({})\n", c.scan, c.reason);
    }
  }
  if (shared_scale) {
    out << fmt::format("shared scale {:.5f} +- {:.5f} from {} scans\n", shared_scale->value,
                       shared_scale->stddev, shared_scale->scans.size());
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
    std::vector<ScanMatches> matches;
    std::vector<std::optional<geom::Rigid3>> priors;
    for (const ScanEntry& entry : scans) {
      const fs::path path = workspace.matches() / (entry.name + ".json");
      if (!fs::exists(path)) {
        throw Error(path.string(), "",
                    "no matches for scan " + entry.name + " (run `scanmerge match` first)");
      }
      matches.push_back(ReadScanMatches(path));
      if (matches.back().scan != entry.name) {
        throw Error(path.string(), "scan", "expected \"" + entry.name + "\"");
      }
      priors.push_back(entry.sfm_from_scan_prior);
    }
    std::optional<geom::Reconstruction> model;
    if (options.refine_by_reprojection || options.figures_per_scan > 0) {
      model = geom::ReadColmapModel(workspace.sparse().string());
      for (size_t s = 0; s < matches.size(); ++s) {
        const std::vector<Correspondence>& list = matches[s].correspondences;
        for (size_t i = 0; i < list.size(); ++i) {
          if (list[i].image_id < 0 ||
              model->images.Find(static_cast<uint32_t>(list[i].image_id)) == nullptr) {
            throw Error((workspace.matches() / (scans[s].name + ".json")).string(),
                        fmt::format("correspondences[{}].image_id", i),
                        fmt::format("image {} is not in the SfM model", list[i].image_id));
          }
        }
      }
    }
    summary.scans =
        RegisterScans(matches, priors, model ? &*model : nullptr, options, &summary.shared_scale);

    CoarseSummary coarse_summary;
    coarse_summary.shared_scale = summary.shared_scale;
    fs::create_directories(staging / "figures");
    for (size_t s = 0; s < scans.size(); ++s) {
      const ScanEntry& entry = scans[s];
      const CoarseRegistration& coarse = summary.scans[s];
      WriteCoarseRegistration(staging / (entry.name + ".json"), coarse);
      const int inliers =
          static_cast<int>(coarse.inliers_ground.size() + coarse.inliers_aerial.size());
      coarse_summary.scans.push_back({coarse.scan, coarse.status, coarse.reason, inliers});
      if (coarse.status == CoarseStatus::kLeftOut) {
        spdlog::warn("register: scan {} left out: {}", entry.name, coarse.reason);
      }
      if (coarse.status != CoarseStatus::kRegistered || options.figures_per_scan <= 0) continue;
      const geom::Scan scan = LoadScan(entry);
      const std::vector<int64_t> images = ImagesByInliers(matches[s], coarse);
      for (size_t k = 0; k < images.size() && k < static_cast<size_t>(options.figures_per_scan);
           ++k) {
        const geom::Image* image = model->images.Find(static_cast<uint32_t>(images[k]));
        const geom::Camera* camera = model->cameras.Find(image->camera_id);
        const render::Image<geom::Rgb8> captured =
            render::ReadColorImage((workspace.images() / image->name).string());
        if (captured.width != static_cast<int>(camera->width) ||
            captured.height != static_cast<int>(camera->height)) {
          throw Error((workspace.images() / image->name).string(), "",
                      "image size differs from its camera's");
        }
        render::WriteImage(
            (staging / "figures" / (entry.name + "_" + FigureStem(image->name) + ".png")).string(),
            OverlayScan(captured, *camera, image->cam_from_world, coarse.sfm_from_scan, scan.points,
                        options.figure_opacity));
      }
    }
    WriteCoarseSummary(staging / "summary.json", coarse_summary);
  });
  return summary;
}

}  // namespace scanmerge::pipeline
