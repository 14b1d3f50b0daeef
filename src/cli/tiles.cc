// keepout tiles: code JSON lines of floats and ints with tiles3's algorithm
#include <iostream>
#include <memory>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <nlohmann/json.hpp>

#include "cli.h"
#include "json_lines.h"
#include "keepout/files.h"
#include "keepout/tiles.h"

namespace keepout::cli {

int tiles_lines(const TilesArgs& a, std::istream& in, std::FILE* out, std::FILE* err) {
  std::optional<IndexHashTable> iht;
  if (a.hashed == 0) {
    check_memory(IndexHashTable::bytes_for(a.iht), fmt::format("--iht {}", a.iht));
    iht.emplace(a.iht);
  }
  std::vector<std::uint32_t> indices(static_cast<std::size_t>(a.tilings));
  std::vector<double> floats;
  std::vector<std::int64_t> ints;
  std::string line;
  for (int n = 1;; ++n) {
    bool too_long = false;
    if (!read_bounded_line(in, line, kMaxLineBytes, fmt::format("stdin:{}", n), &too_long)) break;
    if (!too_long && line.find_first_not_of(" \t\r") == std::string::npos) continue;
    try {
      if (too_long) throw std::invalid_argument(fmt::format("a line longer than {} bytes", kMaxLineBytes));
      nlohmann::json j;
      try {
        j = parse_json_line(line);
      } catch (const LineError& e) {
        throw std::invalid_argument(e.message);
      }
      if (!j.is_object() || !j.contains("floats") || !j["floats"].is_array())
        throw std::invalid_argument(R"(expected {"floats": [numbers], "ints": [integers]})");
      // read strictly: nlohmann's get<> would take 1.5 as the int 1 and a
      // number past 64 bits modulo 2^64
      floats.clear();
      for (const auto& x : j["floats"]) {
        if (!x.is_number()) throw std::invalid_argument(fmt::format("floats: {} is not a number", brief(x)));
        floats.push_back(x.get<double>());
      }
      ints.clear();
      if (j.contains("ints")) {
        if (!j["ints"].is_array()) throw std::invalid_argument("ints: expected an array of integers");
        for (const auto& x : j["ints"]) {
          if (!x.is_number_integer() ||
              (x.is_number_unsigned() && x.get<std::uint64_t>() > static_cast<std::uint64_t>(INT64_MAX)))
            throw std::invalid_argument(fmt::format("ints: {} is not an integer of 64 bits", brief(x)));
          ints.push_back(x.get<std::int64_t>());
        }
      }
      if (a.hashed != 0)
        tiles_hashed(a.hashed, a.tilings, floats, a.wrap, ints, indices);
      else if (a.wrap.empty())
        tiles(*iht, a.tilings, floats, ints, indices);
      else
        tiles_wrap(*iht, a.tilings, floats, a.wrap, ints, indices);
    } catch (const std::exception& e) {
      fmt::print(err, "keepout: tiles: stdin:{}: {}\n", n, e.what());
      return 2;
    }
    fmt::print(out, "[{}]\n", fmt::join(indices, ","));
  }
  return 0;
}

namespace {

int run_tiles(const TilesArgs& a) { return tiles_lines(a, std::cin, stdout, stderr); }

}  // namespace

Action add_tiles(CLI::App& app) {
  auto* sub = app.add_subcommand(
      "tiles", "tile-code JSON lines {\"floats\": [...], \"ints\": [...]} from stdin, as tiles3 does");
  auto args = std::make_shared<TilesArgs>();
  sub->add_option("--tilings", args->tilings, "number of tilings")->check(CLI::Range(1, 64))->capture_default_str();
  sub->add_option("--iht", args->iht, "size of the index hash table (shared by all lines)")
      ->check(at_least(1))->capture_default_str();
  sub->add_option("--wrap-widths", args->wrap, "tileswrap: tiles per wrap for each float, 0 = no wrap")
      ->delimiter(',');
  sub->add_option("--hashed", args->hashed, "fast mode: hash into a table of this size, no IHT");
  return [sub, args]() { return sub->parsed() ? run_tiles(*args) : -1; };
}

}  // namespace keepout::cli
