#include "render/gltf_writer.h"

#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#include <Eigen/Geometry>
// As render/gltf_writer.cpp compiles tinygltf: without its image codecs.
#define TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#define TINYGLTF_NO_EXTERNAL_IMAGE
#include <tiny_gltf.h>

#include "geom/error.h"
#include "test_util.h"

namespace scanmerge::render {
namespace {

tinygltf::Model LoadGlb(const std::string& path) {
  tinygltf::TinyGLTF loader;
  tinygltf::Model model;
  std::string err, warn;
  EXPECT_TRUE(loader.LoadBinaryFromFile(&model, &err, &warn, path)) << err;
  EXPECT_TRUE(err.empty()) << err;
  return model;
}

Eigen::Matrix4d LocalMatrix(const tinygltf::Node& node) {
  Eigen::Affine3d m = Eigen::Affine3d::Identity();
  if (node.translation.size() == 3) {
    m.translate(Eigen::Vector3d(node.translation[0], node.translation[1], node.translation[2]));
  }
  if (node.rotation.size() == 4) {
    m.rotate(
        Eigen::Quaterniond(node.rotation[3], node.rotation[0], node.rotation[1], node.rotation[2]));
  }
  if (node.scale.size() == 3) m.scale(Eigen::Vector3d(node.scale[0], node.scale[1], node.scale[2]));
  return m.matrix();
}

// gltf_from_node, walking up from the node to the scene root.
Eigen::Matrix4d GlobalMatrix(const tinygltf::Model& model, int node) {
  Eigen::Matrix4d m = LocalMatrix(model.nodes[node]);
  for (bool found = true; found;) {
    found = false;
    for (size_t p = 0; p < model.nodes.size(); ++p) {
      for (int child : model.nodes[p].children) {
        if (child == node) {
          m = LocalMatrix(model.nodes[p]) * m;
          node = static_cast<int>(p);
          found = true;
        }
      }
    }
  }
  return m;
}

int FindNode(const tinygltf::Model& model, const std::string& name) {
  for (size_t i = 0; i < model.nodes.size(); ++i) {
    if (model.nodes[i].name == name) return static_cast<int>(i);
  }
  ADD_FAILURE() << "no node " << name;
  return -1;
}

template <typename T>
std::vector<T> AccessorData(const tinygltf::Model& model, int accessor_index, int components) {
  const tinygltf::Accessor& accessor = model.accessors[accessor_index];
  const tinygltf::BufferView& view = model.bufferViews[accessor.bufferView];
  const tinygltf::Buffer& buffer = model.buffers[view.buffer];
  std::vector<T> values(accessor.count * components);
  std::memcpy(values.data(), buffer.data.data() + view.byteOffset + accessor.byteOffset,
              values.size() * sizeof(T));
  return values;
}

TEST(GltfWriterTest, PointsMeshMarkersAndCountsReadBack) {
  testing::ScopedTempDir dir;
  GltfSceneBuilder builder;
  const std::vector<Eigen::Vector3f> points = {{0, 0, 0}, {1, 2, 3}, {-1, 5, 0.5f}};
  const std::vector<geom::Rgb8> colors = {{255, 0, 0}, {0, 255, 0}, {0, 0, 255}};
  const int scans = builder.AddGroup({"scans", GltfNodeInfo::kWorld, R"({"count": 1})"});
  const geom::Sim3 sfm_from_scan(
      2.0, Eigen::Quaterniond(Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ())),
      Eigen::Vector3d(10, 0, 0));
  const int scan = builder.AddPoints({"scan_0000", scans, R"({"points_in_file": 1000})"}, points,
                                     colors, sfm_from_scan);
  geom::Mesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}};
  mesh.triangles = {{0, 1, 2}, {2, 1, 3}};
  builder.AddMesh({"sfm_mesh"}, mesh, {200, 200, 200});
  const std::vector<GltfMarker> markers = {{"station_00", {1, 1, 1}, R"({"area": 3.5})"},
                                           {"station_01", {2, 2, 1}, ""}};
  builder.AddMarkers({"planned_stations"}, markers, {255, 128, 0}, 0.3);
  builder.SetSceneExtras(R"({"workspace": "ws"})");
  const GltfSceneSummary summary = builder.Summary();
  EXPECT_EQ(summary.nodes, 1 + 2 + 1 + 1 + 2);
  EXPECT_EQ(summary.points, 3);
  EXPECT_EQ(summary.triangles, 2 + 2 * 8);

  const std::string path = dir.File("scene.glb");
  builder.WriteGlb(path);
  EXPECT_EQ(testing::ReadBytes(path).substr(0, 4), "glTF");
  const tinygltf::Model model = LoadGlb(path);
  ASSERT_EQ(model.nodes.size(), 7u);
  EXPECT_EQ(model.nodes[0].name, "world");
  EXPECT_EQ(model.scenes[0].nodes, std::vector<int>{0});
  EXPECT_EQ(model.scenes[0].extras.Get("workspace").Get<std::string>(), "ws");
  EXPECT_EQ(model.meshes.size(), 3u);  // the marker nodes share one mesh

  // The scan node: POINTS with COLOR_0 as normalized bytes, and its transform.
  const tinygltf::Node& scan_node = model.nodes[scan];
  EXPECT_EQ(scan_node.name, "scan_0000");
  EXPECT_EQ(scan_node.extras.Get("points_in_file").Get<int>(), 1000);
  const tinygltf::Primitive& primitive = model.meshes[scan_node.mesh].primitives[0];
  EXPECT_EQ(primitive.mode, TINYGLTF_MODE_POINTS);
  const tinygltf::Accessor& position = model.accessors[primitive.attributes.at("POSITION")];
  EXPECT_EQ(position.count, 3u);
  EXPECT_EQ(position.componentType, TINYGLTF_COMPONENT_TYPE_FLOAT);
  EXPECT_EQ(position.minValues, (std::vector<double>{-1, 0, 0}));
  EXPECT_EQ(position.maxValues, (std::vector<double>{1, 5, 3}));
  const tinygltf::Accessor& color = model.accessors[primitive.attributes.at("COLOR_0")];
  EXPECT_EQ(color.componentType, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE);
  EXPECT_TRUE(color.normalized);
  EXPECT_EQ(color.type, TINYGLTF_TYPE_VEC4);
  const std::vector<uint8_t> rgba =
      AccessorData<uint8_t>(model, primitive.attributes.at("COLOR_0"), 4);
  EXPECT_EQ(rgba, (std::vector<uint8_t>{255, 0, 0, 255, 0, 255, 0, 255, 0, 0, 255, 255}));
  const std::vector<float> xyz = AccessorData<float>(model, primitive.attributes.at("POSITION"), 3);
  EXPECT_EQ(xyz[4], 2.0f);
  EXPECT_EQ(model.materials[primitive.material].extensions.count("KHR_materials_unlit"), 1u);

  // Where point 1 ends up: glTF root (Z up onto Y) * sfm_from_scan.
  const Eigen::Vector4d in_gltf = GlobalMatrix(model, scan) * Eigen::Vector4d(1, 2, 3, 1);
  const Eigen::Vector3d in_sfm = sfm_from_scan * Eigen::Vector3d(1, 2, 3);
  EXPECT_NEAR(in_gltf.x(), in_sfm.x(), 1e-9);
  EXPECT_NEAR(in_gltf.y(), in_sfm.z(), 1e-9);  // world up is glTF's +Y
  EXPECT_NEAR(in_gltf.z(), -in_sfm.y(), 1e-9);

  // The mesh: indices, two triangles.
  const tinygltf::Primitive& surface =
      model.meshes[model.nodes[FindNode(model, "sfm_mesh")].mesh].primitives[0];
  EXPECT_EQ(surface.mode, TINYGLTF_MODE_TRIANGLES);
  EXPECT_EQ(model.accessors[surface.indices].count, 6u);
  EXPECT_EQ(AccessorData<uint32_t>(model, surface.indices, 1),
            (std::vector<uint32_t>{0, 1, 2, 2, 1, 3}));

  // Markers: children of the group, translated, same mesh.
  const int group = FindNode(model, "planned_stations");
  ASSERT_EQ(model.nodes[group].children.size(), 2u);
  const tinygltf::Node& first = model.nodes[model.nodes[group].children[0]];
  EXPECT_EQ(first.name, "station_00");
  EXPECT_EQ(first.translation, (std::vector<double>{1, 1, 1}));
  EXPECT_DOUBLE_EQ(first.extras.Get("area").Get<double>(), 3.5);
  EXPECT_EQ(first.mesh, model.nodes[model.nodes[group].children[1]].mesh);
}

