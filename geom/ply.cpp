#include "geom/ply.h"

#include <algorithm>
#include <array>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <iterator>
#include <limits>
#include <optional>
#include <stdexcept>
#include <type_traits>
#include <utility>

#include "geom/atomic_file.h"
#include "geom/binary_reader.h"
#include "geom/error.h"
#include "geom/text_reader.h"

namespace scanmerge::geom {
namespace {

// Binary vertex data is read and decoded this many bytes at a time.
constexpr size_t kBlockBytes = 4 << 20;

struct TypeName {
  std::string_view name;
  PlyType type;
};
// The classic names first (PlyTypeName returns them), then the sized aliases.
constexpr TypeName kTypeNames[] = {
    {"char", PlyType::kInt8},      {"uchar", PlyType::kUint8},    {"short", PlyType::kInt16},
    {"ushort", PlyType::kUint16},  {"int", PlyType::kInt32},      {"uint", PlyType::kUint32},
    {"float", PlyType::kFloat32},  {"double", PlyType::kFloat64}, {"int8", PlyType::kInt8},
    {"uint8", PlyType::kUint8},    {"int16", PlyType::kInt16},    {"uint16", PlyType::kUint16},
    {"int32", PlyType::kInt32},    {"uint32", PlyType::kUint32},  {"float32", PlyType::kFloat32},
    {"float64", PlyType::kFloat64}};

bool ParseType(std::string_view name, PlyType* type) {
  for (const TypeName& entry : kTypeNames) {
    if (entry.name == name) {
      *type = entry.type;
      return true;
    }
  }
  return false;
}

bool IsInteger(PlyType type) { return type != PlyType::kFloat32 && type != PlyType::kFloat64; }

// Calls f with a value of the C++ type of `type`.
template <typename F>
decltype(auto) VisitType(PlyType type, F&& f) {
  switch (type) {
    case PlyType::kInt8:
      return f(int8_t{});
    case PlyType::kUint8:
      return f(uint8_t{});
    case PlyType::kInt16:
      return f(int16_t{});
    case PlyType::kUint16:
      return f(uint16_t{});
    case PlyType::kInt32:
      return f(int32_t{});
    case PlyType::kUint32:
      return f(uint32_t{});
    case PlyType::kFloat32:
      return f(float{});
    case PlyType::kFloat64:
      return f(double{});
  }
  throw std::logic_error("invalid PlyType");
}

template <typename T>
T Load(const uint8_t* bytes, bool swap) {
  T value;
  std::memcpy(&value, bytes, sizeof(T));
  if constexpr (sizeof(T) > 1) {
    if (swap) value = BinaryReader::ByteSwap(value);
  }
  return value;
}

// A list count or a face index; the header parser admits only integer types for these.
int64_t LoadInteger(const uint8_t* bytes, PlyType type, bool swap) {
  return VisitType(type, [&](auto zero) -> int64_t {
    using T = decltype(zero);
    if constexpr (std::is_integral_v<T>) {
      return Load<T>(bytes, swap);
    } else {
      throw std::logic_error("PLY integer of a floating-point type");
    }
  });
}

// One ascii value into its binary form (native byte order); false unless the token is a number that
// the type holds exactly (integers) or at all (floats).
bool ParseAsciiValue(std::string_view token, PlyType type, uint8_t* out) {
  return VisitType(type, [&](auto zero) {
    using T = decltype(zero);
    T value;
    if constexpr (std::is_floating_point_v<T>) {
      if (!ParseNumber(token, &value)) return false;
    } else {
      int64_t wide;
      if (!ParseNumber(token, &wide) || std::cmp_less(wide, std::numeric_limits<T>::min()) ||
          std::cmp_greater(wide, std::numeric_limits<T>::max())) {
        return false;
      }
      value = static_cast<T>(wide);
    }
    std::memcpy(out, &value, sizeof(T));
    return true;
  });
}

// ---------------------------------------------------------------------------------------------------------
// Header.

const char* FormatName(PlyFormat format) {
  switch (format) {
    case PlyFormat::kAscii:
      return "ascii";
    case PlyFormat::kBinaryLittleEndian:
      return "binary_little_endian";
    case PlyFormat::kBinaryBigEndian:
      return "binary_big_endian";
  }
  throw std::logic_error("invalid PlyFormat");
}

bool IsFaceIndexList(const PlyElement& element, const PlyProperty& property) {
  return element.name == "face" &&
         (property.name == "vertex_indices" || property.name == "vertex_index");
}

// The text after the keyword of a comment or obj_info line.
std::string RestOfLine(std::string_view line, std::string_view keyword) {
  std::string_view rest =
      line.substr(static_cast<size_t>(keyword.data() - line.data()) + keyword.size());
  if (!rest.empty() && (rest.front() == ' ' || rest.front() == '\t')) rest.remove_prefix(1);
  return std::string(rest);
}

// Reads the first bytes before any line reading, so that a big file of another kind is rejected at
// once.
uint64_t CheckMagic(const std::string& path) {
  BinaryReader reader(path);
  char magic[4] = {};
  if (reader.file_size() >= 4) reader.Read(magic, 4, "the magic number");
  if (std::memcmp(magic, "ply\n", 4) != 0 && std::memcmp(magic, "ply\r", 4) != 0) {
    throw Error::AtLine(path, 1, "not a PLY file: the first line must be 'ply'");
  }
  return reader.file_size();
}

// Checks what an element, complete, must hold: x y z in the vertex element, an index list in the
// face element, and properties whenever there are records.
void CheckElement(const std::string& path, const PlyElement& element, int64_t line) {
  if (element.count > 0 && element.properties.empty()) {
    throw Error::AtLine(path, line,
                        "element " + Quoted(element.name) + " has records but no properties");
  }
  if (element.name == "vertex") {
    for (const char* axis : {"x", "y", "z"}) {
      const bool found = std::any_of(element.properties.begin(), element.properties.end(),
                                     [&](const PlyProperty& p) { return p.name == axis; });
      if (!found)
        throw Error::AtLine(path, line, std::string("the vertex element has no property ") + axis);
    }
  }
  if (element.name == "face" && element.count > 0) {
    const bool found =
        std::any_of(element.properties.begin(), element.properties.end(),
                    [&](const PlyProperty& p) { return IsFaceIndexList(element, p); });
    if (!found) {
      throw Error::AtLine(path, line,
                          "the face element has no vertex_indices (or vertex_index) list");
    }
  }
}

// Rejects declared counts that cannot fit in the bytes after the header, before anything is
// allocated: a binary record needs its scalars and list counts, an ascii one at least two
// characters a value.
void CheckCounts(const std::string& path, const PlyHeader& header,
                 const std::vector<int64_t>& lines, uint64_t file_size) {
  const bool ascii = header.format == PlyFormat::kAscii;
  // An ascii file's last line may lack its line break.
  uint64_t room = file_size - header.data_offset + (ascii ? 1 : 0);
  for (size_t i = 0; i < header.elements.size(); ++i) {
    const PlyElement& element = header.elements[i];
    uint64_t least = 0;
    for (const PlyProperty& property : element.properties) {
      least += ascii ? 2 : PlyTypeSize(property.is_list ? property.count_type : property.type);
    }
    if (least == 0) continue;  // no properties, so no records (CheckElement)
    if (element.count > room / least) {
      throw Error::AtLine(path, lines[i],
                          "element " + Quoted(element.name) + " declares " +
                              std::to_string(element.count) + " records of at least " +
                              std::to_string(least) + " bytes, more than the file can hold");
    }
    room -= element.count * least;
  }
}

PlyHeader ParseHeader(TextReader* reader, uint64_t file_size) {
  const std::string& path = reader->path();
  PlyHeader header;
  std::string_view line;
  std::vector<std::string_view> tokens;
  reader->NextLine(&line);  // "ply", checked by CheckMagic
  bool have_format = false;
  std::vector<int64_t> element_lines;
  while (true) {
    if (!reader->NextLine(&line)) {
      throw Error::AtLine(path, reader->line_number(), "file ends before end_header");
    }
    SplitTokens(line, &tokens);
    if (tokens.empty()) reader->Fail("blank line in the header");
    const std::string_view keyword = tokens[0];
    if (keyword == "comment") {
      header.comments.push_back(RestOfLine(line, keyword));
    } else if (keyword == "obj_info") {
      header.obj_info.push_back(RestOfLine(line, keyword));
    } else if (keyword == "format") {
      if (have_format) reader->Fail("a second format line");
      if (tokens.size() != 3) reader->Fail("expected 'format FORMAT 1.0'");
      if (tokens[1] == "ascii") {
        header.format = PlyFormat::kAscii;
      } else if (tokens[1] == "binary_little_endian") {
        header.format = PlyFormat::kBinaryLittleEndian;
      } else if (tokens[1] == "binary_big_endian") {
        header.format = PlyFormat::kBinaryBigEndian;
      } else {
        reader->Fail("unknown format " + Quoted(tokens[1]) +
                     " (expected ascii, binary_little_endian or binary_big_endian)");
      }
      if (tokens[2] != "1.0") reader->Fail("unsupported PLY version " + Quoted(tokens[2]));
      have_format = true;
    } else if (keyword == "element") {
      if (!have_format) reader->Fail("element before the format line");
      if (tokens.size() != 3) reader->Fail("expected 'element NAME COUNT'");
      if (!header.elements.empty())
        CheckElement(path, header.elements.back(), element_lines.back());
      if (header.Find(tokens[1]) != nullptr) reader->Fail("a second element " + Quoted(tokens[1]));
      PlyElement element;
      element.name = tokens[1];
      if (!ParseNumber(tokens[2], &element.count)) {
        reader->Fail("element count " + Quoted(tokens[2]) + " is not a non-negative integer");
      }
      header.elements.push_back(std::move(element));
      element_lines.push_back(reader->line_number());
    } else if (keyword == "property") {
      if (header.elements.empty()) reader->Fail("property before any element");
      PlyElement& element = header.elements.back();
      PlyProperty property;
      if (tokens.size() == 5 && tokens[1] == "list") {
        property.is_list = true;
        if (!ParseType(tokens[2], &property.count_type) || !IsInteger(property.count_type)) {
          reader->Fail("list count type " + Quoted(tokens[2]) + " is not a PLY integer type");
        }
        if (!ParseType(tokens[3], &property.type)) {
          reader->Fail("unknown property type " + Quoted(tokens[3]));
        }
      } else if (tokens.size() == 3 && tokens[1] != "list") {
        if (!ParseType(tokens[1], &property.type)) {
          reader->Fail("unknown property type " + Quoted(tokens[1]));
        }
      } else {
        reader->Fail("expected 'property TYPE NAME' or 'property list COUNT_TYPE ITEM_TYPE NAME'");
      }
      property.name = tokens.back();
      for (const PlyProperty& other : element.properties) {
        if (other.name == property.name) reader->Fail("a second property " + Quoted(property.name));
      }
      if (element.name == "vertex" && property.is_list &&
          (property.name == "x" || property.name == "y" || property.name == "z")) {
        reader->Fail("vertex coordinate " + property.name + " must not be a list");
      }
      if (IsFaceIndexList(element, property) && (!property.is_list || !IsInteger(property.type))) {
        reader->Fail(property.name + " must be a list of integers");
      }
      element.properties.push_back(std::move(property));
    } else if (keyword == "end_header") {
      if (tokens.size() != 1) reader->Fail("unexpected text after end_header");
      break;
    } else {
      reader->Fail("unknown header keyword " + Quoted(keyword) +
                   " (expected format, comment, obj_info, element, property or end_header)");
    }
  }
  header.data_offset = reader->offset();
  header.num_header_lines = reader->line_number();
  if (!have_format) reader->Fail("the header has no format line");
  if (!header.elements.empty()) CheckElement(path, header.elements.back(), element_lines.back());
  CheckCounts(path, header, element_lines, file_size);
  return header;
}

// ---------------------------------------------------------------------------------------------------------
// Vertex decoding: records (scalar properties only, in file byte order) to PointCloud columns.

// Colours: uchar as they are, floats from [0, 1], ushort scaled down, other integers clamped.
template <typename Src>
uint8_t ToColor(Src value) {
  if constexpr (std::is_same_v<Src, uint8_t>) {
    return value;
  } else if constexpr (std::is_floating_point_v<Src>) {
    if (!(value > 0)) return 0;  // NaN too
    if (value >= 1) return 255;
    return static_cast<uint8_t>(value * 255 + Src(0.5));
  } else if constexpr (std::is_same_v<Src, uint16_t>) {
    return static_cast<uint8_t>((static_cast<uint32_t>(value) + 128) / 257);
  } else {
    return static_cast<uint8_t>(std::clamp<int64_t>(value, 0, 255));
  }
}

// Decodes `width` consecutive values of type Src from each of n records into consecutive Dst
// values, one output group every out_stride values. The type, byte order and width are template
// arguments, so the loop has no branches; for x y z float it is one 12-byte copy a record.
template <typename Src, typename Dst, bool kSwap, int kWidth>
void DecodeColumn(const uint8_t* src, size_t n, size_t stride, void* out_void, size_t out_stride) {
  Dst* out = static_cast<Dst*>(out_void);
  for (size_t i = 0; i < n; ++i, src += stride, out += out_stride) {
    Src values[kWidth];
    std::memcpy(values, src, sizeof(values));
    for (int k = 0; k < kWidth; ++k) {
      if constexpr (kSwap && sizeof(Src) > 1) values[k] = BinaryReader::ByteSwap(values[k]);
      if constexpr (std::is_same_v<Dst, uint8_t>) {
        out[k] = ToColor(values[k]);
      } else {
        out[k] = static_cast<Dst>(values[k]);
      }
    }
  }
}

using ColumnFn = void (*)(const uint8_t* src, size_t n, size_t stride, void* out,
                          size_t out_stride);

template <typename Src, typename Dst>
ColumnFn PickColumn(bool swap, int width) {
  if (swap) return width == 3 ? &DecodeColumn<Src, Dst, true, 3> : &DecodeColumn<Src, Dst, true, 1>;
  return width == 3 ? &DecodeColumn<Src, Dst, false, 3> : &DecodeColumn<Src, Dst, false, 1>;
}

// Offsets of the scalar properties in a record that holds only those; lists get no place.
std::vector<size_t> ScalarOffsets(const PlyElement& element, size_t* record_size) {
  std::vector<size_t> offsets(element.properties.size(), 0);
  size_t offset = 0;
  for (size_t j = 0; j < element.properties.size(); ++j) {
    offsets[j] = offset;
    if (!element.properties[j].is_list) offset += PlyTypeSize(element.properties[j].type);
  }
  *record_size = offset;
  return offsets;
}

class VertexDecoder {
 public:
  VertexDecoder(const PlyElement& vertex, bool swap) : element_(vertex) {
    offsets_ = ScalarOffsets(vertex, &record_size_);
    has_lists_ = std::any_of(vertex.properties.begin(), vertex.properties.end(),
                             [](const PlyProperty& p) { return p.is_list; });
    used_.assign(vertex.properties.size(), false);
    AddGroup({"x", "y", "z"}, Dest::kXyz, swap);  // the header parser made sure they exist
    has_colors_ = AddGroup({"red", "green", "blue"}, Dest::kRgb, swap);
    has_normals_ = AddGroup({"nx", "ny", "nz"}, Dest::kNormal, swap);
    for (size_t j = 0; j < vertex.properties.size(); ++j) {
      const PlyProperty& p = vertex.properties[j];
      if (p.is_list || used_[j]) continue;
      if (!has_intensity_ && (p.name == "intensity" || p.name == "scalar_intensity")) {
        has_intensity_ = true;
        AddColumn(j, 1, Dest::kIntensity, 0, 1, swap);
      } else if (p.name != "alpha") {
        AddColumn(j, 1, Dest::kScalar, scalar_fields_.size(), 1, swap);
        scalar_fields_.push_back(PlyScalarField{p.name, p.type, {}});
      }
    }
  }

