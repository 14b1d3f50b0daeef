// experiment: experiments planned from a config and run on a thread pool,
// their SQLite store and summaries; agents from checkpoints on disk, Match and
// the hindsight oracle. Includes the rest of the module: config.h, stats.h,
// files.h and replay.h.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <ostream>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "keepout/config.h"
#include "keepout/env.h"
#include "keepout/files.h"
#include "keepout/learn.h"
#include "keepout/replay.h"
#include "keepout/stats.h"

struct sqlite3;

namespace keepout {

// --- experiments -------------------------------------------------------------

// "attacker:defender" as its two agent names. Either may be ckpt:PATH: a
// defender checkpoint starts at ":ckpt:" ("random:ckpt:d.ckpt",
// "ckpt:a.ckpt:ckpt:d.ckpt"); else an attacker checkpoint ends at the last
// colon ("ckpt:a.ckpt:random"); an attacker fixed:K at the colon after K
// ("fixed:3:random"); else the first colon splits. Throws
// std::invalid_argument when a name is empty or there is no colon.
std::pair<std::string, std::string> split_pairing(std::string_view pairing);

// one pairing under one protocol at one grid point: the unit results are grouped by
struct Cell {
  int index = 0;
  std::string attacker;
  std::string defender;
  Protocol protocol = Protocol::kOnline;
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
  // --shard i/N: this plan runs and stores only shard i of N, the runs whose
  // index is i mod N (interleaved, so that every shard gets a share of every
  // cell's cost); the shards' databases are merged with merge_stores
  int shard = 0, shards = 1;
  bool in_shard(const RunSpec& r) const { return r.index % shards == shard; }
};

// "i/N" with 0 <= i < N as the shard (i, N); throws std::invalid_argument saying what is wrong
std::pair<int, int> parse_shard(std::string_view text);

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

// one run, from scratch; deterministic in (cell config, run seed). With
// `stop`: once *stop is true the run gives up at its next trial, throwing an
// exception of the runner's own that run_experiment catches
RunResult execute_run(const Plan& plan, const RunSpec& run);
RunResult execute_run(const Plan& plan, const RunSpec& run, const std::atomic<bool>* stop);

// the SQLite results database: experiment metadata, one row per run and per block
// kWrite: an experiment's store; a new file gets keepout's tables, an
// existing one must be keepout's (or an empty SQLite file), and one writer at
// a time holds it (a second gets a clear error, not SQLite's). kRead: export
// and plot; opened read-only, never written, refused unless it is a keepout
// database that SQLite finds sound.
enum class StoreAccess { kWrite, kRead };

// the commit this build is of (git rev-parse --short=12, "-dirty" when the
// tracked files differed, "unknown" outside a checkout): stored with every
// experiment, printed by keepout --version
const char* git_commit();

// the CSV files of `keepout export` (and what `keepout plot` reads): the
// experiments, their cells, their runs and blocks (each with its cell), and a
// summary per cell (the mean of the runs' attacker win fractions, its t interval)
enum class ExportTable : std::uint8_t { kExperiments, kCells, kRuns, kBlocks, kSummary };
inline constexpr Name<ExportTable> kExportTableNames[] = {{"experiments", ExportTable::kExperiments},
                                                          {"cells", ExportTable::kCells},
                                                          {"runs", ExportTable::kRuns},
                                                          {"blocks", ExportTable::kBlocks},
                                                          {"summary", ExportTable::kSummary}};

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
  int finished_count(std::int64_t experiment) const;  // without reading them
  void save(std::int64_t experiment, const Plan& plan, const RunResult& result);  // one transaction
  const std::string& path() const { return path_; }

  // the tables `keepout export` writes, as CSV with a header of column names
  // (configs/README.md lists the columns); every experiment of the database
  void export_csv(ExportTable table, std::ostream& out) const;
  // the first experiment's id and config (the TOML that made it), if any
  std::optional<std::pair<std::int64_t, std::string>> first_experiment() const;

  // Combines the databases of an experiment's shards (experiment --shard i/N)
  // into `out`, a new database that export, plot and the summary read as they
  // read the experiment run on one machine. Refuses inputs of another
  // experiment, config, commit or shard count, a run recorded twice with
  // different results, and (naming them) missing runs; the same run twice
  // with the same results is taken once. Nothing is written unless it
  // succeeds (the database is built beside `out` and renamed into place).
  struct MergeReport {
    int runs = 0;        // in the merged database: every run of the plan
    int duplicates = 0;  // runs found in more than one input, with the same results
    int shards = 0;
  };
  static MergeReport merge(const std::string& out, std::span<const std::string> inputs);
  // (shard, shards) of an experiment: (0, 1) for one run whole
  std::pair<int, int> shard_of(std::int64_t experiment) const;

