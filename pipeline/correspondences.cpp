#include "pipeline/correspondences.h"

#include <cmath>
#include <set>

#include "geom/error.h"
#include "optimize/ransac.h"
#include "pipeline/json_io.h"

namespace scanmerge::pipeline {
namespace {

constexpr const char* kMatchesFormat = "scanmerge-matches-2";
constexpr const char* kCoarseFormat = "scanmerge-coarse-1";
constexpr const char* kSummaryFormat = "scanmerge-coarse-summary-1";

// Typed access to one member, with errors naming file and key path.
class Reader {
 public:
  explicit Reader(std::string file) : file_(std::move(file)) {}

  const std::string& file() const { return file_; }

  static std::string Path(const std::string& where, const char* key) {
    return where.empty() ? key : where + "." + key;
  }

  const nlohmann::json& Member(const nlohmann::json& v, const char* key,
                               const std::string& where) const {
    return JsonMember(v, key, file_, where);
  }

  std::string String(const nlohmann::json& v, const char* key, const std::string& where) const {
    const nlohmann::json& m = Member(v, key, where);
    if (!m.is_string()) throw Error(file_, Path(where, key), "expected a string");
    return m.get<std::string>();
  }

  int64_t Integer(const nlohmann::json& v, const char* key, const std::string& where,
                  int64_t min_value) const {
    const nlohmann::json& m = Member(v, key, where);
    if (!m.is_number_integer() || m.get<int64_t>() < min_value) {
      throw Error(file_, Path(where, key), "expected an integer >= " + std::to_string(min_value));
    }
    return m.get<int64_t>();
  }

  int Count(const nlohmann::json& v, const char* key, const std::string& where) const {
    const int64_t n = Integer(v, key, where, 0);
    if (n > INT32_MAX) throw Error(file_, Path(where, key), "count too large");
    return static_cast<int>(n);
  }

  double Number(const nlohmann::json& v, const char* key, const std::string& where,
                double min_value) const {
    const nlohmann::json& m = Member(v, key, where);
    if (!m.is_number() || !std::isfinite(m.get<double>()) || m.get<double>() < min_value) {
      throw Error(file_, Path(where, key),
                  "expected a finite number >= " + FormatNumber(min_value));
    }
    return m.get<double>();
  }

  template <int N>
  Eigen::Matrix<double, N, 1> Vector(const nlohmann::json& v, const char* key,
                                     const std::string& where) const {
    const nlohmann::json& m = Member(v, key, where);
    const std::string path = Path(where, key);
    if (!m.is_array() || m.size() != N) {
      throw Error(file_, path, "expected an array of " + std::to_string(N) + " numbers");
    }
    Eigen::Matrix<double, N, 1> out;
    for (int i = 0; i < N; ++i) {
      if (!m[i].is_number() || !std::isfinite(m[i].get<double>())) {
        throw Error(file_, path + "[" + std::to_string(i) + "]", "expected a finite number");
      }
      out[i] = m[i].get<double>();
    }
    return out;
  }

  const nlohmann::json& Array(const nlohmann::json& v, const char* key,
                              const std::string& where) const {
    const nlohmann::json& m = Member(v, key, where);
    if (!m.is_array()) throw Error(file_, Path(where, key), "expected an array");
    return m;
  }

  void CheckFormat(const nlohmann::json& root, const char* expected) const {
    const nlohmann::json& m = Member(root, "format", "");
    if (!m.is_string() || m.get<std::string>() != expected) {
      throw Error(file_, "format", std::string("expected \"") + expected + "\"");
    }
  }

 private:
  static std::string FormatNumber(double x) {
    std::string s = std::to_string(x);
    while (s.size() > 1 && s.back() == '0') s.pop_back();
    if (!s.empty() && s.back() == '.') s.pop_back();
    return s;
  }