  const PlyElement& element() const { return element_; }
  const std::vector<size_t>& offsets() const { return offsets_; }
  size_t record_size() const { return record_size_; }
  bool has_lists() const { return has_lists_; }
  // The extra fields, without values.
  const std::vector<PlyScalarField>& scalar_fields() const { return scalar_fields_; }

  void Reserve(size_t n, PointCloud* cloud, std::vector<PlyScalarField>* scalars) const {
    cloud->Reserve(cloud->size() + n, has_colors_, has_normals_, has_intensity_);
    if (scalars != nullptr) {
      for (PlyScalarField& field : *scalars) field.values.reserve(field.values.size() + n);
    }
  }

  // Appends n records to the cloud, and to `scalars` (as scalar_fields()) unless it is null.
  void Decode(const uint8_t* records, size_t n, PointCloud* cloud,
              std::vector<PlyScalarField>* scalars) const {
    if (n == 0) return;
    const size_t first = cloud->size();
    cloud->xyz.resize(first + n);
    if (has_colors_) cloud->rgb.resize(first + n);
    if (has_normals_) cloud->normals.resize(first + n);
    if (has_intensity_) cloud->intensity.resize(first + n);
    if (scalars != nullptr) {
      for (PlyScalarField& field : *scalars) field.values.resize(first + n);
    }
    for (const Column& column : columns_) {
      void* out = nullptr;
      switch (column.dest) {
        case Dest::kXyz:
          out = cloud->xyz[first].data() + column.component;
          break;
        case Dest::kRgb:
          out = cloud->rgb[first].data() + column.component;
          break;
        case Dest::kNormal:
          out = cloud->normals[first].data() + column.component;
          break;
        case Dest::kIntensity:
          out = &cloud->intensity[first];
          break;
        case Dest::kScalar:
          if (scalars == nullptr) continue;
          out = &(*scalars)[column.component].values[first];
          break;
      }
      column.fn(records + column.offset, n, record_size_, out, column.out_stride);
    }
  }

