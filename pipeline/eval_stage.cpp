#include "pipeline/eval_stage.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <numeric>
#include <random>
#include <tuple>
#include <type_traits>
#include <unordered_map>
#include <unordered_set>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "geom/atomic_file.h"
#include "geom/colmap_io.h"
#include "geom/error.h"
#include "geom/kdtree.h"
#include "geom/ply.h"
#include "geom/progress.h"
#include "geom/text_reader.h"
#include "optimize/umeyama.h"
#include "pipeline/completeness.h"
#include "pipeline/correspondences.h"
#include "pipeline/json_io.h"
#include "pipeline/plan_evaluation.h"
#include "pipeline/scan_set.h"
#include "pipeline/surface_visibility.h"
#include "pipeline/tc_experiment.h"
#include "pipeline/truth_csv.h"
#include "render/image_io.h"
#include "render/parallel.h"

namespace scanmerge::pipeline {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;

// ---------------------------------------------------------------------------------------------
// Small JSON readers that name the file and key.

bool BoolMember(const json& value, const char* key, const std::string& file,
                const std::string& where) {
  const json& v = JsonMember(value, key, file, where);
  if (!v.is_boolean()) throw Error(file, where + "." + key, "expected true or false");
  return v.get<bool>();
}

double NumberMember(const json& value, const char* key, const std::string& file,
                    const std::string& where) {
  const json& v = JsonMember(value, key, file, where);
  if (!v.is_number() || !std::isfinite(v.get<double>())) {
    throw Error(file, where + "." + key, "expected a finite number");
  }
  return v.get<double>();
}

std::string StringMember(const json& value, const char* key, const std::string& file,
                         const std::string& where) {
  const json& v = JsonMember(value, key, file, where);
  if (!v.is_string()) throw Error(file, where + "." + key, "expected a string");
  return v.get<std::string>();
}

Eigen::Vector3d Vector3Member(const json& value, const char* key, const std::string& file,
                              const std::string& where) {
  const json& v = JsonMember(value, key, file, where);
  const std::string path = where + "." + key;
  if (!v.is_array() || v.size() != 3) throw Error(file, path, "expected an array of 3 numbers");
  Eigen::Vector3d x;
  for (int i = 0; i < 3; ++i) {
    if (!v[i].is_number() || !std::isfinite(v[i].get<double>())) {
      throw Error(file, path + "[" + std::to_string(i) + "]", "expected a finite number");
    }
    x[i] = v[i].get<double>();
  }
  return x;
}

json ArrayFile(const std::string& file) {
  json value = ReadJsonFile(file);
  if (!value.is_array()) throw Error(file, "(root)", "expected an array");
  return value;
}

double Rms(const std::vector<double>& values) {
  if (values.empty()) return 0.0;
  double sum = 0.0;
  for (double v : values) sum += v * v;
  return std::sqrt(sum / values.size());
}

// A scan a result is measured in: its estimated and true frames.
struct MeasuringScan {
  const std::string* name;
  geom::Sim3 scan_from_sfm;
  geom::Rigid3 scan_from_world;
  Eigen::Vector3d origin_in_world;
};

// Throws scanmerge::Error for a scan truth/scans.json lacks.
std::vector<MeasuringScan> MeasuringScans(const ScanPoses& sfm_from_scan, const EvalTruth& truth) {
  std::vector<MeasuringScan> scans;
  for (const auto& [name, sim] : sfm_from_scan) {
    auto it = truth.world_from_scan.find(name);
    if (it == truth.world_from_scan.end()) {
      throw Error("truth/scans.json", name, "no true pose for this scan");
    }
    scans.push_back({&name, sim.Inverse(), it->second.Inverse(), it->second.translation});
  }
  return scans;
}

double Median(std::vector<double> values) {
  if (values.empty()) return 0.0;
  const size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + mid, values.end());
  const double upper = values[mid];
  if (values.size() % 2 == 1) return upper;
  return 0.5 * (upper + *std::max_element(values.begin(), values.begin() + mid));
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Truth.

EvalTruth LoadEvalTruth(const Workspace& workspace) {
  const fs::path truth = workspace.truth();
  if (!fs::is_directory(truth)) {
    throw Error(truth.string(), "", "no truth folder: eval needs the simulator's ground truth");
  }
  EvalTruth result;
  {
    const std::string file = (truth / "reference_pairs.json").string();
    const json pairs = ArrayFile(file);
    for (size_t i = 0; i < pairs.size(); ++i) {
      const std::string where = "[" + std::to_string(i) + "]";
      const json& id = JsonMember(pairs[i], "point3D_id", file, where);
      if (!id.is_number_unsigned()) {
        throw Error(file, where + ".point3D_id", "expected an integer >= 0");
      }
      result.reference_pairs.push_back({id.get<uint64_t>(),
                                        Vector3Member(pairs[i], "world", file, where),
                                        BoolMember(pairs[i], "indoor", file, where)});
    }
  }
  {
    const std::string file = (truth / "cameras.json").string();
    const json cameras = ArrayFile(file);
    for (size_t i = 0; i < cameras.size(); ++i) {
      const std::string where = "[" + std::to_string(i) + "]";
      TrueCamera camera;
      camera.cam_from_world = RigidFromJson(JsonMember(cameras[i], "cam_from_world", file, where),
                                            file, where + ".cam_from_world");
      camera.aerial = BoolMember(cameras[i], "aerial", file, where);
      camera.indoor = BoolMember(cameras[i], "indoor", file, where);
      const std::string name = StringMember(cameras[i], "name", file, where);
      if (!result.cameras.emplace(name, camera).second) {
        throw Error(file, where + ".name", "image " + name + " appears twice");
      }
    }
  }
  if (const fs::path path = truth / "scans.json"; fs::exists(path)) {
    const std::string file = path.string();
    const json scans = ReadJsonFile(file);
    if (!scans.is_object()) throw Error(file, "(root)", "expected an object");
    for (const auto& [name, value] : scans.items()) {
      result.world_from_scan[name] = RigidFromJson(JsonMember(value, "world_from_scan", file, name),
                                                   file, name + ".world_from_scan");
    }
  }
  if (const fs::path path = truth / "sfm_error.json"; fs::exists(path)) {
    const std::string file = path.string();
    const json error = ReadJsonFile(file);
    result.sfm_scale =
        Sim3FromJson(JsonMember(error, "sfm_from_world", file, ""), file, "sfm_from_world").scale;
  }
  if (const fs::path path = truth / "world.json"; fs::exists(path)) {
    const std::string file = path.string();
    const json world = ReadJsonFile(file);
    geom::SurfaceSamplerOptions sampling;
    sampling.spacing = NumberMember(world, "gt_spacing", file, "");
    sampling.patch_size = NumberMember(world, "gt_patch_size", file, "");
    const json& seed = JsonMember(world, "gt_seed", file, "");
    if (!seed.is_number_unsigned()) throw Error(file, "gt_seed", "expected an integer >= 0");
    sampling.seed = seed.get<uint64_t>();
    if (!(sampling.spacing > 0.0)) throw Error(file, "gt_spacing", "expected a number > 0");
    if (!(sampling.patch_size > 0.0)) throw Error(file, "gt_patch_size", "expected a number > 0");
    result.gt_sampling = sampling;
    if (world.contains("reference_radius")) {
      const double radius = NumberMember(world, "reference_radius", file, "");
      if (!(radius > 0.0)) throw Error(file, "reference_radius", "expected a number > 0");
      result.reference_radius = radius;
    }
  }
  if (fs::exists(truth / "mesh.ply") && fs::exists(truth / "faces.csv")) {
    result.mesh = truth / "mesh.ply";
    result.faces = truth / "faces.csv";
  }
  if (const fs::path path = truth / "points.csv"; fs::exists(path)) {
    for (const TruePoint& point : ReadTruePoints(path)) {
      if (point.consistent && point.face >= 0)
        result.sfm_point_world[point.point3D_id] = point.world;
    }
  }
  return result;
}

// ---------------------------------------------------------------------------------------------
// Merging accuracy.

PairVisibility ComputePairVisibility(
    const EvalTruth& truth,
    const std::map<std::string, std::vector<Eigen::Vector3f>>& points_in_scan, double radius) {
  if (!(radius > 0.0)) throw Error("", "reference_radius", "must be > 0");
  PairVisibility visibility;
  for (const auto& [name, points] : points_in_scan) {
    auto it = truth.world_from_scan.find(name);
    if (it == truth.world_from_scan.end()) {
      throw Error("truth/scans.json", name, "no true pose for this scan");
    }
    const geom::Rigid3 scan_from_world = it->second.Inverse();
    const geom::KdTree tree(points);
    std::vector<uint8_t>& seen = visibility[name];
    seen.assign(truth.reference_pairs.size(), 0);
    for (size_t i = 0; i < truth.reference_pairs.size(); ++i) {
      geom::Neighbor n;
      const Eigen::Vector3f q = (scan_from_world * truth.reference_pairs[i].world).cast<float>();
      seen[i] = tree.Nearest(q, &n) && std::sqrt(n.distance_squared) < radius;
    }
  }
  return visibility;
}

void SelectReferencePairs(int pairs, EvalTruth* truth, PairVisibility* visibility) {
  std::vector<size_t> kept;
  int left[2] = {pairs - pairs / 2, pairs / 2};  // outdoor, indoor
  for (size_t i = 0; i < truth->reference_pairs.size(); ++i) {
    int& room = left[truth->reference_pairs[i].indoor ? 1 : 0];
    if (room == 0) continue;
    bool seen = false;
    for (const auto& [name, flags] : *visibility) seen = seen || flags.at(i) != 0;
    if (!seen) continue;
    kept.push_back(i);
    --room;
  }
  std::vector<ReferencePair> selected;
  for (size_t i : kept) selected.push_back(truth->reference_pairs[i]);
  truth->reference_pairs = std::move(selected);
  for (auto& [name, flags] : *visibility) {
    std::vector<uint8_t> kept_flags;
    for (size_t i : kept) kept_flags.push_back(flags[i]);
    flags = std::move(kept_flags);
  }
}

namespace {

enum class Statistic { kRms, kMedian };

// The statistic of one side of the samples, each weighted by how often a resample drew its
// cluster, without copying them: a median walks the samples in the order of their values (sorted
// once) to the middle rank of the weighted multiset.
class WeightedStatistic {
 public:
  WeightedStatistic(Statistic statistic, std::vector<double> values,
                    const std::vector<uint32_t>& cluster_of)
      : statistic_(statistic), values_(std::move(values)), cluster_of_(cluster_of) {
    order_.resize(values_.size());
    std::iota(order_.begin(), order_.end(), size_t{0});
    std::sort(order_.begin(), order_.end(),
              [&](size_t i, size_t j) { return values_[i] < values_[j]; });
  }

  // weight[c]: the draws of cluster c; total: the samples drawn (sum of weight over the samples).
  double Of(const std::vector<uint32_t>& weight, size_t total) const {
    if (total == 0) return 0.0;
    if (statistic_ == Statistic::kRms) {
      double sum = 0.0;
      for (size_t i = 0; i < values_.size(); ++i) {
        sum += weight[cluster_of_[i]] * values_[i] * values_[i];
      }
      return std::sqrt(sum / static_cast<double>(total));
    }
    // The values at ranks (total - 1) / 2 and total / 2 of the multiset; their mean is the median.
    const size_t lower_rank = (total - 1) / 2, upper_rank = total / 2;
    double lower = 0.0;
    size_t seen = 0;  // samples of the multiset before this value
    for (size_t i : order_) {
      const size_t w = weight[cluster_of_[i]];
      if (seen <= lower_rank && lower_rank < seen + w) lower = values_[i];
      if (upper_rank < seen + w) return 0.5 * (lower + values_[i]);
      seen += w;
    }
    return lower;  // not reached: seen ends at total
  }

