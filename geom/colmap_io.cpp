#include "geom/colmap_io.h"

#include <array>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <string_view>
#include <type_traits>
#include <unordered_map>
#include <vector>

#include "geom/atomic_file.h"
#include "geom/binary_reader.h"
#include "geom/error.h"
#include "geom/text_reader.h"

namespace scanmerge::geom {
namespace {

constexpr std::array<std::string_view, 3> kFileStems = {"cameras", "images", "points3D"};

std::string PathIn(const std::string& dir, std::string_view stem, std::string_view extension) {
  return (std::filesystem::path(dir) / (std::string(stem) + std::string(extension))).string();
}

// ---- Values shared by readers and writers ----

// COLMAP 3.8's models after the five of camera.h (ids 5..10), so that errors can name them.
constexpr int kFirstUnsupportedModelId = 5;
constexpr std::array<std::string_view, 6> kUnsupportedModels = {
    "OPENCV_FISHEYE",        "FULL_OPENCV",    "FOV",
    "SIMPLE_RADIAL_FISHEYE", "RADIAL_FISHEYE", "THIN_PRISM_FISHEYE"};
constexpr char kSupportedModels[] = "SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV";

std::string UnsupportedModel(std::string_view name) {
  return "camera model " + std::string(name) + " is not supported (supported: " + kSupportedModels +
         ")";
}

// Rounding leaves |q|^2 of a normalized double quaternion a few 1e-16 away from 1; renormalizing
// such a quaternion would change its last bits and break the byte-identical round trip.
constexpr double kUnitNormTolerance = 1e-12;

// Makes a finite quaternion unit (unless it is already, up to rounding); returns why it cannot be.
const char* MakeUnit(Eigen::Quaterniond* q) {
  const double squared_norm = q->squaredNorm();
  if (squared_norm == 0.0) return "the quaternion has zero norm";
  if (!std::isfinite(squared_norm)) return "the quaternion's norm overflows";
  if (std::abs(squared_norm - 1.0) > kUnitNormTolerance) q->normalize();
  return nullptr;
}

// Blanks and line breaks would split or end a text record.
bool FitsTextName(const std::string& name) {
  return name.find_first_of(" \t\r\n") == std::string::npos;
}

// Where the records of a model are, so that a link error names the record that dangles: lines or
// byte offsets for a model read from files, ids and the folder for a model about to be written.
class Places {
 public:
  enum class Kind { kMemory, kText, kBinary };

  // A model in memory, to be written into `dir`.
  explicit Places(std::string dir) : kind_(Kind::kMemory), images_path_(std::move(dir)) {}
  // A model read from these files.
  Places(Kind kind, std::string images_path, std::string points3D_path)
      : kind_(kind),
        images_path_(std::move(images_path)),
        points3D_path_(std::move(points3D_path)) {}

  const std::string& images_path() const { return images_path_; }
  const std::string& points3D_path() const { return points3D_path_; }

  // Per image in file order: the line of its record, or the byte where it starts.
  std::vector<uint64_t> image_at;
  // Per image: the line of its 2D points, or the byte of its first 2D point.
  std::vector<uint64_t> points2D_at;
  // Per point3D in file order: the line of its record, or the byte of its first track element.
  std::vector<uint64_t> track_at;

  [[noreturn]] void FailCamera(size_t pos, const Image& image, const std::string& what) const {
    switch (kind_) {
      case Kind::kText:
        throw Error::AtLine(images_path_, static_cast<int64_t>(image_at[pos]), what);
      case Kind::kBinary:  // at its CAMERA_ID, after IMAGE_ID and the 7 pose doubles
        throw Error::AtByte(images_path_, image_at[pos] + 60, what);
      case Kind::kMemory:
        break;
    }
    throw Error(images_path_, "image " + std::to_string(image.image_id), what);
  }
  [[noreturn]] void FailPoint2D(size_t pos, const Image& image, size_t idx,
                                const std::string& what) const {
    switch (kind_) {
      case Kind::kText:
        throw Error::AtLine(images_path_, static_cast<int64_t>(points2D_at[pos]), what);
      case Kind::kBinary:  // at its POINT3D_ID, after X and Y
        throw Error::AtByte(images_path_, points2D_at[pos] + 24 * idx + 16, what);
      case Kind::kMemory:
        break;
    }
    throw Error(images_path_,
                "image " + std::to_string(image.image_id) + " 2D point " + std::to_string(idx),
                what);
  }
  [[noreturn]] void FailTrack(size_t pos, const Point3D& point, size_t element,
                              const std::string& what) const {
    switch (kind_) {
      case Kind::kText:
        throw Error::AtLine(points3D_path_, static_cast<int64_t>(track_at[pos]), what);
      case Kind::kBinary:
        throw Error::AtByte(points3D_path_, track_at[pos] + 8 * element, what);
      case Kind::kMemory:
        break;
    }
    throw Error(images_path_, "point3D " + std::to_string(point.point3D_id), what);
  }

