#include "geom/colmap_io.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <filesystem>
#include <limits>
#include <random>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include <gtest/gtest.h>

#include "geom/error.h"
#include "test_util.h"

namespace scanmerge::geom {
namespace {

namespace fs = std::filesystem;

std::string TinyDir() { return (testing::AssetsDir() / "colmap_tiny").string(); }

uint64_t Bits(double value) { return std::bit_cast<uint64_t>(value); }

#define EXPECT_SAME_DOUBLE(a, b) EXPECT_EQ(Bits(a), Bits(b)) << (a) << " vs " << (b)

// Every value bit for bit, and every table in the same order.
void ExpectSameModel(const Reconstruction& a, const Reconstruction& b) {
  ASSERT_EQ(a.cameras.size(), b.cameras.size());
  for (auto ca = a.cameras.begin(), cb = b.cameras.begin(); ca != a.cameras.end(); ++ca, ++cb) {
    EXPECT_EQ(ca->camera_id, cb->camera_id);
    EXPECT_EQ(ca->model, cb->model);
    EXPECT_EQ(ca->width, cb->width);
    EXPECT_EQ(ca->height, cb->height);
    ASSERT_EQ(ca->params.size(), cb->params.size());
    for (size_t i = 0; i < ca->params.size(); ++i) EXPECT_SAME_DOUBLE(ca->params[i], cb->params[i]);
  }
  ASSERT_EQ(a.images.size(), b.images.size());
  for (auto ia = a.images.begin(), ib = b.images.begin(); ia != a.images.end(); ++ia, ++ib) {
    EXPECT_EQ(ia->image_id, ib->image_id);
    EXPECT_EQ(ia->camera_id, ib->camera_id);
    EXPECT_EQ(ia->name, ib->name);
    for (int k = 0; k < 4; ++k) {
      EXPECT_SAME_DOUBLE(ia->cam_from_world.rotation.coeffs()[k],
                         ib->cam_from_world.rotation.coeffs()[k]);
    }
    for (int k = 0; k < 3; ++k) {
      EXPECT_SAME_DOUBLE(ia->cam_from_world.translation[k], ib->cam_from_world.translation[k]);
    }
    ASSERT_EQ(ia->points2D.size(), ib->points2D.size());
    for (size_t j = 0; j < ia->points2D.size(); ++j) {
      EXPECT_SAME_DOUBLE(ia->points2D[j].xy.x(), ib->points2D[j].xy.x());
      EXPECT_SAME_DOUBLE(ia->points2D[j].xy.y(), ib->points2D[j].xy.y());
      EXPECT_EQ(ia->points2D[j].point3D_id, ib->points2D[j].point3D_id);
    }
  }
  ASSERT_EQ(a.points3D.size(), b.points3D.size());
  for (auto pa = a.points3D.begin(), pb = b.points3D.begin(); pa != a.points3D.end(); ++pa, ++pb) {
    EXPECT_EQ(pa->point3D_id, pb->point3D_id);
    for (int k = 0; k < 3; ++k) EXPECT_SAME_DOUBLE(pa->xyz[k], pb->xyz[k]);
    EXPECT_EQ(pa->rgb, pb->rgb);
    EXPECT_SAME_DOUBLE(pa->error, pb->error);
    ASSERT_EQ(pa->track.size(), pb->track.size());
    for (size_t e = 0; e < pa->track.size(); ++e) {
      EXPECT_EQ(pa->track[e].image_id, pb->track[e].image_id);
      EXPECT_EQ(pa->track[e].point2D_idx, pb->track[e].point2D_idx);
    }
  }
}

// A consistent model with full-precision random values: a camera of every model, ids out of order,
// unmatched 2D points between matched ones, tracks of 2..5 images.
Reconstruction RandomModel(uint64_t seed, int num_images, int num_points) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  Reconstruction model;
  for (int m = 0; m < 5; ++m) {
    Camera camera;
    camera.camera_id = 40 - 7 * m;
    camera.model = static_cast<CameraModel>(m);
    camera.width = 640 + m;
    camera.height = 480 - m;
    for (int i = 0; i < NumParams(camera.model); ++i) camera.params.push_back(1000 * uniform(rng));
    model.cameras.Add(camera.camera_id, camera);
  }
  std::vector<uint32_t> image_ids;
  for (int i = 0; i < num_images; ++i) {
    Image image;
    image.image_id = 1000 - 13 * i;
    image.camera_id = 40 - 7 * (i % 5);
    image.name = "set" + std::to_string(i % 3) + "/img_" + std::to_string(i) + ".png";
    image.cam_from_world =
        Rigid3(Eigen::Quaterniond(uniform(rng), uniform(rng), uniform(rng), uniform(rng)),
               100 * Eigen::Vector3d(uniform(rng), uniform(rng), uniform(rng)));
    image_ids.push_back(image.image_id);
    model.images.Add(image.image_id, image);
  }
  auto add_point2D = [&](uint32_t image_id, uint64_t point3D_id) {
    Image* image = model.images.Find(image_id);
    image->points2D.push_back(
        {Eigen::Vector2d(5000 * uniform(rng), 5000 * uniform(rng)), point3D_id});
    return static_cast<uint32_t>(image->points2D.size() - 1);
  };
  for (int k = 0; k < num_points; ++k) {
    Point3D point;
    point.point3D_id = 7 + 11 * static_cast<uint64_t>(k);
    point.xyz = 1e3 * Eigen::Vector3d(uniform(rng), uniform(rng), uniform(rng));
    point.rgb = {static_cast<uint8_t>(rng()), static_cast<uint8_t>(rng()),
                 static_cast<uint8_t>(rng())};
    point.error = std::abs(uniform(rng));
    std::vector<uint32_t> seen = image_ids;
    std::shuffle(seen.begin(), seen.end(), rng);
    seen.resize(std::min<size_t>(seen.size(), 2 + rng() % 4));
    for (uint32_t image_id : seen) {
      if (rng() % 3 == 0) add_point2D(image_id, kInvalidPoint3DId);
      point.track.push_back({image_id, add_point2D(image_id, point.point3D_id)});
    }
    model.points3D.Add(point.point3D_id, point);
  }
  return model;
}

std::string FileBytes(const fs::path& dir, std::string_view name) {
  return testing::ReadBytes((dir / name).string());
}

void ExpectSameFiles(const fs::path& a, const fs::path& b, std::string_view extension) {
  for (std::string_view stem : {"cameras", "images", "points3D"}) {
    const std::string name = std::string(stem) + std::string(extension);
    const std::string bytes = FileBytes(a, name);
    EXPECT_FALSE(bytes.empty()) << name;
    EXPECT_EQ(bytes, FileBytes(b, name)) << name;
  }
}

// Little-endian bytes laid out by hand, independently of the writer.
class Bytes {
 public:
  template <typename T>
  Bytes& Put(T value) {
    using Unsigned = std::conditional_t<sizeof(T) == 8, uint64_t,
                                        std::conditional_t<sizeof(T) == 4, uint32_t, uint8_t>>;
    const Unsigned bits = std::bit_cast<Unsigned>(value);
    for (size_t i = 0; i < sizeof(T); ++i)
      data_.push_back(static_cast<char>((bits >> (8 * i)) & 0xFF));
    return *this;
  }
  Bytes& Name(std::string_view name) {
    data_.append(name);
    data_.push_back('\0');
    return *this;
  }
  const std::string& str() const { return data_; }

