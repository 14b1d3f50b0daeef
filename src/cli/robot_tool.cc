// keepout track / keepout robot from keepout: run keepout-robot, the binary
// that links OpenCV (see cli.h)
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <string_view>
#include <vector>

#include <unistd.h>

#include <fmt/format.h>

#include "cli.h"

namespace keepout::cli {

namespace {
bool is_robot_tool(std::string_view cmd) { return cmd == "track" || cmd == "robot" || cmd == "transfer"; }
}  // namespace

void run_robot_tool_if_asked(int argc, char** argv) {
  if (argc < 2 || !is_robot_tool(argv[1])) return;
  std::error_code ec;
  const auto self = std::filesystem::read_symlink("/proc/self/exe", ec);
  const std::string tool = ((ec ? std::filesystem::path(argv[0]) : self).parent_path() / "keepout-robot").string();
  std::vector<char*> args(argv, argv + argc);
  args.push_back(nullptr);
  args[0] = const_cast<char*>(tool.c_str());
  ::execv(tool.c_str(), args.data());
  // only when it could not be run
  fmt::print(stderr,
             "keepout {}: {} cannot be run ({}): it is built when OpenCV with its ArUco module is found "
             "(apt-get install libopencv-dev libopencv-contrib-dev, then rebuild)\n",
             argv[1], tool, std::strerror(errno));
  std::exit(2);
}

void add_robot_tool_help(CLI::App& app) {
  app.add_subcommand("track", "track the robots' markers in a camera, video or folder of images (keepout-robot)")
      ->allow_extras();
  app.add_subcommand("robot", "the closed loop on robots: camera, tracker, agents, NXT bricks (keepout-robot)")
      ->allow_extras();
  app.add_subcommand("transfer", "play a pairing on the robots and in the simulator in the rig's game, and print "
                     "the gap (keepout-robot)")
      ->allow_extras();
}

}  // namespace keepout::cli