 private:
  Statistic statistic_;
  std::vector<double> values_;
  const std::vector<uint32_t>& cluster_of_;
  std::vector<size_t> order_;
};

// statistic(a) / statistic(b) over the samples both measured (matched by point3D_id), with the 95 %
// interval of a bootstrap over their clusters: samples whose cluster_key is the same are drawn
// together.
template <typename Sample, typename ClusterKey>
std::optional<ErrorRatio> BootstrapRatio(const std::vector<Sample>& a_samples,
                                         const std::vector<Sample>& b_samples,
                                         const ClusterKey& cluster_key, Statistic statistic,
                                         int resamples) {
  if (resamples < 1) throw Error("", "resamples", "must be >= 1");
  std::unordered_map<uint64_t, double> b_error;
  for (const Sample& p : b_samples) b_error[p.point3D_id] = p.error;
  std::vector<std::pair<double, double>> samples;  // (a, b) per common sample
  std::map<std::invoke_result_t<ClusterKey, const Sample&>, size_t> cluster_of_key;
  std::vector<std::vector<size_t>> clusters;  // clusters[c]: the indices of cluster c's samples
  for (const Sample& p : a_samples) {
    const auto it = b_error.find(p.point3D_id);
    if (it == b_error.end()) continue;
    const auto [entry, added] = cluster_of_key.try_emplace(cluster_key(p), clusters.size());
    if (added) clusters.emplace_back();
    clusters[entry->second].push_back(samples.size());
    samples.emplace_back(p.error, it->second);
  }
  std::vector<uint32_t> cluster_of(samples.size());
  for (size_t c = 0; c < clusters.size(); ++c) {
    for (size_t i : clusters[c]) cluster_of[i] = static_cast<uint32_t>(c);
  }
  std::vector<double> a(samples.size()), b(samples.size());
  for (size_t i = 0; i < samples.size(); ++i) std::tie(a[i], b[i]) = samples[i];
  const WeightedStatistic of_a(statistic, std::move(a), cluster_of);
  const WeightedStatistic of_b(statistic, std::move(b), cluster_of);
  std::vector<uint32_t> weight(clusters.size(), 1);
  auto ratio_of = [&]() {
    size_t total = 0;
    for (size_t c = 0; c < clusters.size(); ++c) total += weight[c] * clusters[c].size();
    const double denominator = of_b.Of(weight, total);
    return denominator > 0.0 ? of_a.Of(weight, total) / denominator
                             : std::numeric_limits<double>::quiet_NaN();
  };
  ErrorRatio result;
  result.num_samples = static_cast<int>(samples.size());
  result.num_clusters = static_cast<int>(clusters.size());
  result.ratio = ratio_of();
  if (clusters.size() < 2 || !std::isfinite(result.ratio)) return std::nullopt;
  // mt19937_64 is the same everywhere; the standard distributions are not, so indices are drawn
  // from its top 53 bits.
  std::mt19937_64 rng(1);
  std::vector<double> ratios;
  ratios.reserve(resamples);
  const size_t n = clusters.size();
  for (int r = 0; r < resamples; ++r) {
    std::fill(weight.begin(), weight.end(), 0);
    for (size_t k = 0; k < n; ++k) {
      ++weight[static_cast<size_t>(static_cast<double>(rng() >> 11) * 0x1p-53 * n)];
    }
    const double ratio = ratio_of();
    if (std::isfinite(ratio)) ratios.push_back(ratio);
  }
  if (ratios.empty()) return std::nullopt;
  std::sort(ratios.begin(), ratios.end());
  const double last = static_cast<double>(ratios.size() - 1);
  result.low = ratios[static_cast<size_t>(std::floor(0.025 * last))];
  result.high = ratios[static_cast<size_t>(std::ceil(0.975 * last))];
  return result;
}

}  // namespace

std::optional<ErrorRatio> BootstrapRmsRatio(const std::vector<PairError>& a,
                                            const std::vector<PairError>& b, int resamples) {
  return BootstrapRatio(
      a, b, [](const PairError& p) { return p.point3D_id; }, Statistic::kRms, resamples);
}

MergingAccuracy ComputeMergingAccuracy(const geom::Reconstruction& model,
                                       const ScanPoses& sfm_from_scan, const EvalTruth& truth,
                                       const PairVisibility* visibility) {
  if (sfm_from_scan.empty()) throw Error("", "scans", "no registered scan to measure in");
  const std::vector<MeasuringScan> scans = MeasuringScans(sfm_from_scan, truth);
  MergingAccuracy accuracy;
  std::vector<double> all, indoor, outdoor;
  for (size_t i = 0; i < truth.reference_pairs.size(); ++i) {
    const ReferencePair& pair = truth.reference_pairs[i];
    const geom::Point3D* point = model.points3D.Find(pair.point3D_id);
    if (point == nullptr) {
      ++accuracy.num_missing;
      continue;
    }
    // The nearest scan (by its true origin) that saw the point: the scan a surveyor would pick
    // the laser point in.
    const MeasuringScan* best = nullptr;
    for (const MeasuringScan& c : scans) {
      if (visibility != nullptr) {
        auto it = visibility->find(*c.name);
        if (it == visibility->end() || !it->second.at(i)) continue;
      }
      if (best == nullptr || (c.origin_in_world - pair.world).squaredNorm() <
                                 (best->origin_in_world - pair.world).squaredNorm()) {
        best = &c;
      }
    }
    if (best == nullptr) {
      ++accuracy.num_unseen;
      continue;
    }
    const double error =
        (best->scan_from_sfm * point->xyz - best->scan_from_world * pair.world).norm();
    accuracy.pairs.push_back({pair.point3D_id, pair.indoor, *best->name, error});
    all.push_back(error);
    (pair.indoor ? indoor : outdoor).push_back(error);
  }
  accuracy.rms = Rms(all);
  accuracy.rms_indoor = Rms(indoor);
  accuracy.rms_outdoor = Rms(outdoor);
  accuracy.num_indoor = static_cast<int>(indoor.size());
  accuracy.num_outdoor = static_cast<int>(outdoor.size());
  return accuracy;
}

NearScanAccuracy ComputeNearScanAccuracy(const geom::Reconstruction& model,
                                         const ScanPoses& sfm_from_scan, const EvalTruth& truth,
                                         double radius) {
  const std::vector<MeasuringScan> scans = MeasuringScans(sfm_from_scan, truth);
  NearScanAccuracy accuracy;
  for (const geom::Point3D& point : model.points3D) {
    const auto truth_it = truth.sfm_point_world.find(point.point3D_id);
    if (truth_it == truth.sfm_point_world.end()) continue;
    const Eigen::Vector3d& world = truth_it->second;
    const MeasuringScan* best = nullptr;
    for (const MeasuringScan& c : scans) {
      if (best == nullptr || (c.origin_in_world - world).squaredNorm() <
                                 (best->origin_in_world - world).squaredNorm()) {
        best = &c;
      }
    }
    if (best == nullptr || (best->origin_in_world - world).norm() > radius) continue;
    accuracy.points.push_back(
        {point.point3D_id, world,
         (best->scan_from_sfm * point.xyz - best->scan_from_world * world).norm()});
  }
  accuracy.num_points = static_cast<int>(accuracy.points.size());
  if (accuracy.points.empty()) return accuracy;
  std::vector<double> errors;
  for (const NearScanError& p : accuracy.points) errors.push_back(p.error);
  accuracy.median = Median(errors);
  const auto p90 =
      errors.begin() + std::min(errors.size() - 1, size_t(0.9 * double(errors.size())));
  std::nth_element(errors.begin(), p90, errors.end());
  accuracy.p90 = *p90;
  return accuracy;
}

std::optional<ErrorRatio> BootstrapMedianRatio(const NearScanAccuracy& a, const NearScanAccuracy& b,
                                               double cell, int resamples) {
  if (!(cell > 0.0) || !std::isfinite(cell)) throw Error("", "cell", "must be finite and > 0");
  const auto cube_of = [cell](const NearScanError& p) {
    const Eigen::Vector3d cube = (p.world / cell).array().floor();
    return std::array<int64_t, 3>{static_cast<int64_t>(cube.x()), static_cast<int64_t>(cube.y()),
                                  static_cast<int64_t>(cube.z())};
  };
  return BootstrapRatio(a.points, b.points, cube_of, Statistic::kMedian, resamples);
}

// ---------------------------------------------------------------------------------------------
// Pose errors.

PoseErrors ComputePoseErrors(const geom::Reconstruction& model, const ScanPoses& sfm_from_scan,
                             const EvalTruth& truth) {
  std::vector<Eigen::Vector3d> source, target;
  std::vector<const geom::Image*> images;
  std::vector<const TrueCamera*> true_cameras;
  for (const geom::Image& image : model.images) {
    auto it = truth.cameras.find(image.name);
    if (it == truth.cameras.end()) continue;
    source.push_back(image.cam_from_world.Origin());
    target.push_back(it->second.cam_from_world.Origin());
    images.push_back(&image);
    true_cameras.push_back(&it->second);
  }
  const std::optional<geom::Sim3> world_from_sfm = optimize::EstimateSim3(source, target);
  if (!world_from_sfm) {
    throw Error("truth/cameras.json", "",
                fmt::format("{} cameras match the model by name: too few, or their centres do not "
                            "fix a similarity",
                            source.size()));
  }
  PoseErrors errors;
  errors.world_from_sfm = *world_from_sfm;
  errors.num_cameras = static_cast<int>(source.size());
  std::vector<double> positions, rotations;
  for (size_t i = 0; i < source.size(); ++i) {
    positions.push_back((*world_from_sfm * source[i] - target[i]).norm());
    const geom::Rigid3 cam_from_world = world_from_sfm->TransformPose(images[i]->cam_from_world);
    rotations.push_back(
        geom::AngleBetween(cam_from_world.rotation, true_cameras[i]->cam_from_world.rotation) *
        kRadToDeg);
  }
  errors.position_rms = Rms(positions);
  errors.position_median = Median(positions);
  errors.position_max = *std::max_element(positions.begin(), positions.end());
  errors.rotation_mean_deg =
      std::accumulate(rotations.begin(), rotations.end(), 0.0) / rotations.size();
  errors.rotation_median_deg = Median(rotations);
  errors.rotation_max_deg = *std::max_element(rotations.begin(), rotations.end());
  for (const auto& [name, sim] : sfm_from_scan) {
    auto it = truth.world_from_scan.find(name);
    if (it == truth.world_from_scan.end()) {
      throw Error("truth/scans.json", name, "no true pose for this scan");
    }
    const geom::Sim3 world_from_scan = *world_from_sfm * sim;
    errors.scans.push_back(
        {name, (world_from_scan.translation - it->second.translation).norm(),
         geom::AngleBetween(world_from_scan.rotation, it->second.rotation) * kRadToDeg,
         world_from_scan.scale});
  }
  return errors;
}

// ---------------------------------------------------------------------------------------------
// Completeness inputs.

std::vector<Eigen::Vector3f> GroundSfmPoints(const geom::Reconstruction& model,
                                             const EvalTruth& truth,
                                             const geom::Sim3& world_from_sfm) {
  std::unordered_map<uint32_t, bool> aerial;  // image_id -> aerial
  for (const geom::Image& image : model.images) {
    auto it = truth.cameras.find(image.name);
    aerial[image.image_id] = it != truth.cameras.end() && it->second.aerial;
  }
  std::vector<Eigen::Vector3f> points;
  points.reserve(model.points3D.size());
  for (const geom::Point3D& point : model.points3D) {
    const bool seen_from_ground =
        std::any_of(point.track.begin(), point.track.end(), [&](const geom::TrackElement& e) {
          return aerial.count(e.image_id) && !aerial[e.image_id];
        });
    if (seen_from_ground) points.push_back((world_from_sfm * point.xyz).cast<float>());
  }
  return points;
}

std::vector<uint8_t> ReadFaceIndoor(const fs::path& faces_path, size_t num_faces) {
  // faces.csv: face,material,low_texture,complex,indoor,area (a header, one line per face).
  std::vector<uint8_t> face_indoor(num_faces, 0);
  std::vector<uint8_t> seen(num_faces, 0);
  geom::TextReader reader(faces_path.string());
  std::string_view line;
  if (!reader.NextLine(&line)) reader.Fail("empty file: expected a header");
  int indoor_column = -1, face_column = -1;
  {
    int column = 0;
    size_t start = 0;
    const std::string header(line);
    while (start <= header.size()) {
      const size_t comma = std::min(header.find(',', start), header.size());
      const std::string name = header.substr(start, comma - start);
      if (name == "indoor") indoor_column = column;
      if (name == "face") face_column = column;
      ++column;
      start = comma + 1;
    }
  }
  if (indoor_column < 0 || face_column < 0) reader.Fail("expected columns face and indoor");
  while (reader.NextLine(&line)) {
    if (line.empty()) continue;
    std::vector<std::string_view> fields;
    size_t start = 0;
    while (start <= line.size()) {
      const size_t comma = std::min(line.find(',', start), line.size());
      fields.push_back(line.substr(start, comma - start));
      start = comma + 1;
    }
    int64_t face = 0, flag = 0;
    if (static_cast<int>(fields.size()) <= std::max(indoor_column, face_column) ||
        !geom::ParseNumber(fields[face_column], &face) ||
        !geom::ParseNumber(fields[indoor_column], &flag) || (flag != 0 && flag != 1)) {
      reader.Fail("expected a face index and an indoor flag 0 or 1");
    }
    if (face < 0 || face >= static_cast<int64_t>(num_faces)) {
      reader.Fail(fmt::format("face {} is not in the mesh ({} faces)", face, num_faces));
    }
    face_indoor[face] = static_cast<uint8_t>(flag);
    seen[face] = 1;
  }
  if (std::find(seen.begin(), seen.end(), 0) != seen.end()) {
    throw Error(faces_path.string(), "", "does not label every face of the mesh");
  }
  return face_indoor;
}

// ---------------------------------------------------------------------------------------------
// Plots.

namespace {

// 5x7 glyphs, one byte per row, bit 4 the leftmost column.
struct Glyph {
  char c;
  std::array<uint8_t, 7> rows;
};

constexpr Glyph kFont[] = {
    {'0', {0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E}},
    {'1', {0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E}},
    {'2', {0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F}},
    {'3', {0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E}},
    {'4', {0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02}},
    {'5', {0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E}},
    {'6', {0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E}},
    {'7', {0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08}},
    {'8', {0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E}},
    {'9', {0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C}},
    {'A', {0x0E, 0x11, 0x11, 0x11, 0x1F, 0x11, 0x11}},
    {'B', {0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E}},
    {'C', {0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E}},
    {'D', {0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C}},
    {'E', {0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F}},
    {'F', {0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10}},
    {'G', {0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F}},
    {'H', {0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11}},
    {'I', {0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E}},
    {'J', {0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C}},
    {'K', {0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11}},
    {'L', {0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F}},
    {'M', {0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11}},
    {'N', {0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11}},
    {'O', {0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E}},
    {'P', {0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10}},
    {'Q', {0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D}},
    {'R', {0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11}},
    {'S', {0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E}},
    {'T', {0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04}},
    {'U', {0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E}},
    {'V', {0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04}},
    {'W', {0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A}},
    {'X', {0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11}},
    {'Y', {0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04}},
    {'Z', {0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F}},
    {'.', {0x00, 0x00, 0x00, 0x00, 0x00, 0x0C, 0x0C}},
    {',', {0x00, 0x00, 0x00, 0x00, 0x0C, 0x04, 0x08}},
    {'-', {0x00, 0x00, 0x00, 0x1F, 0x00, 0x00, 0x00}},
    {'+', {0x00, 0x04, 0x04, 0x1F, 0x04, 0x04, 0x00}},
    {'=', {0x00, 0x00, 0x1F, 0x00, 0x1F, 0x00, 0x00}},
    {'(', {0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02}},
    {')', {0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08}},
    {'/', {0x00, 0x01, 0x02, 0x04, 0x08, 0x10, 0x00}},
    {':', {0x00, 0x0C, 0x0C, 0x00, 0x0C, 0x0C, 0x00}},
    {'%', {0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03}},
    {'_', {0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x1F}},
    {'?', {0x0E, 0x11, 0x01, 0x02, 0x04, 0x00, 0x04}},
};

constexpr int kGlyphAdvance = 6;  // 5 columns and a gap

using Canvas = render::Image<geom::Rgb8>;

void SetPixel(Canvas* canvas, int x, int y, const geom::Rgb8& color) {
  if (x >= 0 && y >= 0 && x < canvas->width && y < canvas->height) (*canvas)(x, y) = color;
}

void FillRect(Canvas* canvas, int x0, int y0, int x1, int y1, const geom::Rgb8& color) {
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) SetPixel(canvas, x, y, color);
  }
}