// A point in front of a COLMAP camera is in front of the glTF camera (looking down -Z, +Y up), and
// projects through yfov and aspectRatio to the same pixel.
TEST(GltfWriterTest, CameraLooksWhereTheColmapCameraLooks) {
  testing::ScopedTempDir dir;
  GltfSceneBuilder builder;
  const geom::Camera camera = geom::Camera::Pinhole(1, 640, 480, 500.0, 450.0, 320.0, 240.0);
  const geom::Rigid3 cam_from_world(
      Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized())),
      Eigen::Vector3d(0.5, -1.0, 2.0));
  const int node = builder.AddCamera({"g0000", GltfNodeInfo::kWorld, R"({"image_id": 7})"}, camera,
                                     cam_from_world);
  const std::string path = dir.File("camera.glb");
  builder.WriteGlb(path);
  const tinygltf::Model model = LoadGlb(path);
  ASSERT_EQ(model.cameras.size(), 1u);
  const tinygltf::Camera& gltf_camera = model.cameras[0];
  EXPECT_EQ(gltf_camera.type, "perspective");
  EXPECT_NEAR(gltf_camera.perspective.yfov, 2 * std::atan(240.0 / 450.0), 1e-12);
  EXPECT_NEAR(gltf_camera.perspective.aspectRatio, (640.0 / 500.0) / (480.0 / 450.0), 1e-12);
  EXPECT_GT(gltf_camera.perspective.zfar, gltf_camera.perspective.znear);
  const tinygltf::Node& camera_node = model.nodes[node];
  EXPECT_EQ(camera_node.camera, 0);
  EXPECT_EQ(camera_node.extras.Get("image_id").Get<int>(), 7);
  EXPECT_EQ(camera_node.extras.Get("colmap_model").Get<std::string>(), "PINHOLE");
  EXPECT_DOUBLE_EQ(camera_node.extras.Get("principal_point").Get(0).Get<double>(), 320.0);

  // gltf_from_world: the root node's rotation; world points go through it as the scene does.
  const Eigen::Matrix4d gltf_from_world = LocalMatrix(model.nodes[0]);
  const Eigen::Matrix4d gltfcam_from_gltf = GlobalMatrix(model, node).inverse();
  const double tan_half_y = std::tan(gltf_camera.perspective.yfov / 2);
  const double tan_half_x = tan_half_y * gltf_camera.perspective.aspectRatio;
  for (const Eigen::Vector2d& pixel :
       {Eigen::Vector2d(320, 240), Eigen::Vector2d(100, 50), Eigen::Vector2d(600, 400)}) {
    const double depth = 3.0;
    const Eigen::Vector2d xy = camera.CamFromImg(pixel);
    const Eigen::Vector3d in_cam = depth * Eigen::Vector3d(xy.x(), xy.y(), 1.0);
    const Eigen::Vector3d in_world = cam_from_world.Inverse() * in_cam;
    const Eigen::Vector4d in_gltf_cam =
        gltfcam_from_gltf * gltf_from_world * in_world.homogeneous();
    EXPECT_NEAR(in_gltf_cam.z(), -depth, 1e-9) << "in front: down -Z";
    // NDC of a glTF perspective camera, then pixels with +Y up.
    const double ndc_x = in_gltf_cam.x() / (-in_gltf_cam.z() * tan_half_x);
    const double ndc_y = in_gltf_cam.y() / (-in_gltf_cam.z() * tan_half_y);
    EXPECT_NEAR((ndc_x + 1) / 2 * 640, pixel.x(), 1e-6);
    EXPECT_NEAR((1 - ndc_y) / 2 * 480, pixel.y(), 1e-6);
  }
}

