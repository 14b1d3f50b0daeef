// keepout-robot: keepout track and keepout robot, the commands that need
// OpenCV; keepout runs this binary for them (cli.h)
#include <exception>

#include <fmt/format.h>

#include "cli.h"

int main(int argc, char** argv) {
  using namespace keepout::cli;
  CLI::App app{"keepout track / keepout robot: the overhead camera's tracker and the real-robot loop (docs/ROBOTS.md)"};
  app.name("keepout");
  app.require_subcommand(1);
  const Action actions[] = {add_track(app), add_robot(app)};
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
