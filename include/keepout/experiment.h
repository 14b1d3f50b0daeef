// experiment: configuration files, statistics, and what runs write (replays).
#pragma once

#include <array>
#include <cstdint>
#include <fstream>
#include <memory>
#include <functional>
#include <limits>
#include <span>
#include <map>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "keepout/env.h"
#include "keepout/learn.h"

struct sqlite3;

namespace keepout {

// --- configuration -----------------------------------------------------------

// what `keepout experiment` runs: every pairing under every protocol at every
// point of the sweep grid, `seeds` independent runs each
struct ExperimentConfig {
  std::string name = "experiment";
  std::int64_t seed = 1;
  int seeds = 10;
  // "online": `trials` trials from scratch, all counted (the report's protocol);
  // "train-eval": `train_trials` learning, then `eval_trials` frozen, the latter counted
  std::vector<std::string> protocols = {"online"};
  std::vector<std::string> pairings = {"random:random"};  // "attacker:defender" (split_pairing)
  int trials = 150;
  int train_trials = 20000;
  int eval_trials = 2000;
  int block = 50;  // trials per row of the learning curve
  // the report's attacker win fraction for each pairing (nan: none) and its trial count
  std::vector<double> report_attacker_wins;
  int report_trials = 150;
  // when not empty, the report's figures apply only at grid points holding this
  // "key=value" (as `keepout experiment` prints it), e.g. "reward.kind='shaped'"
  std::string report_grid;
  // --quick: the same experiment at demo scale
  int quick_seeds = 4;
  int quick_trials = 150;
  int quick_train_trials = 2000;
  int quick_eval_trials = 500;
};

// one axis of a sweep: a config key and the values (TOML text) it takes
struct SweepAxis {
  std::string key;
  std::vector<std::string> values;
};

// everything a run is made from
struct Config {
  GameConfig game;
  LearnConfig learn;
  ExperimentConfig experiment;
  std::vector<SweepAxis> sweep;  // the grid is their Cartesian product, in this order
};

// a bad config: the message names the file, line and column (or --set), the
// key, and what is allowed
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Builds a Config from the defaults, then TOML files and --set overrides in the
// order given; every key is checked for existence and type as it is read, and
// the whole config for consistency by build().
class ConfigBuilder {
 public:
  ConfigBuilder& file(const std::string& path);
  ConfigBuilder& text(std::string_view toml, std::string_view source_name);
  // "dotted.key=value", value in TOML syntax; a bare word is taken as a string
  ConfigBuilder& set(std::string_view assignment);
  Config build() const;
  // where a key was set ("file:line:col" or "--set k=v"), "" for a default
  std::string source_of(std::string_view key) const;

 private:
  Config cfg_;
  std::map<std::string, std::string, std::less<>> where_;  // key -> "file:line:col"
};

// the full effective config as TOML, every key with its value and meaning
std::string dump_config(const Config& cfg);

// every dotted key the config files know, in dump order
std::vector<std::string> config_keys();

// --- statistics --------------------------------------------------------------

// the mean of samples with its 95% Student-t interval (half width 0 for one sample)
struct MeanInterval {
  double mean = 0.0;
  double half_width = 0.0;
  int n = 0;
};
MeanInterval mean_interval(std::span<const double> samples);
// mean -+ half width, clamped to what the quantity can take ([0, 1] for a
// fraction: a t interval of win fractions may otherwise leave it)
struct Interval;
Interval bounds(const MeanInterval& m, double lo = 0.0, double hi = 1.0);
// Student's t quantile for a two-sided 95% interval
double t_quantile_975(int degrees_of_freedom);

struct Interval {
  double lo = 0.0;
  double hi = 0.0;
};

// the Wilson score interval for `successes` out of `n`, 95% by default
Interval wilson(std::int64_t successes, std::int64_t n, double z = 1.959963984540054);

// outcome counts of a series of trials
struct WinTable {
  std::int64_t trials = 0;
  std::int64_t attacker_wins = 0;
  std::int64_t impeded = 0;
  std::int64_t timeouts = 0;
  double total_seconds = 0.0;  // simulated time, summed over trials