TEST(GltfWriterTest, LinesAndFrustum) {
  const geom::Camera camera = geom::Camera::Pinhole(1, 200, 100, 100, 100, 100, 50);
  const std::vector<Eigen::Vector3f> segments = CameraFrustumSegments(camera, geom::Rigid3(), 2.0);
  ASSERT_EQ(segments.size(), 16u);
  EXPECT_EQ(segments[0], Eigen::Vector3f::Zero());
  EXPECT_TRUE(segments[1].isApprox(Eigen::Vector3f(-2, -1, 2)));
  testing::ScopedTempDir dir;
  GltfSceneBuilder builder;
  builder.AddLines({"frusta"}, segments, {0, 0, 255});
  builder.WriteGlb(dir.File("lines.glb"));
  const tinygltf::Model model = LoadGlb(dir.File("lines.glb"));
  EXPECT_EQ(model.meshes[0].primitives[0].mode, TINYGLTF_MODE_LINE);
  EXPECT_EQ(model.accessors[model.meshes[0].primitives[0].attributes.at("POSITION")].count, 16u);
}

TEST(GltfWriterTest, RejectsBadInput) {
  GltfSceneBuilder builder;
  const std::vector<Eigen::Vector3f> points = {{0, 0, 0}};
  const std::vector<geom::Rgb8> two_colors = {{0, 0, 0}, {1, 1, 1}};
  EXPECT_THROW(builder.AddPoints({"a"}, points, two_colors), std::invalid_argument);
  EXPECT_THROW(builder.AddPoints({"a"}, {}, {}), std::invalid_argument);
  EXPECT_THROW(builder.AddPoints({"a", 42}, points, {}), std::invalid_argument);
  EXPECT_THROW(builder.AddPoints({"a", GltfNodeInfo::kWorld, "[1, 2]"}, points, {}),
               std::invalid_argument);
  const std::vector<Eigen::Vector3f> nan_point = {{0, NAN, 0}};
  EXPECT_THROW(builder.AddPoints({"a"}, nan_point, {}), std::invalid_argument);
  EXPECT_THROW(
      builder.AddPoints({"a"}, points, {},
                        geom::Sim3(0.0, Eigen::Quaterniond::Identity(), Eigen::Vector3d::Zero())),
      std::invalid_argument);
  EXPECT_THROW(builder.AddLines({"l"}, points, {0, 0, 0}), std::invalid_argument);
  EXPECT_THROW(builder.AddMarkers({"m"}, {}, {0, 0, 0}, 1.0), std::invalid_argument);
  geom::Camera bad = geom::Camera::Pinhole(1, 10, 10, -1, 1, 5, 5);
  EXPECT_THROW(builder.AddCamera({"c"}, bad, {}), std::invalid_argument);
  GltfSceneOptions options;
  options.camera_near = 0;
  EXPECT_THROW(GltfSceneBuilder{options}, std::invalid_argument);
  // Nothing bad got in: the scene is just the root.
  EXPECT_EQ(builder.Summary().nodes, 1);
  EXPECT_THROW(builder.WriteGlb("/proc/no/such/dir/x.glb"), Error);
}

}  // namespace
}  // namespace scanmerge::render
