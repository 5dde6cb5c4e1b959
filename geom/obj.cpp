#include "geom/obj.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "geom/atomic_file.h"
#include "geom/error.h"
#include "geom/text_reader.h"

namespace scanmerge::geom {
namespace {

constexpr int32_t kNone = -1;
constexpr size_t kWriteChunk = 1 << 20;

// One face corner: 0-based indices into the file's v, vt and vn lists; vt/vn kNone when absent.
struct Corner {
  int32_t v;
  int32_t vt;
  int32_t vn;
  bool operator==(const Corner&) const = default;
};

struct CornerHash {
  size_t operator()(const Corner& c) const {
    uint64_t h = static_cast<uint32_t>(c.v);
    h = h * 0x9E3779B97F4A7C15ull ^ static_cast<uint32_t>(c.vt);
    h = h * 0x9E3779B97F4A7C15ull ^ static_cast<uint32_t>(c.vn);
    return static_cast<size_t>(h ^ (h >> 29));
  }
};

class ObjParser {
 public:
  explicit ObjParser(const std::string& path) : reader_(path) {}

  Mesh Parse() {
    std::string_view line;
    while (reader_.NextLine(&line)) {
      const size_t hash = line.find('#');
      if (hash != std::string_view::npos) line = line.substr(0, hash);
      SplitTokens(line, &tokens_);
      if (tokens_.empty()) continue;
      const std::string_view keyword = tokens_[0];
      if (keyword == "v") {
        ParseVertex();
      } else if (keyword == "vt") {
        ParseTexCoord();
      } else if (keyword == "vn") {
        ParseNormal();
      } else if (keyword == "f") {
        ParseFace();
      } else if (keyword == "usemtl") {
        ParseUseMtl();
      } else if (keyword != "mtllib" && keyword != "g" && keyword != "o" && keyword != "s") {
        reader_.Fail("unsupported OBJ statement " + Quoted(keyword) +
                     " (this reader takes v, vt, vn, f, usemtl; mtllib, g, o, s are ignored)");
      }
    }
    if (positions_.empty()) {
      throw Error::AtLine(reader_.path(), std::max<int64_t>(1, reader_.line_number()),
                          "no vertices: expected 'v' lines in an OBJ mesh");
    }
    return Assemble();
  }

 private:
  float Number(size_t k, const char* what) const {
    float value = 0.0f;
    if (!ParseNumber(tokens_[k], &value) || !std::isfinite(value)) {
      reader_.Fail(std::string("expected a finite number (") + what + "), got " +
                   Quoted(tokens_[k]));
    }
    return value;
  }

  void ExpectArguments(size_t min, size_t max, const char* form) const {
    const size_t n = tokens_.size() - 1;
    if (n < min || n > max) {
      reader_.Fail(std::string("expected '") + form + "', got " + std::to_string(n) + " values");
    }
  }

  void ParseVertex() {
    ExpectArguments(3, 6, "v x y z [w]' or 'v x y z r g b");
    const size_t n = tokens_.size() - 1;
    if (n == 5) reader_.Fail("expected 'v x y z [w]' or 'v x y z r g b', got 5 values");
    positions_.emplace_back(Number(1, "x"), Number(2, "y"), Number(3, "z"));
    if (n == 4)
      Number(4, "w");  // a rational weight; meaningless for polygons, but must be a number
    const bool coloured = n == 6;
    if (positions_.size() == 1) {
      coloured_ = coloured;
    } else if (coloured != coloured_) {
      reader_.Fail(std::string("vertex colours on some vertices only: this vertex has ") +
                   (coloured ? "one" : "none") + ", the first vertex " +
                   (coloured_ ? "had one" : "had none"));
    }
    if (coloured) {
      Rgb8 rgb;
      for (int c = 0; c < 3; ++c) {
        const float value = Number(4 + c, "colour");
        if (value < 0.0f || value > 1.0f) {
          reader_.Fail("expected a vertex colour channel in 0..1, got " + Quoted(tokens_[4 + c]));
        }
        rgb[c] = static_cast<uint8_t>(std::lround(value * 255.0f));
      }
      colors_.push_back(rgb);
    }
    slots_.push_back(Slot{});
  }

  void ParseTexCoord() {
    ExpectArguments(1, 3, "vt u [v [w]]");
    const float u = Number(1, "u");
    const float v = tokens_.size() > 2 ? Number(2, "v") : 0.0f;
    if (tokens_.size() > 3) Number(3, "w");
    texcoords_.emplace_back(u, v);
  }