  void add(const TrialResult& r);
  std::int64_t defender_wins() const { return impeded + timeouts; }
  double fraction(std::int64_t count) const {
    return trials > 0 ? static_cast<double>(count) / static_cast<double>(trials) : 0.0;
  }
  double mean_trial_seconds() const {
    return trials > 0 ? total_seconds / static_cast<double>(trials) : 0.0;
  }
};

// --- experiments -------------------------------------------------------------

// "attacker:defender" as its two agent names. Either may be ckpt:PATH: a
// defender checkpoint starts at ":ckpt:" ("random:ckpt:d.ckpt",
// "ckpt:a.ckpt:ckpt:d.ckpt"); else an attacker checkpoint ends at the last
// colon ("ckpt:a.ckpt:random"); else the first colon splits. Throws
// std::invalid_argument when a name is empty or there is no colon.
std::pair<std::string, std::string> split_pairing(std::string_view pairing);

// one pairing under one protocol at one grid point: the unit results are grouped by
struct Cell {
  int index = 0;
  std::string attacker;
  std::string defender;
  std::string protocol;           // "online" or "train-eval"
  std::vector<std::string> grid;  // "key=value" for each sweep axis
  Config config;                  // with the grid point applied
};

// one independent run of a cell
struct RunSpec {
  int index = 0;  // position in the plan: its seed is derive_seed(experiment seed, index)
  int cell = 0;
  int seed_index = 0;
  std::uint64_t seed = 0;
};

struct Plan {
  std::string name;
  bool quick = false;
  int seeds = 0, trials = 0, train_trials = 0, eval_trials = 0, block = 0;
  std::vector<Cell> cells;
  std::vector<RunSpec> runs;  // cell-major, seed-minor
  std::string config_toml;    // the full effective config, for the record
};

// expands the experiment of `builder` (pairings x protocols x grid x seeds);
// every grid point's config is built, so a bad point fails before anything runs
Plan plan_experiment(const ConfigBuilder& builder, bool quick);

struct Block {
  std::string phase;  // "online", "train" or "eval"
  int index = 0;
  int first_trial = 0;
  WinTable table;
  // summed over the block's trials and over the team's agents (team_return)
  double attacker_return = 0.0;
  double defender_return = 0.0;
};

struct RunResult {
  int run = -1;
  WinTable counted;  // the trials the protocol counts (online: all; train-eval: eval)
  double attacker_return = 0.0;
  double defender_return = 0.0;
  std::vector<Block> blocks;
};

// one run, from scratch; deterministic in (cell config, run seed)
RunResult execute_run(const Plan& plan, const RunSpec& run);

// the SQLite results database: experiment metadata, one row per run and per block
// kWrite: an experiment's store; a new file gets keepout's tables, an
// existing one must be keepout's (or an empty SQLite file), and one writer at
// a time holds it (a second gets a clear error, not SQLite's). kRead: export
// and plot; opened read-only, never written, refused unless it is a keepout
// database that SQLite finds sound.
enum class StoreAccess { kWrite, kRead };

class ResultStore {
 public:
  explicit ResultStore(const std::string& path, StoreAccess access = StoreAccess::kWrite);
  ~ResultStore();
  ResultStore(const ResultStore&) = delete;
  ResultStore& operator=(const ResultStore&) = delete;

  // the experiment's id. A new database gets the plan; an existing one must
  // hold the same experiment and then only `resume` may go on with it
  std::int64_t open_experiment(const Plan& plan, bool resume);
  std::vector<RunResult> finished(std::int64_t experiment) const;
  void save(std::int64_t experiment, const Plan& plan, const RunResult& result);  // one transaction
  const std::string& path() const { return path_; }
  ::sqlite3* handle() const { return db_; }

