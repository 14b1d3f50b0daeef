// The line loop behind keepout nxt and keepout ssl: JSON lines in, one output
// line per input line (an answer, or that line's error), the stream going on
// after a bad line
#pragma once

#include <cstdio>
#include <functional>
#include <istream>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "keepout/json_brief.h"

namespace keepout::cli {

// a line that cannot be used: where (a field's path, or empty) and what
struct LineError {
  std::string field, message;
};

// one output line; bytes of the input that are not UTF-8 (in a message that
// quotes it, or in a decoded string) become U+FFFD instead of an exception
template <class Json>
std::string line_of_json(const Json& j) {
  return j.dump(-1, ' ', false, Json::error_handler_t::replace);
}

// each non-blank line parsed as JSON and answered by `answer` (which throws
// LineError for a bad one: "keepout TOOL: stdin:N: field: message" on err, and
// {"error": "bad input", ...} on out); a line longer than kMaxLineBytes is
// answered so too and skipped; exit code 0, or 2 when a line was bad
// A line parsed as JSON, or LineError: nested deeper than max_depth (checked
// before parsing, so a line of 100,000 brackets is refused, not recursed
// into), or not JSON
inline constexpr int kMaxJsonDepth = 64;
nlohmann::json parse_json_line(const std::string& line, int max_depth = kMaxJsonDepth);
// how deep a line's arrays and objects nest (strings skipped)
int json_depth(std::string_view line);

int json_lines(std::string_view tool, const std::function<std::string(const nlohmann::json&)>& answer,
               std::istream& in, std::FILE* out, std::FILE* err);

}  // namespace keepout::cli