int TextWidth(const std::string& text, int scale) {
  return static_cast<int>(text.size()) * kGlyphAdvance * scale;
}

// Draws `text` with its top-left corner at (x, y); `vertical` turns it a quarter counter-clockwise
// (reading bottom to top, for the y axis label), then (x, y) is its bottom-left corner.
void DrawText(Canvas* canvas, const std::string& text, int x, int y, int scale,
              const geom::Rgb8& color, bool vertical = false) {
  for (size_t k = 0; k < text.size(); ++k) {
    char c = text[k];
    if (c >= 'a' && c <= 'z') c = static_cast<char>(c - 'a' + 'A');
    if (c == ' ') continue;
    const Glyph* glyph = nullptr;
    for (const Glyph& g : kFont) {
      if (g.c == c) glyph = &g;
    }
    if (glyph == nullptr) glyph = &kFont[std::size(kFont) - 1];  // '?'
    const int offset = static_cast<int>(k) * kGlyphAdvance * scale;
    for (int row = 0; row < 7; ++row) {
      for (int col = 0; col < 5; ++col) {
        if (!((glyph->rows[row] >> (4 - col)) & 1)) continue;
        for (int sy = 0; sy < scale; ++sy) {
          for (int sx = 0; sx < scale; ++sx) {
            const int u = offset + col * scale + sx, v = row * scale + sy;
            if (vertical) {
              SetPixel(canvas, x + v, y - u, color);
            } else {
              SetPixel(canvas, x + u, y + v, color);
            }
          }
        }
      }
    }
  }
}

// A line two pixels wide (Bresenham, each step a 2x2 dot).
void DrawLine(Canvas* canvas, int x0, int y0, int x1, int y1, const geom::Rgb8& color) {
  const int dx = std::abs(x1 - x0), dy = -std::abs(y1 - y0);
  const int sx = x0 < x1 ? 1 : -1, sy = y0 < y1 ? 1 : -1;
  int error = dx + dy;
  while (true) {
    FillRect(canvas, x0, y0, x0 + 1, y0 + 1, color);
    if (x0 == x1 && y0 == y1) break;
    const int e2 = 2 * error;
    if (e2 >= dy) {
      error += dy;
      x0 += sx;
    }
    if (e2 <= dx) {
      error += dx;
      y0 += sy;
    }
  }
}

std::string TickLabel(double value) {
  if (std::abs(value) < 1e-12) return "0";
  return fmt::format("{:.3g}", value);
}

}  // namespace

render::Image<geom::Rgb8> DrawLinePlot(const LinePlot& plot) {
  if (plot.width < 200 || plot.height < 150) {
    throw Error("", "plot", "a canvas of at least 200 x 150 pixels is needed");
  }
  if (!(plot.x_max > plot.x_min) || !(plot.y_max > plot.y_min) || !std::isfinite(plot.x_min) ||
      !std::isfinite(plot.x_max) || !std::isfinite(plot.y_min) || !std::isfinite(plot.y_max)) {
    throw Error("", "plot", "expected finite ranges with max > min");
  }
  const geom::Rgb8 white = {255, 255, 255}, black = {0, 0, 0}, grid = {225, 225, 225};
  Canvas canvas(plot.width, plot.height, white);
  const int left = 70, right = plot.width - 20, top = 36, bottom = plot.height - 46;
  auto to_x = [&](double x) {
    return left + static_cast<int>(
                      std::lround((x - plot.x_min) / (plot.x_max - plot.x_min) * (right - left)));
  };
  auto to_y = [&](double y) {
    return bottom - static_cast<int>(
                        std::lround((y - plot.y_min) / (plot.y_max - plot.y_min) * (bottom - top)));
  };
  // Four steps on x (the curves span 4 τ: ticks at τ, 2τ, ...), five on y (20 % steps).
  constexpr int kTicksX = 4, kTicksY = 5;
  for (int i = 0; i <= kTicksX; ++i) {
    const double xv = plot.x_min + (plot.x_max - plot.x_min) * i / kTicksX;
    const int x = to_x(xv);
    for (int yy = top; yy <= bottom; ++yy) SetPixel(&canvas, x, yy, grid);
    FillRect(&canvas, x, bottom, x, bottom + 5, black);
    const std::string label = TickLabel(xv);
    DrawText(&canvas, label, x - TextWidth(label, 1) / 2, bottom + 9, 1, black);
  }
  for (int i = 0; i <= kTicksY; ++i) {
    const double yv = plot.y_min + (plot.y_max - plot.y_min) * i / kTicksY;
    const int y = to_y(yv);
    for (int xx = left; xx <= right; ++xx) SetPixel(&canvas, xx, y, grid);
    FillRect(&canvas, left - 5, y, left, y, black);
    const std::string label = TickLabel(yv);
    DrawText(&canvas, label, left - 9 - TextWidth(label, 1), y - 3, 1, black);
  }
  FillRect(&canvas, left, top, left, bottom, black);
  FillRect(&canvas, left, bottom, right, bottom, black);
  DrawText(&canvas, plot.title, (left + right) / 2 - TextWidth(plot.title, 2) / 2, 10, 2, black);
  DrawText(&canvas, plot.x_label, (left + right) / 2 - TextWidth(plot.x_label, 1) / 2, bottom + 24,
           1, black);
  DrawText(&canvas, plot.y_label, 14, (top + bottom) / 2 + TextWidth(plot.y_label, 1) / 2, 1, black,
           /*vertical=*/true);
  for (const PlotSeries& series : plot.series) {
    for (size_t i = 1; i < series.points.size(); ++i) {
      const Eigen::Vector2d& a = series.points[i - 1];
      const Eigen::Vector2d& b = series.points[i];
      if (!a.allFinite() || !b.allFinite()) continue;
      DrawLine(&canvas, to_x(a.x()), to_y(a.y()), to_x(b.x()), to_y(b.y()), series.color);
    }
  }
  // Legend, bottom right inside the axes (the curves rise to the upper left).
  int legend_width = 0;
  for (const PlotSeries& series : plot.series) {
    legend_width = std::max(legend_width, TextWidth(series.label, 1));
  }
  const int row = 12;
  const int x0 = right - legend_width - 40;
  int y0 = bottom - 10 - row * static_cast<int>(plot.series.size());
  for (const PlotSeries& series : plot.series) {
    FillRect(&canvas, x0, y0 + 2, x0 + 20, y0 + 4, series.color);
    DrawText(&canvas, series.label, x0 + 26, y0, 1, black);
    y0 += row;
  }
  return canvas;
}