 private:
  Kind kind_;
  std::string images_path_;  // the folder for a model in memory
  std::string points3D_path_;
};

// Every link resolves and 2D-3D links are seen from both ends, each exactly once.
void CheckLinks(const Reconstruction& model, const Places& places) {
  struct Slot {
    const Image* image;
    size_t first;  // index of its first 2D point in `listed`
  };
  std::unordered_map<uint32_t, Slot> slots;
  slots.reserve(model.images.size());
  size_t num_points2D = 0;
  size_t pos = 0;
  for (const Image& image : model.images) {
    if (!model.cameras.Contains(image.camera_id)) {
      places.FailCamera(pos, image,
                        "image " + std::to_string(image.image_id) + " names camera " +
                            std::to_string(image.camera_id) + ", which does not exist");
    }
    slots.emplace(image.image_id, Slot{&image, num_points2D});
    num_points2D += image.points2D.size();
    ++pos;
  }

  // Which 2D points some track lists.
  std::vector<uint8_t> listed(num_points2D, 0);
  pos = 0;
  for (const Point3D& point : model.points3D) {
    const std::string owner = "point3D " + std::to_string(point.point3D_id) + "'s track names ";
    for (size_t e = 0; e < point.track.size(); ++e) {
      const TrackElement& element = point.track[e];
      const auto slot = slots.find(element.image_id);
      if (slot == slots.end()) {
        places.FailTrack(
            pos, point, e,
            owner + "image " + std::to_string(element.image_id) + ", which does not exist");
      }
      const Image& image = *slot->second.image;
      const std::string target = "2D point " + std::to_string(element.point2D_idx) + " of image " +
                                 std::to_string(element.image_id);
      if (element.point2D_idx >= image.points2D.size()) {
        places.FailTrack(pos, point, e,
                         owner + target + ", which has only " +
                             std::to_string(image.points2D.size()) + " 2D points");
      }
      const uint64_t named = image.points2D[element.point2D_idx].point3D_id;
      if (named != point.point3D_id) {
        places.FailTrack(pos, point, e,
                         owner + target + ", which names " +
                             (named == kInvalidPoint3DId ? std::string("no point3D")
                                                         : "point3D " + std::to_string(named)));
      }
      uint8_t& seen = listed[slot->second.first + element.point2D_idx];
      if (seen != 0) places.FailTrack(pos, point, e, owner + target + " twice");
      seen = 1;
    }
    ++pos;
  }

  pos = 0;
  size_t first = 0;
  for (const Image& image : model.images) {
    for (size_t j = 0; j < image.points2D.size(); ++j) {
      const Point2D& p = image.points2D[j];
      if (!p.HasPoint3D() || listed[first + j] != 0) continue;
      const std::string what = "image " + std::to_string(image.image_id) + "'s 2D point " +
                               std::to_string(j) + " names point3D " + std::to_string(p.point3D_id);
      if (!model.points3D.Contains(p.point3D_id)) {
        places.FailPoint2D(pos, image, j, what + ", which does not exist");
      }
      places.FailPoint2D(pos, image, j, what + ", whose track does not list it");
    }
    first += image.points2D.size();
    ++pos;
  }
}

// A model the readers would reject must not be written.
void CheckWritable(const Reconstruction& model, const std::string& dir, bool text) {
  for (const Camera& camera : model.cameras) {
    const std::string record = "camera " + std::to_string(camera.camera_id);
    if (static_cast<int>(camera.params.size()) != NumParams(camera.model)) {
      throw Error(dir, record,
                  std::string(ModelName(camera.model)) + " takes " +
                      std::to_string(NumParams(camera.model)) + " parameters, the camera has " +
                      std::to_string(camera.params.size()));
    }
    if (!camera.IsValid()) throw Error(dir, record, "a camera parameter is not finite");
  }
  for (const Image& image : model.images) {
    const std::string record = "image " + std::to_string(image.image_id);
    if (image.name.empty()) throw Error(dir, record, "the image name is empty");
    if (image.name.find('\0') != std::string::npos) {
      throw Error(dir, record, "the image name contains a NUL character");
    }
    if (text && !FitsTextName(image.name)) {
      throw Error(dir, record,
                  "the image name '" + image.name +
                      "' contains a blank or a line break, which the text format cannot hold");
    }
    Eigen::Quaterniond q = image.cam_from_world.rotation;
    if (!q.coeffs().allFinite()) throw Error(dir, record, "the quaternion is not finite");
    if (const char* why = MakeUnit(&q)) throw Error(dir, record, why);
    if (!image.cam_from_world.translation.allFinite()) {
      throw Error(dir, record, "the translation is not finite");
    }
    for (size_t j = 0; j < image.points2D.size(); ++j) {
      if (!image.points2D[j].xy.allFinite()) {
        throw Error(dir, record + " 2D point " + std::to_string(j),
                    "the coordinates are not finite");
      }
    }
  }
  for (const Point3D& point : model.points3D) {
    const std::string record = "point3D " + std::to_string(point.point3D_id);
    if (point.point3D_id == kInvalidPoint3DId) {
      throw Error(dir, record, "this id is reserved for 'no point3D'");
    }
    if (!point.xyz.allFinite()) throw Error(dir, record, "the position is not finite");
    if (!std::isfinite(point.error)) throw Error(dir, record, "the error is not finite");
  }
  CheckLinks(model, Places(dir));
}

// ---- Text ----

std::string Clip(std::string_view token) {
  constexpr size_t kMax = 40;
  return token.size() <= kMax ? std::string(token) : std::string(token.substr(0, kMax)) + "...";
}

template <typename T>
constexpr const char* KindOf() {
  return std::is_floating_point_v<T> ? "a number" : "an unsigned integer";
}

template <typename T>
T Parse(const TextReader& reader, std::string_view token, const char* field) {
  T value;
  if (!ParseNumber(token, &value)) {
    reader.Fail(std::string("expected ") + KindOf<T>() + " for " + field + ", found '" +
                Clip(token) + "'");
  }
  return value;
}

double ParseFinite(const TextReader& reader, std::string_view token, const char* field) {
  const double value = Parse<double>(reader, token, field);
  if (!std::isfinite(value)) {
    reader.Fail(std::string(field) + " must be finite, found '" + Clip(token) + "'");
  }
  return value;
}

// One of the three text files: records between blank and comment lines, and the count that COLMAP's
// header comment states ("# Number of images: 2, mean ..."), which catches a file cut at a line
// end.
class TextModelFile {
 public:
  TextModelFile(const std::string& path, std::string_view noun)
      : reader_(path), noun_(noun), count_prefix_("# Number of " + std::string(noun) + ":") {}