 private:
  enum class Dest { kXyz, kRgb, kNormal, kIntensity, kScalar };
  struct Column {
    ColumnFn fn;
    size_t offset;  // in the record
    Dest dest;
    size_t component;  // x y z (or r g b) index, or scalar field index
    size_t out_stride;
  };

  void AddColumn(size_t property, int width, Dest dest, size_t component, size_t out_stride,
                 bool swap) {
    const bool to_color = dest == Dest::kRgb;
    const ColumnFn fn = VisitType(element_.properties[property].type, [&](auto zero) {
      using Src = decltype(zero);
      return to_color ? PickColumn<Src, uint8_t>(swap, width) : PickColumn<Src, float>(swap, width);
    });
    columns_.push_back(Column{fn, offsets_[property], dest, component, out_stride});
  }

  // Three properties that fill one 3-vector: one 3-wide column when they are adjacent and of one
  // type, else one column each. False (and nothing added) unless all three are scalar properties.
  bool AddGroup(const std::array<const char*, 3>& names, Dest dest, bool swap) {
    std::array<size_t, 3> index;
    for (int k = 0; k < 3; ++k) {
      const auto& props = element_.properties;
      const auto it = std::find_if(props.begin(), props.end(), [&](const PlyProperty& p) {
        return !p.is_list && p.name == names[k];
      });
      if (it == props.end()) return false;
      index[k] = static_cast<size_t>(it - props.begin());
    }
    const PlyType type = element_.properties[index[0]].type;
    const size_t size = PlyTypeSize(type);
    bool adjacent = true;
    for (int k = 1; k < 3; ++k) {
      adjacent = adjacent && element_.properties[index[k]].type == type &&
                 offsets_[index[k]] == offsets_[index[0]] + k * size;
    }
    if (adjacent) {
      AddColumn(index[0], 3, dest, 0, 3, swap);
    } else {
      for (size_t k = 0; k < 3; ++k) AddColumn(index[k], 1, dest, k, 3, swap);
    }
    for (size_t j : index) used_[j] = true;
    return true;
  }