 private:
  std::string data_;
};

TEST(ColmapText, KnownAnswerTinyModel) {
  const Reconstruction model = ReadColmapText(TinyDir());

  ASSERT_EQ(model.cameras.size(), 3u);
  const Camera* pinhole = model.cameras.Find(1);
  ASSERT_NE(pinhole, nullptr);
  EXPECT_EQ(pinhole->model, CameraModel::kPinhole);
  EXPECT_EQ(pinhole->width, 640u);
  EXPECT_EQ(pinhole->height, 480u);
  EXPECT_EQ(pinhole->params, (std::vector<double>{500, 510.5, 320, 240}));
  EXPECT_EQ(model.cameras.Find(2)->model, CameraModel::kSimpleRadial);
  EXPECT_EQ(model.cameras.Find(2)->params, (std::vector<double>{800.25, 512, 384, -0.0625}));
  EXPECT_EQ(model.cameras.Find(3)->model, CameraModel::kOpenCV);
  EXPECT_EQ(model.cameras.Find(3)->params,
            (std::vector<double>{300, 301, 160, 120, 0.125, -0.03125, 0.001, -0.002}));

  // File order, not id order.
  std::vector<uint32_t> image_ids;
  for (const Image& image : model.images) image_ids.push_back(image.image_id);
  EXPECT_EQ(image_ids, (std::vector<uint32_t>{1, 2, 7, 3}));

  const Image* first = model.images.Find(1);
  EXPECT_EQ(first->camera_id, 1u);
  EXPECT_EQ(first->name, "ground/0001.jpg");
  EXPECT_EQ(first->cam_from_world.rotation.w(), 1.0);
  EXPECT_EQ(first->cam_from_world.translation, Eigen::Vector3d::Zero());
  ASSERT_EQ(first->points2D.size(), 4u);
  EXPECT_EQ(first->points2D[0].xy, Eigen::Vector2d(100.5, 200.25));
  EXPECT_EQ(first->points2D[0].point3D_id, 1u);
  EXPECT_FALSE(first->points2D[1].HasPoint3D());  // -1 in the file
  EXPECT_EQ(first->points2D[3].point3D_id, 5u);

  const Image* second = model.images.Find(2);
  EXPECT_EQ(second->cam_from_world.rotation.coeffs(), Eigen::Vector4d(0.5, 0.5, 0.5, 0.5));
  EXPECT_EQ(second->cam_from_world.translation, Eigen::Vector3d(1.5, -2, 3.25));

  // 17 digits in the file, the nearest doubles in memory.
  const Image* aerial = model.images.Find(7);
  EXPECT_EQ(aerial->name, "aerial/0007.jpg");
  EXPECT_EQ(aerial->camera_id, 3u);
  EXPECT_EQ(aerial->cam_from_world.rotation.coeffs(), Eigen::Vector4d(0.6, 0.8, 0, 0));
  EXPECT_EQ(aerial->cam_from_world.translation, Eigen::Vector3d(0.1, 0.2, 0.3));

  EXPECT_TRUE(model.images.Find(3)->points2D.empty());  // its 2D points line is empty
  EXPECT_EQ(model.images.Find(3)->cam_from_world.rotation.w(), std::sqrt(0.5));

  std::vector<uint64_t> point_ids;
  for (const Point3D& point : model.points3D) point_ids.push_back(point.point3D_id);
  EXPECT_EQ(point_ids, (std::vector<uint64_t>{1, 5, 2, 9}));
  const Point3D* point = model.points3D.Find(1);
  EXPECT_EQ(point->xyz, Eigen::Vector3d(0.5, -1.25, 4));
  EXPECT_EQ(point->rgb, (Rgb8{255, 0, 128}));
  EXPECT_EQ(point->error, 0.75);
  ASSERT_EQ(point->track.size(), 3u);
  EXPECT_EQ(point->track[2].image_id, 7u);
  EXPECT_EQ(point->track[2].point2D_idx, 1u);
  const Point3D* extreme = model.points3D.Find(2);
  EXPECT_EQ(extreme->xyz, Eigen::Vector3d(1e20, 0, 2.5e-7));
  EXPECT_TRUE(std::signbit(extreme->xyz.y()));  // "-0" stays negative zero
  EXPECT_EQ(extreme->error, -1.0);
  EXPECT_TRUE(model.points3D.Find(9)->track.empty());
  EXPECT_EQ(model.points3D.Find(9)->xyz.y(), 1e-300);

  EXPECT_EQ(model.NumObservations(), 8u);
  std::string why;
  EXPECT_TRUE(model.IsConsistent(&why)) << why;
}

// The fixture is laid out as COLMAP 3.8 writes it (header comments with counts and means, 17
// digits, the trailing blank of an empty track), so writing what was read gives the same bytes.
TEST(ColmapText, WritesColmapsLayout) {
  testing::ScopedTempDir dir;
  WriteColmapText(ReadColmapText(TinyDir()), dir.path().string());
  ExpectSameFiles(TinyDir(), dir.path(), ".txt");
}

TEST(ColmapText, ValueIdenticalRoundTripThroughBinary) {
  testing::ScopedTempDir dir;
  const Reconstruction original = RandomModel(1, 12, 200);
  const fs::path text1 = dir.path() / "text1", binary = dir.path() / "bin",
                 text2 = dir.path() / "text2";
  WriteColmapText(original, text1.string());
  const Reconstruction from_text = ReadColmapText(text1.string());
  ExpectSameModel(original, from_text);
  WriteColmapBinary(from_text, binary.string());
  const Reconstruction from_binary = ReadColmapBinary(binary.string());
  ExpectSameModel(original, from_binary);
  WriteColmapText(from_binary, text2.string());
  ExpectSameFiles(text1, text2, ".txt");
  ExpectSameModel(original, ReadColmapText(text2.string()));
}

TEST(ColmapBinary, ByteIdenticalRoundTrip) {
  testing::ScopedTempDir dir;
  const Reconstruction original = RandomModel(2, 15, 300);
  const fs::path first = dir.path() / "first", second = dir.path() / "second";
  WriteColmapBinary(original, first.string());
  const Reconstruction read = ReadColmapBinary(first.string());
  ExpectSameModel(original, read);
  WriteColmapBinary(read, second.string());
  ExpectSameFiles(first, second, ".bin");
}

TEST(ColmapBinary, KnownAnswerHandLaidBytes) {
  testing::ScopedTempDir dir;
  const fs::path in = dir.path() / "in";
  fs::create_directories(in);
  constexpr uint64_t kNone = std::numeric_limits<uint64_t>::max();
  const std::string cameras = Bytes()
                                  .Put<uint64_t>(1)
                                  .Put<uint32_t>(3)  // CAMERA_ID
                                  .Put<int32_t>(2)   // SIMPLE_RADIAL
                                  .Put<uint64_t>(640)
                                  .Put<uint64_t>(480)
                                  .Put(500.0)
                                  .Put(320.0)
                                  .Put(240.0)
                                  .Put(-0.01)
                                  .str();
  const std::string images = Bytes()
                                 .Put<uint64_t>(1)
                                 .Put<uint32_t>(5)  // IMAGE_ID
                                 .Put(0.0)          // QW QX QY QZ
                                 .Put(0.0)
                                 .Put(1.0)
                                 .Put(0.0)
                                 .Put(1.0)  // TX TY TZ
                                 .Put(-2.0)
                                 .Put(3.5)
                                 .Put<uint32_t>(3)  // CAMERA_ID
                                 .Name("a b.png")   // blanks are fine in binary
                                 .Put<uint64_t>(2)
                                 .Put(10.5)
                                 .Put(20.25)
                                 .Put<uint64_t>(kNone)
                                 .Put(30.0)
                                 .Put(40.0)
                                 .Put<uint64_t>(42)
                                 .str();
  const std::string points = Bytes()
                                 .Put<uint64_t>(1)
                                 .Put<uint64_t>(42)
                                 .Put(0.5)
                                 .Put(0.25)
                                 .Put(2.0)
                                 .Put<uint8_t>(7)
                                 .Put<uint8_t>(8)
                                 .Put<uint8_t>(9)
                                 .Put(0.125)  // ERROR
                                 .Put<uint64_t>(1)
                                 .Put<uint32_t>(5)
                                 .Put<uint32_t>(1)
                                 .str();
  EXPECT_EQ(cameras.size(), 8u + 24u + 4u * 8u);
  testing::WriteText((in / "cameras.bin").string(), cameras);
  testing::WriteText((in / "images.bin").string(), images);
  testing::WriteText((in / "points3D.bin").string(), points);

  const Reconstruction model = ReadColmapBinary(in.string());
  ASSERT_EQ(model.cameras.size(), 1u);
  const Camera& camera = *model.cameras.Find(3);
  EXPECT_EQ(camera.model, CameraModel::kSimpleRadial);
  EXPECT_EQ(camera.width, 640u);
  EXPECT_EQ(camera.height, 480u);
  EXPECT_EQ(camera.params, (std::vector<double>{500, 320, 240, -0.01}));
  ASSERT_EQ(model.images.size(), 1u);
  const Image& image = *model.images.Find(5);
  EXPECT_EQ(image.name, "a b.png");
  EXPECT_EQ(image.camera_id, 3u);
  EXPECT_EQ(image.cam_from_world.rotation.coeffs(), Eigen::Vector4d(0, 1, 0, 0));  // x y z w
  EXPECT_EQ(image.cam_from_world.translation, Eigen::Vector3d(1, -2, 3.5));
  ASSERT_EQ(image.points2D.size(), 2u);
  EXPECT_EQ(image.points2D[0].xy, Eigen::Vector2d(10.5, 20.25));
  EXPECT_EQ(image.points2D[0].point3D_id, kInvalidPoint3DId);
  EXPECT_EQ(image.points2D[1].point3D_id, 42u);
  const Point3D& point = *model.points3D.Find(42);
  EXPECT_EQ(point.xyz, Eigen::Vector3d(0.5, 0.25, 2));
  EXPECT_EQ(point.rgb, (Rgb8{7, 8, 9}));
  EXPECT_EQ(point.error, 0.125);
  ASSERT_EQ(point.track.size(), 1u);
  EXPECT_EQ(point.track[0].image_id, 5u);
  EXPECT_EQ(point.track[0].point2D_idx, 1u);

  const fs::path out = dir.path() / "out";
  WriteColmapBinary(model, out.string());
  ExpectSameFiles(in, out, ".bin");
  // The text format cannot hold the blank in the name: refused, naming the folder and the image.
  try {
    WriteColmapText(model, (dir.path() / "text").string());
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.file(), (dir.path() / "text").string());
    EXPECT_EQ(e.where(), "image 5");
  }
  EXPECT_FALSE(fs::exists(dir.path() / "text" / "cameras.txt"));
}

