#include "geom/text_reader.h"

#include <cmath>

#include <gtest/gtest.h>

#include "geom/error.h"
#include "test_util.h"

namespace scanmerge::geom {
namespace {

TEST(TextReader, LinesNumbersAndCrLf) {
  testing::ScopedTempDir dir;
  const std::string path = dir.File("a.txt");
  testing::WriteText(path, "first\r\n\nthird line\nlast without newline");
  TextReader reader(path);
  std::string_view line;
  ASSERT_TRUE(reader.NextLine(&line));
  EXPECT_EQ(line, "first");
  ASSERT_TRUE(reader.NextLine(&line));
  EXPECT_EQ(line, "");
  ASSERT_TRUE(reader.NextLine(&line));
  EXPECT_EQ(line, "third line");
  EXPECT_EQ(reader.line_number(), 3);
  ASSERT_TRUE(reader.NextLine(&line));
  EXPECT_EQ(line, "last without newline");
  EXPECT_FALSE(reader.NextLine(&line));
}

TEST(TextReader, LinesLongerThanTheBuffer) {
  testing::ScopedTempDir dir;
  const std::string path = dir.File("long.txt");
  const std::string long_line(3'000'000, 'x');
  testing::WriteText(path, "a\n" + long_line + "\nb\n");
  TextReader reader(path);
  std::string_view line;
  ASSERT_TRUE(reader.NextLine(&line));
  ASSERT_TRUE(reader.NextLine(&line));
  EXPECT_EQ(line.size(), long_line.size());
  ASSERT_TRUE(reader.NextLine(&line));
  EXPECT_EQ(line, "b");
  EXPECT_EQ(reader.line_number(), 3);
}

TEST(TextReader, FailNamesFileAndLine) {
  testing::ScopedTempDir dir;
  const std::string path = dir.File("bad.txt");
  testing::WriteText(path, "ok\nbad\n");
  TextReader reader(path);
  std::string_view line;
  reader.NextLine(&line);
  reader.NextLine(&line);
  try {
    reader.Fail("expected a number");
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), path + ": line 2: expected a number");
  }
}

TEST(TextReader, MissingFileIsAnError) { EXPECT_THROW(TextReader("/nonexistent/file.txt"), Error); }

TEST(ParseNumber, Strict) {
  double d;
  EXPECT_TRUE(ParseNumber("1.5e3", &d));
  EXPECT_EQ(d, 1500.0);
  EXPECT_TRUE(ParseNumber("+2", &d));
  EXPECT_EQ(d, 2.0);
  EXPECT_FALSE(ParseNumber("1.0abc", &d));
  EXPECT_FALSE(ParseNumber("+-1", &d));
  EXPECT_FALSE(ParseNumber("+", &d));
  EXPECT_FALSE(ParseNumber("", &d));
  EXPECT_TRUE(ParseNumber("nan", &d));
  EXPECT_TRUE(std::isnan(d));
  float f;
  EXPECT_TRUE(ParseNumber("1e-50", &f));
  EXPECT_EQ(f, 0.0f);
  EXPECT_FALSE(ParseNumber("1e50", &f));
  EXPECT_TRUE(ParseNumber("0.1", &f));
  EXPECT_EQ(f, 0.1f);
  int32_t i;
  EXPECT_TRUE(ParseNumber("-42", &i));
  EXPECT_EQ(i, -42);
  EXPECT_FALSE(ParseNumber("4.2", &i));
  EXPECT_FALSE(ParseNumber("99999999999", &i));
  uint32_t u;
  EXPECT_FALSE(ParseNumber("-1", &u));
}

TEST(SplitTokens, Blanks) {
  std::vector<std::string_view> tokens;
  SplitTokens("  a\tbb  c ", &tokens);
  ASSERT_EQ(tokens.size(), 3u);
  EXPECT_EQ(tokens[1], "bb");
}

}  // namespace
}  // namespace scanmerge::geom
