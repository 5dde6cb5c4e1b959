#include "render/gltf_writer.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <sstream>
#include <stdexcept>
#include <tuple>

#include <nlohmann/json.hpp>

// Debian ships tinygltf's implementation as a shared library too; compiling it here (without its
// image codecs, which a scene of points and meshes never needs) keeps render/ free of another link
// dependency, and the tests read the GLB back through these same symbols.
#define TINYGLTF_IMPLEMENTATION
#define TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#define TINYGLTF_NO_EXTERNAL_IMAGE
#include <tiny_gltf.h>

#include "geom/atomic_file.h"
#include "geom/error.h"

namespace scanmerge::render {
namespace {

constexpr char kUnlit[] = "KHR_materials_unlit";

tinygltf::Value ToValue(const nlohmann::json& json) {
  switch (json.type()) {
    case nlohmann::json::value_t::object: {
      tinygltf::Value::Object object;
      for (auto it = json.begin(); it != json.end(); ++it) object[it.key()] = ToValue(it.value());
      return tinygltf::Value(std::move(object));
    }
    case nlohmann::json::value_t::array: {
      tinygltf::Value::Array array;
      for (const nlohmann::json& item : json) array.push_back(ToValue(item));
      return tinygltf::Value(std::move(array));
    }
    case nlohmann::json::value_t::string:
      return tinygltf::Value(json.get<std::string>());
    case nlohmann::json::value_t::boolean:
      return tinygltf::Value(json.get<bool>());
    case nlohmann::json::value_t::number_integer:
    case nlohmann::json::value_t::number_unsigned: {
      // tinygltf's integers are 32-bit; larger ones (point ids) become reals.
      const double value = json.get<double>();
      if (value >= std::numeric_limits<int>::min() && value <= std::numeric_limits<int>::max()) {
        return tinygltf::Value(json.get<int>());
      }
      return tinygltf::Value(value);
    }
    case nlohmann::json::value_t::number_float: {
      const double value = json.get<double>();
      if (!std::isfinite(value)) throw std::invalid_argument("glTF extras: non-finite number");
      return tinygltf::Value(value);
    }
    default:
      return tinygltf::Value();
  }
}

nlohmann::json ParseExtras(const std::string& text, const std::string& owner) {
  if (text.empty()) return nlohmann::json::object();
  nlohmann::json json = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (!json.is_object()) {
    throw std::invalid_argument("glTF " + owner + ": extras must be the text of a JSON object");
  }
  return json;
}

void CheckFinite(const geom::Sim3& sim, const std::string& name) {
  if (!std::isfinite(sim.scale) || !(sim.scale > 0.0) || !sim.rotation.coeffs().allFinite() ||
      !sim.translation.allFinite()) {
    throw std::invalid_argument("glTF node " + name + ": transform not finite or scale <= 0");
  }
}

void SetTransform(const geom::Sim3& parent_from_node, tinygltf::Node* node) {
  const Eigen::Quaterniond q = parent_from_node.rotation.normalized();
  if (q.angularDistance(Eigen::Quaterniond::Identity()) != 0.0) {
    node->rotation = {q.x(), q.y(), q.z(), q.w()};
  }
  if (!parent_from_node.translation.isZero(0.0)) {
    const Eigen::Vector3d& t = parent_from_node.translation;
    node->translation = {t.x(), t.y(), t.z()};
  }
  if (parent_from_node.scale != 1.0) {
    const double s = parent_from_node.scale;
    node->scale = {s, s, s};
  }
}

}  // namespace

void GltfSceneOptions::Check() const {
  if (!world_up.allFinite() || world_up.norm() == 0.0) {
    throw std::invalid_argument("GltfSceneOptions: world_up must be finite and non-zero");
  }
  if (!(camera_near > 0.0 && camera_near < camera_far &&
        camera_far < std::numeric_limits<double>::infinity())) {
    throw std::invalid_argument("GltfSceneOptions: need 0 < camera_near < camera_far < inf");
  }
}

struct GltfSceneBuilder::Impl {
  GltfSceneOptions options;
  tinygltf::Model model;
  std::vector<unsigned char> buffer;
  std::map<std::tuple<uint8_t, uint8_t, uint8_t, bool, bool>, int> materials;
  int64_t points = 0;
  int64_t triangles = 0;