 private:
  std::string path_;
  ::sqlite3* db_ = nullptr;
  int lock_fd_ = -1;  // kWrite: the file, flock()ed while this store is open
};

struct Progress {
  int done = 0;
  int total = 0;
  std::int64_t trials = 0;
  double seconds = 0.0;
};

// runs the plan's unfinished runs on `threads` threads (0: all cores), saving
// each as it finishes; returns every run's result, in plan order
std::vector<RunResult> run_experiment(const Plan& plan, int threads, ResultStore* store,
                                      std::int64_t experiment,
                                      const std::function<void(const Progress&)>& progress = {});

// per-cell summary: mean of the runs' attacker win fractions with its t
// interval, and the pooled Wilson interval
struct CellSummary {
  const Cell* cell = nullptr;
  MeanInterval attacker;
  Interval pooled;
  WinTable total;
  double report = std::numeric_limits<double>::quiet_NaN();  // the report's figure, if any
  double z = 0.0;  // (ours - report) / combined standard error
  // train-eval cells with a learner: the same frozen learners under the other
  // evaluation policy (other_evaluation of the cell's); n = 0 when not played
  MeanInterval other_evaluation;
};
// the evaluation policy that is not e, and the name of the phase it is played in
EvalPolicy other_evaluation(EvalPolicy e);
std::string eval_phase(EvalPolicy e);
std::vector<CellSummary> summarize(const Plan& plan, std::span<const RunResult> results);

// --- files -------------------------------------------------------------------

// Where an output named `path` is written. Symbolic links are followed to the
// file they name. A regular file (or a new one) is written to a temporary
// beside it and renamed over it; anything else that exists (a device such as
// /dev/null or /dev/full, a FIFO, a terminal) is written through, as a shell
// redirection would, and never replaced. A directory is refused.
struct OutputTarget {
  std::string path;      // the file that is finally written (links resolved)
  bool through = false;  // write straight into it: it is not a regular file
};
OutputTarget output_target(const std::string& path);
// a name beside `path` for its temporary, distinct for every call in every
// process (pid and a counter), ending in `ext` (".png" for tools that choose a
// format by the name)
std::string temporary_beside(const std::string& path, std::string_view ext = "");
// fsync `tmp`, rename it to `path` and fsync the directory; throws naming both
void publish(const std::string& tmp, const std::string& path);

// The whole of a file that keepout reads (a config, a checkpoint): errors
// name the file and say what it is not ("is a directory, not a config file"),
// why it cannot be read, or that it is larger than max_bytes.
std::string read_input_file(const std::string& path, std::string_view what, std::size_t max_bytes);
// one line of a stream of lines (a replay, JSON lines on stdin), without its
// newline; false at the end. A line longer than max_bytes is refused, naming
// `where`, before it is all held in memory.
bool read_bounded_line(std::istream& in, std::string& line, std::size_t max_bytes, std::string_view where);
inline constexpr std::size_t kMaxLineBytes = std::size_t{16} << 20;        // 16 MiB
inline constexpr std::size_t kMaxConfigBytes = std::size_t{16} << 20;      // 16 MiB
inline constexpr std::size_t kMaxCheckpointBytes = std::size_t{4} << 30;  // 4 GiB

// A file that appears under its name only when commit() succeeds: it is
// written to a temporary beside it and renamed, so an interrupted run never
// leaves a half-written file under the real name (see OutputTarget for links
// and special files). Errors name the file and the system's reason.
class AtomicFile {
 public:
  explicit AtomicFile(std::string path);
  ~AtomicFile();  // removes the temporary unless committed
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  std::ostream& stream() { return out_; }
  // flush and fsync, so that only the rename is left; commit() does it if not done
  void prepare();
  void commit();  // prepare, rename; throws std::runtime_error naming the file