// ---------------------------------------------------------------------------------------------
// The stage.

void EvalOptions::Check() const {
  if (tau < 0.0 || !std::isfinite(tau)) throw Error("", "tau", "must be finite and >= 0");
  if (reference_radius < 0.0 || !std::isfinite(reference_radius)) {
    throw Error("", "reference_radius", "must be finite and >= 0");
  }
  if (curve_points < 2) throw Error("", "curve_points", "must be >= 2");
  if (reference_pairs < 1) throw Error("", "reference_pairs", "must be >= 1");
  if (!(near_scan_radius > 0.0) || !std::isfinite(near_scan_radius)) {
    throw Error("", "near_scan_radius", "must be finite and > 0");
  }
  if (!(near_scan_cell > 0.0) || !std::isfinite(near_scan_cell)) {
    throw Error("", "near_scan_cell", "must be finite and > 0");
  }
  if (!(gt_piece_size > 0.0) || !std::isfinite(gt_piece_size)) {
    throw Error("", "gt_piece_size", "must be finite and > 0");
  }
  try {
    gt_scanner.Check();
  } catch (const std::invalid_argument& e) {
    throw Error("", "gt_scanner", e.what());
  }
  if (threads < 0) throw Error("", "threads", "must be >= 0");
  if (omega_sweep && omega_lg.empty()) throw Error("", "omega_lg", "must not be empty");
  for (int lg : omega_lg) {
    if (lg < -12 || lg > 12) throw Error("", "omega_lg", "each lg(r_c) must lie in [-12, 12]");
  }
  merge.Check();
}

json EvalOptions::ToJson() const {
  return {{"tau", tau},
          {"reference_radius", reference_radius},
          {"reference_pairs", reference_pairs},
          {"near_scan_radius", near_scan_radius},
          {"near_scan_cell", near_scan_cell},
          {"curve_points", curve_points},
          {"baselines", baselines},
          {"omega_sweep", omega_sweep},
          {"completeness", completeness},
          {"gt_scanned_only", gt_scanned_only},
          {"gt_piece_size", gt_piece_size},
          {"gt_scanner", gt_scanner.ToJson()},
          {"omega_lg", omega_lg},
          {"merge", merge.ToJson()}};
}

