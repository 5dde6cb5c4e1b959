#include "geom/atomic_file.h"

#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string_view>

#include "geom/error.h"

namespace scanmerge::geom {
namespace {

std::string TempPathFor(const std::string& path) {
  static std::atomic<uint64_t> counter{0};
  return path + ".tmp." + std::to_string(::getpid()) + "." + std::to_string(counter++);
}

// The writer's pid of a temporary named by TempPathFor, or -1 for any other name.
long TempOwner(std::string_view name) {
  auto digits = [](std::string_view text) {
    return !text.empty() && text.find_first_not_of("0123456789") == std::string_view::npos;
  };
  const size_t last_dot = name.rfind('.');
  if (last_dot == std::string_view::npos || !digits(name.substr(last_dot + 1))) return -1;
  const size_t pid_dot = name.rfind('.', last_dot - 1);
  if (pid_dot == std::string_view::npos) return -1;
  const std::string_view pid = name.substr(pid_dot + 1, last_dot - pid_dot - 1);
  if (!digits(pid) || pid.size() > 9 || pid_dot < 4 || name.substr(pid_dot - 4, 4) != ".tmp") {
    return -1;
  }
  return std::strtol(std::string(pid).c_str(), nullptr, 10);
}

}  // namespace

AtomicFile::AtomicFile(std::string path) : path_(std::move(path)), temp_path_(TempPathFor(path_)) {
  const std::filesystem::path parent = std::filesystem::path(path_).parent_path();
  std::error_code ec;
  if (!parent.empty()) std::filesystem::create_directories(parent, ec);
  file_ = std::fopen(temp_path_.c_str(), "wb");
  if (file_ == nullptr)
    throw Error(path_, "", std::string("cannot write: ") + std::strerror(errno));
  std::setvbuf(file_, nullptr, _IOFBF, 1 << 20);
}

AtomicFile::~AtomicFile() {
  if (file_ != nullptr) std::fclose(file_);
  if (!committed_) std::remove(temp_path_.c_str());
}

void AtomicFile::Write(const void* data, size_t n) {
  if (n != 0 && std::fwrite(data, 1, n, file_) != n) {
    throw Error(path_, "", std::string("write failed: ") + std::strerror(errno));
  }
}

void AtomicFile::Commit() {
  if (std::fflush(file_) != 0 || ::fsync(::fileno(file_)) != 0) {
    throw Error(path_, "", std::string("write failed: ") + std::strerror(errno));
  }
  std::fclose(file_);
  file_ = nullptr;
  if (std::rename(temp_path_.c_str(), path_.c_str()) != 0) {
    throw Error(path_, "",
                std::string("cannot rename the finished file into place: ") + std::strerror(errno));
  }
  committed_ = true;
}

void WriteFileAtomic(const std::string& path, std::string_view contents) {
  AtomicFile file(path);
  file.Write(contents);
  file.Commit();
}

int RemoveStaleTemporaries(const std::string& folder) {
  std::error_code ec;
  int removed = 0;
  for (const auto& entry : std::filesystem::directory_iterator(folder, ec)) {
    if (!entry.is_regular_file(ec)) continue;
    const long pid = TempOwner(entry.path().filename().string());
    if (pid <= 0) continue;
    // Signal 0 only asks whether the process exists; EPERM means it does, under another user.
    if (::kill(static_cast<pid_t>(pid), 0) == 0 || errno != ESRCH) continue;
    removed += std::filesystem::remove(entry.path(), ec) ? 1 : 0;
  }
  return removed;
}

}  // namespace scanmerge::geom
