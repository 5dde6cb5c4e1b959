// The JSON every stage reads and writes: files loaded with errors that name them, written
// atomically, and the transforms and cameras of the workspace spelled one way (docs/workspace.md).
#pragma once

#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "geom/camera.h"
#include "geom/json.h"
#include "geom/rigid3.h"

namespace scanmerge::pipeline {

// Parses a whole file. Throws scanmerge::Error naming the file when it cannot be opened or parsed
// (with the byte offset of the first bad character).
using geom::ReadJsonFile;
// Writes `value` indented by 2, through AtomicFile. Throws scanmerge::Error for a NaN or infinite
// number anywhere in it: no output file holds one.
void WriteJsonFile(const std::filesystem::path& path, const nlohmann::json& value);

// {"rotation_wxyz": [w, x, y, z], "translation": [x, y, z]}.
nlohmann::json RigidToJson(const geom::Rigid3& rigid);
// {"scale": s, "rotation_wxyz": [...], "translation": [...]}.
nlohmann::json Sim3ToJson(const geom::Sim3& sim);
// {"model": "PINHOLE", "width": w, "height": h, "params": [...]}.
nlohmann::json CameraToJson(const geom::Camera& camera);

// The readers check types, sizes, finiteness, a unit-length quaternion (within 1e-6, then
// normalised), a scale > 0 and a valid camera, and throw scanmerge::Error(file, where, what) with
// `where` the JSON path given by the caller (for example "views[3].cam_from_scan").
geom::Rigid3 RigidFromJson(const nlohmann::json& value, const std::string& file,
                           const std::string& where);
geom::Sim3 Sim3FromJson(const nlohmann::json& value, const std::string& file,
                        const std::string& where);
geom::Camera CameraFromJson(const nlohmann::json& value, const std::string& file,
                            const std::string& where);

// value[key] when it is there, else an Error naming file and where.key.
const nlohmann::json& JsonMember(const nlohmann::json& value, const char* key,
                                 const std::string& file, const std::string& where);

}  // namespace scanmerge::pipeline