  const PlyElement& element_;
  std::vector<size_t> offsets_;
  size_t record_size_ = 0;
  bool has_lists_ = false;
  bool has_colors_ = false;
  bool has_normals_ = false;
  bool has_intensity_ = false;
  std::vector<bool> used_;
  std::vector<Column> columns_;
  std::vector<PlyScalarField> scalar_fields_;
};

// ---------------------------------------------------------------------------------------------------------
// Data reading: the header, then each element in turn, ascii through TextReader, binary through
// BinaryReader.

class PlyDataReader {
 public:
  explicit PlyDataReader(const std::string& path) : path_(path) {
    const uint64_t file_size = CheckMagic(path);
    text_.emplace(path);
    header_ = ParseHeader(&*text_, file_size);
    if (header_.format != PlyFormat::kAscii) {
      text_.reset();
      binary_.emplace(path, header_.data_offset);
      const std::endian order =
          header_.format == PlyFormat::kBinaryBigEndian ? std::endian::big : std::endian::little;
      swap_ = order != std::endian::native;
    }
  }

  const PlyHeader& header() const { return header_; }
  bool swap() const { return swap_; }

  // The element's records, checked for structure and numbers, then dropped.
  void Skip(const PlyElement& element) {
    if (element.count == 0) return;
    if (text_) {
      for (uint64_t r = 0; r < element.count; ++r) {
        NextAsciiRecord(element, r);
        ParseAsciiRecord(element, nullptr, nullptr, -1);
      }
      return;
    }
    const bool has_lists = std::any_of(element.properties.begin(), element.properties.end(),
                                       [](const PlyProperty& p) { return p.is_list; });
    if (has_lists) {
      for (uint64_t r = 0; r < element.count; ++r) ReadBinaryRecord(element, nullptr, nullptr, -1);
      return;
    }
    size_t record_size = 0;
    ScalarOffsets(element, &record_size);
    CheckRoom(element, element.count, record_size);
    uint64_t left = element.count * record_size;
    scratch_.resize(std::min<uint64_t>(left, kBlockBytes));
    while (left > 0) {
      const size_t take = static_cast<size_t>(std::min<uint64_t>(left, scratch_.size()));
      binary_->Read(scratch_.data(), take, "skipped element data");
      left -= take;
    }
  }

