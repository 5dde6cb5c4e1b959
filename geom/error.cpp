#include "geom/error.h"

namespace scanmerge {
namespace {

std::string Compose(const std::string& file, const std::string& where, const std::string& what) {
  std::string message;
  for (const std::string* part : {&file, &where}) {
    if (part->empty()) continue;
    message.append(*part);
    message.append(": ");
  }
  message.append(what);
  return message;
}

}  // namespace

Error::Error(std::string file, std::string where, const std::string& what)
    : std::runtime_error(Compose(file, where, what)),
      file_(std::move(file)),
      where_(std::move(where)) {}

Error Error::AtLine(const std::string& file, int64_t line, const std::string& what) {
  return Error(file, "line " + std::to_string(line), what);
}

Error Error::AtByte(const std::string& file, uint64_t offset, const std::string& what) {
  return Error(file, "byte " + std::to_string(offset), what);
}

}  // namespace scanmerge
