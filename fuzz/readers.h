// The reader entry points that the fuzz targets drive, shared with
// tests/geom/fuzz_regression_test.cpp so that a saved crash input runs through exactly the code
// that found it. Header-only: the test links scanmerge::geom alone and is built without the fuzz
// folder.
//
// The contract checked for every input: each entry point either returns a result that keeps the
// promises of its header (consistent sizes, indices in range, finite coordinates), or throws
// scanmerge::Error naming the file it was reading. Anything else (another exception, a broken
// promise) throws ContractViolation or propagates; a fuzz target lets both escape, so libFuzzer
// records the input as a crash with the stack where it was thrown.
//
// COLMAP models are three files. A fuzz input holds them one after the other, cameras, images,
// points3D, split at the first two occurrences of the 4-byte line kColmapSeparator ("@@@\n"); the
// separator belongs to no file, and a part that is missing (fewer than two separators) is an empty
// file. Text and binary inputs use the same scheme.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "geom/colmap_io.h"
#include "geom/error.h"
#include "geom/obj.h"
#include "geom/ply.h"
#include "geom/ptx.h"

namespace scanmerge::fuzz {

enum class Format { kPly, kPtx, kObj, kColmapText, kColmapBinary };

// The folder name of a format under fuzz/corpus/ and assets/bad/fuzz/.
inline const char* FormatName(Format format) {
  switch (format) {
    case Format::kPly:
      return "ply";
    case Format::kPtx:
      return "ptx";
    case Format::kObj:
      return "obj";
    case Format::kColmapText:
      return "colmap_text";
    case Format::kColmapBinary:
      return "colmap_binary";
  }
  throw std::logic_error("invalid fuzz::Format");
}

inline constexpr std::array<Format, 5> kFormats = {Format::kPly, Format::kPtx, Format::kObj,
                                                   Format::kColmapText, Format::kColmapBinary};

// A reader broke its contract on an input: the message says how.
class ContractViolation : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

inline constexpr std::string_view kColmapSeparator = "@@@\n";

// cameras, images, points3D.
inline std::array<std::string_view, 3> SplitColmap(std::string_view input) {
  std::array<std::string_view, 3> parts;
  for (size_t k = 0; k < 2; ++k) {
    const size_t at = input.find(kColmapSeparator);
    if (at == std::string_view::npos) {
      parts[k] = input;
      input = {};
      continue;
    }
    parts[k] = input.substr(0, at);
    input.remove_prefix(at + kColmapSeparator.size());
  }
  parts[2] = input;
  return parts;
}

inline void WriteBytes(const std::filesystem::path& path, std::string_view bytes) {
  std::FILE* file = std::fopen(path.c_str(), "wb");
  if (file == nullptr) throw std::runtime_error("cannot write fuzz input " + path.string());
  const size_t written = bytes.empty() ? 0 : std::fwrite(bytes.data(), 1, bytes.size(), file);
  if (std::fclose(file) != 0 || written != bytes.size()) {
    throw std::runtime_error("cannot write fuzz input " + path.string());
  }
}

// The three file paths of a COLMAP model in `dir`, as the readers build them.
inline std::array<std::string, 3> ColmapPaths(const std::filesystem::path& dir, bool binary) {
  const char* extension = binary ? ".bin" : ".txt";
  std::array<std::string, 3> paths;
  const std::array<const char*, 3> stems = {"cameras", "images", "points3D"};
  for (size_t k = 0; k < 3; ++k) paths[k] = (dir / (std::string(stems[k]) + extension)).string();
  return paths;
}

// Writes `input` into `dir` the way the format's reader takes it; returns what to pass the reader
// (a file, or the model folder for COLMAP).
inline std::string WriteInput(Format format, std::string_view input,
                              const std::filesystem::path& dir) {
  switch (format) {
    case Format::kPly:
    case Format::kPtx:
    case Format::kObj: {
      const std::filesystem::path path = dir / (std::string("input.") + FormatName(format));
      WriteBytes(path, input);
      return path.string();
    }
    case Format::kColmapText:
    case Format::kColmapBinary: {
      const auto paths = ColmapPaths(dir, format == Format::kColmapBinary);
      const auto parts = SplitColmap(input);
      for (size_t k = 0; k < 3; ++k) WriteBytes(paths[k], parts[k]);
      return dir.string();
    }
  }
  throw std::logic_error("invalid fuzz::Format");
}

// Calls read(); true when it returned, false when it threw scanmerge::Error naming one of `files`.
// An Error naming another file (or none) is a ContractViolation; other exceptions propagate.
template <typename Read>
bool ReturnsOrNames(const char* entry, const std::vector<std::string>& files, Read&& read) {
  try {
    read();
    return true;
  } catch (const Error& e) {
    const std::string what = e.what();
    const bool named = std::any_of(files.begin(), files.end(), [&](const std::string& file) {
      return e.file() == file && what.find(file) != std::string::npos;
    });
    if (!named) {
      throw ContractViolation(std::string(entry) + " threw scanmerge::Error naming '" + e.file() +
                              "', not the input: " + what);
    }
    return false;
  }
}

inline void Require(bool condition, const char* entry, const std::string& what) {
  if (!condition) throw ContractViolation(std::string(entry) + " returned " + what);
}

template <typename Vector>
bool AllFinite(const std::vector<Vector>& values) {
  return std::all_of(values.begin(), values.end(), [](const Vector& v) { return v.allFinite(); });
}

inline void CheckPointCloud(const char* entry, const geom::PointCloud& cloud) {
  Require(cloud.IsConsistent(), entry, "a point cloud whose attributes differ in size");
  Require(AllFinite(cloud.xyz), entry, "a non-finite point");
}

inline bool ReadPlyAll(const std::string& path) {
  const std::vector<std::string> files = {path};
  // Every entry point starts with this same header parse, so a header it rejects they all reject
  // alike; skipping them then saves three openings of the file per input.
  if (!ReturnsOrNames("ReadPlyHeader", files, [&] { geom::ReadPlyHeader(path); })) return false;

  geom::PlyData whole;
  const bool whole_ok = ReturnsOrNames("ReadPly", files, [&] { whole = geom::ReadPly(path); });
  if (whole_ok) {
    CheckPointCloud("ReadPly", whole.points);
    for (const geom::PlyScalarField& field : whole.scalars) {
      Require(field.values.size() == whole.points.size(), "ReadPly",
              "scalar field '" + field.name + "' with a value count unlike the point count");
    }
    for (const Eigen::Vector3i& t : whole.triangles) {
      Require((t.array() >= 0).all() && (t.array() < static_cast<int>(whole.points.size())).all(),
              "ReadPly", "a triangle index out of range");
    }
  }

  geom::PointCloud points;
  const bool points_ok =
      ReturnsOrNames("ReadPlyPoints", files, [&] { points = geom::ReadPlyPoints(path); });
  if (points_ok) CheckPointCloud("ReadPlyPoints", points);
  if (whole_ok) {
    Require(points_ok && points.xyz == whole.points.xyz, "ReadPlyPoints",
            "other points than ReadPly (or threw where ReadPly did not)");
  }

  // Odd, small chunks, so that chunk and block boundaries fall inside records.
  constexpr size_t kChunk = 5;
  std::vector<Eigen::Vector3f> streamed;
  const bool stream_ok = ReturnsOrNames("PlyVertexStream", files, [&] {
    geom::PlyVertexStream stream(path);
    const uint64_t declared = stream.remaining();
    geom::PointCloud chunk;
    std::vector<geom::PlyScalarField> scalars;
    while (const size_t n = stream.Next(kChunk, &chunk, &scalars)) {
      Require(n == chunk.size() && n <= kChunk, "PlyVertexStream::Next", "a chunk of wrong size");
      CheckPointCloud("PlyVertexStream::Next", chunk);
      for (const geom::PlyScalarField& field : scalars) {
        Require(field.values.size() == n, "PlyVertexStream::Next",
                "scalar field '" + field.name + "' with a value count unlike the chunk's");
      }
      streamed.insert(streamed.end(), chunk.xyz.begin(), chunk.xyz.end());
    }
    Require(stream.remaining() == 0 && streamed.size() == declared, "PlyVertexStream",
            "fewer vertices than its header declares");
  });
  if (whole_ok) {
    Require(stream_ok && streamed == whole.points.xyz, "PlyVertexStream",
            "other vertices than ReadPly (or threw where ReadPly did not)");
  }
  return whole_ok && points_ok && stream_ok;
}

inline bool ReadPtxAll(const std::string& path) {
  std::vector<geom::Scan> scans;
  if (!ReturnsOrNames("ReadPtx", {path}, [&] { scans = geom::ReadPtx(path); })) return false;
  Require(!scans.empty(), "ReadPtx", "no scans");
  for (const geom::Scan& scan : scans) {
    Require(scan.IsConsistent(), "ReadPtx", "an inconsistent scan " + scan.name);
    CheckPointCloud("ReadPtx", scan.points);
    Require(std::all_of(scan.points.intensity.begin(), scan.points.intensity.end(),
                        [](float i) { return std::isfinite(i); }),
            "ReadPtx", "a non-finite intensity in scan " + scan.name);
    Require(scan.world_from_scan.has_value() && scan.world_from_scan->ToMatrix4().allFinite() &&
                scan.origin_in_scan.allFinite(),
            "ReadPtx", "a missing or non-finite pose or origin in scan " + scan.name);
  }
  return true;
}

inline bool ReadObjAll(const std::string& path) {
  geom::Mesh mesh;
  if (!ReturnsOrNames("ReadObj", {path}, [&] { mesh = geom::ReadObj(path); })) return false;
  Require(mesh.IsConsistent(), "ReadObj", "an inconsistent mesh");
  Require(!mesh.vertices.empty() && AllFinite(mesh.vertices) && AllFinite(mesh.normals) &&
              AllFinite(mesh.uvs),
          "ReadObj", "no vertices, or a non-finite vertex, normal or UV");
  return true;
}

inline bool ReadColmapAll(const std::string& dir, bool binary) {
  const auto paths = ColmapPaths(dir, binary);
  const char* entry = binary ? "ReadColmapBinary" : "ReadColmapText";
  geom::Reconstruction model;
  const bool ok = ReturnsOrNames(entry, {paths.begin(), paths.end()}, [&] {
    model = binary ? geom::ReadColmapBinary(dir) : geom::ReadColmapText(dir);
  });
  if (!ok) return false;
  std::string why;
  Require(model.IsConsistent(&why), entry, "an inconsistent model: " + why);
  return true;
}

// Runs every entry point of the format on what WriteInput returned; true when each one parsed,
// false when some threw scanmerge::Error naming the input.
inline bool ReadAll(Format format, const std::string& path) {
  switch (format) {
    case Format::kPly:
      return ReadPlyAll(path);
    case Format::kPtx:
      return ReadPtxAll(path);
    case Format::kObj:
      return ReadObjAll(path);
    case Format::kColmapText:
      return ReadColmapAll(path, false);
    case Format::kColmapBinary:
      return ReadColmapAll(path, true);
  }
  throw std::logic_error("invalid fuzz::Format");
}

}  // namespace scanmerge::fuzz