TEST(ColmapModel, EmptyModelRoundTrips) {
  testing::ScopedTempDir dir;
  const Reconstruction empty;
  WriteColmapText(empty, dir.path().string());
  EXPECT_EQ(FileBytes(dir.path(), "images.txt"),
            "# Image list with two lines of data per image:\n"
            "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
            "#   POINTS2D[] as (X, Y, POINT3D_ID)\n"
            "# Number of images: 0, mean observations per image: 0\n");
  WriteColmapBinary(empty, dir.path().string());
  EXPECT_EQ(FileBytes(dir.path(), "points3D.bin"), std::string(8, '\0'));
  const Reconstruction read = ReadColmapModel(dir.path().string());
  EXPECT_TRUE(read.cameras.empty() && read.images.empty() && read.points3D.empty());
}

TEST(ColmapModel, PrefersBinaryThenTextElseFails) {
  testing::ScopedTempDir dir;
  const std::string path = dir.path().string();
  const Reconstruction tiny = ReadColmapText(TinyDir());
  const Reconstruction other = RandomModel(3, 4, 10);
  WriteColmapText(tiny, path);
  WriteColmapBinary(other, path);
  ExpectSameModel(ReadColmapModel(path), other);
  fs::remove(dir.path() / "images.bin");
  ExpectSameModel(ReadColmapModel(path), tiny);
  fs::remove(dir.path() / "points3D.txt");
  try {
    ReadColmapModel(path);
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.file(), path);
    EXPECT_NE(std::string(e.what()).find("no COLMAP model"), std::string::npos) << e.what();
  }
}

