// The one exception type for bad user input: it names the file, the place in it and what was
// expected, so that `main` can print one line and exit with code 2.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>

namespace scanmerge {

class Error : public std::runtime_error {
 public:
  // `where` is a place in the file ("line 12", "byte 4096", "image 7"); empty when the whole file
  // is meant.
  Error(std::string file, std::string where, const std::string& what);

  static Error AtLine(const std::string& file, int64_t line, const std::string& what);
  static Error AtByte(const std::string& file, uint64_t offset, const std::string& what);

  const std::string& file() const { return file_; }
  const std::string& where() const { return where_; }

 private:
  std::string file_;
  std::string where_;
};

}  // namespace scanmerge