  void ParseNormal() {
    ExpectArguments(3, 3, "vn x y z");
    normals_.emplace_back(Number(1, "x"), Number(2, "y"), Number(3, "z"));
  }

  // A 1-based or negative (relative) index into a list of `count` elements, 0-based.
  int32_t Index(std::string_view token, size_t count, const char* what) const {
    int64_t index = 0;
    if (!ParseNumber(token, &index)) {
      reader_.Fail(std::string("expected an integer ") + what + " index, got " + Quoted(token));
    }
    const int64_t resolved = index > 0 ? index - 1 : static_cast<int64_t>(count) + index;
    if (index == 0 || resolved < 0 || resolved >= static_cast<int64_t>(count)) {
      reader_.Fail(std::string(what) + " index " + std::string(token) + " is out of range: " +
                   std::to_string(count) + " defined so far (indices are 1-based, 0 is invalid)");
    }
    return static_cast<int32_t>(resolved);
  }

  Corner ParseCorner(std::string_view token) const {
    std::string_view parts[3];
    size_t n = 0;
    size_t start = 0;
    while (true) {
      const size_t slash = token.find('/', start);
      if (n == 3) reader_.Fail("malformed face corner " + Quoted(token) + ": more than 3 indices");
      parts[n++] = token.substr(start, slash == std::string_view::npos ? slash : slash - start);
      if (slash == std::string_view::npos) break;
      start = slash + 1;
    }
    // Valid: v, v/vt, v//vn, v/vt/vn.
    if (parts[0].empty() || (n == 2 && parts[1].empty()) || (n == 3 && parts[2].empty())) {
      reader_.Fail("malformed face corner " + Quoted(token) +
                   ": expected v, v/vt, v//vn or v/vt/vn");
    }
    Corner corner{Index(parts[0], positions_.size(), "vertex"), kNone, kNone};
    if (n >= 2 && !parts[1].empty()) corner.vt = Index(parts[1], texcoords_.size(), "texture");
    if (n == 3) corner.vn = Index(parts[2], normals_.size(), "normal");
    return corner;
  }

  // The output vertex of a corner, encoded: >= 0 a file vertex, < 0 the split ~k.
  int64_t VertexOf(const Corner& corner) {
    Slot& slot = slots_[corner.v];
    if (!slot.used) {
      slot = Slot{true, corner.vt, corner.vn};
      return corner.v;
    }
    if (slot.vt == corner.vt && slot.vn == corner.vn) return corner.v;
    const auto [it, inserted] = split_of_.try_emplace(corner, static_cast<int64_t>(splits_.size()));
    if (inserted) splits_.push_back(corner);
    return ~it->second;
  }

  void ParseFace() {
    const size_t n = tokens_.size() - 1;
    if (n < 3) reader_.Fail("a face needs at least 3 corners, got " + std::to_string(n));
    corners_.clear();
    for (size_t k = 1; k <= n; ++k) {
      const Corner corner = ParseCorner(tokens_[k]);
      any_vt_ = any_vt_ || corner.vt != kNone;
      any_vn_ = any_vn_ || corner.vn != kNone;
      corners_.push_back(VertexOf(corner));
    }
    for (size_t k = 1; k + 1 < n; ++k) {
      triangles_.push_back({corners_[0], corners_[k], corners_[k + 1]});
      face_materials_.push_back(material_);
    }
  }

  void ParseUseMtl() {
    ExpectArguments(1, 1, "usemtl name");
    const auto [it, inserted] = material_of_.try_emplace(std::string(tokens_[1]),
                                                         static_cast<int32_t>(material_of_.size()));
    material_ = it->second;
    any_material_ = true;
  }