  // Appends the next n vertices.
  void ReadVertices(const VertexDecoder& decoder, uint64_t n, PointCloud* cloud,
                    std::vector<PlyScalarField>* scalars) {
    const PlyElement& element = decoder.element();
    const size_t record_size = decoder.record_size();
    const size_t block_records = std::max<size_t>(1, kBlockBytes / record_size);
    block_.resize(static_cast<size_t>(std::min<uint64_t>(n, block_records)) * record_size);
    while (n > 0) {
      const size_t count = static_cast<size_t>(std::min<uint64_t>(n, block_records));
      const int64_t first_line = text_ ? text_->line_number() + 1 : 0;
      const uint64_t first_byte = binary_ ? binary_->offset() : 0;
      if (text_) {
        for (size_t i = 0; i < count; ++i) {
          NextAsciiRecord(element, vertices_read_ + i);
          ParseAsciiRecord(element, &decoder.offsets(), block_.data() + i * record_size, -1);
        }
      } else if (decoder.has_lists()) {
        record_starts_.resize(count);
        for (size_t i = 0; i < count; ++i) {
          record_starts_[i] = binary_->offset();
          ReadBinaryRecord(element, &decoder.offsets(), block_.data() + i * record_size, -1);
        }
      } else {
        CheckRoom(element, count, record_size, vertices_read_);
        binary_->Read(block_.data(), count * record_size, "vertex data");
      }
      // Ascii values were parsed into native byte order.
      const size_t first = cloud->size();
      decoder.Decode(block_.data(), count, cloud, scalars);
      for (size_t i = 0; i < count; ++i) {
        const Eigen::Vector3f& p = cloud->xyz[first + i];
        if (p.allFinite()) continue;
        const std::string what = "vertex " + std::to_string(vertices_read_ + i) +
                                 " has a non-finite coordinate (" + std::to_string(p.x()) + ", " +
                                 std::to_string(p.y()) + ", " + std::to_string(p.z()) + ")";
        if (text_) throw Error::AtLine(path_, first_line + static_cast<int64_t>(i), what);
        throw Error::AtByte(
            path_, decoder.has_lists() ? record_starts_[i] : first_byte + i * record_size, what);
      }
      n -= count;
      vertices_read_ += count;
    }
  }

  // Appends the faces, triangulated by fan; indices must be below num_vertices.
  void ReadFaces(const PlyElement& element, uint64_t num_vertices,
                 std::vector<Eigen::Vector3i>* triangles) {
    int keep = -1;
    for (size_t j = 0; j < element.properties.size(); ++j) {
      if (IsFaceIndexList(element, element.properties[j])) keep = static_cast<int>(j);
    }
    // Eigen::Vector3i holds int32 indices.
    const uint64_t limit =
        std::min<uint64_t>(num_vertices, uint64_t{std::numeric_limits<int32_t>::max()} + 1);
    triangles->reserve(triangles->size() + element.count);
    for (uint64_t f = 0; f < element.count; ++f) {
      const uint64_t at = binary_ ? binary_->offset() : 0;
      if (text_) {
        NextAsciiRecord(element, f);
        ParseAsciiRecord(element, nullptr, nullptr, keep);
      } else {
        ReadBinaryRecord(element, nullptr, nullptr, keep);
      }
      const auto fail = [&](const std::string& what) {
        const std::string message = "face " + std::to_string(f) + ": " + what;
        if (text_) text_->Fail(message);
        throw Error::AtByte(path_, at, message);
      };
      if (items_.size() < 3) {
        fail("has " + std::to_string(items_.size()) + " vertex indices, a face needs at least 3");
      }
      for (const int64_t index : items_) {
        if (index < 0 || static_cast<uint64_t>(index) >= limit) {
          fail("vertex index " + std::to_string(index) + " is out of range (the file has " +
               std::to_string(num_vertices) + " vertices)");
        }
      }
      for (size_t k = 1; k + 1 < items_.size(); ++k) {
        triangles->emplace_back(static_cast<int>(items_[0]), static_cast<int>(items_[k]),
                                static_cast<int>(items_[k + 1]));
      }
    }
  }

  // Nothing may follow the last element but blank lines (ascii).
  void ExpectEnd() {
    if (binary_) {
      if (binary_->remaining() > 0) {
        binary_->Fail(std::to_string(binary_->remaining()) +
                      " bytes after the last element; the header declares fewer records");
      }
      return;
    }
    std::string_view line;
    while (text_->NextLine(&line)) {
      if (line.find_first_not_of(" \t") != std::string_view::npos) {
        text_->Fail("data after the last element; the header declares fewer records");
      }
    }
  }

 private:
  // Throws unless `count` records of `record_size` bytes are left, naming the first incomplete one.
  void CheckRoom(const PlyElement& element, uint64_t count, size_t record_size,
                 uint64_t first = 0) {
    if (count <= binary_->remaining() / record_size) return;
    const uint64_t whole = binary_->remaining() / record_size;
    throw Error::AtByte(path_, binary_->offset() + whole * record_size,
                        "file ends inside " + element.name + " " + std::to_string(first + whole) +
                            " of " + std::to_string(element.count));
  }

  void NextAsciiRecord(const PlyElement& element, uint64_t index) {
    std::string_view line;
    if (!text_->NextLine(&line)) {
      throw Error::AtLine(path_, text_->line_number(),
                          "file ends before " + element.name + " " + std::to_string(index) +
                              " of " + std::to_string(element.count));
    }
    SplitTokens(line, &tokens_);
  }

