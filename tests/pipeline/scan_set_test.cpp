#include "pipeline/scan_set.h"

#include <gtest/gtest.h>

#include "geom/error.h"
#include "geom/ply.h"
#include "geom/ptx.h"
#include "pipeline/json_io.h"
#include "tests/test_util.h"

namespace scanmerge::pipeline {
namespace {

namespace fs = std::filesystem;
using testing::ScopedTempDir;
using testing::WriteText;

geom::PointCloud ThreePoints() {
  geom::PointCloud cloud;
  cloud.xyz = {{1, 0, 0}, {0, 2, 0}, {0, 0, 3}};
  cloud.rgb = {{{255, 0, 0}}, {{0, 255, 0}}, {{0, 0, 255}}};
  return cloud;
}

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(ScanSet, ListsScansByNamePreferringPlyAndReadsPriors) {
  ScopedTempDir dir;
  const Workspace ws(dir.path());
  fs::create_directories(ws.scans());
  geom::WritePly((ws.scans() / "b.ply").string(), ThreePoints());
  geom::Scan ptx_scan;
  ptx_scan.points = ThreePoints();
  geom::WritePtx((ws.scans() / "b.ptx").string(), {ptx_scan});
  geom::WritePtx((ws.scans() / "a.ptx").string(), {ptx_scan});
  WriteText((ws.scans() / "notes.txt").string(), "not a scan");
  const geom::Rigid3 prior(Eigen::Quaterniond(Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ())),
                           Eigen::Vector3d(1, 2, 3));
  WriteJsonFile(ws.scans() / "b.json",
                {{"name", "b"}, {"indoor", true}, {"sfm_from_scan_prior", RigidToJson(prior)}});

  const std::vector<ScanEntry> scans = ListScans(ws);
  ASSERT_EQ(scans.size(), 2u);
  EXPECT_EQ(scans[0].name, "a");
  EXPECT_EQ(scans[0].points_path.extension(), ".ptx");
  EXPECT_FALSE(scans[0].sfm_from_scan_prior.has_value());
  EXPECT_EQ(scans[1].name, "b");
  EXPECT_EQ(scans[1].points_path.extension(), ".ply");
  EXPECT_TRUE(scans[1].indoor);
  ASSERT_TRUE(scans[1].sfm_from_scan_prior.has_value());
  EXPECT_LT((scans[1].sfm_from_scan_prior->translation - prior.translation).norm(), 1e-15);

  for (const ScanEntry& entry : scans) {
    const geom::Scan scan = LoadScan(entry);
    EXPECT_EQ(scan.name, entry.name);
    ASSERT_EQ(scan.size(), 3u);
    EXPECT_TRUE(scan.points.HasColors());
  }
}

TEST(ScanSet, BadWorkspacesAndScansAreNamedErrors) {
  ScopedTempDir dir;
  const Workspace ws(dir.path());
  EXPECT_NE(ErrorOf([&] { ListScans(ws); }).find("no scans folder"), std::string::npos);
  fs::create_directories(ws.scans());
  EXPECT_NE(ErrorOf([&] { ListScans(ws); }).find("holds no scan"), std::string::npos);

  // WritePly refuses NaN, so this one is written by hand, as another program might.
  WriteText((ws.scans() / "nan.ply").string(),
            "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
            "property float z\nend_header\n1 2 3\n4 nan 6\n");
  geom::WritePly((ws.scans() / "empty.ply").string(), geom::PointCloud());
  geom::Scan scan;
  scan.points = ThreePoints();
  geom::WritePtx((ws.scans() / "two.ptx").string(), {scan, scan});
  const std::vector<ScanEntry> scans = ListScans(ws);
  ASSERT_EQ(scans.size(), 3u);
  EXPECT_NE(ErrorOf([&] { LoadScan(scans[0]); }).find("no point"), std::string::npos);
  const std::string nan_error = ErrorOf([&] { LoadScan(scans[1]); });
  EXPECT_NE(nan_error.find("nan.ply"), std::string::npos) << nan_error;
  EXPECT_NE(nan_error.find("line 9"), std::string::npos) << nan_error;
  EXPECT_NE(ErrorOf([&] { LoadScan(scans[2]); }).find("several scans"), std::string::npos);

  WriteText((ws.scans() / "nan.json").string(), "{\"indoor\": 3}");
  const std::string sidecar_error = ErrorOf([&] { ListScans(ws); });
  EXPECT_NE(sidecar_error.find("nan.json"), std::string::npos) << sidecar_error;
  EXPECT_NE(sidecar_error.find("indoor"), std::string::npos) << sidecar_error;
}

}  // namespace
}  // namespace scanmerge::pipeline