  Mesh Assemble() const {
    const size_t num_file = positions_.size();
    const size_t num = num_file + splits_.size();
    if (num > static_cast<size_t>(std::numeric_limits<int32_t>::max())) {
      throw Error(reader_.path(), "",
                  "more vertices than a mesh can index: " + std::to_string(num));
    }
    Mesh mesh;
    mesh.vertices.reserve(num);
    mesh.vertices = positions_;
    for (const Corner& c : splits_) mesh.vertices.push_back(positions_[c.v]);
    if (coloured_) {
      mesh.colors.reserve(num);
      mesh.colors = colors_;
      for (const Corner& c : splits_) mesh.colors.push_back(colors_[c.v]);
    }
    auto vt_of = [&](size_t i) { return i < num_file ? slots_[i].vt : splits_[i - num_file].vt; };
    auto vn_of = [&](size_t i) { return i < num_file ? slots_[i].vn : splits_[i - num_file].vn; };
    if (any_vt_) {
      mesh.uvs.resize(num, Eigen::Vector2f::Zero());
      for (size_t i = 0; i < num; ++i) {
        if (vt_of(i) != kNone) mesh.uvs[i] = texcoords_[vt_of(i)];
      }
    }
    if (any_vn_) {
      mesh.normals.resize(num, Eigen::Vector3f::Zero());
      for (size_t i = 0; i < num; ++i) {
        if (vn_of(i) != kNone) mesh.normals[i] = normals_[vn_of(i)];
      }
    }
    mesh.triangles.reserve(triangles_.size());
    for (const auto& t : triangles_) {
      Eigen::Vector3i triangle;
      for (int k = 0; k < 3; ++k) {
        triangle[k] = static_cast<int>(t[k] >= 0 ? t[k] : static_cast<int64_t>(num_file) + ~t[k]);
      }
      mesh.triangles.push_back(triangle);
    }
    if (any_material_) mesh.material_ids = face_materials_;
    return mesh;
  }

  // The vt/vn a file vertex was first used with.
  struct Slot {
    bool used = false;
    int32_t vt = kNone;
    int32_t vn = kNone;
  };

  TextReader reader_;
  std::vector<std::string_view> tokens_;
  std::vector<Eigen::Vector3f> positions_;
  std::vector<Rgb8> colors_;
  bool coloured_ = false;
  std::vector<Eigen::Vector2f> texcoords_;
  std::vector<Eigen::Vector3f> normals_;
  std::vector<Slot> slots_;
  std::vector<Corner> splits_;
  std::unordered_map<Corner, int64_t, CornerHash> split_of_;
  bool any_vt_ = false;
  bool any_vn_ = false;
  std::vector<int64_t> corners_;
  std::vector<std::array<int64_t, 3>> triangles_;
  std::vector<int32_t> face_materials_;
  std::unordered_map<std::string, int32_t> material_of_;
  int32_t material_ = kNone;
  bool any_material_ = false;
};

}  // namespace

Mesh ReadObj(const std::string& path) { return ObjParser(path).Parse(); }

void WriteObj(const std::string& path, const Mesh& mesh) {
  if (!mesh.IsConsistent()) {
    throw Error(path, "", "inconsistent mesh: attribute sizes or face indices do not match");
  }
  AtomicFile file(path);
  std::string out = "# scanmerge OBJ\n";
  out.reserve(kWriteChunk + 256);
  auto flush_if_full = [&] {
    if (out.size() >= kWriteChunk) {
      file.Write(out);
      out.clear();
    }
  };
  auto append_values = [&](std::string_view keyword, const float* values, int n) {
    out += keyword;
    for (int k = 0; k < n; ++k) {
      out += ' ';
      AppendNumber(&out, values[k]);
    }
    out += '\n';
    flush_if_full();
  };
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    float values[6];
    for (int k = 0; k < 3; ++k) values[k] = mesh.vertices[i][k];
    if (!mesh.colors.empty()) {
      for (int k = 0; k < 3; ++k) values[3 + k] = mesh.colors[i][k] / 255.0f;
    }
    append_values("v", values, mesh.colors.empty() ? 3 : 6);
  }
  for (const Eigen::Vector2f& uv : mesh.uvs) append_values("vt", uv.data(), 2);
  for (const Eigen::Vector3f& n : mesh.normals) append_values("vn", n.data(), 3);

  const bool uvs = !mesh.uvs.empty();
  const bool normals = !mesh.normals.empty();
  int32_t material = kNone;
  for (size_t f = 0; f < mesh.triangles.size(); ++f) {
    if (!mesh.material_ids.empty() && mesh.material_ids[f] != material) {
      if (mesh.material_ids[f] < 0) {
        throw Error(path, "face " + std::to_string(f),
                    "material id " + std::to_string(mesh.material_ids[f]) +
                        " after a face with a material: OBJ cannot unset a material");
      }
      material = mesh.material_ids[f];
      out += "usemtl material_";
      AppendNumber(&out, material);
      out += '\n';
    }
    out += 'f';
    for (int k = 0; k < 3; ++k) {
      out += ' ';
      const int index = mesh.triangles[f][k] + 1;
      AppendNumber(&out, index);
      if (uvs || normals) {
        out += '/';
        if (uvs) AppendNumber(&out, index);
        if (normals) {
          out += '/';
          AppendNumber(&out, index);
        }
      }
    }
    out += '\n';
    flush_if_full();
  }
  file.Write(out);
  file.Commit();
}

}  // namespace scanmerge::geom
