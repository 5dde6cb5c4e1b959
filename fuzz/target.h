// What every fuzz target shares: the readers take paths, so each input is first written to a file
// in a folder of this process (on tmpfs when /dev/shm exists, so that the write costs no disk I/O).
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <system_error>

#include "fuzz/readers.h"

namespace scanmerge::fuzz {

// Created on first use, removed when the process exits normally (a crash leaves it behind for
// scripts/fuzz.sh to clear).
class ScratchDir {
 public:
  static const std::filesystem::path& Get() {
    static const ScratchDir dir;
    return dir.path_;
  }

 private:
  ScratchDir() {
    std::error_code ec;
    const std::filesystem::path root = std::filesystem::is_directory("/dev/shm", ec)
                                           ? std::filesystem::path("/dev/shm")
                                           : std::filesystem::temp_directory_path();
    path_ = root / ("scanmerge-fuzz-" + std::to_string(::getpid()));
    std::filesystem::remove_all(path_, ec);
    std::filesystem::create_directories(path_);
  }
  ~ScratchDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }

  std::filesystem::path path_;
};

inline std::string_view AsText(const uint8_t* data, size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

// The body of LLVMFuzzerTestOneInput for one of the geom formats: parsed or rejected are both fine;
// whatever else escapes is a crash to libFuzzer.
inline int RunOne(Format format, const uint8_t* data, size_t size) {
  const std::filesystem::path& dir = ScratchDir::Get();
  static_cast<void>(ReadAll(format, WriteInput(format, AsText(data, size), dir)));
  return 0;
}

}  // namespace scanmerge::fuzz
