// keepout-robot: keepout track and keepout robot, the commands that need
// OpenCV; keepout runs this binary for them (cli.h)
#include "cli.h"

int main(int argc, char** argv) {
  using namespace keepout::cli;
  CLI::App app{"keepout track / keepout robot: the overhead camera's tracker and the real-robot loop (docs/ROBOTS.md)"};
  app.name("keepout");
  app.require_subcommand(1);
  const Action actions[] = {add_track(app), add_robot(app)};
  return run_app(app, argc, argv, actions);
}