  // Parses the tokens of one ascii record: scalars into `record` at `offsets` (native byte order)
  // unless record is null, the items of list property `keep` into items_.
  void ParseAsciiRecord(const PlyElement& element, const std::vector<size_t>* offsets,
                        uint8_t* record, int keep) {
    const auto fail_value = [&](std::string_view token, const PlyProperty& property) {
      text_->Fail(Quoted(token) + " is not a valid " + PlyTypeName(property.type) + " for " +
                  element.name + " property " + property.name);
    };
    uint8_t scratch[8];
    size_t t = 0;
    for (size_t j = 0; j < element.properties.size(); ++j) {
      const PlyProperty& property = element.properties[j];
      if (t == tokens_.size()) {
        text_->Fail("line ends before " + element.name + " property " + property.name + " (" +
                    std::to_string(tokens_.size()) + " values)");
      }
      if (!property.is_list) {
        if (!ParseAsciiValue(tokens_[t], property.type,
                             record ? record + (*offsets)[j] : scratch)) {
          fail_value(tokens_[t], property);
        }
        ++t;
        continue;
      }
      if (!ParseAsciiValue(tokens_[t], property.count_type, scratch)) {
        text_->Fail(Quoted(tokens_[t]) + " is not a valid " + PlyTypeName(property.count_type) +
                    " count for list " + property.name);
      }
      const int64_t count = LoadInteger(scratch, property.count_type, false);
      ++t;
      if (count < 0 || static_cast<uint64_t>(count) > tokens_.size() - t) {
        text_->Fail("list " + property.name + " declares " + std::to_string(count) +
                    " items, but the line has " + std::to_string(tokens_.size() - t) +
                    " more values");
      }
      if (static_cast<int>(j) == keep) items_.clear();
      for (int64_t i = 0; i < count; ++i, ++t) {
        if (!ParseAsciiValue(tokens_[t], property.type, scratch)) fail_value(tokens_[t], property);
        if (static_cast<int>(j) == keep)
          items_.push_back(LoadInteger(scratch, property.type, false));
      }
    }
    if (t != tokens_.size()) {
      text_->Fail(std::to_string(tokens_.size()) + " values, more than the " + element.name +
                  " properties declare (" + std::to_string(t) + ")");
    }
  }

  // Reads one binary record: scalars into `record` at `offsets` (file byte order) unless record is
  // null, the items of list property `keep` into items_.
  void ReadBinaryRecord(const PlyElement& element, const std::vector<size_t>* offsets,
                        uint8_t* record, int keep) {
    const std::string what = element.name + " data";
    uint8_t scratch[8];
    for (size_t j = 0; j < element.properties.size(); ++j) {
      const PlyProperty& property = element.properties[j];
      if (!property.is_list) {
        binary_->Read(record ? record + (*offsets)[j] : scratch, PlyTypeSize(property.type),
                      what.c_str());
        continue;
      }
      const uint64_t at = binary_->offset();
      binary_->Read(scratch, PlyTypeSize(property.count_type), "a list count");
      const int64_t count = LoadInteger(scratch, property.count_type, swap_);
      if (count < 0) {
        throw Error::AtByte(
            path_, at, "list " + property.name + " has a negative count " + std::to_string(count));
      }
      const size_t item_size = PlyTypeSize(property.type);
      binary_->Expect(static_cast<uint64_t>(count), item_size,
                      ("items of list " + property.name).c_str());
      list_bytes_.resize(static_cast<size_t>(count) * item_size);
      binary_->Read(list_bytes_.data(), list_bytes_.size(), what.c_str());
      if (static_cast<int>(j) == keep) {
        items_.resize(static_cast<size_t>(count));
        for (size_t i = 0; i < items_.size(); ++i) {
          items_[i] = LoadInteger(list_bytes_.data() + i * item_size, property.type, swap_);
        }
      }
    }
  }

  std::string path_;
  PlyHeader header_;
  std::optional<TextReader> text_;
  std::optional<BinaryReader> binary_;
  bool swap_ = false;
  uint64_t vertices_read_ = 0;
  std::vector<uint8_t> block_;
  std::vector<uint8_t> scratch_;
  std::vector<uint8_t> list_bytes_;
  std::vector<uint64_t> record_starts_;
  std::vector<std::string_view> tokens_;
  std::vector<int64_t> items_;
};

const PlyElement& FindVertexElement(const std::string& path, const PlyHeader& header) {
  const PlyElement* vertex = header.Find("vertex");
  if (vertex == nullptr)
    throw Error::AtLine(path, header.num_header_lines, "the header has no vertex element");
  return *vertex;
}

PlyData Read(const std::string& path, bool faces_and_scalars) {
  PlyDataReader reader(path);
  const PlyHeader& header = reader.header();
  const PlyElement& vertex = FindVertexElement(path, header);
  const VertexDecoder decoder(vertex, reader.swap());
  PlyData data;
  std::vector<PlyScalarField>* scalars = nullptr;
  if (faces_and_scalars) {
    data.scalars = decoder.scalar_fields();
    scalars = &data.scalars;
  }
  decoder.Reserve(vertex.count, &data.points, scalars);
  for (const PlyElement& element : header.elements) {
    if (&element == &vertex) {
      reader.ReadVertices(decoder, vertex.count, &data.points, scalars);
    } else if (faces_and_scalars && element.name == "face") {
      reader.ReadFaces(element, vertex.count, &data.triangles);
    } else {
      reader.Skip(element);
    }
  }
  reader.ExpectEnd();
  return data;
}

// ---------------------------------------------------------------------------------------------------------
// Writing.

// Buffers records and hands them to the AtomicFile in large writes.
class PlyWriter {
 public:
  PlyWriter(const std::string& path, PlyFormat format)
      : file_(path), ascii_(format == PlyFormat::kAscii) {
    const std::endian order =
        format == PlyFormat::kBinaryBigEndian ? std::endian::big : std::endian::little;
    swap_ = !ascii_ && order != std::endian::native;
    buffer_.resize(1 << 20);
  }