namespace {

struct Method {
  std::string key;    // report.json key
  std::string label;  // table column
  const geom::Reconstruction* model = nullptr;
  ScanPoses scans;
};

ScanPoses PosesOf(const MergeResult& result) {
  ScanPoses poses;
  for (const MergedScan& scan : result.scans) poses.emplace_back(scan.name, scan.sfm_from_scan);
  return poses;
}

// The merge's inputs with only the named scans.
MergeInputs ScansOnly(const MergeInputs& inputs, const std::vector<std::string>& names) {
  MergeInputs subset{inputs.workspace, inputs.model, {}};
  for (const MergeInputs::Scan& scan : inputs.scans) {
    if (std::find(names.begin(), names.end(), scan.name) != names.end()) {
      subset.scans.push_back(scan);
    }
  }
  return subset;
}

// merged/scans.json: the fine result's scans.
ScanPoses ReadMergedScans(const Workspace& workspace) {
  const std::string file = (workspace.merged() / "scans.json").string();
  const json merged = ReadJsonFile(file);
  const json& scans = JsonMember(merged, "scans", file, "");
  if (!scans.is_array()) throw Error(file, "scans", "expected an array");
  ScanPoses poses;
  for (size_t i = 0; i < scans.size(); ++i) {
    const std::string where = "scans[" + std::to_string(i) + "]";
    poses.emplace_back(StringMember(scans[i], "name", file, where),
                       Sim3FromJson(JsonMember(scans[i], "sfm_from_scan", file, where), file,
                                    where + ".sfm_from_scan"));
  }
  if (poses.empty()) throw Error(file, "scans", "no merged scan");
  return poses;
}

// The registered scans of coarse/ in name order, with both coarse poses (PoseOf).
struct CoarseScans {
  ScanPoses refined;
  ScanPoses ransac;
  std::vector<std::string> without_ransac;  // those whose `ransac` pose is the refined one
};

CoarseScans ReadCoarseScans(const Workspace& workspace) {
  const fs::path folder = workspace.coarse();
  if (!fs::is_directory(folder)) throw Error(folder.string(), "", "no coarse folder");
  std::vector<fs::path> files;
  for (const fs::directory_entry& entry : fs::directory_iterator(folder)) {
    if (entry.path().extension() == ".json" && entry.path().filename() != "summary.json") {
      files.push_back(entry.path());
    }
  }
  std::sort(files.begin(), files.end());
  CoarseScans scans;
  for (const fs::path& path : files) {
    const CoarseRegistration coarse = ReadCoarseRegistration(path);
    if (coarse.status != CoarseStatus::kRegistered) continue;
    scans.refined.emplace_back(coarse.scan, PoseOf(coarse, CoarsePose::kRefined));
    scans.ransac.emplace_back(coarse.scan, PoseOf(coarse, CoarsePose::kRansac));
    if (RansacModel(coarse) == nullptr) scans.without_ransac.push_back(coarse.scan);
  }
  if (scans.refined.empty()) throw Error(folder.string(), "", "no registered scan");
  return scans;
}

json PrToJson(const PrecisionRecall& s) {
  return {{"tau", s.tau},
          {"precision", s.precision},
          {"recall", s.recall},
          {"fscore", s.fscore},
          {"num_reconstruction", s.num_reconstruction},
          {"num_ground_truth", s.num_ground_truth}};
}

json AccuracyToJson(const MergingAccuracy& a) {
  json pairs = json::array();
  for (const PairError& p : a.pairs) {
    pairs.push_back(
        {{"point3D_id", p.point3D_id}, {"indoor", p.indoor}, {"scan", p.scan}, {"error", p.error}});
  }
  return {{"rms", a.rms},
          {"rms_indoor", a.rms_indoor},
          {"rms_outdoor", a.rms_outdoor},
          {"num_indoor", a.num_indoor},
          {"num_outdoor", a.num_outdoor},
          {"num_missing", a.num_missing},
          {"num_unseen", a.num_unseen},
          {"pairs", pairs}};
}

json NearScanToJson(const NearScanAccuracy& a) {
  return {{"median", a.median}, {"p90", a.p90}, {"num_points", a.num_points}};
}

json PoseErrorsToJson(const PoseErrors& e) {
  json scans = json::array();
  for (const ScanPoseError& s : e.scans) {
    scans.push_back({{"name", s.name},
                     {"position", s.position},
                     {"rotation_deg", s.rotation_deg},
                     {"scale", s.scale}});
  }
  return {{"world_from_sfm", Sim3ToJson(e.world_from_sfm)},
          {"num_cameras", e.num_cameras},
          {"position_rms", e.position_rms},
          {"position_median", e.position_median},
          {"position_max", e.position_max},
          {"rotation_mean_deg", e.rotation_mean_deg},
          {"rotation_median_deg", e.rotation_median_deg},
          {"rotation_max_deg", e.rotation_max_deg},
          {"scans", scans}};
}

// Tanks and Temples colours: within τ a ramp from dark blue (0) over green to yellow (τ), beyond τ
// red.
geom::Rgb8 ErrorColor(float distance, double tau) {
  // +inf: nothing within 4 τ, so beyond τ too.
  if (!(distance < tau)) return {220, 30, 30};
  const double t = distance / tau;
  const double r = t < 0.5 ? 0.0 : (t - 0.5) * 2.0 * 250.0;
  const double g = t < 0.5 ? 60.0 + t * 2.0 * 140.0 : 200.0 + (t - 0.5) * 2.0 * 30.0;
  const double b = t < 0.5 ? 160.0 - t * 2.0 * 100.0 : 60.0 - (t - 0.5) * 2.0 * 60.0;
  return {static_cast<uint8_t>(std::lround(r)), static_cast<uint8_t>(std::lround(g)),
          static_cast<uint8_t>(std::lround(b))};
}

void WriteErrorPly(const fs::path& path, const std::vector<Eigen::Vector3f>& points,
                   const std::vector<float>& distances, double tau, const std::string& comment) {
  geom::PointCloud cloud;
  cloud.xyz = points;
  cloud.rgb.resize(points.size());
  geom::PlyScalarField distance{"distance", geom::PlyType::kFloat32, {}};
  distance.values.resize(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    cloud.rgb[i] = ErrorColor(distances[i], tau);
    // -1: nothing on the other side within the largest threshold of the curves (4 τ).
    distance.values[i] = std::isfinite(distances[i]) ? distances[i] : -1.0f;
  }
  geom::PlyWriteOptions options;
  options.comments = {comment,
                      fmt::format("scanmerge eval: tau {} m; distance -1 = not within 4 tau", tau)};
  geom::WritePly(path.string(), cloud, {distance}, options);
}

// The first point of each cube of size `cell`, with its distance: the clouds at τ/2 are GBs.
void ThinToCubes(double cell, std::vector<Eigen::Vector3f>* points, std::vector<float>* distances) {
  std::unordered_set<VoxelKey, VoxelKeyHash> taken;
  size_t kept = 0;
  for (size_t i = 0; i < points->size(); ++i) {
    const Eigen::Vector3f& p = (*points)[i];
    const VoxelKey cube{static_cast<int64_t>(std::floor(p.x() / cell)),
                        static_cast<int64_t>(std::floor(p.y() / cell)),
                        static_cast<int64_t>(std::floor(p.z() / cell))};
    if (!taken.insert(cube).second) continue;
    (*points)[kept] = p;
    (*distances)[kept] = (*distances)[i];
    ++kept;
  }
  points->resize(kept);
  distances->resize(kept);
}

std::string Mm(double metres) { return fmt::format("{:.2f} mm", metres * 1000.0); }

std::string Pct(double share) { return fmt::format("{:.2f}", share * 100.0); }

// The paper's τ (Sec. IV, after Tanks and Temples).
constexpr double kPaperTau = 0.01;
// precision_fine.ply and recall_fine.ply show one voxel per cube of about this size (metres): all
// of them would be GBs on the `small` world.
constexpr double kRecallPlyCell = 0.05;

// The paper's τ where its voxels (τ/2) hold at least 2 x 2 samples of the surface, so that the
// ground truth has no holes; else 4 x the spacing, which keeps that ratio.
bool PaperTauFits(const EvalTruth& truth) {
  return truth.gt_sampling && 2 * truth.gt_sampling->spacing <= kPaperTau / 2 * (1 + 1e-9);
}

double DefaultTau(const EvalTruth& truth) {
  if (!truth.gt_sampling) return 0.05;
  return PaperTauFits(truth) ? kPaperTau : 4 * truth.gt_sampling->spacing;
}

std::string TauRule(const EvalTruth& truth) {
  if (!truth.gt_sampling) return "default 5 cm";
  return PaperTauFits(truth) ? "the paper's 1 cm (tau/2 >= 2 x gt_spacing)"
                             : "4 x gt_spacing (the paper's 1 cm needs gt_spacing <= 2.5 mm)";
}

// The scans of each t_c of the plan and whether they are all in the workspace.
struct PlannedSet {
  double t_c = 0.0;
  std::string label;               // "1/8"
  int num_scans = -1;              // -1: unknown (no plan)
  std::vector<std::string> scans;  // merged scans that belong to it, in plan order
  bool measured = false;
  // Measured with a merge of its own scans alone, as the paper plans, scans and merges at each
  // t_c; false where they are every scan of merged/.
  bool own_merge = false;
  // Measured in the t_c experiment's workspace instead (the scans above are then the ones it
  // merged): its root, and its merged/scans.json.
  fs::path experiment;
  ScanPoses experiment_scans;
  std::string note;
};

// "1/8" or "0.125".
bool ParseFraction(std::string_view token, double* value) {
  const size_t slash = token.find('/');
  if (slash == std::string_view::npos) return geom::ParseNumber(token, value) && *value > 0.0;
  double a = 0.0, b = 0.0;
  if (!geom::ParseNumber(token.substr(0, slash), &a) ||
      !geom::ParseNumber(token.substr(slash + 1), &b) || !(b > 0.0) || !(a > 0.0)) {
    return false;
  }
  *value = a / b;
  return true;
}

std::vector<std::string_view> SplitCsv(std::string_view line) {
  std::vector<std::string_view> fields;
  size_t start = 0;
  while (start <= line.size()) {
    const size_t comma = std::min(line.find(',', start), line.size());
    std::string_view field = line.substr(start, comma - start);
    while (!field.empty() && (field.front() == ' ' || field.front() == '"')) field.remove_prefix(1);
    while (!field.empty() && (field.back() == ' ' || field.back() == '"' || field.back() == '\r')) {
      field.remove_suffix(1);
    }
    fields.push_back(field);
    start = comma + 1;
  }
  return fields;
}

// plan/coverage.csv: a header naming the t_c column ("coverage_threshold") and the scan-count
// column ("scans"), then one row per t_c.
std::vector<std::pair<double, int>> ReadCoverageCsv(const fs::path& path) {
  geom::TextReader reader(path.string());
  std::string_view line;
  if (!reader.NextLine(&line)) reader.Fail("empty file: expected a header");
  const std::vector<std::string_view> header = SplitCsv(line);
  int tc_column = -1, scans_column = -1;
  for (size_t i = 0; i < header.size(); ++i) {
    if (header[i] == "coverage_threshold") tc_column = static_cast<int>(i);
    if (header[i] == "scans") scans_column = static_cast<int>(i);
  }
  if (tc_column < 0 || scans_column < 0) {
    reader.Fail("expected a header with columns coverage_threshold and scans");
  }
  std::vector<std::pair<double, int>> rows;
  while (reader.NextLine(&line)) {
    if (line.empty()) continue;
    const std::vector<std::string_view> fields = SplitCsv(line);
    double t_c = 0.0;
    int64_t n = 0;
    if (static_cast<int>(fields.size()) <= std::max(tc_column, scans_column) ||
        !ParseFraction(fields[tc_column], &t_c) || !geom::ParseNumber(fields[scans_column], &n) ||
        n < 0) {
      reader.Fail("expected t_c > 0 (a number or a/b) and a scan count >= 0");
    }
    rows.emplace_back(t_c, static_cast<int>(n));
  }
  return rows;
}

std::string FractionLabel(double t_c) {
  for (int d : {1, 2, 4, 8, 16, 32, 64}) {
    if (std::abs(t_c * d - std::round(t_c * d)) < 1e-9 && std::round(t_c * d) == 1) {
      return d == 1 ? "1" : "1/" + std::to_string(d);
    }
  }
  return fmt::format("{:g}", t_c);
}

// The scan taken at each planned station, in plan order ("" where none was). The simulator's
// sidecars name the station a scan was taken at; the plan's stations are mapped to the same ids
// through their images (truth/cameras.json).
std::vector<std::string> PlannedScanNames(const Workspace& workspace,
                                          const std::vector<ScanEntry>& scans) {
  std::map<int64_t, std::string> scan_at_station;
  for (const ScanEntry& entry : scans) {
    if (entry.station) scan_at_station[*entry.station] = entry.name;
  }
  std::vector<std::string> names;
  for (int station : PlannedWorldStations(workspace)) {
    auto it = scan_at_station.find(station);
    names.push_back(it == scan_at_station.end() ? std::string() : it->second);
  }
  return names;
}

// A planned scan that was taken but that registration left out counts as the method's result
// without it (the note names it). A t_c with a planned scan not taken is measured in its
// experiment's workspace (pipeline/tc_experiment.h) where that has a merge, and is not measured
// otherwise; so is a plan none of whose scans registered.
std::vector<PlannedSet> PlannedSets(const Workspace& workspace, const std::vector<ScanEntry>& scans,
                                    const ScanPoses& merged) {
  const fs::path coverage = workspace.plan() / "coverage.csv";
  const fs::path stations_path = workspace.plan() / "stations.json";
  if (!fs::exists(coverage) || !fs::exists(stations_path)) return {};
  const std::vector<std::pair<double, int>> rows = ReadCoverageCsv(coverage);
  const std::vector<std::string> planned = PlannedScanNames(workspace, scans);
  std::vector<std::string> merged_names;
  for (const auto& [name, sim] : merged) merged_names.push_back(name);
  std::sort(merged_names.begin(), merged_names.end());
  std::vector<PlannedSet> sets;
  for (double t_c : kReconstructionTableTcs) {
    PlannedSet set;
    set.t_c = t_c;
    set.label = FractionLabel(t_c);
    for (const auto& [row_tc, n] : rows) {
      if (std::abs(row_tc - t_c) < 1e-9) set.num_scans = n;
    }
    if (set.num_scans < 0) {
      set.note = "not in plan/coverage.csv";
      sets.push_back(set);
      continue;
    }
    // The set's scans among `names` (plan order) merged in `in`; counts those not taken.
    std::string left_out;
    auto resolve = [&](const std::vector<std::string>& names, const ScanPoses& in) {
      set.scans.clear();
      left_out.clear();
      int not_taken = 0;
      for (int k = 0; k < set.num_scans; ++k) {
        const std::string name = k < static_cast<int>(names.size()) ? names[k] : "";
        if (name.empty()) {
          ++not_taken;
        } else if (std::none_of(in.begin(), in.end(),
                                [&](const auto& scan) { return scan.first == name; })) {
          left_out += (left_out.empty() ? "" : ", ") + name;
        } else {
          set.scans.push_back(name);
        }
      }
      return not_taken;
    };
    int not_taken = resolve(planned, merged);
    std::string how = "the fine merge of merged/";
    const Workspace experiment(TcExperimentRoot(workspace, t_c));
    if (not_taken > 0 && fs::exists(experiment.merged() / "scans.json")) {
      set.experiment = experiment.root();
      set.experiment_scans = ReadMergedScans(experiment);
      not_taken =
          resolve(PlannedScanNames(experiment, ListScans(experiment)), set.experiment_scans);
      how = fmt::format("merged by themselves in {}",
                        fs::relative(experiment.root(), workspace.root()).generic_string());
    }
    set.measured = not_taken == 0 && !set.scans.empty();
    std::vector<std::string> sorted = set.scans;
    std::sort(sorted.begin(), sorted.end());
    set.own_merge = set.measured && set.experiment.empty() && sorted != merged_names;
    if (set.own_merge) how = "merged by themselves";
    if (not_taken > 0) {
      set.note = fmt::format("not measured: {} of its {} planned scans were not taken", not_taken,
                             set.num_scans);
    } else if (set.num_scans == 0) {
      set.note = "not measured: no scan planned";
    } else if (set.scans.empty()) {
      set.note =
          fmt::format("not measured: registration left out its planned scans ({})", left_out);
    } else if (left_out.empty()) {
      set.note = fmt::format("the {} planned scans, {}", set.num_scans, how);
    } else {
      set.note = fmt::format("{} of the {} planned scans, {} ({} left out by registration)",
                             set.scans.size(), set.num_scans, how, left_out);
    }
    sets.push_back(set);
  }
  return sets;
}

struct SweepEntry {
  int lg = 0;
  double omega = 0.0;
  double initial_cost_ratio = 0.0;
  int iterations = 0;
  MergingAccuracy accuracy;
  NearScanAccuracy near_scan;
};

struct CompletenessMethod {
  std::string key;
  std::string label;
  bool measured = false;
  std::string note;
  std::vector<std::string> scans;
  PrecisionRecall all, indoor, outdoor;
  std::vector<PrecisionRecall> curve;
};

const geom::Rgb8 kSeriesColors[] = {{90, 90, 90},  {200, 40, 40},  {40, 110, 200},
                                    {40, 150, 60}, {150, 60, 180}, {230, 140, 20}};

void WriteCurvePlot(const fs::path& path, const std::vector<CompletenessMethod>& methods,
                    double max_tau, bool precision) {
  LinePlot plot;
  plot.title = precision ? "Precision" : "Recall";
  plot.x_label = "tau (cm)";
  plot.y_label = precision ? "precision (%)" : "recall (%)";
  plot.x_max = max_tau * 100.0;
  plot.y_max = 100.0;
  size_t color = 0;
  for (const CompletenessMethod& m : methods) {
    if (!m.measured) continue;
    PlotSeries series;
    series.label = m.label;
    series.color = kSeriesColors[color++ % std::size(kSeriesColors)];
    series.points.emplace_back(0.0, 0.0);
    for (const PrecisionRecall& s : m.curve) {
      series.points.emplace_back(s.tau * 100.0, (precision ? s.precision : s.recall) * 100.0);
    }
    plot.series.push_back(std::move(series));
  }
  render::WriteImage(path.string(), DrawLinePlot(plot));
}

std::string MarkdownTables(const json& report) {
  std::string md;
  const json& merging = report["merging"];
  // Table comparison.
  md += "### Merging accuracy (Table comparison: RMS of the reference pairs)\n\n";
  const std::pair<const char*, const char*> columns[] = {
      {"coarse", "Baseline: Coarse"},
      {"coarse_refined", "Coarse + reprojection"},
      {"similarity_icp", "Knapitsch et al."},
      {"point_to_plane_icp", "Schöps et al."},
      {"fine", "Ours: Fine"}};
  md += "| Method |";
  std::string rule = "|---|";
  for (const auto& [key, label] : columns) {
    md += fmt::format(" {} |", label);
    rule += "---|";
  }
  md += "\n" + rule + "\n";
  for (const auto& [row, key_rms, key_n] :
       {std::tuple{"all", "rms", ""}, std::tuple{"indoor", "rms_indoor", "num_indoor"},
        std::tuple{"outdoor", "rms_outdoor", "num_outdoor"}}) {
    md += fmt::format("| {} |", row);
    for (const auto& [key, label] : columns) {
      if (!merging.contains(key)) {
        md += " not measured |";
        continue;
      }
      const json& m = merging[key];
      const bool empty = std::string(key_n).empty() ? m["pairs"].empty() : m[key_n].get<int>() == 0;
      md += empty ? " - |" : fmt::format(" {} |", Mm(m[key_rms].get<double>()));
    }
    md += "\n";
  }
  if (merging.contains("fine")) {
    const json& f = merging["fine"];
    md += fmt::format(
        "\n{} reference pairs measured ({} indoor, {} outdoor), the first of the {} candidates "
        "(farthest-point order) that a scan saw, each in the nearest scan that has a laser point "
        "within {:.3g} cm of it; {} seen by no merged scan, {} not in the model.\n",
        f["pairs"].size(), f["num_indoor"].get<int>(), f["num_outdoor"].get<int>(),
        report.value("reference_candidates", size_t{0}),
        report["reference_radius"].get<double>() * 100.0, f["num_unseen"].get<int>(),
        f["num_missing"].get<int>());
  }
  md +=
      "\nBaseline: Coarse is the paper's coarse registration, RANSAC + Umeyama on the 3D-3D pairs";
  if (!report["coarse_fallbacks"].empty()) {
    md += fmt::format(" ({}: no RANSAC model, the registered pose)",
                      fmt::join(report["coarse_fallbacks"].get<std::vector<std::string>>(), ", "));
  }
  md += fmt::format(
      "; Coarse + reprojection is the register stage's result, each scan refined on its laser "
      "points' reprojection into the captured images with the cameras held. Knapitsch et al., "
      "Schöps et al. and the ω sweep start each scan from the {} (merge --start {}), and Eq. "
      "cost sets ω at the {} (--omega-from {}).\n",
      report.value("merge_start", "") == "ransac" ? "former" : "latter",
      report.value("merge_start", ""),
      report.value("merge_omega_from", "") == "ransac" ? "former" : "latter",
      report.value("merge_omega_from", ""));
  auto interval = [&](const std::string& key) {
    if (!report.contains(key + "_interval")) return std::string();
    const json& i = report[key + "_interval"];
    return fmt::format(" ({:.2f}-{:.2f})", i[0].get<double>(), i[1].get<double>());
  };
  // "fine / coarse: 0.431 (0.28-0.80); fine / (coarse + reprojection): ..." over the methods
  // measured, of the pairs' RMS (suffix "") or the near-scan median ("_near_scan").
  auto ratios = [&](const std::string& suffix) {
    const std::pair<const char*, const char*> labels[] = {
        {"coarse", "coarse"},
        {"coarse_refined", "(coarse + reprojection)"},
        {"similarity_icp", "Knapitsch et al."},
        {"point_to_plane_icp", "Schöps et al."}};
    std::vector<std::string> items;
    for (const auto& [method, label] : labels) {
      const std::string key = std::string("fine_over_") + method + suffix;
      if (!report.contains(key)) continue;
      items.push_back(
          fmt::format("fine / {}: {:.3f}{}", label, report[key].get<double>(), interval(key)));
    }
    return fmt::format("{}", fmt::join(items, "; "));
  };
  if (report.contains("fine_over_coarse")) {
    std::string line = ratios("");
    line[0] = 'F';
    md += "\n" + line + ".";
    if (report.contains("fine_over_coarse_interval")) {
      md += " In brackets: the 95 % interval of a paired bootstrap over the pairs both measured.";
    }
    md += "\n";
  }
  if (report.contains("fine_over_coarse_near_scan")) {
    md += fmt::format(
        "\nEvery SfM point within {:.3g} m of a scan (true places from truth/points.csv), measured "
        "as a pair, median | 90th percentile:\n\n| Method |",
        report["near_scan_radius"].get<double>());
    std::string sep = "|---|", row = "| near scans |";
    for (const auto& [key, label] : columns) {
      if (!merging.contains(key) || !merging[key].contains("near_scan")) continue;
      const json& n = merging[key]["near_scan"];
      md += fmt::format(" {} |", label);
      sep += "---|";
      row += fmt::format(" {} \\| {} ({} points) |", Mm(n["median"].get<double>()),
                         Mm(n["p90"].get<double>()), n["num_points"].get<int>());
    }
    md += "\n" + sep + "\n" + row + "\n";
    md += "\nNear scans, " + ratios("_near_scan") + ".";
    if (report.contains("fine_over_coarse_near_scan_interval")) {
      md += fmt::format(
          " In brackets: the 95 % interval of a bootstrap over the {} cubes of {:.3g} m the points "
          "fall in (a cube's points share their errors).",
          report.value("near_scan_cubes", 0), report["near_scan_cell"].get<double>());
    }
    md += "\n";
  }
  // Table omega.
  if (report.contains("omega_sweep")) {
    const json& sweep = report["omega_sweep"];
    md += "\n### ω sweep (Table omega: RMS against lg(r_c), r_c = C_S(ω) / C_R)\n\n| lg(r_c) |";
    double best = std::numeric_limits<double>::infinity();
    for (const json& e : sweep["entries"]) best = std::min(best, e["rms"].get<double>());
    // A ratio with its 95 % interval, bold where the interval lies above 1 (the samples tell the
    // entry from the adaptive one).
    auto ratio = [](const json& r) {
      const std::string text = fmt::format("{:.3f} ({:.3f}-{:.3f})", r[0].get<double>(),
                                           r[1].get<double>(), r[2].get<double>());
      return r[1].get<double>() > 1.0 ? "**" + text + "**" : text;
    };
    // One row per entry key; a row that some entry lacks (no truth of the SfM points, no adaptive
    // entry) is left out.
    struct Row {
      std::string text;
      const char* key;
      std::function<std::string(const json&)> cell;
      bool complete = true;
    };
    std::vector<Row> rows = {
        {"| RMS |", "rms",
         [&](const json& v) {
           const double value = v.get<double>();
           return value == best ? "**" + Mm(value) + "**" : Mm(value);
         }},
        {"| RMS / adaptive |", "rms_over_adaptive", ratio},
        {"| ω |", "omega", [](const json& v) { return fmt::format("{:.3g}", v.get<double>()); }},
        {"| near scans, median |", "near_scan",
         [](const json& v) { return Mm(v["median"].get<double>()); }},
        {"| near scans / adaptive |", "near_scan_over_adaptive", ratio}};
    std::string sep = "|---|";
    for (const json& e : sweep["entries"]) {
      md += fmt::format(" {} |", e["lg_rc"].get<int>());
      sep += "---|";
      for (Row& row : rows) {
        if (!e.contains(row.key)) {
          row.complete = false;
        } else {
          row.text += " " + row.cell(e[row.key]) + " |";
        }
      }
    }
    md += "\n" + sep + "\n";
    for (const Row& row : rows) {
      if (row.complete) md += row.text + "\n";
    }
    if (rows[1].complete) {
      md += fmt::format(
          "\nEach entry over the adaptive one, with its 95 % interval (pairs: paired bootstrap{}); "
          "in bold where the interval lies above 1, so that the samples tell the entry worse than "
          "the adaptive ω.\n",
          rows[4].complete ? fmt::format("; near scans: bootstrap over {:.3g} m cubes",
                                         report.value("near_scan_cell", 0.0))
                           : "");
    }
    if (sweep.contains("adaptive")) {
      const json& a = sweep["adaptive"];
      md += fmt::format(
          "\nAdaptive ω (Eq. cost, lg(r_c) = 0): {}, rank {} of {} ({}){}.\n",
          Mm(a["rms"].get<double>()), a["rank"].get<int>(), sweep["entries"].size(),
          a["within_best_two"].get<bool>() ? "within the best two" : "NOT within the best two",
          a.contains("near_scan_rank")
              ? fmt::format("; near scans rank {}", a["near_scan_rank"].get<int>())
              : "");
    }
  }
  // Table reconstruction.
  if (report.contains("completeness")) {
    const json& c = report["completeness"];
    md += fmt::format(
        "\n### Reconstruction (Table reconstruction: P(τ) | R(τ) | F(τ) in %, τ = {:.3g} cm)\n\n",
        c["tau"].get<double>() * 100.0);
    if (c.value("gt_surface", "") == "scanned") {
      md += fmt::format(
          "Ground truth: the true surface a laser scanner sees from some ground station ({} "
          "stations: {:.0f} of {:.0f} m2).\n\n",
          c["gt_stations"].get<int>(), c["gt_area"].get<double>(), c["surface_area"].get<double>());
    } else if (c.contains("gt_surface")) {
      md += fmt::format("Ground truth: the whole true surface ({:.0f} m2).\n\n",
                        c["surface_area"].get<double>());
    }
    md += "| Method |";
    std::string sep = "|---|", scans = "| # scans |", measures = "| Measures |";
    for (const json& m : c["methods"]) {
      md += fmt::format(" {} |", m["label"].get<std::string>());
      sep += "---|";
      scans +=
          m["num_scans"].get<int>() < 0 ? " - |" : fmt::format(" {} |", m["num_scans"].get<int>());
      measures += " P(τ) \\| R(τ) \\| F(τ) |";
    }
    md += "\n" + sep + "\n" + measures + "\n" + scans + "\n";
    for (const char* region : {"all", "indoor", "outdoor"}) {
      const std::string name =
          std::string(region) == "all" ? "whole scene" : std::string(region) + " scene";
      std::string line = "| " + name + " |";
      bool any = false;
      for (const json& m : c["methods"]) {
        if (!m["measured"].get<bool>() || !m.contains(region)) {
          line += " not measured |";
          continue;
        }
        any = true;
        const json& s = m[region];
        line += fmt::format(" {} \\| {} \\| {} |", Pct(s["precision"].get<double>()),
                            Pct(s["recall"].get<double>()), Pct(s["fscore"].get<double>()));
      }
      if (any) md += line + "\n";
    }
    md += "\n";
    for (const json& m : c["methods"]) {
      md += fmt::format("- {}: {}\n", m["label"].get<std::string>(), m["note"].get<std::string>());
    }
  }
  // Poses.
  if (report.contains("poses")) {
    md += "\n### Pose errors against truth (after the best similarity of the camera centres)\n\n";
    md += "| Result | cameras | position RMS | median | max | rotation mean | median | max |\n";
    md += "|---|---|---|---|---|---|---|---|\n";
    for (const auto& [key, e] : report["poses"].items()) {
      md +=
          fmt::format("| {} | {} | {} | {} | {} | {:.4f}° | {:.4f}° | {:.4f}° |\n", key,
                      e["num_cameras"].get<int>(), Mm(e["position_rms"].get<double>()),
                      Mm(e["position_median"].get<double>()), Mm(e["position_max"].get<double>()),
                      e["rotation_mean_deg"].get<double>(), e["rotation_median_deg"].get<double>(),
                      e["rotation_max_deg"].get<double>());
    }
    md += "\n| Result | scan | position | rotation | scale |\n|---|---|---|---|---|\n";
    for (const auto& [key, e] : report["poses"].items()) {
      for (const json& s : e["scans"]) {
        md += fmt::format("| {} | {} | {} | {:.4f}° | {:.5f} |\n", key,
                          s["name"].get<std::string>(), Mm(s["position"].get<double>()),
                          s["rotation_deg"].get<double>(), s["scale"].get<double>());
      }
    }
  }
  return md;
}

}  // namespace

