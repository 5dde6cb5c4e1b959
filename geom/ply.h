// PLY (Stanford polygon file) reading and writing: ascii, binary little and big endian.
//
// Reading maps the vertex element onto PointCloud (x y z, red green blue, nx ny nz, intensity or
// scalar_intensity), returns every other scalar vertex property as a named extra field, and
// triangulates the face element's vertex_indices (or vertex_index) polygons by fan. Other elements
// and list properties are checked for structure and skipped. Every inconsistency throws
// scanmerge::Error naming the file and the line (header, ascii data) or the byte offset (binary
// data).
//
// Binary vertex data is read in large blocks and decoded column by column with one templated loop
// per property group, so the common layouts run at memory speed; PlyVertexStream yields the
// vertices in chunks for scans too big to hold whole.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "geom/mesh.h"
#include "geom/point_cloud.h"

namespace scanmerge::geom {

enum class PlyFormat { kAscii, kBinaryLittleEndian, kBinaryBigEndian };

enum class PlyType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

// The classic name ("uchar", "float", ...) and the size in bytes.
const char* PlyTypeName(PlyType type);
size_t PlyTypeSize(PlyType type);

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::kFloat32;  // of the value, or of the items for a list
  bool is_list = false;
  PlyType count_type = PlyType::kUint8;  // lists only
};

struct PlyElement {
  std::string name;
  uint64_t count = 0;
  std::vector<PlyProperty> properties;
};

struct PlyHeader {
  PlyFormat format = PlyFormat::kAscii;
  std::vector<PlyElement> elements;  // in file order
  std::vector<std::string> comments;
  std::vector<std::string> obj_info;
  uint64_t data_offset = 0;      // first byte after the end_header line
  int64_t num_header_lines = 0;  // including "ply" and "end_header"

  // nullptr when there is no element of that name.
  const PlyElement* Find(std::string_view name) const;
};

// Parses and checks the header alone: keywords, types, the vertex element's x y z, the face
// element's index list, and that the declared counts fit in the bytes after the header.
PlyHeader ReadPlyHeader(const std::string& path);

// One extra per-vertex value, such as a label or a confidence. `type` is how it is (or was) stored
// in the file; the values are floats whatever the type.
struct PlyScalarField {
  std::string name;
  PlyType type = PlyType::kFloat32;
  std::vector<float> values;
};

struct PlyData {
  PointCloud points;
  std::vector<Eigen::Vector3i> triangles;
  std::vector<PlyScalarField>
      scalars;  // vertex properties that PointCloud has no place for, in file order
};

// The whole file. A file without a vertex element is an Error.
PlyData ReadPly(const std::string& path);
// The vertex element only; faces are checked for structure, extra scalars not decoded.
PointCloud ReadPlyPoints(const std::string& path);
// Vertices (with colours and normals when present) and triangles.
Mesh ReadPlyMesh(const std::string& path);

// Reads the vertex element of a file in chunks, so that a scan of any size can be processed in
// bounded memory. Elements before the vertex element are skipped; those after it are not read.
class PlyVertexStream {
 public:
  explicit PlyVertexStream(const std::string& path);
  ~PlyVertexStream();
  PlyVertexStream(PlyVertexStream&&) noexcept;
  PlyVertexStream& operator=(PlyVertexStream&&) noexcept;

  const PlyHeader& header() const;
  // Vertices not yet returned.
  uint64_t remaining() const;
  // Replaces *chunk with the next min(max_points, remaining()) vertices (max_points > 0) and
  // returns how many; 0 at the end. With `scalars`, also replaces it with the chunk's extra scalar
  // fields.
  size_t Next(size_t max_points, PointCloud* chunk, std::vector<PlyScalarField>* scalars = nullptr);

 private:
  class Impl;
  std::unique_ptr<Impl> impl_;
};

struct PlyWriteOptions {
  PlyFormat format = PlyFormat::kBinaryLittleEndian;
  std::vector<std::string> comments;  // one header line each, without line breaks
};

// Writes x y z as float, then red green blue (uchar), nx ny nz (float) and intensity (float) where
// the cloud has them, then each extra scalar field as its `type`; integer types must hold their
// values exactly. Ascii floats are written with the fewest digits that read back to the same float.
// Atomic.
void WritePly(const std::string& path, const PointCloud& cloud,
              const std::vector<PlyScalarField>& scalars = {}, const PlyWriteOptions& options = {});
// Writes the vertices (float), their colours and normals where present, and the triangles as
// "list uchar int vertex_indices". UVs and material ids have no standard PLY property and are not
// written.
void WritePly(const std::string& path, const Mesh& mesh, const PlyWriteOptions& options = {});

}  // namespace scanmerge::geom
