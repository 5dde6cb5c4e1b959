// Atomic writes: everything goes to a temporary file beside the target, which replaces the target
// by a rename only once it is complete. A crash leaves either the old file or the new one, never
// half of one.
#pragma once

#include <cstdio>
#include <string>
#include <string_view>

namespace scanmerge::geom {

class AtomicFile {
 public:
  // Creates the parent folder if needed. Throws scanmerge::Error when the temp file cannot be made.
  explicit AtomicFile(std::string path);
  // Without Commit(), the temp file is removed and the target left as it was.
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  void Write(const void* data, size_t n);
  void Write(std::string_view text) { Write(text.data(), text.size()); }
  // Flushes, syncs and renames onto the target.
  void Commit();

  std::FILE* file() { return file_; }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  std::string temp_path_;
  std::FILE* file_ = nullptr;
  bool committed_ = false;
};

// The whole file at once.
void WriteFileAtomic(const std::string& path, std::string_view contents);

// Removes from `folder` (not below it) the temporaries AtomicFile left behind in processes that no
// longer run ("<name>.tmp.<pid>.<n>" with no live process <pid>): a process killed while writing
// leaves its temp file, which no later run would otherwise touch. Those of live processes, and
// every other file, stay. Returns how many were removed; a missing folder has none.
int RemoveStaleTemporaries(const std::string& folder);

}  // namespace scanmerge::geom
