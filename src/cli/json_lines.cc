#include "json_lines.h"

#include <fmt/format.h>

#include "cli.h"
#include "keepout/files.h"

namespace keepout::cli {

int json_lines(std::string_view tool, const std::function<std::string(const nlohmann::json&)>& answer,
               std::istream& in, std::FILE* out, std::FILE* err) {
  std::string line;
  int bad = 0;
  for (int n = 1; read_bounded_line(in, line, kMaxLineBytes, fmt::format("stdin:{}", n)); ++n) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    try {
      nlohmann::json j;
      try {
        j = nlohmann::json::parse(line);
      } catch (const nlohmann::json::exception& e) {  // a syntax error, or a number out of range (1e400)
        throw LineError{"", fmt::format("not JSON: {}", e.what())};
      }
      fmt::print(out, "{}\n", answer(j));
    } catch (const LineError& e) {
      ++bad;
      const std::string where = e.field.empty() ? "" : e.field + ": ";
      fmt::print(err, "keepout {}: stdin:{}: {}{}\n", tool, n, where, e.message);
      // keep one output line per input line, so outputs line up with inputs
      nlohmann::ordered_json row = {{"error", "bad input"}, {"line", n}, {"field", e.field}, {"message", e.message}};
      fmt::print(out, "{}\n", line_of_json(row));
    }
  }
  std::fflush(out);
  return bad == 0 ? 0 : 2;
}

}  // namespace keepout::cli
