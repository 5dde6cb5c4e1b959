#include "geom/reconstruction.h"

#include <gtest/gtest.h>

namespace scanmerge::geom {
namespace {

// Two images of one camera observing one point.
Reconstruction TwoViews() {
  Reconstruction model;
  model.cameras.Add(1, Camera::Pinhole(1, 100, 100, 100, 100, 50, 50));
  for (uint32_t id = 1; id <= 2; ++id) {
    Image image;
    image.image_id = id;
    image.camera_id = 1;
    image.name = "im" + std::to_string(id);
    image.cam_from_world =
        Rigid3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(id == 1 ? 0.0 : -1.0, 0, 0));
    image.points2D.push_back({Eigen::Vector2d(50, 50), 7});
    image.points2D.push_back({Eigen::Vector2d(10, 10), kInvalidPoint3DId});
    model.images.Add(id, image);
  }
  Point3D point;
  point.point3D_id = 7;
  point.xyz = {0, 0, 5};
  point.track = {{1, 0}, {2, 0}};
  model.points3D.Add(7, point);
  return model;
}

TEST(Reconstruction, ConsistentModelAndReprojection) {
  Reconstruction model = TwoViews();
  std::string why;
  EXPECT_TRUE(model.IsConsistent(&why)) << why;
  EXPECT_EQ(model.NumObservations(), 2u);
  // Image 2 is shifted 1 m: the point projects 20 px to the left of the observation.
  EXPECT_NEAR(model.MeanReprojectionError(), 10.0, 1e-12);
}

TEST(Reconstruction, DanglingLinksAreFound) {
  std::string why;
  Reconstruction model = TwoViews();
  model.images.Find(2)->camera_id = 9;
  EXPECT_FALSE(model.IsConsistent(&why));
  EXPECT_NE(why.find("camera 9"), std::string::npos) << why;

  model = TwoViews();
  model.images.Find(1)->points2D[1].point3D_id = 8;
  EXPECT_FALSE(model.IsConsistent(&why));

  model = TwoViews();
  model.points3D.Find(7)->track.push_back({2, 5});
  EXPECT_FALSE(model.IsConsistent(&why));

  // A 2D point naming a point whose track does not list it.
  model = TwoViews();
  model.points3D.Find(7)->track.pop_back();
  EXPECT_FALSE(model.IsConsistent(&why));

  // The same element twice, compensated by an unlisted 2D point: still caught.
  model = TwoViews();
  model.points3D.Find(7)->track = {{1, 0}, {1, 0}};
  EXPECT_FALSE(model.IsConsistent(&why));
  EXPECT_NE(why.find("twice"), std::string::npos) << why;
}

TEST(IdTable, KeepsOrderAndRejectsDuplicates) {
  IdTable<uint32_t, int> table;
  EXPECT_TRUE(table.Add(5, 50));
  EXPECT_TRUE(table.Add(2, 20));
  EXPECT_FALSE(table.Add(5, 51));
  std::vector<int> order(table.begin(), table.end());
  EXPECT_EQ(order, (std::vector<int>{50, 20}));
  EXPECT_EQ(*table.Find(2), 20);
  EXPECT_EQ(table.Find(3), nullptr);
}

}  // namespace
}  // namespace scanmerge::geom
