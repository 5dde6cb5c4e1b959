#include "pipeline/json_io.h"

#include <cmath>

#include "geom/atomic_file.h"
#include "geom/error.h"

namespace scanmerge::pipeline {
namespace {

// The first non-finite number in `value`, as a JSON path; empty when there is none.
std::string FindNonFinite(const nlohmann::json& value, const std::string& where) {
  if (value.is_number_float()) {
    return std::isfinite(value.get<double>()) ? "" : (where.empty() ? "(root)" : where);
  }
  if (value.is_array()) {
    for (size_t i = 0; i < value.size(); ++i) {
      std::string found = FindNonFinite(value[i], where + "[" + std::to_string(i) + "]");
      if (!found.empty()) return found;
    }
  } else if (value.is_object()) {
    for (const auto& [key, item] : value.items()) {
      std::string found = FindNonFinite(item, where.empty() ? key : where + "." + key);
      if (!found.empty()) return found;
    }
  }
  return "";
}

Eigen::VectorXd NumberArray(const nlohmann::json& value, size_t size, const std::string& file,
                            const std::string& where) {
  if (!value.is_array() || value.size() != size) {
    throw Error(file, where, "expected an array of " + std::to_string(size) + " numbers");
  }
  Eigen::VectorXd out(size);
  for (size_t i = 0; i < size; ++i) {
    if (!value[i].is_number() || !std::isfinite(value[i].get<double>())) {
      throw Error(file, where + "[" + std::to_string(i) + "]", "expected a finite number");
    }
    out[i] = value[i].get<double>();
  }
  return out;
}

Eigen::Quaterniond QuaternionFromJson(const nlohmann::json& value, const std::string& file,
                                      const std::string& where) {
  const Eigen::VectorXd q = NumberArray(JsonMember(value, "rotation_wxyz", file, where), 4, file,
                                        where + ".rotation_wxyz");
  if (std::abs(q.norm() - 1.0) > 1e-6) {
    throw Error(file, where + ".rotation_wxyz", "expected a unit quaternion (w, x, y, z)");
  }
  return Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized();
}

}  // namespace

void WriteJsonFile(const std::filesystem::path& path, const nlohmann::json& value) {
  const std::string bad = FindNonFinite(value, "");
  if (!bad.empty()) throw Error(path.string(), bad, "refusing to write a NaN or infinite number");
  geom::WriteFileAtomic(path.string(), value.dump(2) + "\n");
}

nlohmann::json RigidToJson(const geom::Rigid3& rigid) {
  const Eigen::Quaterniond& q = rigid.rotation;
  const Eigen::Vector3d& t = rigid.translation;
  return {{"rotation_wxyz", {q.w(), q.x(), q.y(), q.z()}}, {"translation", {t.x(), t.y(), t.z()}}};
}

nlohmann::json Sim3ToJson(const geom::Sim3& sim) {
  nlohmann::json out = RigidToJson(geom::Rigid3(sim.rotation, sim.translation));
  out["scale"] = sim.scale;
  return out;
}

nlohmann::json CameraToJson(const geom::Camera& camera) {
  return {{"model", std::string(geom::ModelName(camera.model))},
          {"width", camera.width},
          {"height", camera.height},
          {"params", camera.params}};
}

const nlohmann::json& JsonMember(const nlohmann::json& value, const char* key,
                                 const std::string& file, const std::string& where) {
  const std::string path = where.empty() ? key : where + "." + key;
  if (!value.is_object()) throw Error(file, where.empty() ? "(root)" : where, "expected an object");
  const auto it = value.find(key);
  if (it == value.end()) throw Error(file, path, "missing");
  return *it;
}

geom::Rigid3 RigidFromJson(const nlohmann::json& value, const std::string& file,
                           const std::string& where) {
  const Eigen::Quaterniond q = QuaternionFromJson(value, file, where);
  const Eigen::Vector3d t =
      NumberArray(JsonMember(value, "translation", file, where), 3, file, where + ".translation");
  return geom::Rigid3(q, t);
}

geom::Sim3 Sim3FromJson(const nlohmann::json& value, const std::string& file,
                        const std::string& where) {
  const geom::Rigid3 rigid = RigidFromJson(value, file, where);
  const nlohmann::json& scale = JsonMember(value, "scale", file, where);
  if (!scale.is_number() || !(scale.get<double>() > 0.0) || !std::isfinite(scale.get<double>())) {
    throw Error(file, where + ".scale", "expected a finite number > 0");
  }
  return geom::Sim3(scale.get<double>(), rigid.rotation, rigid.translation);
}

geom::Camera CameraFromJson(const nlohmann::json& value, const std::string& file,
                            const std::string& where) {
  geom::Camera camera;
  const nlohmann::json& model = JsonMember(value, "model", file, where);
  if (!model.is_string() || !geom::ModelFromName(model.get<std::string>(), &camera.model)) {
    throw Error(file, where + ".model", "expected a COLMAP camera model name");
  }
  for (const char* key : {"width", "height"}) {
    const nlohmann::json& side = JsonMember(value, key, file, where);
    if (!side.is_number_unsigned() || side.get<uint64_t>() == 0) {
      throw Error(file, where + "." + key, "expected a positive integer");
    }
  }
  camera.width = value["width"].get<uint64_t>();
  camera.height = value["height"].get<uint64_t>();
  const nlohmann::json& params = JsonMember(value, "params", file, where);
  const Eigen::VectorXd p = NumberArray(params, static_cast<size_t>(geom::NumParams(camera.model)),
                                        file, where + ".params");
  camera.params.assign(p.data(), p.data() + p.size());
  if (!camera.IsValid()) throw Error(file, where, "invalid camera parameters");
  return camera;
}

}  // namespace scanmerge::pipeline
