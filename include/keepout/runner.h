// experiment's runner: an experiment planned from its config (cells, runs,
// seeds), each run executed from scratch, the plan run on a thread pool into a
// ResultStore (store.h), and the per-cell summaries. Deterministic: a run's
// results depend on its cell's config and its seed, not on the threads.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <limits>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "keepout/config.h"
#include "keepout/match.h"
#include "keepout/stats.h"

namespace keepout {

class ResultStore;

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
  // cell's cost); the shards' databases are merged by ResultStore::merge
  int shard = 0, shards = 1;
  bool in_shard(const RunSpec& r) const { return r.index % shards == shard; }
  // agents of the embedding program a pairing may name (keepout.experiment's
  // Python learners); null: keepout's own only
  std::shared_ptr<const ExternalAgents> external;
};

// "i/N" with 0 <= i < N as the shard (i, N); throws std::invalid_argument saying what is wrong
std::pair<int, int> parse_shard(std::string_view text);

// expands the experiment of `builder` (pairings x protocols x grid x seeds);
// every grid point's config is built, so a bad point fails before anything runs
// (and external's names beside keepout's own, each checked by check_external_name)
Plan plan_experiment(const ConfigBuilder& builder, bool quick,
                     std::shared_ptr<const ExternalAgents> external = nullptr);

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

// what run_experiment's workers did, counted as it happened: the runs they
// started, and of those the runs that finished, that gave up when asked to
// stop and that threw; and how many had started and finished when the first
// failure was seen (-1: none was). A run starts, and a failure is recorded,
// under one lock, so every run either started before the failure or never
// started; a cancellation is checked by these counts, not by how long it took
struct RunCounts {
  int started = 0, finished = 0, cancelled = 0, failed = 0;
  int started_at_failure = -1, finished_at_failure = -1;
};

// runs the plan's unfinished runs on `threads` threads (0: all cores), saving
// each as it finishes; returns every run's result, in plan order. `store` may
// be null (nothing is kept); it is read and written on the calling thread
// only, and `progress` is called there, after each run is saved. The first
// failure on any thread (a run, the store, the progress callback) stops every
// worker at its next trial, and the exception leaves once they have stopped;
// the runs saved before it stay saved: no run starts after the failure, and
// at most the runs under way (one a worker) finish. `counts`, when given, is
// filled in once the workers have stopped, whether it returns or throws.
std::vector<RunResult> run_experiment(const Plan& plan, int threads, ResultStore* store,
                                      std::int64_t experiment,
                                      const std::function<void(const Progress&)>& progress = {},
                                      RunCounts* counts = nullptr);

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

// --- an experiment run as `keepout experiment` runs it ---------------------------

// what `keepout experiment FILE` is asked (its options but --slurm and --status)
struct ExperimentJob {
  std::string file;
  std::vector<std::string> configs;  // game configs applied over the file
  std::vector<std::string> sets;     // KEY=VALUE overrides
  bool quick = false, json = false, resume = false;
  std::string db;     // empty: default_db
  std::string shard;  // "i/N" or empty
  int threads = 0;
  std::shared_ptr<const ExternalAgents> external;  // the embedding program's agents
  // when given and set (a signal handler of the embedding program's), the job
  // stops after the run that finishes next, as after a failure: the finished
  // runs are kept, and run_job throws JobInterrupted
  const std::atomic<bool>* interrupt = nullptr;
};
struct JobInterrupted : std::runtime_error {
  JobInterrupted() : std::runtime_error("interrupted: the runs finished are kept (--resume goes on)") {}
};
// the plan of a job (its file, configs, sets, shard and external agents)
Plan plan_job(const ExperimentJob& job);
// results/<name>[.<config stems>][.quick][.shard-i-of-N].db
std::string default_db(const Plan& plan, const ExperimentJob& job);
// Runs the job: opens (or resumes) its database, prints the header, progress
// on stderr and the results table (or with json one JSON object) on stdout,
// and returns the per-cell summaries (of the returned plan's cells)
struct JobResult {
  Plan plan;
  std::string db;
  std::vector<CellSummary> summary;
};
JobResult run_job(const ExperimentJob& job);
// the results as `keepout experiment` prints them: the table and its note, or one JSON object
std::string summary_text(const Plan& plan, std::span<const CellSummary> summary);
std::string summary_json(const Plan& plan, std::span<const CellSummary> summary, std::string_view db);

}  // namespace keepout
