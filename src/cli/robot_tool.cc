// keepout track / keepout robot from keepout: run keepout-robot, the binary
// that links OpenCV (see cli.h); and keepout experiment --agent: run Python's
// keepout.experiment, which hosts the Python learners the pairings name
#include <cerrno>
#include <cstdlib>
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

namespace {

std::filesystem::path self_dir(const char* argv0) {
  std::error_code ec;
  const auto self = std::filesystem::read_symlink("/proc/self/exe", ec);
  return (ec ? std::filesystem::path(argv0) : self).parent_path();
}

}  // namespace

void run_python_experiment_if_asked(int argc, char** argv) {
  if (argc < 2 || std::string_view(argv[1]) != "experiment") return;
  bool asked = false;
  for (int i = 2; i < argc; ++i) {
    const std::string_view a = argv[i];
    if (a == "--") break;
    asked |= a == "--agent" || a.starts_with("--agent=");
  }
  if (!asked) return;
  // the interpreter the module was built for (the environment's
  // KEEPOUT_PYTHON_EXECUTABLE overrides), and the package beside this binary:
  // the build tree's python/, or the installed one
  std::string python = KEEPOUT_PYTHON_EXECUTABLE;
  if (const char* p = std::getenv("KEEPOUT_PYTHON_EXECUTABLE"); p != nullptr && *p != '\0') python = p;
  if (python.empty()) {
    fmt::print(stderr, "keepout experiment --agent: this keepout was built without its Python module, which runs "
                       "Python learners (apt-get install pybind11-dev python3-dev python3-numpy, then rebuild; "
                       "docs/PYTHON.md)\n");
    std::exit(2);
  }
  const std::filesystem::path dir = self_dir(argv[0]);
  for (const std::filesystem::path& p : {dir / "python", dir / ".." / KEEPOUT_INSTALL_PYTHONDIR}) {
    std::error_code ec;
    if (!std::filesystem::exists(p / "keepout" / "__init__.py", ec)) continue;
    const char* old = std::getenv("PYTHONPATH");
    const std::string path = p.lexically_normal().string() + (old && *old ? ":" + std::string(old) : "");
    ::setenv("PYTHONPATH", path.c_str(), 1);
    break;
  }
  std::vector<std::string> words = {python, "-m", "keepout.experiment"};
  for (int i = 2; i < argc; ++i) words.emplace_back(argv[i]);
  std::vector<char*> args;
  for (std::string& w : words) args.push_back(w.data());
  args.push_back(nullptr);
  ::execvp(python.c_str(), args.data());
  fmt::print(stderr, "keepout experiment --agent: {} cannot be run ({}): Python learners run in the Python the "
                     "module was built for; set KEEPOUT_PYTHON_EXECUTABLE to another (docs/PYTHON.md)\n",
             python, std::strerror(errno));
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