 private:
  std::string path_;
  ::sqlite3* db_ = nullptr;
  int lock_fd_ = -1;  // kWrite: the file, flock()ed while this store is open
};

struct Progress {
  int done = 0;   // runs finished, those kept from before included
  int total = 0;  // runs of the plan (of its shard)
  int kept = 0;   // runs found finished in the database when it started
  std::int64_t trials = 0;  // trials played since it started
  double seconds = 0.0;     // since it started
  // the work, in the trials each run plays by the plan: runs cost what their
  // protocol makes them play (train-eval runs a hundred times an online one's)
  std::int64_t work_done = 0, work_total = 0, work_kept = 0;
  // seconds to go: the time so far per trial of work done since the start,
  // times the trials of work left; 0 before the first run ends
  double eta_seconds() const;
};
// the trials a run plays: online, trials; train-eval, the learning trials and
// the frozen ones twice (the counted policy and the other)
std::int64_t planned_trials(const Plan& plan, const RunSpec& run);

// runs the plan's unfinished runs on `threads` threads (0: all cores), saving
// each as it finishes; returns every run's result, in plan order. `store` may
// be null (nothing is kept); it is read and written on the calling thread
// only, and `progress` is called there, after each run is saved. The first
// failure on any thread (a run, the store, the progress callback) stops every
// worker at its next trial, and the exception leaves once they have stopped;
// the runs saved before it stay saved.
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

// --- agents and checkpoints on disk -----------------------------------------

// writes the agent's checkpoint atomically (temporary, fsync, rename); false,
// writing nothing, for an agent with nothing learned to save
bool save_checkpoint(const Agent& agent, const std::string& path);
// reads one; errors name the file and what is wrong with it
Checkpoint read_checkpoint(const std::string& path);

// An agent from a command-line name: random, heuristic, grawolf, pg, sarsa, or
// ckpt:PATH, a saved learner (frozen unless `learning`; then its settings
// must be those of cfg, or the load fails naming what differs). The role and
// the number of actions must match the checkpoint's.
std::unique_ptr<Agent> load_agent(std::string_view spec, Role role, const Config& cfg,
                                  std::uint64_t seed, bool learning = false);

// --- a match's agents: the one way every command builds them -------------------
//
// Seeds: the start positions use stream 0 of the match's seed; attacker i
// stream 1 + 2i, defender i stream 2 + 2i (so 1 v 1 uses 1 and 2). play,
// train, experiments, challenge, the robot loop and Python all build their
// agents with make_match_agents, so a seed means the same match everywhere.
std::uint64_t match_start_seed(std::uint64_t seed);
std::uint64_t match_agent_seed(std::uint64_t seed, Role role, int member);

// what check_match_agents refuses: `robot` is the robot whose name is at
// fault (attackers first; -1 for the list as a whole), so that a caller can
// name the key it came from (experiment.pairings, robot[i].agent, --attacker)
class MatchError : public std::invalid_argument {
 public:
  MatchError(int robot, const std::string& message) : std::invalid_argument(message), robot_(robot) {}
  int robot() const { return robot_; }

 private:
  int robot_;
};

// Checks a match's agent names, one per robot (attackers first), against the
// name tables without building anything: every name known (fixed:K within
// actions.count), and what the builder cannot honour refused: a team that
// cooperates (cooperation.<role> not independent, two members or more) plays
// one name, and a checkpoint does not go on learning in a team that shares a
// policy or its episodes. Checkpoints themselves are read when built.
void check_match_agents(const Config& cfg, std::span<const std::string> agents, bool learning);

// The agents of a match, one per robot, attackers first (a Trial borrows
// them: keep them alive while it runs). A team whose members all play one
// name is built whole by make_team, so cooperation.* applies; other teams
// (independent only) member by member; ckpt:PATH loads one checkpoint for
// each member. check_match_agents first. Learners, and checkpoints when
// `learning`, remember the game (game_text) they learn in.
std::vector<std::unique_ptr<Agent>> make_match_agents(const Config& cfg, std::span<const std::string> agents,
                                                      std::uint64_t seed, bool learning = false);
// every attacker playing attacker_spec, every defender defender_spec
std::vector<std::unique_ptr<Agent>> make_match_agents(const Config& cfg, std::string_view attacker_spec,
                                                      std::string_view defender_spec, std::uint64_t seed,
                                                      bool learning = false);

// The teams by name (make_match_agents), their Trial and the generator of
// start positions, all from one seed. Owns its agents; the Trial borrows them.
struct Match {
  Match(const Config& cfg, std::string_view attacker_spec, std::string_view defender_spec, std::uint64_t seed,
        bool learning = false);
  // one agent name per robot, attackers first
  Match(const Config& cfg, std::span<const std::string> agents, std::uint64_t seed, bool learning = false);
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

}  // namespace keepout