std::string ImagesText(std::string_view pose) { return "1 " + std::string(pose) + " 1 a.png\n\n"; }

void WriteOneImageModel(const fs::path& dir, std::string_view pose) {
  testing::WriteText((dir / "cameras.txt").string(), "1 SIMPLE_PINHOLE 10 10 5 5 5\n");
  testing::WriteText((dir / "images.txt").string(), ImagesText(pose));
  testing::WriteText((dir / "points3D.txt").string(), "");
}

TEST(ColmapQuaternion, NormalizedOnRead) {
  testing::ScopedTempDir dir;
  WriteOneImageModel(dir.path(), "2 0 0 0 0 0 0");
  EXPECT_EQ(ReadColmapText(dir.path().string()).images.Find(1)->cam_from_world.rotation.coeffs(),
            Eigen::Vector4d(0, 0, 0, 1));
  WriteOneImageModel(dir.path(), "-1 1 1 -1 0 0 0");
  EXPECT_EQ(ReadColmapText(dir.path().string()).images.Find(1)->cam_from_world.rotation.coeffs(),
            Eigen::Vector4d(0.5, 0.5, -0.5, -0.5));
  // Off by 1e-6 (six-digit writers): made unit to rounding.
  WriteOneImageModel(dir.path(), "0.6 0 0.800001 0 0 0 0");
  const Eigen::Quaterniond q =
      ReadColmapText(dir.path().string()).images.Find(1)->cam_from_world.rotation;
  EXPECT_NEAR(q.norm(), 1.0, 1e-15);
  EXPECT_NEAR(q.y() / q.w(), 0.800001 / 0.6, 1e-15);
}