  // Appends bytes as a new buffer view, 4-byte aligned as accessors need.
  int AddView(const void* data, size_t bytes, int target) {
    while (buffer.size() % 4 != 0) buffer.push_back(0);
    tinygltf::BufferView view;
    view.buffer = 0;
    view.byteOffset = buffer.size();
    view.byteLength = bytes;
    view.target = target;
    const auto* begin = static_cast<const unsigned char*>(data);
    buffer.insert(buffer.end(), begin, begin + bytes);
    model.bufferViews.push_back(view);
    return static_cast<int>(model.bufferViews.size()) - 1;
  }

  int AddAccessor(int view, int component_type, size_t count, int type, bool normalized) {
    tinygltf::Accessor accessor;
    accessor.bufferView = view;
    accessor.byteOffset = 0;
    accessor.componentType = component_type;
    accessor.count = count;
    accessor.type = type;
    accessor.normalized = normalized;
    model.accessors.push_back(accessor);
    return static_cast<int>(model.accessors.size()) - 1;
  }

  // POSITION needs min and max.
  int AddPositions(std::span<const Eigen::Vector3f> positions, const std::string& name) {
    if (positions.empty()) throw std::invalid_argument("glTF node " + name + ": no vertices");
    Eigen::Vector3f lo = positions[0], hi = positions[0];
    for (const Eigen::Vector3f& p : positions) {
      if (!p.allFinite()) {
        throw std::invalid_argument("glTF node " + name + ": non-finite vertex");
      }
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    std::vector<float> packed(positions.size() * 3);
    for (size_t i = 0; i < positions.size(); ++i) {
      std::memcpy(&packed[3 * i], positions[i].data(), 3 * sizeof(float));
    }
    const int view =
        AddView(packed.data(), packed.size() * sizeof(float), TINYGLTF_TARGET_ARRAY_BUFFER);
    const int accessor = AddAccessor(view, TINYGLTF_COMPONENT_TYPE_FLOAT, positions.size(),
                                     TINYGLTF_TYPE_VEC3, false);
    model.accessors[accessor].minValues = {lo.x(), lo.y(), lo.z()};
    model.accessors[accessor].maxValues = {hi.x(), hi.y(), hi.z()};
    return accessor;
  }

  int AddColors(std::span<const geom::Rgb8> colors) {
    std::vector<uint8_t> rgba(colors.size() * 4, 255);
    for (size_t i = 0; i < colors.size(); ++i) std::memcpy(&rgba[4 * i], colors[i].data(), 3);
    const int view = AddView(rgba.data(), rgba.size(), TINYGLTF_TARGET_ARRAY_BUFFER);
    return AddAccessor(view, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, colors.size(),
                       TINYGLTF_TYPE_VEC4, true);
  }

  int Material(const geom::Rgb8& color, bool unlit, bool double_sided) {
    const auto key = std::make_tuple(color[0], color[1], color[2], unlit, double_sided);
    auto it = materials.find(key);
    if (it != materials.end()) return it->second;
    tinygltf::Material material;
    material.name = std::string(unlit ? "unlit" : "surface") + "_" + std::to_string(color[0]) +
                    "_" + std::to_string(color[1]) + "_" + std::to_string(color[2]);
    material.pbrMetallicRoughness.baseColorFactor = {color[0] / 255.0, color[1] / 255.0,
                                                     color[2] / 255.0, 1.0};
    material.pbrMetallicRoughness.metallicFactor = 0.0;
    material.pbrMetallicRoughness.roughnessFactor = 1.0;
    material.doubleSided = double_sided;
    if (unlit) {
      material.extensions[kUnlit] = tinygltf::Value(tinygltf::Value::Object());
      if (std::find(model.extensionsUsed.begin(), model.extensionsUsed.end(), kUnlit) ==
          model.extensionsUsed.end()) {
        model.extensionsUsed.push_back(kUnlit);
      }
    }
    model.materials.push_back(material);
    const int index = static_cast<int>(model.materials.size()) - 1;
    materials.emplace(key, index);
    return index;
  }

  int AddMeshObject(const std::string& name, tinygltf::Primitive primitive) {
    tinygltf::Mesh mesh;
    mesh.name = name;
    mesh.primitives.push_back(std::move(primitive));
    model.meshes.push_back(std::move(mesh));
    return static_cast<int>(model.meshes.size()) - 1;
  }

  // A node under `info.parent`; the root is node 0.
  int AddNode(const GltfNodeInfo& info, tinygltf::Node node) {
    const int parent = info.parent == GltfNodeInfo::kWorld ? 0 : info.parent;
    if (parent < 0 || parent >= static_cast<int>(model.nodes.size())) {
      throw std::invalid_argument("glTF node " + info.name + ": parent " +
                                  std::to_string(info.parent) + " does not exist");
    }
    node.name = info.name;
    const nlohmann::json extras = ParseExtras(info.extras_json, "node " + info.name);
    if (!extras.empty()) node.extras = ToValue(extras);
    model.nodes.push_back(std::move(node));
    const int index = static_cast<int>(model.nodes.size()) - 1;
    model.nodes[parent].children.push_back(index);
    return index;
  }

  void CheckParent(const GltfNodeInfo& info) const {
    if (info.parent != GltfNodeInfo::kWorld &&
        (info.parent < 0 || info.parent >= static_cast<int>(model.nodes.size()))) {
      throw std::invalid_argument("glTF node " + info.name + ": parent " +
                                  std::to_string(info.parent) + " does not exist");
    }
    ParseExtras(info.extras_json, "node " + info.name);
  }
};

GltfSceneBuilder::GltfSceneBuilder(const GltfSceneOptions& options)
    : impl_(std::make_unique<Impl>()) {
  options.Check();
  impl_->options = options;
  tinygltf::Model& model = impl_->model;
  model.asset.version = "2.0";
  model.asset.generator = "scanmerge";
  model.buffers.emplace_back();
  tinygltf::Node root;
  root.name = "world";
  const Eigen::Quaterniond gltf_from_world =
      Eigen::Quaterniond::FromTwoVectors(options.world_up.normalized(), Eigen::Vector3d::UnitY());
  SetTransform(geom::Sim3(1.0, gltf_from_world, Eigen::Vector3d::Zero()), &root);
  model.nodes.push_back(root);
  tinygltf::Scene scene;
  scene.name = "scanmerge";
  scene.nodes = {0};
  model.scenes.push_back(scene);
  model.defaultScene = 0;
}

GltfSceneBuilder::~GltfSceneBuilder() = default;

int GltfSceneBuilder::AddGroup(const GltfNodeInfo& info, const geom::Sim3& parent_from_group) {
  CheckFinite(parent_from_group, info.name);
  tinygltf::Node node;
  SetTransform(parent_from_group, &node);
  return impl_->AddNode(info, std::move(node));
}

int GltfSceneBuilder::AddPoints(const GltfNodeInfo& info, std::span<const Eigen::Vector3f> points,
                                std::span<const geom::Rgb8> colors,
                                const geom::Sim3& parent_from_points) {
  impl_->CheckParent(info);
  CheckFinite(parent_from_points, info.name);
  if (!colors.empty() && colors.size() != points.size()) {
    throw std::invalid_argument("glTF node " + info.name + ": colours and points differ in count");
  }
  tinygltf::Primitive primitive;
  primitive.mode = TINYGLTF_MODE_POINTS;
  primitive.attributes["POSITION"] = impl_->AddPositions(points, info.name);
  if (!colors.empty()) primitive.attributes["COLOR_0"] = impl_->AddColors(colors);
  primitive.material = impl_->Material({255, 255, 255}, /*unlit=*/true, false);
  tinygltf::Node node;
  node.mesh = impl_->AddMeshObject(info.name, std::move(primitive));
  SetTransform(parent_from_points, &node);
  impl_->points += static_cast<int64_t>(points.size());
  return impl_->AddNode(info, std::move(node));
}

int GltfSceneBuilder::AddMesh(const GltfNodeInfo& info, const geom::Mesh& mesh,
                              const geom::Rgb8& color, const geom::Sim3& parent_from_mesh) {
  impl_->CheckParent(info);
  CheckFinite(parent_from_mesh, info.name);
  if (!mesh.IsConsistent() || mesh.triangles.empty()) {
    throw std::invalid_argument("glTF node " + info.name + ": mesh empty or inconsistent");
  }
  tinygltf::Primitive primitive;
  primitive.mode = TINYGLTF_MODE_TRIANGLES;
  primitive.attributes["POSITION"] = impl_->AddPositions(mesh.vertices, info.name);
  if (!mesh.normals.empty()) {
    // The validator wants unit normals; a zero normal (degenerate fan) gets a valid stand-in.
    std::vector<float> normals(mesh.normals.size() * 3);
    for (size_t i = 0; i < mesh.normals.size(); ++i) {
      Eigen::Vector3f n = mesh.normals[i];
      n = n.allFinite() && n.norm() > 1e-6f ? n.normalized() : Eigen::Vector3f::UnitZ();
      std::memcpy(&normals[3 * i], n.data(), 3 * sizeof(float));
    }
    const int view = impl_->AddView(normals.data(), normals.size() * sizeof(float),
                                    TINYGLTF_TARGET_ARRAY_BUFFER);
    primitive.attributes["NORMAL"] = impl_->AddAccessor(
        view, TINYGLTF_COMPONENT_TYPE_FLOAT, mesh.normals.size(), TINYGLTF_TYPE_VEC3, false);
  }
  if (!mesh.colors.empty()) primitive.attributes["COLOR_0"] = impl_->AddColors(mesh.colors);
  std::vector<uint32_t> indices;
  indices.reserve(mesh.triangles.size() * 3);
  for (const Eigen::Vector3i& t : mesh.triangles) {
    for (int k = 0; k < 3; ++k) indices.push_back(static_cast<uint32_t>(t[k]));
  }
  const int view = impl_->AddView(indices.data(), indices.size() * sizeof(uint32_t),
                                  TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
  primitive.indices = impl_->AddAccessor(view, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, indices.size(),
                                         TINYGLTF_TYPE_SCALAR, false);
  const geom::Rgb8 base = mesh.colors.empty() ? color : geom::Rgb8{255, 255, 255};
  primitive.material = impl_->Material(base, /*unlit=*/false, /*double_sided=*/true);
  tinygltf::Node node;
  node.mesh = impl_->AddMeshObject(info.name, std::move(primitive));
  SetTransform(parent_from_mesh, &node);
  impl_->triangles += static_cast<int64_t>(mesh.triangles.size());
  return impl_->AddNode(info, std::move(node));
}

int GltfSceneBuilder::AddLines(const GltfNodeInfo& info, std::span<const Eigen::Vector3f> endpoints,
                               const geom::Rgb8& color) {
  impl_->CheckParent(info);
  if (endpoints.size() % 2 != 0) {
    throw std::invalid_argument("glTF node " + info.name + ": odd number of line endpoints");
  }
  tinygltf::Primitive primitive;
  primitive.mode = TINYGLTF_MODE_LINE;
  primitive.attributes["POSITION"] = impl_->AddPositions(endpoints, info.name);
  primitive.material = impl_->Material(color, /*unlit=*/true, false);
  tinygltf::Node node;
  node.mesh = impl_->AddMeshObject(info.name, std::move(primitive));
  return impl_->AddNode(info, std::move(node));
}

int GltfSceneBuilder::AddCamera(const GltfNodeInfo& info, const geom::Camera& camera,
                                const geom::Rigid3& cam_from_parent) {
  impl_->CheckParent(info);
  if (!camera.IsValid() || camera.width == 0 || camera.height == 0 || !(camera.FocalX() > 0) ||
      !(camera.FocalY() > 0)) {
    throw std::invalid_argument("glTF camera " + info.name + ": invalid camera");
  }
  const geom::Rigid3 parent_from_cam = cam_from_parent.Inverse();
  CheckFinite(geom::Sim3(parent_from_cam), info.name);

  tinygltf::Camera gltf_camera;
  gltf_camera.name = info.name;
  gltf_camera.type = "perspective";
  const double w = static_cast<double>(camera.width), h = static_cast<double>(camera.height);
  gltf_camera.perspective.yfov = 2.0 * std::atan(h / (2.0 * camera.FocalY()));
  gltf_camera.perspective.aspectRatio = (w / camera.FocalX()) / (h / camera.FocalY());
  gltf_camera.perspective.znear = impl_->options.camera_near;
  gltf_camera.perspective.zfar = impl_->options.camera_far;
  impl_->model.cameras.push_back(gltf_camera);

  // A half turn about x takes glTF's camera axes (y up, looking down -z) to COLMAP's.
  const geom::Rigid3 cam_from_gltf(Eigen::Quaterniond(0.0, 1.0, 0.0, 0.0), Eigen::Vector3d::Zero());
  tinygltf::Node node;
  node.camera = static_cast<int>(impl_->model.cameras.size()) - 1;
  SetTransform(geom::Sim3(parent_from_cam * cam_from_gltf), &node);
  nlohmann::json extras = ParseExtras(info.extras_json, "camera " + info.name);
  extras["colmap_model"] = std::string(geom::ModelName(camera.model));
  extras["image_size"] = {camera.width, camera.height};
  extras["focal_length"] = {camera.FocalX(), camera.FocalY()};
  extras["principal_point"] = {camera.PrincipalX(), camera.PrincipalY()};
  extras["params"] = camera.params;
  GltfNodeInfo with_intrinsics = info;
  with_intrinsics.extras_json = extras.dump();
  return impl_->AddNode(with_intrinsics, std::move(node));
}

int GltfSceneBuilder::AddMarkers(const GltfNodeInfo& info, std::span<const GltfMarker> markers,
                                 const geom::Rgb8& color, double size) {
  impl_->CheckParent(info);
  if (!(size > 0.0 && std::isfinite(size))) {
    throw std::invalid_argument("glTF markers " + info.name + ": size must be finite and > 0");
  }
  if (markers.empty()) throw std::invalid_argument("glTF markers " + info.name + ": none given");
  for (const GltfMarker& marker : markers) {
    if (!marker.position.allFinite()) {
      throw std::invalid_argument("glTF marker " + marker.name + ": non-finite position");
    }
    ParseExtras(marker.extras_json, "marker " + marker.name);
  }
  // One octahedron, outward-facing triangles, shared by every marker node.
  const float r = static_cast<float>(size / 2.0);
  const std::vector<Eigen::Vector3f> vertices = {{r, 0, 0},  {-r, 0, 0}, {0, r, 0},
                                                 {0, -r, 0}, {0, 0, r},  {0, 0, -r}};
  const std::vector<uint16_t> indices = {0, 2, 4, 2, 1, 4, 1, 3, 4, 3, 0, 4,
                                         2, 0, 5, 1, 2, 5, 3, 1, 5, 0, 3, 5};
  tinygltf::Primitive primitive;
  primitive.mode = TINYGLTF_MODE_TRIANGLES;
  primitive.attributes["POSITION"] = impl_->AddPositions(vertices, info.name);
  const int view = impl_->AddView(indices.data(), indices.size() * sizeof(uint16_t),
                                  TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
  primitive.indices = impl_->AddAccessor(view, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT,
                                         indices.size(), TINYGLTF_TYPE_SCALAR, false);
  primitive.material = impl_->Material(color, /*unlit=*/true, false);
  const int mesh = impl_->AddMeshObject(info.name, std::move(primitive));

  const int group = impl_->AddNode(info, tinygltf::Node());
  for (const GltfMarker& marker : markers) {
    tinygltf::Node node;
    node.mesh = mesh;
    node.translation = {marker.position.x(), marker.position.y(), marker.position.z()};
    impl_->AddNode({marker.name, group, marker.extras_json}, std::move(node));
    impl_->triangles += static_cast<int64_t>(indices.size() / 3);
  }
  return group;
}

void GltfSceneBuilder::SetSceneExtras(const std::string& extras_json) {
  impl_->model.scenes[0].extras = ToValue(ParseExtras(extras_json, "scene"));
}

GltfSceneSummary GltfSceneBuilder::Summary() const {
  GltfSceneSummary summary;
  summary.nodes = static_cast<int>(impl_->model.nodes.size());
  summary.meshes = static_cast<int>(impl_->model.meshes.size());
  summary.cameras = static_cast<int>(impl_->model.cameras.size());
  summary.points = impl_->points;
  summary.triangles = impl_->triangles;
  summary.buffer_bytes = static_cast<int64_t>(impl_->buffer.size());
  return summary;
}

void GltfSceneBuilder::WriteGlb(const std::string& path) const {
  // GLB holds 32-bit lengths.
  if (impl_->buffer.size() > (uint64_t{1} << 32) - (uint64_t{1} << 26)) {
    throw Error(path, "", "scene too large for a GLB file (over 4 GB): lower the point budget");
  }
  tinygltf::Model model = impl_->model;
  model.buffers[0].data = impl_->buffer;
  while (model.buffers[0].data.size() % 4 != 0) model.buffers[0].data.push_back(0);
  if (model.buffers[0].data.empty()) model.buffers.clear();
  std::ostringstream stream;
  tinygltf::TinyGLTF writer;
  if (!writer.WriteGltfSceneToStream(&model, stream, /*prettyPrint=*/false, /*writeBinary=*/true)) {
    throw Error(path, "", "tinygltf could not serialize the scene");
  }
  geom::WriteFileAtomic(path, stream.str());
}

std::vector<Eigen::Vector3f> CameraFrustumSegments(const geom::Camera& camera,
                                                   const geom::Rigid3& cam_from_parent,
                                                   double depth) {
  if (!camera.IsValid() || camera.width == 0 || camera.height == 0) {
    throw std::invalid_argument("CameraFrustumSegments: invalid camera");
  }
  if (!(depth > 0.0 && std::isfinite(depth))) {
    throw std::invalid_argument("CameraFrustumSegments: depth must be finite and > 0");
  }
  const geom::Rigid3 parent_from_cam = cam_from_parent.Inverse();
  const double w = static_cast<double>(camera.width), h = static_cast<double>(camera.height);
  const Eigen::Vector2d corners_px[4] = {{0, 0}, {w, 0}, {w, h}, {0, h}};
  Eigen::Vector3f corners[4];
  for (int k = 0; k < 4; ++k) {
    const Eigen::Vector2d xy = camera.CamFromImg(corners_px[k]);
    corners[k] = (parent_from_cam * (depth * Eigen::Vector3d(xy.x(), xy.y(), 1.0))).cast<float>();
  }
  const Eigen::Vector3f centre = parent_from_cam.translation.cast<float>();
  std::vector<Eigen::Vector3f> segments;
  for (int k = 0; k < 4; ++k) {
    segments.push_back(centre);
    segments.push_back(corners[k]);
    segments.push_back(corners[k]);
    segments.push_back(corners[(k + 1) % 4]);
  }
  return segments;
}

}  // namespace scanmerge::render
