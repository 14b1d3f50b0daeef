#include <cstdio>
#include <exception>

#include <fmt/format.h>

#include "cli.h"

int main(int argc, char** argv) {
  using namespace keepout::cli;
  run_robot_tool_if_asked(argc, argv);
  run_python_experiment_if_asked(argc, argv);
  CLI::App app{"keepout: simultaneous multi-agent learning in the robot game Keepout"};
  app.require_subcommand(1);
  app.set_version_flag("--version", [] { return fmt::format("keepout {} (commit {})", KEEPOUT_VERSION, keepout::git_commit()); },
                       "print the version and the git commit it was built from");
  const Action actions[] = {add_experiment(app), add_export(app), add_merge(app), add_plot(app),
                            add_play(app),       add_train(app),  add_challenge(app), add_oracle(app),
                            add_matrix(app),     add_tiles(app),  add_config(app),
                            add_render(app),     add_view(app),   add_bench(app),
                            add_nxt(app),        add_ssl(app),    add_fit(app),      add_completion(app)};
  add_robot_tool_help(app);
  return run_app(app, argc, argv, actions);
}