TEST(ColmapQuaternion, UnitUpToRoundingKeptBitForBit) {
  testing::ScopedTempDir dir;
  // |q|^2 = 1 + 2e-13, within the tolerance: kept, though normalizing would change the low bits.
  WriteOneImageModel(dir.path(), "0.60000000000006 0 0.80000000000008 0 0 0 0");
  const Eigen::Quaterniond q =
      ReadColmapText(dir.path().string()).images.Find(1)->cam_from_world.rotation;
  EXPECT_SAME_DOUBLE(q.w(), 0.60000000000006);
  EXPECT_SAME_DOUBLE(q.y(), 0.80000000000008);
  EXPECT_NE(Bits(q.normalized().w()), Bits(q.w()));
}

TEST(ColmapQuaternion, NormalizedOnWrite) {
  testing::ScopedTempDir dir;
  Reconstruction model;
  model.cameras.Add(1, Camera::Pinhole(1, 10, 10, 5, 5, 5, 5));
  Image image;
  image.image_id = 1;
  image.camera_id = 1;
  image.name = "a.png";
  image.cam_from_world.rotation = Eigen::Quaterniond(0, 0, 0, 3);  // set directly, not unit
  model.images.Add(1, image);
  WriteColmapBinary(model, dir.path().string());
  EXPECT_EQ(ReadColmapBinary(dir.path().string()).images.Find(1)->cam_from_world.rotation.coeffs(),
            Eigen::Vector4d(0, 0, 1, 0));

  model.images.Find(1)->cam_from_world.rotation = Eigen::Quaterniond(0, 0, 0, 0);
  try {
    WriteColmapBinary(model, dir.path().string());
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.where(), "image 1");
    EXPECT_NE(std::string(e.what()).find("zero norm"), std::string::npos) << e.what();
  }
}

