#include "pipeline/json_io.h"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "geom/error.h"
#include "tests/test_util.h"

namespace scanmerge::pipeline {
namespace {

using testing::ScopedTempDir;
using testing::WriteText;

TEST(JsonIo, TransformsAndCamerasRoundTrip) {
  const geom::Sim3 sim(
      1.7, Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized())),
      Eigen::Vector3d(4, -5, 6));
  const geom::Sim3 back = Sim3FromJson(Sim3ToJson(sim), "f", "x");
  EXPECT_DOUBLE_EQ(back.scale, 1.7);
  EXPECT_LT(geom::AngleBetween(back.rotation, sim.rotation), 1e-15);
  EXPECT_EQ(back.translation, sim.translation);

  const geom::Rigid3 rigid =
      RigidFromJson(RigidToJson(geom::Rigid3(sim.rotation, sim.translation)), "f", "x");
  EXPECT_LT(geom::AngleBetween(rigid.rotation, sim.rotation), 1e-15);

  const geom::Camera camera = geom::Camera::Pinhole(3, 640, 480, 500, 501, 320, 240);
  const geom::Camera camera_back = CameraFromJson(CameraToJson(camera), "f", "cam");
  EXPECT_EQ(camera_back.model, camera.model);
  EXPECT_EQ(camera_back.width, 640u);
  EXPECT_EQ(camera_back.params, camera.params);
}

TEST(JsonIo, ReadersNameTheKeyOfBadValues) {
  nlohmann::json sim = Sim3ToJson(geom::Sim3());
  sim["scale"] = -1.0;
  try {
    Sim3FromJson(sim, "a.json", "scans[2].sfm_from_scan");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("a.json"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("scans[2].sfm_from_scan.scale"), std::string::npos)
        << e.what();
  }
  nlohmann::json rigid = RigidToJson(geom::Rigid3());
  rigid["rotation_wxyz"] = {1.0, 0.5, 0.0, 0.0};  // not unit
  EXPECT_THROW(RigidFromJson(rigid, "a.json", "pose"), Error);
  rigid = RigidToJson(geom::Rigid3());
  rigid["translation"] = {1.0, 2.0};
  EXPECT_THROW(RigidFromJson(rigid, "a.json", "pose"), Error);
  rigid.erase("translation");
  try {
    RigidFromJson(rigid, "a.json", "pose");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("pose.translation"), std::string::npos) << e.what();
  }
  nlohmann::json camera = CameraToJson(geom::Camera::Pinhole(1, 10, 10, 5, 5, 5, 5));
  camera["model"] = "FISHEYE_NOT_A_MODEL";
  EXPECT_THROW(CameraFromJson(camera, "a.json", "cam"), Error);
  camera = CameraToJson(geom::Camera::Pinhole(1, 10, 10, 5, 5, 5, 5));
  camera["params"] = {5.0, 5.0, 5.0};
  EXPECT_THROW(CameraFromJson(camera, "a.json", "cam"), Error);
}

TEST(JsonIo, FilesAreParsedWithByteOffsetsAndNeverHoldNaN) {
  ScopedTempDir dir;
  WriteText(dir.File("bad.json"), "{\"a\": [1, 2,, 3]}");
  try {
    ReadJsonFile(dir.File("bad.json"));
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("bad.json"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("byte"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ReadJsonFile(dir.File("missing.json")), Error);

  const nlohmann::json good = {{"a", {1, 2, 3}}, {"b", {{"c", 0.5}}}};
  WriteJsonFile(dir.File("good.json"), good);
  EXPECT_EQ(ReadJsonFile(dir.File("good.json")), good);

  nlohmann::json bad = good;
  bad["b"]["c"] = std::numeric_limits<double>::quiet_NaN();
  try {
    WriteJsonFile(dir.File("good.json"), bad);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("b.c"), std::string::npos) << e.what();
  }
  EXPECT_EQ(ReadJsonFile(dir.File("good.json")), good);  // left as it was
}

}  // namespace
}  // namespace scanmerge::pipeline