  TextReader& reader() { return reader_; }

  // The tokens of the next record; false at the end of the file.
  bool NextRecord(std::vector<std::string_view>* tokens) {
    std::string_view line;
    while (reader_.NextLine(&line)) {
      const size_t first = line.find_first_not_of(" \t");
      if (first == std::string_view::npos) continue;
      if (line[first] == '#') {
        ReadCountComment(line.substr(first));
        continue;
      }
      SplitTokens(line, tokens);
      return true;
    }
    return false;
  }

  // The tokens of the very next line, even an empty one; false at the end of the file.
  bool NextLine(std::vector<std::string_view>* tokens) {
    std::string_view line;
    if (!reader_.NextLine(&line)) return false;
    SplitTokens(line, tokens);
    return true;
  }

  void CheckCount(uint64_t records) const {
    if (count_line_ != 0 && declared_ != records) {
      throw Error::AtLine(reader_.path(), count_line_,
                          "the header declares " + std::to_string(declared_) + " " + noun_ +
                              ", the file holds " + std::to_string(records));
    }
  }

 private:
  void ReadCountComment(std::string_view comment) {
    if (count_line_ != 0 || !comment.starts_with(count_prefix_)) return;
    std::string_view count = comment.substr(count_prefix_.size());
    count = count.substr(0, count.find(','));
    std::vector<std::string_view> tokens;
    SplitTokens(count, &tokens);
    if (tokens.size() != 1 || !ParseNumber(tokens[0], &declared_)) {
      reader_.Fail("expected the number of " + noun_ + " after '" + count_prefix_ + "'");
    }
    count_line_ = reader_.line_number();
  }

