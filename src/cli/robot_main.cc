// keepout-robot: keepout track and keepout robot, the commands that need
// OpenCV; keepout runs this binary for them (cli.h)
#include <string_view>

#include <fmt/format.h>

#include "cli.h"
#include "keepout/vision.h"

int main(int argc, char** argv) {
  using namespace keepout::cli;
  // the robot loop's camera rig reads real cameras, videos and folders
  keepout::vision::set_source_opener(&keepout::vision::open_source);
  CLI::App app{"keepout track / keepout robot: the overhead camera's tracker and the real-robot loop (docs/ROBOTS.md)"};
  app.name("keepout");
  app.require_subcommand(1);
  const Action actions[] = {add_track(app), add_robot(app), add_transfer(app)};
  // keepout completion asks for the part of its script that is this binary's
  if (argc == 2 && std::string_view(argv[1]) == "completion-table") {
    for (const CLI::App* sub : app.get_subcommands({})) fmt::print("{}", completion_table(*sub, "keepout " + sub->get_name()));
    return 0;
  }
  return run_app(app, argc, argv, actions);
}