 private:
  std::string path_;  // as given, for messages
  OutputTarget target_;
  std::string tmp_;   // empty when writing through
  std::ofstream out_;
  bool prepared_ = false;
  bool committed_ = false;
};

// --- agents and checkpoints on disk -----------------------------------------

// writes the agent's checkpoint atomically (temporary, fsync, rename)
void save_checkpoint(const LearningAgent& agent, const std::string& path);
// reads one; errors name the file and what is wrong with it
Checkpoint read_checkpoint(const std::string& path);

// An agent from a command-line name: random, heuristic, grawolf, pg, sarsa, or
// ckpt:PATH, a saved learner (frozen unless `learning`; then its settings
// must be those of cfg, or the load fails naming what differs). The role and
// the number of actions must match the checkpoint's.
std::unique_ptr<Agent> load_agent(std::string_view spec, Role role, const Config& cfg,
                                  std::uint64_t seed, bool learning = false);

// A replay read back: the header's settings and every trial's frames (one per
// tick, from tick 0). A malformed line fails with the file, the line number
// and what was wrong; a last trial cut short is kept, with a warning.
struct Replay {
  struct Robot {
    Role role = Role::kAttacker;
    Vec2 pos, vel;
    int action = -1;
    Vec2 target;
    bool impeded = false;  // an attacker that left play
  };
  struct Frame {
    std::int64_t tick = 0;
    double time_s = 0.0;
    std::vector<Robot> robots;
  };
  struct Trial {
    int index = 0;
    std::vector<Frame> frames;
    std::string outcome;  // empty when the file ends inside the trial
  };
  SimConfig sim;
  ActionConfig actions;
  std::vector<Trial> trials;
  std::vector<std::string> warnings;
};
Replay read_replay(const std::string& path);
// the same from a stream; `path` names it in messages
Replay read_replay(std::istream& in, const std::string& path);

// An attacker and a defender by name, their Trial and the generator of start
// positions, all from one seed: stream 0 of it for the start positions, 1 for
// the attacker, 2 for the defender. Every command that plays uses this, so a
// seed means the same run everywhere.
// Seeds: the start positions use stream 0 of the seed; attacker i stream
// 1 + 2i, defender i stream 2 + 2i (so 1 v 1 uses 1 and 2).
struct Match {
  Match(const Config& cfg, std::string_view attacker_spec, std::string_view defender_spec, std::uint64_t seed,
        bool learning = false);
  Match(const Match&) = delete;
  Match& operator=(const Match&) = delete;

  const TrialResult& run(TrialObserver* observer = nullptr) { return trial.run(rng, observer); }
  // member i of each team (attackers are robots 0..n-1, defenders the rest)
  Agent& attacker(int i = 0) const { return *members[static_cast<std::size_t>(i)]; }
  Agent& defender(int i = 0) const { return *members[static_cast<std::size_t>(attackers + i)]; }

  int attackers;
  std::vector<std::unique_ptr<Agent>> members;
  std::vector<Agent*> agents;
  Trial trial;
  Rng rng;
};

// The hindsight oracle: a ceiling of a kind for one role against a fixed
// opponent. For each of `trials` starts, every route of a grid x grid lattice
// of via points over the arena is played against the same opponent with the
// same future (remade from the same seed for every route), and the trial counts
// as won when any route wins. An attacker's route is its via point, then the
// ball; a defender's is its via point, where it waits; the direct route (the
// attacker straight at the ball, the defender where it starts) is played first.
// Knowing the opponent's future, it is an upper bound on what routes of this
// kind could win, not a policy. The opponent must not learn (random, still,
// heuristic, fixed:K); 1 v 1 only. Trial i starts from derive_seed(seed, 2i),
// its opponent is seeded derive_seed(seed, 2i + 1).
struct OracleResult {
  int trials = 0;
  int routes = 0;                     // a trial's candidates, the direct one included
  std::int64_t oracle_wins = 0;       // trials that some route won for the role
  std::int64_t direct_wins = 0;       // trials the direct route won
  std::int64_t routes_played = 0;     // until the first win of each trial
};
OracleResult hindsight_oracle(const Config& cfg, Role role, std::string_view opponent, std::uint64_t seed,
                              int trials, int grid);

// Writes a replay as JSON lines: a header with the arena, then per trial one
// object per tick (time, positions, velocities, chosen actions and their
// points) and an outcome line. Format in docs/MODEL.md.
class ReplayWriter final : public TrialObserver {
 public:
  explicit ReplayWriter(std::ostream& out) : out_(out) {}
  void on_start(const Trial& trial) override;
  void on_tick(const Trial& trial) override;
  void on_end(const Trial& trial) override;

 private:
  std::ostream& out_;
  int trial_ = -1;
  bool header_written_ = false;
  std::string line_;
};

}  // namespace keepout