  TextReader reader_;
  std::string noun_;
  std::string count_prefix_;
  uint64_t declared_ = 0;
  int64_t count_line_ = 0;  // 0: no count comment
};

void ReadCamerasText(const std::string& path, Reconstruction* model) {
  TextModelFile file(path, "cameras");
  const TextReader& reader = file.reader();
  std::vector<std::string_view> tokens;
  while (file.NextRecord(&tokens)) {
    if (tokens.size() < 4) {
      reader.Fail("expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS[], found " +
                  std::to_string(tokens.size()) + " values");
    }
    Camera camera;
    camera.camera_id = Parse<uint32_t>(reader, tokens[0], "CAMERA_ID");
    if (!ModelFromName(tokens[1], &camera.model)) {
      for (std::string_view name : kUnsupportedModels) {
        if (name == tokens[1]) reader.Fail(UnsupportedModel(name));
      }
      reader.Fail("unknown camera model '" + Clip(tokens[1]) + "'");
    }
    camera.width = Parse<uint64_t>(reader, tokens[2], "WIDTH");
    camera.height = Parse<uint64_t>(reader, tokens[3], "HEIGHT");
    const size_t num_params = tokens.size() - 4;
    if (static_cast<int>(num_params) != NumParams(camera.model)) {
      reader.Fail(std::string(ModelName(camera.model)) + " takes " +
                  std::to_string(NumParams(camera.model)) + " parameters, found " +
                  std::to_string(num_params));
    }
    for (size_t i = 0; i < num_params; ++i) {
      camera.params.push_back(ParseFinite(reader, tokens[4 + i], "a camera parameter"));
    }
    const uint32_t id = camera.camera_id;
    if (!model->cameras.Add(id, std::move(camera))) {
      reader.Fail("duplicate CAMERA_ID " + std::to_string(id));
    }
  }
  file.CheckCount(model->cameras.size());
}

void ReadImagesText(const std::string& path, Reconstruction* model, Places* places) {
  TextModelFile file(path, "images");
  const TextReader& reader = file.reader();
  std::vector<std::string_view> tokens;
  while (file.NextRecord(&tokens)) {
    if (tokens.size() != 10) {
      reader.Fail("expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME, found " +
                  std::to_string(tokens.size()) + " values" +
                  (tokens.size() > 10 ? " (an image name cannot contain blanks)" : ""));
    }
    Image image;
    image.image_id = Parse<uint32_t>(reader, tokens[0], "IMAGE_ID");
    static constexpr std::array<const char*, 7> kPoseFields = {"QW", "QX", "QY", "QZ",
                                                               "TX", "TY", "TZ"};
    std::array<double, 7> pose;
    for (size_t i = 0; i < pose.size(); ++i)
      pose[i] = ParseFinite(reader, tokens[1 + i], kPoseFields[i]);
    Eigen::Quaterniond rotation(pose[0], pose[1], pose[2], pose[3]);
    if (const char* why = MakeUnit(&rotation)) reader.Fail(why);
    // Assigned, not constructed: Rigid3's constructor would renormalize a unit quaternion's last
    // bits.
    image.cam_from_world.rotation = rotation;
    image.cam_from_world.translation = Eigen::Vector3d(pose[4], pose[5], pose[6]);
    image.camera_id = Parse<uint32_t>(reader, tokens[8], "CAMERA_ID");
    image.name = std::string(tokens[9]);

    const int64_t image_line = reader.line_number();
    if (!file.NextLine(&tokens)) {
      throw Error::AtLine(
          path, image_line,
          "the file ends before the 2D points line of image " + std::to_string(image.image_id));
    }
    if (tokens.size() % 3 != 0) {
      reader.Fail("expected X Y POINT3D_ID for each 2D point, found " +
                  std::to_string(tokens.size()) + " values");
    }
    image.points2D.resize(tokens.size() / 3);
    for (size_t j = 0; j < image.points2D.size(); ++j) {
      Point2D& p = image.points2D[j];
      p.xy.x() = ParseFinite(reader, tokens[3 * j], "X");
      p.xy.y() = ParseFinite(reader, tokens[3 * j + 1], "Y");
      const std::string_view id = tokens[3 * j + 2];
      p.point3D_id =
          id == "-1" ? kInvalidPoint3DId : Parse<uint64_t>(reader, id, "POINT3D_ID (or -1)");
    }
    const uint32_t id = image.image_id;
    if (!model->images.Add(id, std::move(image))) {
      throw Error::AtLine(path, image_line, "duplicate IMAGE_ID " + std::to_string(id));
    }
    places->image_at.push_back(static_cast<uint64_t>(image_line));
    places->points2D_at.push_back(static_cast<uint64_t>(reader.line_number()));
  }
  file.CheckCount(model->images.size());
}

void ReadPoints3DText(const std::string& path, Reconstruction* model, Places* places) {
  TextModelFile file(path, "points");
  const TextReader& reader = file.reader();
  std::vector<std::string_view> tokens;
  while (file.NextRecord(&tokens)) {
    if (tokens.size() < 8 || (tokens.size() - 8) % 2 != 0) {
      reader.Fail(
          "expected POINT3D_ID X Y Z R G B ERROR and IMAGE_ID POINT2D_IDX for each track element, "
          "found " +
          std::to_string(tokens.size()) + " values");
    }
    Point3D point;
    point.point3D_id = Parse<uint64_t>(reader, tokens[0], "POINT3D_ID");
    if (point.point3D_id == kInvalidPoint3DId) {
      reader.Fail("POINT3D_ID " + std::to_string(kInvalidPoint3DId) +
                  " is reserved for 'no point3D'");
    }
    static constexpr std::array<const char*, 3> kXyzFields = {"X", "Y", "Z"};
    static constexpr std::array<const char*, 3> kRgbFields = {"R", "G", "B"};
    for (int i = 0; i < 3; ++i) point.xyz[i] = ParseFinite(reader, tokens[1 + i], kXyzFields[i]);
    for (int i = 0; i < 3; ++i) {
      const uint32_t channel = Parse<uint32_t>(reader, tokens[4 + i], kRgbFields[i]);
      if (channel > 255) {
        reader.Fail(std::string(kRgbFields[i]) + " must be 0..255, found " +
                    std::to_string(channel));
      }
      point.rgb[i] = static_cast<uint8_t>(channel);
    }
    point.error = ParseFinite(reader, tokens[7], "ERROR");
    point.track.resize((tokens.size() - 8) / 2);
    for (size_t e = 0; e < point.track.size(); ++e) {
      point.track[e].image_id = Parse<uint32_t>(reader, tokens[8 + 2 * e], "IMAGE_ID");
      point.track[e].point2D_idx = Parse<uint32_t>(reader, tokens[9 + 2 * e], "POINT2D_IDX");
    }
    const uint64_t id = point.point3D_id;
    if (!model->points3D.Add(id, std::move(point))) {
      reader.Fail("duplicate POINT3D_ID " + std::to_string(id));
    }
    places->track_at.push_back(static_cast<uint64_t>(reader.line_number()));
  }
  file.CheckCount(model->points3D.size());
}

// Output gathered in memory and written to its AtomicFile in chunks of about kChunk bytes; nothing
// reaches the file's real name before Commit().
class ChunkedOut {
 public:
  explicit ChunkedOut(const std::string& path) : file_(path) {}
  void Commit() {
    Flush();
    file_.Commit();
  }