StageOutcome RunEvalStage(const Workspace& workspace, const EvalOptions& options, bool force,
                          EvalSummary* summary) {
  options.Check();
  StageSpec spec;
  spec.name = "eval";
  spec.parameters = options.ToJson();
  spec.inputs = {"sparse", "scans", "coarse", "matches", "merged", "plan", "truth", "experiments"};
  spec.output = "eval";
  return RunStage(workspace, spec, force, [&](const fs::path& staging) {
    EvalTruth truth = LoadEvalTruth(workspace);
    const double tau = options.tau > 0.0 ? options.tau : DefaultTau(truth);
    const geom::Reconstruction sparse = geom::ReadColmapModel(workspace.sparse().string());
    const geom::Reconstruction fine_model =
        geom::ReadColmapModel((workspace.merged() / "sparse").string());
    const ScanPoses fine_scans = ReadMergedScans(workspace);
    const CoarseScans coarse = ReadCoarseScans(workspace);

    json report = {{"format", "scanmerge-eval-3"}};
    report["coarse_fallbacks"] = coarse.without_ransac;
    report["merge_start"] = ToString(options.merge.start);
    report["merge_omega_from"] = ToString(options.merge.omega_from);
    // The paper's baseline is its coarse registration, RANSAC + Umeyama; the register stage's
    // refinement by reprojection (cameras held) is a step towards the fine merge, measured apart.
    std::vector<Method> methods = {
        {"coarse", "Baseline: Coarse", &sparse, coarse.ransac},
        {"coarse_refined", "Coarse + reprojection", &sparse, coarse.refined}};
    const std::vector<ScanEntry> scan_entries = ListScans(workspace);
    const std::vector<PlannedSet> planned = PlannedSets(workspace, scan_entries, fine_scans);
    const bool completeness = options.completeness && truth.gt_sampling && !truth.mesh.empty();
    // Each t_c whose scans are not those of merged/ gets a merge of its own scans (one per scan
    // set).
    std::map<std::vector<std::string>, size_t> own_merge_of;  // scans -> index among own merges
    std::vector<std::vector<std::string>> own_merge_scans;
    for (const PlannedSet& p : planned) {
      if (!completeness || !p.own_merge) continue;
      if (own_merge_of.emplace(p.scans, own_merge_scans.size()).second) {
        own_merge_scans.push_back(p.scans);
      }
    }
    // The baselines, the omega sweep and those merges are independent solves of the same inputs:
    // one per thread (each Ceres solve single-threaded, so the results do not depend on the count).
    const std::pair<MergeBaseline, Method> baselines[] = {
        {MergeBaseline::kSimilarityIcp, {"similarity_icp", "Knapitsch et al.", nullptr, {}}},
        {MergeBaseline::kPointToPlaneIcp, {"point_to_plane_icp", "Schöps et al.", nullptr, {}}}};
    const size_t num_baselines = options.baselines ? std::size(baselines) : 0;
    const size_t num_sweep = options.omega_sweep ? options.omega_lg.size() : 0;
    const size_t first_own_merge = num_baselines + num_sweep;
    std::vector<MergeResult> results(first_own_merge + own_merge_scans.size());
    if (!results.empty()) {
      const MergeInputs inputs = LoadMergeInputs(workspace);
      geom::Progress progress("eval: baselines, omega sweep and merges per t_c", results.size());
      render::ParallelFor(results.size(), render::ResolveThreads(options.threads), [&](size_t job) {
        MergeOptions m = options.merge;
        m.solver.show_progress = false;
        if (job < num_baselines) {
          results[job] = ComputeBaseline(inputs, baselines[job].first, m);
        } else if (job < first_own_merge) {
          m.solver.omega = -1.0;
          m.solver.cost_ratio = std::pow(10.0, options.omega_lg[job - num_baselines]);
          results[job] = ComputeMerge(inputs, m);
        } else {
          results[job] = ComputeMerge(ScansOnly(inputs, own_merge_scans[job - first_own_merge]), m);
        }
        progress.Add();
      });
      progress.Finish();
    }
    for (size_t b = 0; b < num_baselines; ++b) {
      Method m = baselines[b].second;
      m.model = &results[b].reconstruction;
      m.scans = PosesOf(results[b]);
      methods.push_back(std::move(m));
    }
    methods.push_back({"fine", "Ours: Fine", &fine_model, fine_scans});
    // The laser points of every scan the truth knows, in their own frames: which reference
    // points each saw, and the clouds of the completeness.
    // The experiments' own scans join it when their columns are scored.
    std::map<std::string, std::vector<Eigen::Vector3f>> points_in_scan;
    for (const ScanEntry& entry : scan_entries) {
      if (truth.world_from_scan.count(entry.name)) {
        points_in_scan[entry.name] = LoadScan(entry).points.xyz;
      }
    }
    const double reference_radius = options.reference_radius > 0.0
                                        ? options.reference_radius
                                        : truth.reference_radius.value_or(0.1);
    PairVisibility visibility = ComputePairVisibility(truth, points_in_scan, reference_radius);
    const size_t num_candidates = truth.reference_pairs.size();
    SelectReferencePairs(options.reference_pairs, &truth, &visibility);
    report["reference_candidates"] = num_candidates;
    json merging = json::object();
    std::map<std::string, MergingAccuracy> accuracy;
    std::map<std::string, NearScanAccuracy> near_scan;
    for (const Method& m : methods) {
      accuracy[m.key] = ComputeMergingAccuracy(*m.model, m.scans, truth, &visibility);
      merging[m.key] = AccuracyToJson(accuracy[m.key]);
      if (!truth.sfm_point_world.empty()) {
        near_scan[m.key] =
            ComputeNearScanAccuracy(*m.model, m.scans, truth, options.near_scan_radius);
        merging[m.key]["near_scan"] = NearScanToJson(near_scan[m.key]);
      }
    }
    report["reference_radius"] = reference_radius;
    report["near_scan_radius"] = options.near_scan_radius;
    report["near_scan_cell"] = options.near_scan_cell;
    report["merging"] = merging;
    for (const char* method :
         {"coarse", "coarse_refined", "similarity_icp", "point_to_plane_icp"}) {
      if (!merging.contains(method)) continue;
      const json& c = merging[method];
      const std::string key = std::string("fine_over_") + method;
      if (c["rms"].get<double>() > 0.0) {
        report[key] = merging["fine"]["rms"].get<double>() / c["rms"].get<double>();
      }
      if (const auto r = BootstrapRmsRatio(accuracy["fine"].pairs, accuracy[method].pairs)) {
        report[key + "_interval"] = {r->low, r->high};
      }
      if (c.contains("near_scan") && c["near_scan"]["median"].get<double>() > 0.0) {
        report[key + "_near_scan"] = merging["fine"]["near_scan"]["median"].get<double>() /
                                     c["near_scan"]["median"].get<double>();
      }
      if (near_scan.count(method)) {
        if (const auto r = BootstrapMedianRatio(near_scan["fine"], near_scan[method],
                                                options.near_scan_cell)) {
          report[key + "_near_scan_interval"] = {r->low, r->high};
          if (key == "fine_over_coarse") report["near_scan_cubes"] = r->num_clusters;
        }
      }
    }

    if (options.omega_sweep) {
      std::vector<SweepEntry> entries;
      for (size_t k = 0; k < num_sweep; ++k) {
        const MergeResult& r = results[num_baselines + k];
        // r_c where Eq. cost took it (MergeOptions::omega_from), not at the start.
        const double rc = r.omega_costs.reprojection > 0.0
                              ? r.summary.omega * r.omega_costs.space() / r.omega_costs.reprojection
                              : 0.0;
        entries.push_back({options.omega_lg[k], r.summary.omega, rc, r.summary.num_iterations,
                           ComputeMergingAccuracy(r.reconstruction, PosesOf(r), truth, &visibility),
                           ComputeNearScanAccuracy(r.reconstruction, PosesOf(r), truth,
                                                   options.near_scan_radius)});
      }
      const auto adaptive = std::find_if(entries.begin(), entries.end(),
                                         [](const SweepEntry& e) { return e.lg == 0; });
      json sweep = {{"entries", json::array()}};
      for (const SweepEntry& e : entries) {
        json& entry =
            sweep["entries"].emplace_back(json{{"lg_rc", e.lg},
                                               {"omega", e.omega},
                                               {"initial_cost_ratio", e.initial_cost_ratio},
                                               {"iterations", e.iterations},
                                               {"rms", e.accuracy.rms},
                                               {"rms_indoor", e.accuracy.rms_indoor},
                                               {"rms_outdoor", e.accuracy.rms_outdoor}});
        if (!truth.sfm_point_world.empty()) entry["near_scan"] = NearScanToJson(e.near_scan);
        // How far each entry lies from the adaptive ω, and whether the samples can tell.
        if (adaptive == entries.end()) continue;
        if (const auto r = BootstrapRmsRatio(e.accuracy.pairs, adaptive->accuracy.pairs)) {
          entry["rms_over_adaptive"] = {r->ratio, r->low, r->high};
        }
        if (!truth.sfm_point_world.empty()) {
          if (const auto r =
                  BootstrapMedianRatio(e.near_scan, adaptive->near_scan, options.near_scan_cell)) {
            entry["near_scan_over_adaptive"] = {r->ratio, r->low, r->high};
          }
        }
      }
      for (const SweepEntry& e : entries) {
        if (e.lg != 0) continue;
        int rank = 1, near_scan_rank = 1;
        for (const SweepEntry& other : entries) {
          rank += other.accuracy.rms < e.accuracy.rms;
          near_scan_rank += other.near_scan.median < e.near_scan.median;
        }
        sweep["adaptive"] = {{"lg_rc", 0},
                             {"omega", e.omega},
                             {"rms", e.accuracy.rms},
                             {"rank", rank},
                             {"within_best_two", rank <= 2}};
        if (!truth.sfm_point_world.empty()) sweep["adaptive"]["near_scan_rank"] = near_scan_rank;
      }
      report["omega_sweep"] = sweep;
    }

    const PoseErrors coarse_poses = ComputePoseErrors(sparse, coarse.refined, truth);
    const PoseErrors fine_poses = ComputePoseErrors(fine_model, fine_scans, truth);
    // The input SfM's cameras with the register stage's scan poses: merging's coarse_refined.
    report["poses"] = {{"coarse_refined", PoseErrorsToJson(coarse_poses)},
                       {"fine", PoseErrorsToJson(fine_poses)}};
    if (truth.sfm_scale) {
      report["scale"] = {{"true_sfm_per_metre", *truth.sfm_scale},
                         {"merged_sfm_per_metre", fine_scans.front().second.scale}};
    }

    json planning = json::array();
    for (const PlannedSet& p : planned) {
      planning.push_back({{"t_c", p.t_c},
                          {"label", p.label},
                          {"num_scans", p.num_scans},
                          {"scans", p.scans},
                          {"measured", p.measured},
                          {"note", p.note},
                          {"own_merge", p.own_merge}});
      if (!p.experiment.empty()) {
        planning.back()["experiment"] =
            fs::relative(p.experiment, workspace.root()).generic_string();
      }
      auto it = own_merge_of.find(p.scans);
      if (p.own_merge && it != own_merge_of.end()) {
        const MergeResult& r = results[first_own_merge + it->second];
        planning.back()["merge"] = {{"omega", r.summary.omega},
                                    {"iterations", r.summary.num_iterations}};
      }
    }
    report["planning"] = planning;

    if (completeness) {
      // The merged SfM points seen from the ground and the laser points of its scans, placed
      // in the world by the best similarity of the model's cameras.
      auto merged_cloud = [&](const geom::Reconstruction& model, const ScanPoses& scans,
                              const geom::Sim3& world_from_sfm, const fs::path& scans_folder) {
        std::vector<Eigen::Vector3f> cloud = GroundSfmPoints(model, truth, world_from_sfm);
        for (const auto& [name, sfm_from_scan] : scans) {
          auto it = points_in_scan.find(name);
          if (it == points_in_scan.end()) {
            throw Error(scans_folder.string(), name, "merged scan not found");
          }
          const geom::Sim3 world_from_scan = world_from_sfm * sfm_from_scan;
          cloud.reserve(cloud.size() + it->second.size());
          for (const Eigen::Vector3f& p : it->second) {
            cloud.push_back((world_from_scan * p.cast<double>()).cast<float>());
          }
        }
        return cloud;
      };
      std::vector<std::string> present;
      for (const auto& [name, sim] : fine_scans) present.push_back(name);

      std::vector<CompletenessMethod> cm;
      cm.push_back({"image_only",
                    "Image based",
                    true,
                    "SfM points without the aerial ones (sparse/), aligned by the cameras",
                    {},
                    {},
                    {},
                    {},
                    {}});
      cm.push_back({"ours_present",
                    "Ours (scans present)",
                    true,
                    fmt::format("the merged SfM points plus the laser points of the {} scans "
                                "present (merged/)",
                                present.size()),
                    present,
                    {},
                    {},
                    {},
                    {}});
      // The merge each method's cloud comes from where it is not merged/'s (none for the images
      // alone): its own, or its experiment's.
      std::vector<const MergeResult*> own_merge(cm.size(), nullptr);
      std::vector<const PlannedSet*> experiment_of(cm.size(), nullptr);
      for (const PlannedSet& p : planned) {
        own_merge.push_back(p.own_merge ? &results[first_own_merge + own_merge_of.at(p.scans)]
                                        : nullptr);
        experiment_of.push_back(p.experiment.empty() ? nullptr : &p);
        cm.push_back({"ours_tc_" + p.label,
                      "Ours (t_c=" + p.label + ")",
                      p.measured,
                      p.note,
                      p.scans,
                      {},
                      {},
                      {},
                      {}});
      }
      // Every measured method's cloud, downsampled one at a time (the raw "ours" clouds hold
      // every laser point), then scored together in one sweep over the streamed ground truth.
      const double voxel_size = tau / 2;
      const std::vector<Eigen::Vector3f> image_cloud =
          GroundSfmPoints(sparse, truth, coarse_poses.world_from_sfm);
      // Methods with the same scans (t_c = 1/8 often is every scan present) share one cloud;
      // so do two t_c whose own merges are of the same scans.
      std::vector<std::vector<Eigen::Vector3f>> clouds;
      std::vector<size_t> cloud_of(cm.size(), 0);
      // Keyed by where the scans were merged ("" here, else the experiment) and which.
      std::map<std::pair<std::string, std::vector<std::string>>, size_t> cloud_index;
      // Method i's cloud, downsampled.
      auto make_cloud = [&](size_t i) {
        if (cm[i].key == "image_only") return VoxelDownsample(image_cloud, voxel_size);
        if (const MergeResult* merge = own_merge[i]) {
          const ScanPoses poses = PosesOf(*merge);
          const geom::Sim3 world_from_sfm =
              ComputePoseErrors(merge->reconstruction, poses, truth).world_from_sfm;
          return VoxelDownsample(
              merged_cloud(merge->reconstruction, poses, world_from_sfm, workspace.scans()),
              voxel_size);
        }
        if (const PlannedSet* experiment = experiment_of[i]) {
          // Placed by its cameras alone: truth/scans.json here lacks the experiment's own scans.
          const Workspace there(experiment->experiment);
          const geom::Reconstruction model =
              geom::ReadColmapModel((there.merged() / "sparse").string());
          const geom::Sim3 world_from_sfm =
              ComputePoseErrors(model, ScanPoses(), truth).world_from_sfm;
          // Its scans of the same name as this workspace's are their hard links: read once.
          for (const ScanEntry& entry : ListScans(there)) {
            if (!points_in_scan.count(entry.name) &&
                std::any_of(experiment->experiment_scans.begin(),
                            experiment->experiment_scans.end(),
                            [&](const auto& scan) { return scan.first == entry.name; })) {
              points_in_scan[entry.name] = LoadScan(entry).points.xyz;
            }
          }
          return VoxelDownsample(
              merged_cloud(model, experiment->experiment_scans, world_from_sfm, there.scans()),
              voxel_size);
        }
        return VoxelDownsample(
            merged_cloud(fine_model, fine_scans, fine_poses.world_from_sfm, workspace.scans()),
            voxel_size);
      };
      geom::Progress clouds_progress(
          "completeness: clouds downsampled",
          std::count_if(cm.begin(), cm.end(), [](const auto& m) { return m.measured; }));
      for (size_t i = 0; i < cm.size(); ++i) {
        if (!cm[i].measured) continue;
        std::vector<std::string> scans = cm[i].scans;
        std::sort(scans.begin(), scans.end());
        const std::string source = cm[i].key == "image_only" ? "images"
                                   : experiment_of[i]        ? experiment_of[i]->experiment.string()
                                                             : "";
        const auto [it, inserted] = cloud_index.emplace(std::pair{source, scans}, clouds.size());
        cloud_of[i] = it->second;
        if (inserted) clouds.push_back(make_cloud(i));
        clouds_progress.Add();
      }
      clouds_progress.Finish();
      int present_cloud = -1;
      for (size_t i = 0; i < cm.size(); ++i) {
        if (cm[i].key == "ours_present") present_cloud = static_cast<int>(cloud_of[i]);
      }
      const geom::Mesh mesh = geom::ReadPlyMesh(truth.mesh.string());
      const std::vector<uint8_t> indoor = ReadFaceIndoor(truth.faces, mesh.NumFaces());
      const geom::SurfaceSampler sampler(mesh, *truth.gt_sampling);
      const std::vector<double> face_areas = mesh.FaceAreas();
      const double surface_area = std::accumulate(face_areas.begin(), face_areas.end(), 0.0);
      CompletenessOptions completeness_options;
      completeness_options.voxel_size = voxel_size;
      // τ first, then the curve's thresholds: the largest (4 τ) bounds the exact distances.
      const std::vector<double> taus = CurveThresholds(4 * tau, options.curve_points);
      completeness_options.thresholds = taus;
      completeness_options.thresholds.push_back(tau);
      std::sort(completeness_options.thresholds.begin(), completeness_options.thresholds.end());
      const size_t tau_index = std::find(completeness_options.thresholds.begin(),
                                         completeness_options.thresholds.end(), tau) -
                               completeness_options.thresholds.begin();
      completeness_options.preview_factor =
          std::max(1, static_cast<int>(std::lround(kRecallPlyCell / voxel_size)));
      completeness_options.preview_method = std::max(0, present_cloud);
      completeness_options.threads = render::ResolveThreads(options.threads);
      // The ground truth: what a laser survey from every ground station sees (the paper scores
      // against laser scans, and drops the aerial SfM points for want of airborne ones), or the
      // whole true surface, asked for or when the world has no ground station.
      std::optional<SurfacePieces> pieces;
      SurfaceMask scanned;
      const std::map<int, Eigen::Vector3d> stations =
          options.gt_scanned_only ? TrueStationCenters(workspace.truth() / "cameras.json")
                                  : std::map<int, Eigen::Vector3d>();
      if (!stations.empty()) {
        pieces.emplace(mesh, options.gt_piece_size);
        scanned.pieces = &*pieces;
        scanned.kept.assign(pieces->size(), 0);
        const render::RayCaster caster(std::span<const geom::Mesh>(&mesh, 1));
        for (const auto& [station, centre] : stations) {
          for (int32_t k : SeenPieces(caster, *pieces, centre.cast<float>(), options.gt_scanner)) {
            scanned.kept[k] = 1;
          }
        }
      }
      const int num_gt_stations = static_cast<int>(stations.size());
      const Completeness scores = ComputeCompleteness(clouds, sampler, indoor, completeness_options,
                                                      pieces ? &scanned : nullptr);
      const size_t gt_points = scores.num_ground_truth[0] + scores.num_ground_truth[1];
      for (size_t i = 0; i < cm.size(); ++i) {
        CompletenessMethod& m = cm[i];
        if (!m.measured) continue;
        const size_t c = cloud_of[i];
        m.all = ScoreAt(scores, c, tau_index);
        m.outdoor = ScoreAt(scores, c, tau_index, 0);
        m.indoor = ScoreAt(scores, c, tau_index, 1);
        for (double t : taus) {
          const size_t k = std::find(completeness_options.thresholds.begin(),
                                     completeness_options.thresholds.end(), t) -
                           completeness_options.thresholds.begin();
          m.curve.push_back(ScoreAt(scores, c, k));
        }
      }
      if (present_cloud >= 0) {
        const std::string comment = "scanmerge eval: the fine merge (SfM points + laser points)";
        std::vector<Eigen::Vector3f> points = clouds[present_cloud];
        std::vector<float> distances = scores.methods[present_cloud].reconstruction_to_gt;
        ThinToCubes(kRecallPlyCell, &points, &distances);
        WriteErrorPly(staging / "precision_fine.ply", points, distances, tau,
                      comment + fmt::format(", reconstruction -> ground truth (one voxel per "
                                            "{:.3g} m cube)",
                                            kRecallPlyCell));
        WriteErrorPly(staging / "recall_fine.ply", scores.preview, scores.preview_distance, tau,
                      comment + fmt::format(", ground truth -> reconstruction (one ground-truth "
                                            "voxel per {:.3g} m cube)",
                                            completeness_options.preview_factor * voxel_size));
      }
      json list = json::array();
      for (const CompletenessMethod& m : cm) {
        int num_scans = static_cast<int>(m.scans.size());
        if (m.key == "image_only") num_scans = 0;
        for (const PlannedSet& p : planned) {
          if (m.key == "ours_tc_" + p.label) num_scans = p.num_scans;
        }
        json entry = {{"key", m.key},   {"label", m.label}, {"measured", m.measured},
                      {"note", m.note}, {"scans", m.scans}, {"num_scans", num_scans}};
        if (m.measured) {
          entry["all"] = PrToJson(m.all);
          entry["indoor"] = PrToJson(m.indoor);
          entry["outdoor"] = PrToJson(m.outdoor);
          json curve = json::array();
          for (const PrecisionRecall& s : m.curve) curve.push_back(PrToJson(s));
          entry["curve"] = curve;
        }
        list.push_back(entry);
      }
      report["completeness"] = {
          {"tau", tau},
          {"tau_rule", options.tau > 0.0 ? "given" : TauRule(truth)},
          {"voxel_size", voxel_size},
          {"gt_spacing", truth.gt_sampling->spacing},
          {"gt_samples", sampler.NumSamples()},
          {"gt_points", gt_points},
          {"gt_surface", pieces ? "scanned" : "whole"},
          {"gt_stations", num_gt_stations},
          {"surface_area", surface_area},
          {"gt_area", pieces ? scanned.KeptArea() : surface_area},
          {"recall_ply_cell", completeness_options.preview_factor * voxel_size},
          {"methods", list}};
      WriteCurvePlot(staging / "precision.png", cm, 4 * tau, true);
      WriteCurvePlot(staging / "recall.png", cm, 4 * tau, false);
    }

    EvalSummary s;
    s.tables = MarkdownTables(report);
    s.markdown = "# scanmerge evaluation\n\nWorkspace: `" + workspace.root().string() +
                 "`. Keys of report.json: docs/eval_report.md.\n\n" + s.tables;
    s.report = std::move(report);
    WriteJsonFile(staging / "report.json", s.report);
    geom::WriteFileAtomic((staging / "report.md").string(), s.markdown);
    if (summary != nullptr) *summary = std::move(s);
  });
}

}  // namespace scanmerge::pipeline
