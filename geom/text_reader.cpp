#include "geom/text_reader.h"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>

#include "geom/error.h"

namespace scanmerge::geom {
namespace {

constexpr size_t kChunk = 1 << 20;

template <typename T>
bool ParseWith(std::string_view token, T* value) {
  if (token.empty()) return false;
  const char* first = token.data();
  const char* last = token.data() + token.size();
  if (*first == '+') {  // from_chars rejects a leading '+', which text files do contain
    ++first;
    if (first == last || *first == '-' || *first == '+') return false;
  }
  const auto [ptr, ec] = std::from_chars(first, last, *value);
  return ec == std::errc() && ptr == last;
}

}  // namespace

TextReader::TextReader(const std::string& path) : path_(path) {
  file_ = std::fopen(path.c_str(), "rb");
  if (file_ == nullptr) throw Error(path, "", std::string("cannot open: ") + std::strerror(errno));
  // A small file gets a small buffer: zeroing 1 MB of fresh pages per open dominated runs over many
  // small files. The buffer still grows for long lines.
  std::error_code ec;
  const uintmax_t size = std::filesystem::file_size(path, ec);
  buffer_.resize(ec ? kChunk : static_cast<size_t>(std::min<uintmax_t>(kChunk, size + 1)));
}

TextReader::~TextReader() {
  if (file_ != nullptr) std::fclose(file_);
}

bool TextReader::Refill() {
  if (eof_) return false;
  // Keep the unread tail, then append a new chunk.
  if (begin_ > 0) {
    std::memmove(buffer_.data(), buffer_.data() + begin_, end_ - begin_);
    end_ -= begin_;
    begin_ = 0;
  }
  if (end_ == buffer_.size()) buffer_.resize(buffer_.size() * 2);
  const size_t got = std::fread(buffer_.data() + end_, 1, buffer_.size() - end_, file_);
  if (got == 0) {
    if (std::ferror(file_)) throw Error(path_, "byte " + std::to_string(consumed_), "read error");
    eof_ = true;
    return false;
  }
  end_ += got;
  return true;
}

bool TextReader::NextLine(std::string_view* line) {
  size_t scan_from = begin_;
  while (true) {
    const void* nl = std::memchr(buffer_.data() + scan_from, '\n', end_ - scan_from);
    if (nl != nullptr) {
      const size_t pos = static_cast<const char*>(nl) - buffer_.data();
      size_t len = pos - begin_;
      consumed_ += len + 1;
      if (len > 0 && buffer_[begin_ + len - 1] == '\r') --len;
      *line = std::string_view(buffer_.data() + begin_, len);
      begin_ = pos + 1;
      ++line_number_;
      return true;
    }
    const size_t scanned = end_ - begin_;
    if (!Refill()) break;
    scan_from = begin_ + scanned;
  }
  if (begin_ == end_) return false;
  // Last line without a newline.
  size_t len = end_ - begin_;
  consumed_ += len;
  if (buffer_[begin_ + len - 1] == '\r') --len;
  long_line_.assign(buffer_.data() + begin_, len);
  begin_ = end_;
  *line = long_line_;
  ++line_number_;
  return true;
}

void TextReader::Fail(const std::string& what) const {
  throw Error::AtLine(path_, line_number_, what);
}

void SplitTokens(std::string_view line, std::vector<std::string_view>* tokens) {
  tokens->clear();
  size_t i = 0;
  const size_t n = line.size();
  while (i < n) {
    while (i < n && (line[i] == ' ' || line[i] == '\t')) ++i;
    if (i == n) break;
    size_t j = i;
    while (j < n && line[j] != ' ' && line[j] != '\t') ++j;
    tokens->push_back(line.substr(i, j - i));
    i = j;
  }
}

bool ParseNumber(std::string_view token, double* value) { return ParseWith(token, value); }
bool ParseNumber(std::string_view token, float* value) {
  if (ParseWith(token, value)) return true;
  // from_chars reports 1e-50 as out of range, yet it is a valid number that rounds to zero or a
  // denormal; only a true overflow fails.
  double wide;
  if (!ParseWith(token, &wide) || std::abs(wide) > std::numeric_limits<float>::max()) return false;
  *value = static_cast<float>(wide);
  return true;
}
bool ParseNumber(std::string_view token, int64_t* value) { return ParseWith(token, value); }
bool ParseNumber(std::string_view token, uint64_t* value) { return ParseWith(token, value); }
bool ParseNumber(std::string_view token, int32_t* value) { return ParseWith(token, value); }
bool ParseNumber(std::string_view token, uint32_t* value) { return ParseWith(token, value); }

}  // namespace scanmerge::geom