 protected:
  std::string& buffer() { return buffer_; }
  void FlushIfFull() {
    if (buffer_.size() >= kChunk) Flush();
  }

 private:
  static constexpr size_t kChunk = 1 << 20;
  void Flush() {
    file_.Write(buffer_);
    buffer_.clear();
  }

  AtomicFile file_;
  std::string buffer_;
};

// Text output.
class TextOut : public ChunkedOut {
 public:
  using ChunkedOut::ChunkedOut;

  TextOut& operator<<(std::string_view text) {
    buffer().append(text);
    return *this;
  }
  TextOut& operator<<(char c) {
    buffer().push_back(c);
    return *this;
  }
  // 17 significant digits, as COLMAP's precision(17) streams: every double reads back
  // bit-identical.
  TextOut& operator<<(double value) {
    char digits[32];
    const auto end =
        std::to_chars(digits, digits + sizeof(digits), value, std::chars_format::general, 17);
    buffer().append(digits, end.ptr);
    return *this;
  }
  template <typename T>
  requires std::is_integral_v<T> TextOut& operator<<(T value) {
    char digits[24];
    const auto end = std::to_chars(digits, digits + sizeof(digits), value);
    buffer().append(digits, end.ptr);
    return *this;
  }

  // At the end of a record.
  void EndLine() {
    buffer().push_back('\n');
    FlushIfFull();
  }
};

double MeanOrZero(size_t sum, size_t count) {
  return count == 0 ? 0.0 : static_cast<double>(sum) / static_cast<double>(count);
}

// ---- Binary ----

// COLMAP writes little-endian whatever the machine.
template <typename T>
T LoadLittle(const char* bytes) {
  T value;
  std::memcpy(&value, bytes, sizeof(T));
  if constexpr (std::endian::native != std::endian::little) value = BinaryReader::ByteSwap(value);
  return value;
}

// Smallest records, for BinaryReader::Expect: a camera with 3 parameters, an image with a one-byte
// name field (its NUL) and no 2D points, a point3D with an empty track.
constexpr uint64_t kMinCameraBytes = 4 + 4 + 8 + 8 + 3 * 8;
constexpr uint64_t kImageFixedBytes = 4 + 7 * 8 + 4;  // IMAGE_ID, pose, CAMERA_ID
constexpr uint64_t kMinImageBytes = kImageFixedBytes + 1 + 8;
constexpr uint64_t kPoint3DFixedBytes = 8 + 3 * 8 + 3 + 8 + 8;  // id, xyz, rgb, error, track length
constexpr uint64_t kPoint2DBytes = 8 + 8 + 8;
constexpr uint64_t kTrackElementBytes = 4 + 4;

void ExpectEnd(const BinaryReader& reader, uint64_t count, const char* noun) {
  if (reader.remaining() != 0) {
    reader.Fail(std::to_string(reader.remaining()) + " bytes follow the last of the " +
                std::to_string(count) + " " + noun + " the file declares");
  }
}

void ReadCamerasBinary(const std::string& path, Reconstruction* model) {
  BinaryReader reader(path);
  const uint64_t count = reader.Get<uint64_t>("the number of cameras");
  reader.Expect(count, kMinCameraBytes, "cameras");
  for (uint64_t i = 0; i < count; ++i) {
    const uint64_t at = reader.offset();
    Camera camera;
    camera.camera_id = reader.Get<uint32_t>("CAMERA_ID");
    const int32_t model_id = reader.Get<int32_t>("MODEL_ID");
    if (!ModelFromId(model_id, &camera.model)) {
      const int64_t unsupported =
          int64_t{model_id} - kFirstUnsupportedModelId;  // no overflow at INT_MIN
      throw Error::AtByte(
          path, at + 4,
          unsupported >= 0 && unsupported < static_cast<int64_t>(kUnsupportedModels.size())
              ? UnsupportedModel(kUnsupportedModels[unsupported])
              : "unknown camera model id " + std::to_string(model_id));
    }
    camera.width = reader.Get<uint64_t>("WIDTH");
    camera.height = reader.Get<uint64_t>("HEIGHT");
    camera.params.resize(NumParams(camera.model));
    for (double& param : camera.params) {
      const uint64_t param_at = reader.offset();
      param = reader.Get<double>("a camera parameter");
      if (!std::isfinite(param))
        throw Error::AtByte(path, param_at, "a camera parameter is not finite");
    }
    const uint32_t id = camera.camera_id;
    if (!model->cameras.Add(id, std::move(camera))) {
      throw Error::AtByte(path, at, "duplicate CAMERA_ID " + std::to_string(id));
    }
  }
  ExpectEnd(reader, count, "cameras");
}

void ReadImagesBinary(const std::string& path, Reconstruction* model, Places* places) {
  BinaryReader reader(path);
  const uint64_t count = reader.Get<uint64_t>("the number of images");
  reader.Expect(count, kMinImageBytes, "images");
  std::vector<char> bytes;
  for (uint64_t i = 0; i < count; ++i) {
    const uint64_t at = reader.offset();
    char fixed[kImageFixedBytes];
    reader.Read(fixed, sizeof(fixed), "an image record");
    Image image;
    image.image_id = LoadLittle<uint32_t>(fixed);
    std::array<double, 7> pose;
    for (size_t k = 0; k < pose.size(); ++k) {
      pose[k] = LoadLittle<double>(fixed + 4 + 8 * k);
      if (!std::isfinite(pose[k])) {
        throw Error::AtByte(
            path, at + 4 + 8 * k,
            k < 4 ? "the quaternion is not finite" : "the translation is not finite");
      }
    }
    Eigen::Quaterniond rotation(pose[0], pose[1], pose[2], pose[3]);
    if (const char* why = MakeUnit(&rotation)) throw Error::AtByte(path, at + 4, why);
    image.cam_from_world.rotation = rotation;  // not through Rigid3's normalizing constructor
    image.cam_from_world.translation = Eigen::Vector3d(pose[4], pose[5], pose[6]);
    image.camera_id = LoadLittle<uint32_t>(fixed + 60);

    const uint64_t name_at = reader.offset();
    for (char c = reader.Get<char>("the image name"); c != '\0';
         c = reader.Get<char>("the image name")) {
      image.name.push_back(c);
    }
    if (image.name.empty()) throw Error::AtByte(path, name_at, "the image name is empty");

    const uint64_t num_points2D = reader.Get<uint64_t>("the number of 2D points");
    reader.Expect(num_points2D, kPoint2DBytes, "2D points");
    const uint64_t points_at = reader.offset();
    bytes.resize(num_points2D * kPoint2DBytes);
    reader.Read(bytes.data(), bytes.size(), "the 2D points");
    image.points2D.resize(num_points2D);
    for (size_t j = 0; j < num_points2D; ++j) {
      const char* record = bytes.data() + j * kPoint2DBytes;
      Point2D& p = image.points2D[j];
      p.xy = Eigen::Vector2d(LoadLittle<double>(record), LoadLittle<double>(record + 8));
      if (!p.xy.allFinite()) {
        throw Error::AtByte(path, points_at + j * kPoint2DBytes,
                            "2D point " + std::to_string(j) + " is not finite");
      }
      p.point3D_id = LoadLittle<uint64_t>(record + 16);
    }
    const uint32_t id = image.image_id;
    if (!model->images.Add(id, std::move(image))) {
      throw Error::AtByte(path, at, "duplicate IMAGE_ID " + std::to_string(id));
    }
    places->image_at.push_back(at);
    places->points2D_at.push_back(points_at);
  }
  ExpectEnd(reader, count, "images");
}

void ReadPoints3DBinary(const std::string& path, Reconstruction* model, Places* places) {
  BinaryReader reader(path);
  const uint64_t count = reader.Get<uint64_t>("the number of points3D");
  reader.Expect(count, kPoint3DFixedBytes, "points3D");
  std::vector<char> bytes;
  for (uint64_t i = 0; i < count; ++i) {
    const uint64_t at = reader.offset();
    char fixed[kPoint3DFixedBytes];
    reader.Read(fixed, sizeof(fixed), "a point3D record");
    Point3D point;
    point.point3D_id = LoadLittle<uint64_t>(fixed);
    if (point.point3D_id == kInvalidPoint3DId) {
      throw Error::AtByte(
          path, at,
          "POINT3D_ID " + std::to_string(kInvalidPoint3DId) + " is reserved for 'no point3D'");
    }
    for (int k = 0; k < 3; ++k) {
      point.xyz[k] = LoadLittle<double>(fixed + 8 + 8 * k);
      if (!std::isfinite(point.xyz[k])) {
        throw Error::AtByte(path, at + 8 + 8 * k, "the position is not finite");
      }
    }
    for (int k = 0; k < 3; ++k) point.rgb[k] = static_cast<uint8_t>(fixed[32 + k]);
    point.error = LoadLittle<double>(fixed + 35);
    if (!std::isfinite(point.error)) throw Error::AtByte(path, at + 35, "the error is not finite");
    const uint64_t track_length = LoadLittle<uint64_t>(fixed + 43);
    reader.Expect(track_length, kTrackElementBytes, "track elements");
    const uint64_t track_at = reader.offset();
    bytes.resize(track_length * kTrackElementBytes);
    reader.Read(bytes.data(), bytes.size(), "the track");
    point.track.resize(track_length);
    for (size_t e = 0; e < track_length; ++e) {
      const char* record = bytes.data() + e * kTrackElementBytes;
      point.track[e] = {LoadLittle<uint32_t>(record), LoadLittle<uint32_t>(record + 4)};
    }
    const uint64_t id = point.point3D_id;
    if (!model->points3D.Add(id, std::move(point))) {
      throw Error::AtByte(path, at, "duplicate POINT3D_ID " + std::to_string(id));
    }
    places->track_at.push_back(track_at);
  }
  ExpectEnd(reader, count, "points3D");
}

// Little-endian output.
class BinaryOut : public ChunkedOut {
 public:
  using ChunkedOut::ChunkedOut;

