// the part of main() both binaries share: parse, run the chosen subcommand,
// turn errors into messages and exit codes
#include <charconv>
#include <exception>
#include <new>
#include <string_view>
#include <vector>

#include <fmt/format.h>

#include "cli.h"

namespace keepout::cli {

namespace {

// CLI11 reads integers with strtoll/strtoull in base 0: "-1" becomes 2^64 - 1
// for an unsigned option, "010" is octal, "0x10" hex, and a number past the
// type's range is clamped. Every integer option is checked first: decimal
// digits only, a sign only where the type has one, within 64 bits (CLI11 then
// refuses what does not fit a narrower type).
std::string integer_error(std::string& s, bool is_signed) {
  std::string_view digits = s;
  if (is_signed && digits.starts_with('-')) digits.remove_prefix(1);
  const bool decimal = !digits.empty() && digits.find_first_not_of("0123456789") == std::string_view::npos;
  if (!decimal)
    return fmt::format("{} is not {} integer (decimal digits{})", s, is_signed ? "an" : "a non-negative",
                       is_signed ? ", with a leading - if negative" : " only");
  // leading zeros go (CLI11 would read 010 as octal 8); beyond 64 bits: compare as text
  while (digits.size() > 1 && digits.front() == '0') digits.remove_prefix(1);
  const std::string_view max = is_signed ? (s.starts_with('-') ? "9223372036854775808" : "9223372036854775807")
                                         : "18446744073709551615";
  if (digits.size() > max.size() || (digits.size() == max.size() && digits > max))
    return fmt::format("{} is outside the range of a {}-bit integer", s, 64);
  s = (s.starts_with('-') ? "-" : "") + std::string(digits);
  return "";
}

void check_integers(CLI::App* app) {
  for (CLI::Option* opt : app->get_options()) {
    // the type name, without the validators' descriptions CLI11 appends ("INT:at least 1")
    const std::string full = opt->get_type_name();
    const std::string type = full.substr(0, full.find(':'));
    if (type != "INT" && type != "UINT") continue;
    const bool is_signed = type == "INT";
    // a transform, not a check: CLI11 keeps the string without leading zeros
    opt->transform(CLI::Validator([is_signed](std::string& s) { return integer_error(s, is_signed); },
                                  "", is_signed ? "integer" : "non-negative integer"));
  }
  for (CLI::App* sub : app->get_subcommands({})) check_integers(sub);
}

// the end of every command's --help (a subcommand copies its parent's footer
// only when it is made, and these were made first)
void add_exit_status_help(CLI::App* app) {
  if (app->get_footer().empty()) app->footer(kExitStatusHelp);
  for (CLI::App* sub : app->get_subcommands({})) add_exit_status_help(sub);
}

}  // namespace

CLI::Validator at_least(std::int64_t min) {
  return CLI::Validator(
      [min](std::string& s) {
        // decimal, as check_integers reads it (CLI11's own reading would take 010 as octal)
        std::int64_t v = 0;
        const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v, 10);
        if (ec != std::errc() || end != s.data() + s.size()) return fmt::format("{} is not an integer", s);
        return v < min ? fmt::format("must be at least {}, got {}", min, s) : std::string();
      },
      fmt::format("at least {}", min), fmt::format("AT_LEAST_{}", min));
}

int run_app(CLI::App& app, int argc, char** argv, std::span<const Action> actions) {
  check_integers(&app);
  add_exit_status_help(&app);
  // bare keepout and keepout help print the help; keepout help CMD is CMD --help;
  // keepout version is --version
  static char help_flag[] = "--help", version_flag[] = "--version";
  std::vector<char*> args(argv, argv + argc);
  const std::string_view first = argc > 1 ? argv[1] : "";
  if (argc == 1) {
    args.push_back(help_flag);
  } else if (first == "help") {
    args.erase(args.begin() + 1);
    args.push_back(help_flag);
  } else if (first == "version" && app.get_version_ptr() != nullptr) {
    args[1] = version_flag;
  }
  // an unknown word where the subcommand goes: say so (CLI11 says only that a subcommand is required)
  if (args.size() > 1 && args[1][0] != '-' &&
      app.get_subcommands([&](CLI::App* s) { return s->check_name(args[1]); }).empty()) {
    std::string names;
    for (const CLI::App* s : app.get_subcommands({}))
      if (!s->get_name().empty()) names += (names.empty() ? "" : ", ") + s->get_name();
    fmt::print(stderr, "keepout: unknown command '{}'; the commands: {} (keepout --help says what each does)\n",
               args[1], names);
    return 2;
  }
  try {
    app.parse(static_cast<int>(args.size()), args.data());
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help, --version
    // a usage error: say where to look, and exit 2 like a config error
    std::string where = "keepout";
    for (const CLI::App* s = &app;;) {
      const auto subs = s->get_subcommands();
      if (subs.empty()) break;
      s = subs.front();
      where += " " + s->get_name();
    }
    fmt::print(stderr, "keepout: {} ({} --help lists what it takes)\n", e.what(), where);
    return 2;
  }
  try {
    for (const auto& act : actions)
      if (int rc = act(); rc >= 0) return rc;
  } catch (const keepout::ConfigError& e) {
    fmt::print(stderr, "keepout: config error: {}\n", e.what());
    return 2;
  } catch (const std::invalid_argument& e) {  // a bad value given: an unknown agent, a bad --time
    fmt::print(stderr, "keepout: error: {}\n", e.what());
    return 2;
  } catch (const std::bad_alloc&) {
    fmt::print(stderr, "keepout: error: out of memory: the run needs more memory than this machine gives it "
                       "(a large tiles.memory_size, a long run kept in memory, or a huge input file)\n");
    return 1;
  } catch (const std::exception& e) {
    fmt::print(stderr, "keepout: error: {}\n", e.what());
    return 1;
  }
  return 0;
}

}  // namespace keepout::cli
