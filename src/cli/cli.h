// the keepout command: each subcommand registers itself on the app
#pragma once

#include <cstdio>
#include <functional>
#include <istream>
#include <span>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "keepout/experiment.h"

namespace keepout::cli {

// --config FILE and --set KEY=VALUE, shared by every subcommand that runs the game
struct ConfigArgs {
  std::string file;
  std::vector<std::string> sets;

  void add_to(CLI::App& app);
  Config build() const;
};

// experiment --slurm: the job array of shards and the merge job (slurm.cc)
struct SlurmArgs {
  bool enabled = false;
  int shards = 10;
  std::string partition, time;
  int cpus_per_task = 2;
  int max_parallel = 0;  // 0: as many tasks at once as Slurm gives
  bool submit = false;
  bool force = false;  // replace scripts that exist
  std::vector<std::string> sbatch_options;  // KEY=VALUE: an #SBATCH --KEY=VALUE line in both scripts
};
// the most threads a Slurm task is given (--cpus-per-task, its --threads)
inline constexpr int kMaxCpusPerTask = 256;
// writes the two scripts beside `db` (the merged database) and, with submit,
// submits them; the exit code
int write_slurm(const SlurmArgs& s, const Plan& plan, const std::string& db, bool quick);
// experiment --status: the runs finished, running and missing in `db` and in
// the databases of its shards beside it (status.cc); reads only
int experiment_status(const Plan& plan, const std::string& db, bool json);

// each returns the action to run when its subcommand was chosen; it returns
// the process exit code
using Action = std::function<int()>;
Action add_play(CLI::App& app);
Action add_config(CLI::App& app);
Action add_train(CLI::App& app);
Action add_tiles(CLI::App& app);
Action add_matrix(CLI::App& app);
Action add_experiment(CLI::App& app);
Action add_merge(CLI::App& app);
Action add_export(CLI::App& app);
Action add_plot(CLI::App& app);
Action add_challenge(CLI::App& app);
Action add_oracle(CLI::App& app);
Action add_render(CLI::App& app);
Action add_bench(CLI::App& app);
Action add_view(CLI::App& app);  // the SDL2 viewer, or a message saying it was not built
Action add_nxt(CLI::App& app);   // keepout nxt encode / decode
Action add_ssl(CLI::App& app);   // keepout ssl encode / decode (built with protobuf)
Action add_fit(CLI::App& app);   // keepout fit: a rig's game from robot session logs
// keepout track and keepout robot live in a second binary, keepout-robot,
// built when OpenCV is found, so that keepout itself does not load OpenCV's
// ~280 shared libraries at every start; keepout runs it for these two
Action add_track(CLI::App& app);  // the tracker alone
Action add_robot(CLI::App& app);  // the closed loop on robots
Action add_transfer(CLI::App& app);  // the same pairing on the robots and in the simulator
// in keepout: if argv[1] is track or robot, replaces the process with
// keepout-robot (beside keepout) and does not return; else returns
void run_robot_tool_if_asked(int argc, char** argv);
// keepout experiment ... --agent NAME=module:factory: replaces this process by
// `python -m keepout.experiment ...` (its Python learners live there); returns
// when --agent is not given
void run_python_experiment_if_asked(int argc, char** argv);
// in keepout: help entries for the two, so that keepout --help lists them
void add_robot_tool_help(CLI::App& app);

// parses, runs the chosen subcommand's action and returns the exit code: 2
// for a usage or config error, 1 for another error, each with a message on
// stderr (kExitStatusHelp, the end of every --help, lists them)
inline constexpr const char* kExitStatusHelp =
    "Exit status: 0 done; 2 a usage or config error (for tiles, nxt and ssl also a bad input\n"
    "line, after the other lines are answered); 1 any other error (a file that cannot be read\n"
    "or written, a run that failed). Every error message starts with 'keepout:'.";
int run_app(CLI::App& app, int argc, char** argv, std::span<const Action> actions);

// an integer option's check: at least `min` (CLI11's PositiveNumber prints
// the largest double, 309 digits, as its bound)
CLI::Validator at_least(std::int64_t min);

// the line readers behind keepout tiles, keepout nxt and keepout ssl, on any streams (the
// fuzzers call them): JSON lines in, one output line per input line
struct TilesArgs {
  int tilings = 16;
  std::uint32_t iht = 4096;
  std::uint32_t hashed = 0;
  std::vector<int> wrap;
};
int tiles_lines(const TilesArgs& a, std::istream& in, std::FILE* out, std::FILE* err);
int nxt_lines(bool decode, std::istream& in, std::FILE* out, std::FILE* err);
int ssl_lines(bool decode, std::istream& in, std::FILE* out, std::FILE* err);

// keepout completion (completion.cc): the bash script, from the command tree
Action add_completion(CLI::App& app);
// the table of the script for `app` and its subcommands, whose command line
// so far is `path` ("keepout", "keepout nxt")
std::string completion_table(const CLI::App& app, const std::string& path);
// the words the script offers after this option (besides those of an IsMember check)
CLI::Option* complete_with(CLI::Option* opt, std::vector<std::string> words);

// the names of a names.h table, for CLI::IsMember
template <class E, std::size_t N>
std::vector<std::string> table_names(const Name<E> (&table)[N]) {
  std::vector<std::string> out;
  for (const auto& [name, value] : table) out.emplace_back(name);
  return out;
}

// the agent names for help texts, and for completion (those without a parameter)
std::string agent_list();
std::vector<std::string> agent_words();

}  // namespace keepout::cli