  template <typename T>
  void Put(T value) {
    if constexpr (std::endian::native != std::endian::little) value = BinaryReader::ByteSwap(value);
    buffer().append(reinterpret_cast<const char*>(&value), sizeof(T));
  }
  void PutBytes(std::string_view bytes) { buffer().append(bytes); }
  // At the end of a record.
  void EndRecord() { FlushIfFull(); }
};

// The quaternion as written: unit, with the reader's rule for what is unit already.
Eigen::Quaterniond WrittenRotation(const Image& image) {
  Eigen::Quaterniond q = image.cam_from_world.rotation;
  MakeUnit(&q);  // CheckWritable has ruled out the failures
  return q;
}

}  // namespace

Reconstruction ReadColmapText(const std::string& dir) {
  Reconstruction model;
  Places places(Places::Kind::kText, PathIn(dir, "images", ".txt"),
                PathIn(dir, "points3D", ".txt"));
  ReadCamerasText(PathIn(dir, "cameras", ".txt"), &model);
  ReadImagesText(places.images_path(), &model, &places);
  ReadPoints3DText(places.points3D_path(), &model, &places);
  CheckLinks(model, places);
  return model;
}

Reconstruction ReadColmapBinary(const std::string& dir) {
  Reconstruction model;
  Places places(Places::Kind::kBinary, PathIn(dir, "images", ".bin"),
                PathIn(dir, "points3D", ".bin"));
  ReadCamerasBinary(PathIn(dir, "cameras", ".bin"), &model);
  ReadImagesBinary(places.images_path(), &model, &places);
  ReadPoints3DBinary(places.points3D_path(), &model, &places);
  CheckLinks(model, places);
  return model;
}

Reconstruction ReadColmapModel(const std::string& dir) {
  const auto all_exist = [&](std::string_view extension) {
    for (std::string_view stem : kFileStems) {
      std::error_code ec;
      if (!std::filesystem::is_regular_file(PathIn(dir, stem, extension), ec)) return false;
    }
    return true;
  };
  if (all_exist(".bin")) return ReadColmapBinary(dir);
  if (all_exist(".txt")) return ReadColmapText(dir);
  throw Error(dir, "",
              "no COLMAP model: expected cameras, images and points3D all as .bin or all as .txt");
}

void WriteColmapText(const Reconstruction& model, const std::string& dir) {
  CheckWritable(model, dir, /*text=*/true);
  const size_t num_observations = model.NumObservations();

  TextOut cameras(PathIn(dir, "cameras", ".txt"));
  cameras << "# Camera list with one line of data per camera:\n"
          << "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
          << "# Number of cameras: " << model.cameras.size() << '\n';
  for (const Camera& camera : model.cameras) {
    cameras << camera.camera_id << ' ' << ModelName(camera.model) << ' ' << camera.width << ' '
            << camera.height;
    for (double param : camera.params) cameras << ' ' << param;
    cameras.EndLine();
  }
  cameras.Commit();

  TextOut images(PathIn(dir, "images", ".txt"));
  images << "# Image list with two lines of data per image:\n"
         << "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
         << "#   POINTS2D[] as (X, Y, POINT3D_ID)\n"
         << "# Number of images: " << model.images.size()
         << ", mean observations per image: " << MeanOrZero(num_observations, model.images.size())
         << '\n';
  for (const Image& image : model.images) {
    const Eigen::Quaterniond q = WrittenRotation(image);
    const Eigen::Vector3d& t = image.cam_from_world.translation;
    images << image.image_id << ' ' << q.w() << ' ' << q.x() << ' ' << q.y() << ' ' << q.z() << ' '
           << t.x() << ' ' << t.y() << ' ' << t.z() << ' ' << image.camera_id << ' ' << image.name;
    images.EndLine();
    for (size_t j = 0; j < image.points2D.size(); ++j) {
      const Point2D& p = image.points2D[j];
      if (j > 0) images << ' ';
      images << p.xy.x() << ' ' << p.xy.y() << ' ';
      if (p.HasPoint3D()) {
        images << p.point3D_id;
      } else {
        images << "-1";
      }
    }
    images.EndLine();
  }
  images.Commit();

  TextOut points(PathIn(dir, "points3D", ".txt"));
  points << "# 3D point list with one line of data per point:\n"
         << "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n"
         << "# Number of points: " << model.points3D.size()
         << ", mean track length: " << MeanOrZero(num_observations, model.points3D.size()) << '\n';
  for (const Point3D& point : model.points3D) {
    points << point.point3D_id << ' ' << point.xyz.x() << ' ' << point.xyz.y() << ' '
           << point.xyz.z() << ' ' << int{point.rgb[0]} << ' ' << int{point.rgb[1]} << ' '
           << int{point.rgb[2]} << ' ' << point.error << ' ';
    // As COLMAP: a blank after ERROR, then the track; so an empty track leaves a trailing blank.
    for (size_t e = 0; e < point.track.size(); ++e) {
      if (e > 0) points << ' ';
      points << point.track[e].image_id << ' ' << point.track[e].point2D_idx;
    }
    points.EndLine();
  }
  points.Commit();
}

void WriteColmapBinary(const Reconstruction& model, const std::string& dir) {
  CheckWritable(model, dir, /*text=*/false);

  BinaryOut cameras(PathIn(dir, "cameras", ".bin"));
  cameras.Put<uint64_t>(model.cameras.size());
  for (const Camera& camera : model.cameras) {
    cameras.Put<uint32_t>(camera.camera_id);
    cameras.Put<int32_t>(static_cast<int32_t>(camera.model));
    cameras.Put<uint64_t>(camera.width);
    cameras.Put<uint64_t>(camera.height);
    for (double param : camera.params) cameras.Put<double>(param);
    cameras.EndRecord();
  }
  cameras.Commit();

  BinaryOut images(PathIn(dir, "images", ".bin"));
  images.Put<uint64_t>(model.images.size());
  for (const Image& image : model.images) {
    const Eigen::Quaterniond q = WrittenRotation(image);
    const Eigen::Vector3d& t = image.cam_from_world.translation;
    images.Put<uint32_t>(image.image_id);
    for (double value : {q.w(), q.x(), q.y(), q.z(), t.x(), t.y(), t.z()})
      images.Put<double>(value);
    images.Put<uint32_t>(image.camera_id);
    images.PutBytes(image.name);
    images.Put<char>('\0');
    images.Put<uint64_t>(image.points2D.size());
    for (const Point2D& p : image.points2D) {
      images.Put<double>(p.xy.x());
      images.Put<double>(p.xy.y());
      images.Put<uint64_t>(p.point3D_id);
    }
    images.EndRecord();
  }
  images.Commit();

  BinaryOut points(PathIn(dir, "points3D", ".bin"));
  points.Put<uint64_t>(model.points3D.size());
  for (const Point3D& point : model.points3D) {
    points.Put<uint64_t>(point.point3D_id);
    for (int k = 0; k < 3; ++k) points.Put<double>(point.xyz[k]);
    for (int k = 0; k < 3; ++k) points.Put<uint8_t>(point.rgb[k]);
    points.Put<double>(point.error);
    points.Put<uint64_t>(point.track.size());
    for (const TrackElement& element : point.track) {
      points.Put<uint32_t>(element.image_id);
      points.Put<uint32_t>(element.point2D_idx);
    }
    points.EndRecord();
  }
  points.Commit();
}

}  // namespace scanmerge::geom
