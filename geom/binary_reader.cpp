#include "geom/binary_reader.h"

#include <algorithm>
#include <cerrno>
#include <filesystem>

#include "geom/error.h"

namespace scanmerge::geom {

BinaryReader::BinaryReader(const std::string& path, uint64_t start) : path_(path) {
  file_ = std::fopen(path.c_str(), "rb");
  if (file_ == nullptr) throw Error(path, "", std::string("cannot open: ") + std::strerror(errno));
  std::error_code ec;
  file_size_ = std::filesystem::file_size(path, ec);
  if (ec) throw Error(path, "", "cannot read the file size: " + ec.message());
  buffer_.resize(static_cast<size_t>(std::min<uint64_t>(1 << 20, file_size_ + 1)));
  if (start > file_size_) throw Error::AtByte(path, file_size_, "file ends before its data starts");
  if (start > 0 && std::fseek(file_, static_cast<long>(start), SEEK_SET) != 0) {
    throw Error::AtByte(path, start, "cannot seek");
  }
  offset_ = start;
}

BinaryReader::~BinaryReader() {
  if (file_ != nullptr) std::fclose(file_);
}

void BinaryReader::Read(void* out, size_t n, const char* what) {
  char* dst = static_cast<char*>(out);
  const uint64_t at = offset_;
  while (n > 0) {
    if (begin_ == end_) {
      begin_ = 0;
      end_ = std::fread(buffer_.data(), 1, buffer_.size(), file_);
      if (end_ == 0) {
        if (std::ferror(file_))
          throw Error::AtByte(path_, offset_, std::string("read error while reading ") + what);
        throw Error::AtByte(path_, at, std::string("file ends while reading ") + what);
      }
    }
    const size_t take = std::min(n, end_ - begin_);
    std::memcpy(dst, buffer_.data() + begin_, take);
    begin_ += take;
    dst += take;
    n -= take;
    offset_ += take;
  }
}

void BinaryReader::Expect(uint64_t count, uint64_t bytes_each, const char* what) const {
  if (bytes_each != 0 && count > remaining() / bytes_each) {
    throw Error::AtByte(path_, offset_,
                        "declares " + std::to_string(count) + " " + what + ", more than the " +
                            std::to_string(remaining()) + " bytes left in the file can hold");
  }
}

void BinaryReader::Fail(const std::string& what) const {
  throw Error::AtByte(path_, offset_, what);
}

}  // namespace scanmerge::geom
