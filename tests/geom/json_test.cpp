#include "geom/json.h"

#include <gtest/gtest.h>

#include "geom/error.h"

namespace scanmerge::geom {
namespace {

void ExpectErrorAt(const std::string& text, const std::string& where, const std::string& what) {
  try {
    ParseJson(text, "f.json");
    ADD_FAILURE() << "no error for " << text;
  } catch (const Error& e) {
    EXPECT_EQ(e.file(), "f.json");
    EXPECT_EQ(e.where(), where) << e.what();
    EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
  }
}

TEST(ParseJson, ParsesAndNamesTheByteOfEveryFailure) {
  EXPECT_EQ(ParseJson(R"({"a": [1, 2.5]})", "f.json")["a"][1].get<double>(), 2.5);
  ExpectErrorAt(R"({"a": [1, 2.5})", "byte 14", "malformed JSON");
  // nlohmann reports a number beyond a double without a position: found again, its last byte.
  ExpectErrorAt(R"({"a": [1, 1e999]})", "byte 15", "beyond the range of a double");
  ExpectErrorAt("", "byte 1", "malformed JSON");
}

}  // namespace
}  // namespace scanmerge::geom
