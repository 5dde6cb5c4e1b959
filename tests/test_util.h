// Helpers shared by the tests: a fresh temporary folder per test, the assets folder, small file
// writers.
#pragma once

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <string_view>

#include <gtest/gtest.h>

namespace scanmerge::testing {

// The project's assets/ folder.
inline std::filesystem::path AssetsDir() { return SCANMERGE_ASSETS_DIR; }

// A new empty folder for the running test, under the build tree; removed again on success.
class ScopedTempDir {
 public:
  ScopedTempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = std::filesystem::path(SCANMERGE_BINARY_DIR) / "test_tmp" /
            (std::string(info->test_suite_name()) + "." + info->name());
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~ScopedTempDir() {
    if (!::testing::Test::HasFailure()) {
      std::error_code ec;
      std::filesystem::remove_all(path_, ec);
    }
  }
  const std::filesystem::path& path() const { return path_; }
  std::string File(std::string_view name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

// Both throw std::runtime_error naming the file where it cannot be written or opened, so that a
// fixture writing into a missing folder fails where it goes wrong, not in a later assertion.
inline void WriteText(const std::string& path, std::string_view text) {
  std::ofstream out(path, std::ios::binary);
  out.write(text.data(), static_cast<std::streamsize>(text.size()));
  if (!out) throw std::runtime_error("WriteText: cannot write " + path);
}

inline std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("ReadBytes: cannot open " + path);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// Runs a shell command; returns its stdout and stderr together and sets its exit code (-1 if
// killed).
inline std::string RunCommand(const std::string& command, int* exit_code) {
  FILE* pipe = popen((command + " 2>&1").c_str(), "r");
  std::string output;
  std::array<char, 4096> buffer;
  size_t n;
  while ((n = fread(buffer.data(), 1, buffer.size(), pipe)) > 0) output.append(buffer.data(), n);
  const int status = pclose(pipe);
  *exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return output;
}

#ifdef SCANMERGE_EXE
// Runs the scanmerge executable with `args`, as RunCommand.
inline std::string RunScanmerge(const std::string& args, int* exit_code) {
  return RunCommand(std::string(SCANMERGE_EXE) + " " + args, exit_code);
}
#endif

}  // namespace scanmerge::testing
