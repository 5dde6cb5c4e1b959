// Parsing JSON text with every failure a scanmerge::Error that names the file and the byte.
#pragma once

#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

namespace scanmerge::geom {

// Parses `text` (the contents of `file`). Malformed text is an error at the byte where the parser
// gave up, as is a number beyond the range of a double (1e999), which nlohmann reports without a
// position.
nlohmann::json ParseJson(const std::string& text, const std::string& file);
// Parses a whole file: an error naming it when it cannot be opened, else as ParseJson.
nlohmann::json ReadJsonFile(const std::filesystem::path& path);

}  // namespace scanmerge::geom
