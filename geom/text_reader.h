// Line-by-line reading of text formats (PLY ascii, PTX, COLMAP text, OBJ) that streams big files
// and knows the line number, so every parse error names the file and the line.
#pragma once

#include <charconv>
#include <cstdint>
#include <cstdio>
#include <string>
#include <string_view>
#include <vector>

namespace scanmerge::geom {

class TextReader {
 public:
  // Throws scanmerge::Error when the file cannot be opened.
  explicit TextReader(const std::string& path);
  ~TextReader();
  TextReader(const TextReader&) = delete;
  TextReader& operator=(const TextReader&) = delete;

  // The next line without its end-of-line ("\n" or "\r\n"); false at end of file. The view stays
  // valid until the next call.
  bool NextLine(std::string_view* line);
  // 1-based number of the line NextLine returned last.
  int64_t line_number() const { return line_number_; }
  // Byte offset just past the line NextLine returned last.
  uint64_t offset() const { return consumed_; }
  const std::string& path() const { return path_; }

  // Errors at the current line.
  [[noreturn]] void Fail(const std::string& what) const;

 private:
  bool Refill();

  std::string path_;
  std::FILE* file_ = nullptr;
  std::vector<char> buffer_;
  size_t begin_ = 0;  // start of unread data in buffer_
  size_t end_ = 0;    // end of valid data in buffer_
  bool eof_ = false;
  int64_t line_number_ = 0;
  uint64_t consumed_ = 0;
  std::string long_line_;
};

// Splits a line on blanks (spaces, tabs); views into the line.
void SplitTokens(std::string_view line, std::vector<std::string_view>* tokens);

// A token as the readers' errors quote it: 'token'. Built by appends: GCC 12 warns (-Wrestrict, a
// false positive) on "'" + std::string(token).
inline std::string Quoted(std::string_view token) {
  std::string quoted;
  quoted.reserve(token.size() + 2);
  quoted += '\'';
  quoted += token;
  quoted += '\'';
  return quoted;
}

// Strict number parsing: the whole token must be a number ("1e3" yes, "1.0abc" no). Floating-point
// parsing accepts "nan" and "inf"; callers that forbid them check std::isfinite.
bool ParseNumber(std::string_view token, double* value);
bool ParseNumber(std::string_view token, float* value);
bool ParseNumber(std::string_view token, int64_t* value);
bool ParseNumber(std::string_view token, uint64_t* value);
bool ParseNumber(std::string_view token, int32_t* value);
bool ParseNumber(std::string_view token, uint32_t* value);

// Appends the shortest text that reads back (ParseNumber) to exactly `value`: the writers' half of
// the text formats.
template <typename T>
void AppendNumber(std::string* out, T value) {
  char buffer[64];
  const auto [end, ec] = std::to_chars(buffer, buffer + sizeof(buffer), value);
  out->append(buffer, end);
}

}  // namespace scanmerge::geom
