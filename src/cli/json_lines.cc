#include "json_lines.h"

#include <algorithm>

#include <fmt/format.h>

#include "cli.h"
#include "keepout/files.h"

namespace keepout::cli {

int json_depth(std::string_view line) {
  int depth = 0, most = 0;
  bool in_string = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (in_string) {
      if (c == '\\') ++i;
      else if (c == '"') in_string = false;
    } else if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      most = std::max(most, ++depth);
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
  return most;
}

nlohmann::json parse_json_line(const std::string& line, int max_depth) {
  if (const int d = json_depth(line); d > max_depth)
    throw LineError{"", fmt::format("nested {} levels deep; expected at most {}", d, max_depth)};
  try {
    return nlohmann::json::parse(line);
  } catch (const nlohmann::json::exception& e) {  // a syntax error, or a number out of range (1e400)
    throw LineError{"", fmt::format("not JSON: {}", e.what())};
  }
}


int json_lines(std::string_view tool, const std::function<std::string(const nlohmann::json&)>& answer,
               std::istream& in, std::FILE* out, std::FILE* err) {
  std::string line;
  int bad = 0;
  for (int n = 1;; ++n) {
    bool too_long = false;
    if (!read_bounded_line(in, line, kMaxLineBytes, fmt::format("stdin:{}", n), &too_long)) break;
    if (!too_long && line.find_first_not_of(" \t\r") == std::string::npos) continue;
    try {
      if (too_long) throw LineError{"", fmt::format("longer than {} bytes; skipped", kMaxLineBytes)};
      fmt::print(out, "{}\n", answer(parse_json_line(line)));
    } catch (const LineError& e) {
      ++bad;
      const std::string where = e.field.empty() ? "" : e.field + ": ";
      fmt::print(err, "keepout: {}: stdin:{}: {}{}\n", tool, n, where, e.message);
      // keep one output line per input line, so outputs line up with inputs
      nlohmann::ordered_json row = {{"error", "bad input"}, {"line", n}, {"field", e.field}, {"message", e.message}};
      fmt::print(out, "{}\n", line_of_json(row));
    }
  }
  std::fflush(out);
  return bad == 0 ? 0 : 2;
}

}  // namespace keepout::cli