TEST(ColmapWrite, RefusesInconsistentModels) {
  testing::ScopedTempDir dir;
  const std::string path = dir.path().string();
  const Reconstruction tiny = ReadColmapText(TinyDir());
  auto expect_refused = [&](const Reconstruction& model, const std::string& where,
                            const std::string& what) {
    for (bool text : {true, false}) {
      try {
        text ? WriteColmapText(model, path) : WriteColmapBinary(model, path);
        ADD_FAILURE() << "no error for " << where;
      } catch (const Error& e) {
        EXPECT_EQ(e.file(), path);
        EXPECT_EQ(e.where(), where);
        EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
      }
    }
    EXPECT_TRUE(fs::is_empty(dir.path()));  // nothing written
  };

  Reconstruction model = tiny;
  model.images.Find(2)->camera_id = 4;
  expect_refused(model, "image 2", "names camera 4, which does not exist");

  model = tiny;
  model.images.Find(7)->points2D[1].point3D_id = kInvalidPoint3DId;
  expect_refused(model, "point3D 1", "track names 2D point 1 of image 7, which names no point3D");

  model = tiny;
  model.points3D.Find(5)->track.pop_back();
  expect_refused(model, "image 1 2D point 3", "whose track does not list it");

  model = tiny;
  model.cameras.Find(3)->params.pop_back();
  expect_refused(model, "camera 3", "OPENCV takes 8 parameters");

  model = tiny;
  model.points3D.Find(2)->xyz.z() = std::nan("");
  expect_refused(model, "point3D 2", "not finite");

  model = tiny;
  model.images.Find(1)->points2D[0].xy.x() = INFINITY;
  expect_refused(model, "image 1 2D point 0", "not finite");
}

// ---- The corpus of bad files: each names its file and the line or byte of the fault. ----

struct BadCase {
  const char* name;   // folder under assets/bad/colmap
  const char* file;   // the file the error names
  const char* where;  // "line N" or "byte N"
  const char* what;   // part of the message
};