  void WriteHeader(const std::string& header) { file_.Write(header); }

  template <typename T>
  void Put(T value) {
    if (pos_ + 32 > buffer_.size()) Flush();
    char* out = buffer_.data() + pos_;
    if (ascii_) {
      if (!line_start_) *out++ = ' ';
      // Floats: the shortest text that reads back to the same value.
      out = std::to_chars(out, buffer_.data() + buffer_.size(), value).ptr;
    } else {
      if constexpr (sizeof(T) > 1) {
        if (swap_) value = BinaryReader::ByteSwap(value);
      }
      std::memcpy(out, &value, sizeof(T));
      out += sizeof(T);
    }
    pos_ = static_cast<size_t>(out - buffer_.data());
    line_start_ = false;
  }

  void EndRecord() {
    if (ascii_) {
      if (pos_ + 1 > buffer_.size()) Flush();
      buffer_[pos_++] = '\n';
    }
    line_start_ = true;
  }

  void Commit() {
    Flush();
    file_.Commit();
  }

 private:
  void Flush() {
    file_.Write(buffer_.data(), pos_);
    pos_ = 0;
  }

  AtomicFile file_;
  bool ascii_;
  bool swap_ = false;
  std::vector<char> buffer_;
  size_t pos_ = 0;
  bool line_start_ = true;
};

std::string HeaderStart(const std::string& path, const PlyWriteOptions& options) {
  std::string header = std::string("ply\nformat ") + FormatName(options.format) + " 1.0\n";
  for (const std::string& comment : options.comments) {
    if (comment.find_first_of("\r\n") != std::string::npos) {
      throw Error(path, "", "a PLY comment must be one line: " + Quoted(comment));
    }
    header += "comment " + comment + "\n";
  }
  return header;
}

std::string VertexProperties(bool colors, bool normals) {
  std::string text = "property float x\nproperty float y\nproperty float z\n";
  if (colors) text += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  if (normals) text += "property float nx\nproperty float ny\nproperty float nz\n";
  return text;
}

void CheckFiniteVertices(const std::string& path, const std::vector<Eigen::Vector3f>& xyz) {
  for (size_t i = 0; i < xyz.size(); ++i) {
    if (!xyz[i].allFinite()) {
      throw Error(path, "", "vertex " + std::to_string(i) + " has a non-finite coordinate");
    }
  }
}

// Extra fields must come back as extra fields: a valid, unused name, one value per point.
void CheckScalarFields(const std::string& path, const std::vector<PlyScalarField>& scalars,
                       size_t num_points) {
  static const char* const kReserved[] = {"x",     "y",    "z",         "red",
                                          "green", "blue", "alpha",     "nx",
                                          "ny",    "nz",   "intensity", "scalar_intensity"};
  for (size_t i = 0; i < scalars.size(); ++i) {
    const std::string& name = scalars[i].name;
    const bool reserved =
        std::find(std::begin(kReserved), std::end(kReserved), name) != std::end(kReserved);
    const bool repeated =
        std::any_of(scalars.begin(), scalars.begin() + static_cast<std::ptrdiff_t>(i),
                    [&](const PlyScalarField& f) { return f.name == name; });
    if (name.empty() || name.find_first_of(" \t\r\n") != std::string::npos || reserved ||
        repeated) {
      throw Error(path, "",
                  "cannot write scalar field " + Quoted(name) +
                      ": the name is empty, has blanks, is taken or repeats");
    }
    if (scalars[i].values.size() != num_points) {
      throw Error(path, "",
                  "scalar field " + Quoted(name) + " has " +
                      std::to_string(scalars[i].values.size()) + " values for " +
                      std::to_string(num_points) + " points");
    }
  }
}

void PutScalar(const std::string& path, const PlyScalarField& field, size_t i, PlyWriter* writer) {
  const float value = field.values[i];
  VisitType(field.type, [&](auto zero) {
    using T = decltype(zero);
    if constexpr (std::is_floating_point_v<T>) {
      writer->Put(static_cast<T>(value));
    } else {
      // The float must be an integer the type holds; NaN fails the first test.
      const double wide = value;
      if (!(std::nearbyint(wide) == wide) ||
          wide < static_cast<double>(std::numeric_limits<T>::min()) ||
          wide > static_cast<double>(std::numeric_limits<T>::max())) {
        throw Error(path, "",
                    "value " + std::to_string(value) + " of scalar field " + Quoted(field.name) +
                        " (point " + std::to_string(i) + ") is not a " + PlyTypeName(field.type));
      }
      writer->Put(static_cast<T>(static_cast<int64_t>(wide)));
    }
  });
}

void PutVertex(PlyWriter* writer, const Eigen::Vector3f& p) {
  writer->Put(p.x());
  writer->Put(p.y());
  writer->Put(p.z());
}

void PutColor(PlyWriter* writer, const Rgb8& c) {
  for (const uint8_t channel : c) writer->Put(channel);
}

}  // namespace

const char* PlyTypeName(PlyType type) {
  for (const TypeName& entry : kTypeNames) {
    if (entry.type == type) return entry.name.data();
  }
  throw std::logic_error("invalid PlyType");
}

size_t PlyTypeSize(PlyType type) {
  return VisitType(type, [](auto zero) { return sizeof(zero); });
}

const PlyElement* PlyHeader::Find(std::string_view name) const {
  for (const PlyElement& element : elements) {
    if (element.name == name) return &element;
  }
  return nullptr;
}

PlyHeader ReadPlyHeader(const std::string& path) {
  const uint64_t file_size = CheckMagic(path);
  TextReader reader(path);
  return ParseHeader(&reader, file_size);
}

PlyData ReadPly(const std::string& path) { return Read(path, true); }

PointCloud ReadPlyPoints(const std::string& path) { return std::move(Read(path, false).points); }

Mesh ReadPlyMesh(const std::string& path) {
  PlyData data = Read(path, true);
  Mesh mesh;
  mesh.vertices = std::move(data.points.xyz);
  mesh.colors = std::move(data.points.rgb);
  mesh.normals = std::move(data.points.normals);
  mesh.triangles = std::move(data.triangles);
  return mesh;
}

class PlyVertexStream::Impl {
 public:
  explicit Impl(const std::string& path)
      : reader_(path),
        vertex_(FindVertexElement(path, reader_.header())),
        decoder_(vertex_, reader_.swap()),
        remaining_(vertex_.count) {
    for (const PlyElement& element : reader_.header().elements) {
      if (&element == &vertex_) break;
      reader_.Skip(element);
    }
  }

