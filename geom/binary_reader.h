// Buffered reading of binary formats (PLY binary, COLMAP .bin) that knows its byte offset and the
// file size, so a truncated file or a declared count larger than the file is an Error naming the
// offset.
#pragma once

#include <bit>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

namespace scanmerge::geom {

class BinaryReader {
 public:
  // Throws scanmerge::Error when the file cannot be opened. `start` skips a header already parsed.
  explicit BinaryReader(const std::string& path, uint64_t start = 0);
  ~BinaryReader();
  BinaryReader(const BinaryReader&) = delete;
  BinaryReader& operator=(const BinaryReader&) = delete;

  uint64_t offset() const { return offset_; }
  uint64_t file_size() const { return file_size_; }
  uint64_t remaining() const { return file_size_ - offset_; }
  const std::string& path() const { return path_; }

  // Reads exactly n bytes or throws (truncated file), naming what was being read.
  void Read(void* out, size_t n, const char* what);
  // A little- or big-endian scalar.
  template <typename T>
  T Get(const char* what, std::endian order = std::endian::little) {
    T value;
    Read(&value, sizeof(T), what);
    if (order != std::endian::native) value = ByteSwap(value);
    return value;
  }
  // Throws unless `count` items of `bytes_each` can still be in the file (declared sizes beyond
  // it).
  void Expect(uint64_t count, uint64_t bytes_each, const char* what) const;
  [[noreturn]] void Fail(const std::string& what) const;

  template <typename T>
  static T ByteSwap(T value) {
    unsigned char bytes[sizeof(T)];
    std::memcpy(bytes, &value, sizeof(T));
    for (size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(bytes[i], bytes[sizeof(T) - 1 - i]);
    std::memcpy(&value, bytes, sizeof(T));
    return value;
  }

 private:
  std::string path_;
  std::FILE* file_ = nullptr;
  std::vector<char> buffer_;
  size_t begin_ = 0;
  size_t end_ = 0;
  uint64_t offset_ = 0;
  uint64_t file_size_ = 0;
};

}  // namespace scanmerge::geom