const BadCase kBadCases[] = {
    {"text_truncated_points3D", "points3D.txt", "line 3",
     "header declares 4 points, the file holds 2"},
    {"text_images_missing_points_line", "images.txt", "line 11", "ends before the 2D points line"},
    {"text_not_a_number", "cameras.txt", "line 4",
     "expected an unsigned integer for WIDTH, found '64O'"},
    {"text_nan_pose", "images.txt", "line 7", "TX must be finite"},
    {"text_inf_point", "points3D.txt", "line 5", "Y must be finite"},
    {"text_nan_camera_param", "cameras.txt", "line 5", "a camera parameter must be finite"},
    {"text_zero_quaternion", "images.txt", "line 9", "zero norm"},
    {"text_wrong_param_count", "cameras.txt", "line 4", "PINHOLE takes 4 parameters, found 3"},
    {"text_unsupported_model", "cameras.txt", "line 6",
     "camera model FULL_OPENCV is not supported"},
    {"text_duplicate_image_id", "images.txt", "line 9", "duplicate IMAGE_ID 2"},
    {"text_dangling_camera", "images.txt", "line 7",
     "image 2 names camera 4, which does not exist"},
    {"text_dangling_point3D", "images.txt", "line 6",
     "image 1's 2D point 1 names point3D 99, which does not exist"},
    {"text_track_missing_image", "points3D.txt", "line 6",
     "point3D 2's track names image 4, which does not exist"},
    {"text_track_index_out_of_range", "points3D.txt", "line 4",
     "2D point 2 of image 7, which has only 2 2D points"},
    {"text_not_mutual", "images.txt", "line 6", "names point3D 5, whose track does not list it"},
    {"text_duplicate_track_element", "points3D.txt", "line 6", "2D point 2 of image 1 twice"},
    {"text_bad_rgb", "points3D.txt", "line 7", "G must be 0..255, found 256"},
    {"text_count_mismatch", "cameras.txt", "line 3", "header declares 2 cameras, the file holds 3"},
    {"bin_truncated_points3D", "points3D.bin", "byte 225",
     "file ends while reading a point3D record"},
    {"bin_image_count_too_large", "images.bin", "byte 8", "declares 1000000000000 images"},
    {"bin_points2D_count_too_large", "images.bin", "byte 280",
     "declares 2305843009213693952 2D points"},
    {"bin_unknown_model", "cameras.bin", "byte 12", "unknown camera model id 42"},
    {"bin_unsupported_model", "cameras.bin", "byte 124",
     "camera model FULL_OPENCV is not supported"},
    {"bin_nan_pose", "images.bin", "byte 204", "the quaternion is not finite"},
    {"bin_trailing_bytes", "cameras.bin", "byte 208", "3 bytes follow the last of the 3 cameras"},
    {"bin_track_index_out_of_range", "points3D.bin", "byte 75",
     "2D point 5 of image 7, which has only 2 2D points"},
    {"bin_duplicate_point3D_id", "points3D.bin", "byte 158", "duplicate POINT3D_ID 5"},
    {"bin_unterminated_name", "images.bin", "byte 557", "file ends while reading the image name"},
    {"bin_zero_quaternion", "images.bin", "byte 12", "zero norm"},
    {"bin_dangling_point3D", "images.bin", "byte 136",
     "image 1's 2D point 1 names point3D 99, which does not exist"},
    {"bin_dangling_camera", "images.bin", "byte 412",
     "image 7 names camera 9, which does not exist"},
};

void PrintTo(const BadCase& bad, std::ostream* out) { *out << bad.name; }

fs::path BadDir() { return testing::AssetsDir() / "bad" / "colmap"; }

class ColmapBadInput : public ::testing::TestWithParam<BadCase> {};

TEST_P(ColmapBadInput, ThrowsNamingFileAndPlace) {
  const BadCase& bad = GetParam();
  const fs::path dir = BadDir() / bad.name;
  try {
    ReadColmapModel(dir.string());
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    const std::string message = e.what();
    const std::string file = (dir / bad.file).string();
    EXPECT_EQ(e.file(), file) << message;
    EXPECT_EQ(e.where(), bad.where) << message;
    EXPECT_EQ(message.rfind(file + ": " + bad.where + ": ", 0), 0u) << message;
    EXPECT_NE(message.find(bad.what), std::string::npos) << message;
  }
}

INSTANTIATE_TEST_SUITE_P(Corpus, ColmapBadInput, ::testing::ValuesIn(kBadCases),
                         [](const ::testing::TestParamInfo<BadCase>& case_info) {
                           return std::string(case_info.param.name);
                         });

TEST(ColmapBadInput, EveryCorpusFolderIsTested) {
  std::set<std::string> on_disk, tested;
  for (const auto& entry : fs::directory_iterator(BadDir())) {
    if (entry.is_directory()) on_disk.insert(entry.path().filename().string());
  }
  for (const BadCase& bad : kBadCases) tested.insert(bad.name);
  EXPECT_EQ(on_disk, tested);
}

}  // namespace
}  // namespace scanmerge::geom