  const PlyHeader& header() const { return reader_.header(); }
  uint64_t remaining() const { return remaining_; }

  size_t Next(size_t max_points, PointCloud* chunk, std::vector<PlyScalarField>* scalars) {
    if (max_points == 0)
      throw std::invalid_argument("PlyVertexStream::Next: max_points must be > 0");
    const size_t n = static_cast<size_t>(std::min<uint64_t>(max_points, remaining_));
    // Cleared, not replaced, so that a caller reusing one chunk reuses its memory.
    chunk->xyz.clear();
    chunk->rgb.clear();
    chunk->normals.clear();
    chunk->intensity.clear();
    if (scalars != nullptr) *scalars = decoder_.scalar_fields();
    decoder_.Reserve(n, chunk, scalars);
    reader_.ReadVertices(decoder_, n, chunk, scalars);
    remaining_ -= n;
    return n;
  }

 private:
  PlyDataReader reader_;
  const PlyElement& vertex_;
  VertexDecoder decoder_;
  uint64_t remaining_;
};

PlyVertexStream::PlyVertexStream(const std::string& path) : impl_(std::make_unique<Impl>(path)) {}
PlyVertexStream::~PlyVertexStream() = default;
PlyVertexStream::PlyVertexStream(PlyVertexStream&&) noexcept = default;
PlyVertexStream& PlyVertexStream::operator=(PlyVertexStream&&) noexcept = default;

const PlyHeader& PlyVertexStream::header() const { return impl_->header(); }
uint64_t PlyVertexStream::remaining() const { return impl_->remaining(); }
size_t PlyVertexStream::Next(size_t max_points, PointCloud* chunk,
                             std::vector<PlyScalarField>* scalars) {
  return impl_->Next(max_points, chunk, scalars);
}

void WritePly(const std::string& path, const PointCloud& cloud,
              const std::vector<PlyScalarField>& scalars, const PlyWriteOptions& options) {
  if (!cloud.IsConsistent())
    throw Error(path, "", "point cloud attributes differ in size from its points");
  CheckFiniteVertices(path, cloud.xyz);
  CheckScalarFields(path, scalars, cloud.size());
  std::string header = HeaderStart(path, options);
  header += "element vertex " + std::to_string(cloud.size()) + "\n";
  header += VertexProperties(cloud.HasColors(), cloud.HasNormals());
  if (cloud.HasIntensity()) header += "property float intensity\n";
  for (const PlyScalarField& field : scalars) {
    header += std::string("property ") + PlyTypeName(field.type) + " " + field.name + "\n";
  }
  header += "end_header\n";

  PlyWriter writer(path, options.format);
  writer.WriteHeader(header);
  for (size_t i = 0; i < cloud.size(); ++i) {
    PutVertex(&writer, cloud.xyz[i]);
    if (cloud.HasColors()) PutColor(&writer, cloud.rgb[i]);
    if (cloud.HasNormals()) PutVertex(&writer, cloud.normals[i]);
    if (cloud.HasIntensity()) writer.Put(cloud.intensity[i]);
    for (const PlyScalarField& field : scalars) PutScalar(path, field, i, &writer);
    writer.EndRecord();
  }
  writer.Commit();
}

void WritePly(const std::string& path, const Mesh& mesh, const PlyWriteOptions& options) {
  if (!mesh.IsConsistent())
    throw Error(path, "", "mesh attributes or face indices are inconsistent");
  CheckFiniteVertices(path, mesh.vertices);
  const bool colors = !mesh.colors.empty();
  const bool normals = !mesh.normals.empty();
  std::string header = HeaderStart(path, options);
  header += "element vertex " + std::to_string(mesh.NumVertices()) + "\n";
  header += VertexProperties(colors, normals);
  header += "element face " + std::to_string(mesh.NumFaces()) + "\n";
  header += "property list uchar int vertex_indices\nend_header\n";

  PlyWriter writer(path, options.format);
  writer.WriteHeader(header);
  for (size_t i = 0; i < mesh.NumVertices(); ++i) {
    PutVertex(&writer, mesh.vertices[i]);
    if (colors) PutColor(&writer, mesh.colors[i]);
    if (normals) PutVertex(&writer, mesh.normals[i]);
    writer.EndRecord();
  }
  for (const Eigen::Vector3i& triangle : mesh.triangles) {
    writer.Put(uint8_t{3});
    for (int k = 0; k < 3; ++k) writer.Put(static_cast<int32_t>(triangle[k]));
    writer.EndRecord();
  }
  writer.Commit();
}

}  // namespace scanmerge::geom
