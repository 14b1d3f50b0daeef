// the part of main() both binaries share: parse, run the chosen subcommand,
// turn errors into messages and exit codes
#include <exception>

#include <fmt/format.h>

#include "cli.h"

namespace keepout::cli {

int run_app(CLI::App& app, int argc, char** argv, std::span<const Action> actions) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    for (const auto& act : actions)
      if (int rc = act(); rc >= 0) return rc;
  } catch (const keepout::ConfigError& e) {
    fmt::print(stderr, "keepout: config error: {}\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    fmt::print(stderr, "keepout: error: {}\n", e.what());
    return 1;
  }
  return 0;
}

}  // namespace keepout::cli