  std::string file_;
};

std::string Item(const char* array, size_t i) {
  return std::string(array) + "[" + std::to_string(i) + "]";
}

nlohmann::json Vec(const Eigen::Vector2d& v) { return {v.x(), v.y()}; }
nlohmann::json Vec(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

CorrespondenceKind ParseKind(const Reader& r, const nlohmann::json& v, const std::string& where) {
  const std::string name = r.String(v, "kind", where);
  if (name == "ground") return CorrespondenceKind::kGround;
  if (name == "aerial") return CorrespondenceKind::kAerial;
  throw Error(r.file(), where + ".kind", "expected \"ground\" or \"aerial\"");
}

SfmPointSource ParseSource(const Reader& r, const nlohmann::json& v, const std::string& where) {
  const std::string name = r.String(v, "source", where);
  if (name == "track") return SfmPointSource::kTrack;
  if (name == "mesh") return SfmPointSource::kMesh;
  throw Error(r.file(), where + ".source", "expected \"track\" or \"mesh\"");
}

CoarseStatus ParseStatus(const Reader& r, const nlohmann::json& v, const std::string& where) {
  const std::string name = r.String(v, "status", where);
  if (name == "registered") return CoarseStatus::kRegistered;
  if (name == "left_out") return CoarseStatus::kLeftOut;
  throw Error(r.file(), Reader::Path(where, "status"), "expected \"registered\" or \"left_out\"");
}

// The reason is required for a left-out scan and absent (or empty) for a registered one.
std::string ParseReason(const Reader& r, const nlohmann::json& v, const std::string& where,
                        CoarseStatus status) {
  if (status == CoarseStatus::kRegistered) {
    if (v.contains("reason")) {
      const std::string reason = r.String(v, "reason", where);
      if (!reason.empty()) {
        throw Error(r.file(), Reader::Path(where, "reason"), "a registered scan has no reason");
      }
    }
    return "";
  }
  const std::string reason = r.String(v, "reason", where);
  if (reason.empty()) {
    throw Error(r.file(), Reader::Path(where, "reason"), "a left-out scan needs a reason");
  }
  return reason;
}

std::vector<int> ParseInliers(const Reader& r, const nlohmann::json& inliers, const char* key,
                              int correspondences, std::set<int>* seen) {
  const std::string where = "inliers";
  const nlohmann::json& list = r.Array(inliers, key, where);
  std::vector<int> out;
  out.reserve(list.size());
  for (size_t i = 0; i < list.size(); ++i) {
    const std::string path = where + "." + key + "[" + std::to_string(i) + "]";
    if (!list[i].is_number_integer() || list[i].get<int64_t>() < 0 ||
        list[i].get<int64_t>() >= correspondences) {
      throw Error(r.file(), path,
                  "expected an index in [0, " + std::to_string(correspondences) + ")");
    }
    const int index = static_cast<int>(list[i].get<int64_t>());
    if (!seen->insert(index).second) throw Error(r.file(), path, "index listed twice");
    out.push_back(index);
  }
  return out;
}

nlohmann::json ResidualsToJson(const ResidualStats& residuals) {
  return {{"rms", residuals.rms}, {"median", residuals.median}, {"max", residuals.max}};
}

ResidualStats ParseResiduals(const Reader& r, const nlohmann::json& parent,
                             const std::string& where) {
  const std::string path = Reader::Path(where, "residuals");
  const nlohmann::json& v = r.Member(parent, "residuals", where);
  return {r.Number(v, "rms", path, 0.0), r.Number(v, "median", path, 0.0),
          r.Number(v, "max", path, 0.0)};
}

}  // namespace

const char* CorrespondenceKindName(CorrespondenceKind kind) {
  return kind == CorrespondenceKind::kGround ? "ground" : "aerial";
}

const char* SfmPointSourceName(SfmPointSource source) {
  return source == SfmPointSource::kTrack ? "track" : "mesh";
}

const char* CoarseStatusName(CoarseStatus status) {
  return status == CoarseStatus::kRegistered ? "registered" : "left_out";
}

const geom::Sim3* RansacModel(const CoarseRegistration& coarse) {
  const bool success =
      coarse.ransac &&
      coarse.ransac->status == optimize::ToString(optimize::Sim3RansacStatus::kSuccess);
  return success ? &coarse.ransac->sfm_from_scan : nullptr;
}

const char* ToString(CoarsePose pose) {
  switch (pose) {
    case CoarsePose::kRansac:
      return "ransac";
    case CoarsePose::kRefined:
      return "refined";
  }
  return "?";
}

CoarsePose ParseCoarsePose(const std::string& text, const std::string& flag) {
  for (CoarsePose pose : {CoarsePose::kRansac, CoarsePose::kRefined}) {
    if (text == ToString(pose)) return pose;
  }
  throw Error("", flag, "expected ransac or refined, got \"" + text + "\"");
}

const geom::Sim3& PoseOf(const CoarseRegistration& coarse, CoarsePose pose) {
  const geom::Sim3* ransac = pose == CoarsePose::kRansac ? RansacModel(coarse) : nullptr;
  return ransac != nullptr ? *ransac : coarse.sfm_from_scan;
}

void WriteScanMatches(const std::filesystem::path& path, const ScanMatches& matches) {
  nlohmann::json pairs = nlohmann::json::array();
  for (const ViewImagePair& p : matches.pairs) {
    pairs.push_back({{"view", p.view},
                     {"image", p.image},
                     {"image_id", p.image_id},
                     {"keypoints_synthetic", p.keypoints_synthetic},
                     {"keypoints_captured", p.keypoints_captured},
                     {"raw", p.raw},
                     {"verified", p.verified},
                     {"kept", p.kept}});
  }
  nlohmann::json correspondences = nlohmann::json::array();
  for (const Correspondence& c : matches.correspondences) {
    correspondences.push_back({{"kind", CorrespondenceKindName(c.kind)},
                               {"view", c.view},
                               {"image_id", c.image_id},
                               {"xy_synthetic", Vec(c.xy_synthetic)},
                               {"xy_captured", Vec(c.xy_captured)},
                               {"laser_index", c.laser_index},
                               {"point_in_scan", Vec(c.point_in_scan)},
                               {"point_in_sfm", Vec(c.point_in_sfm)},
                               {"source", SfmPointSourceName(c.source)},
                               {"point3D_id", c.point3D_id},
                               {"range", c.range},
                               {"footprint", c.footprint}});
  }
  WriteJsonFile(path, {{"format", kMatchesFormat},
                       {"scan", matches.scan},
                       {"pairs", std::move(pairs)},
                       {"correspondences", std::move(correspondences)}});
}

ScanMatches ReadScanMatches(const std::filesystem::path& path) {
  const nlohmann::json root = ReadJsonFile(path);
  const Reader r(path.string());
  r.CheckFormat(root, kMatchesFormat);
  ScanMatches out;
  out.scan = r.String(root, "scan", "");
  const nlohmann::json& pairs = r.Array(root, "pairs", "");
  for (size_t i = 0; i < pairs.size(); ++i) {
    const std::string where = Item("pairs", i);
    const nlohmann::json& v = pairs[i];
    ViewImagePair p;
    p.view = r.String(v, "view", where);
    p.image = r.String(v, "image", where);
    p.image_id = r.Integer(v, "image_id", where, 0);
    p.keypoints_synthetic = r.Count(v, "keypoints_synthetic", where);
    p.keypoints_captured = r.Count(v, "keypoints_captured", where);
    p.raw = r.Count(v, "raw", where);
    p.verified = r.Count(v, "verified", where);
    p.kept = r.Count(v, "kept", where);
    if (p.verified > p.raw || p.kept > p.verified) {
      throw Error(r.file(), where, "expected kept <= verified <= raw");
    }
    out.pairs.push_back(std::move(p));
  }
  const nlohmann::json& list = r.Array(root, "correspondences", "");
  out.correspondences.reserve(list.size());
  for (size_t i = 0; i < list.size(); ++i) {
    const std::string where = Item("correspondences", i);
    const nlohmann::json& v = list[i];
    Correspondence c;
    c.kind = ParseKind(r, v, where);
    c.view = r.String(v, "view", where);
    c.image_id = r.Integer(v, "image_id", where, 0);
    c.xy_synthetic = r.Vector<2>(v, "xy_synthetic", where);
    c.xy_captured = r.Vector<2>(v, "xy_captured", where);
    c.laser_index = r.Integer(v, "laser_index", where, 0);
    c.point_in_scan = r.Vector<3>(v, "point_in_scan", where);
    c.point_in_sfm = r.Vector<3>(v, "point_in_sfm", where);
    c.source = ParseSource(r, v, where);
    c.point3D_id = r.Integer(v, "point3D_id", where, -1);
    if ((c.source == SfmPointSource::kTrack) != (c.point3D_id >= 0)) {
      throw Error(r.file(), where + ".point3D_id",
                  "expected a point3D_id >= 0 for source \"track\" and -1 for \"mesh\"");
    }
    c.range = r.Number(v, "range", where, 0.0);
    c.footprint = r.Number(v, "footprint", where, 0.0);
    out.correspondences.push_back(std::move(c));
  }
  return out;
}

void WriteCoarseRegistration(const std::filesystem::path& path, const CoarseRegistration& coarse) {
  nlohmann::json root = {
      {"format", kCoarseFormat},
      {"scan", coarse.scan},
      {"status", CoarseStatusName(coarse.status)},
      {"sfm_from_scan", Sim3ToJson(coarse.sfm_from_scan)},
      {"correspondences", coarse.correspondences},
      {"inliers", {{"ground", coarse.inliers_ground}, {"aerial", coarse.inliers_aerial}}},
      {"residuals", ResidualsToJson(coarse.residuals)}};
  if (coarse.status == CoarseStatus::kLeftOut) root["reason"] = coarse.reason;
  if (coarse.ransac) {
    const RansacRegistration& ransac = *coarse.ransac;
    root["ransac"] = {{"status", ransac.status},
                      {"sfm_from_scan", Sim3ToJson(ransac.sfm_from_scan)},
                      {"inliers", ransac.inliers},
                      {"residuals", ResidualsToJson(ransac.residuals)}};
  }
  if (coarse.reprojection) {
    const ReprojectionRegistration& refined = *coarse.reprojection;
    root["reprojection"] = {{"start", refined.start},
                            {"status", refined.status},
                            {"inliers", refined.inliers},
                            {"rms_px", refined.rms_px},
                            {"median_px", refined.median_px},
                            {"scale_prior", refined.scale_prior},
                            {"scale_prior_sigma", refined.scale_prior_sigma}};
    if (refined.scale_stddev) root["reprojection"]["scale_stddev"] = *refined.scale_stddev;
    if (refined.position_stddev) root["reprojection"]["position_stddev"] = *refined.position_stddev;
    if (refined.rotation_stddev_deg) {
      root["reprojection"]["rotation_stddev_deg"] = *refined.rotation_stddev_deg;
    }
  }
  WriteJsonFile(path, root);
}

CoarseRegistration ReadCoarseRegistration(const std::filesystem::path& path) {
  const nlohmann::json root = ReadJsonFile(path);
  const Reader r(path.string());
  r.CheckFormat(root, kCoarseFormat);
  CoarseRegistration out;
  out.scan = r.String(root, "scan", "");
  out.status = ParseStatus(r, root, "");
  out.reason = ParseReason(r, root, "", out.status);
  out.sfm_from_scan = Sim3FromJson(r.Member(root, "sfm_from_scan", ""), r.file(), "sfm_from_scan");
  out.correspondences = r.Count(root, "correspondences", "");
  const nlohmann::json& inliers = r.Member(root, "inliers", "");
  std::set<int> seen;
  out.inliers_ground = ParseInliers(r, inliers, "ground", out.correspondences, &seen);
  out.inliers_aerial = ParseInliers(r, inliers, "aerial", out.correspondences, &seen);
  out.residuals = ParseResiduals(r, root, "");
  if (root.contains("ransac")) {
    const nlohmann::json& v = r.Member(root, "ransac", "");
    RansacRegistration ransac;
    ransac.status = r.String(v, "status", "ransac");
    ransac.sfm_from_scan =
        Sim3FromJson(r.Member(v, "sfm_from_scan", "ransac"), r.file(), "ransac.sfm_from_scan");
    ransac.inliers = r.Count(v, "inliers", "ransac");
    ransac.residuals = ParseResiduals(r, v, "ransac");
    out.ransac = std::move(ransac);
  }
  if (root.contains("reprojection")) {
    const nlohmann::json& v = r.Member(root, "reprojection", "");
    const std::string where = "reprojection";
    ReprojectionRegistration refined;
    refined.start = r.String(v, "start", where);
    if (refined.start != "ransac" && refined.start != "prior") {
      throw Error(r.file(), "reprojection.start", "expected \"ransac\" or \"prior\"");
    }
    refined.status = r.String(v, "status", where);
    refined.inliers = r.Count(v, "inliers", where);
    refined.rms_px = r.Number(v, "rms_px", where, 0.0);
    refined.median_px = r.Number(v, "median_px", where, 0.0);
    refined.scale_prior = r.Number(v, "scale_prior", where, 0.0);
    refined.scale_prior_sigma = r.Number(v, "scale_prior_sigma", where, 0.0);
    if (v.contains("scale_stddev")) refined.scale_stddev = r.Number(v, "scale_stddev", where, 0.0);
    if (v.contains("position_stddev")) {
      refined.position_stddev = r.Number(v, "position_stddev", where, 0.0);
    }
    if (v.contains("rotation_stddev_deg")) {
      refined.rotation_stddev_deg = r.Number(v, "rotation_stddev_deg", where, 0.0);
    }
    out.reprojection = std::move(refined);
  }
  return out;
}

void WriteCoarseSummary(const std::filesystem::path& path, const CoarseSummary& summary) {
  nlohmann::json scans = nlohmann::json::array();
  for (const CoarseSummaryEntry& e : summary.scans) {
    nlohmann::json item = {
        {"scan", e.scan}, {"status", CoarseStatusName(e.status)}, {"inliers", e.inliers}};
    if (e.status == CoarseStatus::kLeftOut) item["reason"] = e.reason;
    scans.push_back(std::move(item));
  }
  nlohmann::json root = {{"format", kSummaryFormat}, {"scans", std::move(scans)}};
  if (summary.shared_scale) {
    root["shared_scale"] = {{"value", summary.shared_scale->value},
                            {"stddev", summary.shared_scale->stddev},
                            {"scans", summary.shared_scale->scans}};
  }
  WriteJsonFile(path, root);
}

CoarseSummary ReadCoarseSummary(const std::filesystem::path& path) {
  const nlohmann::json root = ReadJsonFile(path);
  const Reader r(path.string());
  r.CheckFormat(root, kSummaryFormat);
  const nlohmann::json& scans = r.Array(root, "scans", "");
  CoarseSummary out;
  for (size_t i = 0; i < scans.size(); ++i) {
    const std::string where = Item("scans", i);
    CoarseSummaryEntry e;
    e.scan = r.String(scans[i], "scan", where);
    e.status = ParseStatus(r, scans[i], where);
    e.reason = ParseReason(r, scans[i], where, e.status);
    e.inliers = r.Count(scans[i], "inliers", where);
    out.scans.push_back(std::move(e));
  }
  if (root.contains("shared_scale")) {
    const nlohmann::json& v = r.Member(root, "shared_scale", "");
    SharedScale shared;
    shared.value = r.Number(v, "value", "shared_scale", 0.0);
    if (!(shared.value > 0.0)) throw Error(r.file(), "shared_scale.value", "expected > 0");
    shared.stddev = r.Number(v, "stddev", "shared_scale", 0.0);
    const nlohmann::json& names = r.Array(v, "scans", "shared_scale");
    for (size_t i = 0; i < names.size(); ++i) {
      if (!names[i].is_string()) {
        throw Error(r.file(), Item("shared_scale.scans", i), "expected a scan name");
      }
      shared.scans.push_back(names[i].get<std::string>());
    }
    out.shared_scale = std::move(shared);
  }
  return out;
}

}  // namespace scanmerge::pipeline
