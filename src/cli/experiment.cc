// keepout experiment: the report's experiments from config files
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <memory>
#include <tuple>

#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <fmt/ranges.h>

#include "cli.h"

namespace keepout::cli {

namespace {

struct ExperimentArgs {
  ExperimentJob job;
  bool status = false;
  std::vector<std::string> agents;  // --agent: never parsed here (main hands the command to Python first)
  SlurmArgs slurm;
};

int experiment(const ExperimentArgs& a) {
  const Plan plan = plan_job(a.job);
  const std::string db = default_db(plan, a.job);
  if (a.slurm.enabled) return write_slurm(a.slurm, plan, db, a.job.quick);
  if (a.status) return experiment_status(plan, db, a.job.json);
  run_job(a.job);
  return 0;
}

}  // namespace

Action add_experiment(CLI::App& app) {
  auto* sub = app.add_subcommand("experiment", "run an experiment of the report from its config file");
  auto args = std::make_shared<ExperimentArgs>();
  sub->add_option("file", args->job.file, "the experiment's TOML file, e.g. configs/table1.toml")->required();
  sub->add_option("--config", args->job.configs,
                  "a game config applied over the experiment file, e.g. configs/report.toml (repeatable; "
                  "the default database name gets its name: results/<name>.report.db)")
      ->allow_extra_args(false);
  sub->add_option("--agent", args->agents,
                  "a Python learner of yours the pairings can name: NAME=MODULE:FACTORY (repeatable; the "
                  "experiment then runs in Python's keepout.experiment, docs/PYTHON.md)")
      ->type_name("NAME=MODULE:FACTORY")->allow_extra_args(false);
  sub->add_option("--set", args->job.sets, "override one key (repeatable)")->type_name("KEY=VALUE")->allow_extra_args(false);
  sub->add_flag("--quick", args->job.quick, "the same experiment at demo scale (the file's quick_* keys)");
  sub->add_flag("--json", args->job.json, "print the results as one JSON object");
  sub->add_flag("--resume", args->job.resume, "go on with the experiment already in the database, skipping finished runs");
  sub->add_option("--db", args->job.db, "results database (default results/<name>[.quick].db)");
  // more threads than cores only hold more runs in memory at once (the results do not depend on the number)
  const int most = 4 * static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  sub->add_option("--threads", args->job.threads, fmt::format("worker threads (0: every core; at most {}, 4 a core)", most))
      ->check(CLI::Range(0, most))->capture_default_str();
  sub->add_option("--shard", args->job.shard,
                  "run only shard i of N (the runs whose index is i mod N), into its own database (default "
                  "results/<name>[.quick].shard-i-of-N.db); keepout merge combines the shards")
      ->type_name("i/N")
      ->check(CLI::Validator(
          [](std::string& v) {
            try {
              parse_shard(v);
              return std::string();
            } catch (const std::invalid_argument& e) {
              return std::string(e.what());
            }
          },
          "i/N"));
  auto* slurm = sub->add_flag("--slurm", args->slurm.enabled,
                               "write a Slurm job array (a task a shard) and a merge job after it, beside the "
                               "--db database (the merged one), instead of running (docs/CLUSTER.md)");
  slurm->excludes("--shard")->excludes("--resume");
  sub->add_flag("--status", args->status,
                "print how far the experiment has got, in its database and its shards' beside it (runs finished, "
                "shards running or missing); reads only")
      ->excludes("--shard")->excludes("--resume")->excludes(slurm);
  sub->add_option("--shards", args->slurm.shards, "--slurm: the number of shards (array tasks)")
      ->check(at_least(1))->capture_default_str()->needs(slurm);
  sub->add_option("--partition", args->slurm.partition, "--slurm: the partition to run on")->needs(slurm);
  sub->add_option("--time", args->slurm.time, "--slurm: each task's time limit, as sbatch takes it (e.g. 2:00:00)")
      ->needs(slurm);
  sub->add_option("--cpus-per-task", args->slurm.cpus_per_task,
                  fmt::format("--slurm: cores a task (its --threads; at most {})", kMaxCpusPerTask))
      ->check(at_least(1))->capture_default_str()->needs(slurm);
  sub->add_option("--sbatch-option", args->slurm.sbatch_options,
                  "--slurm: one more #SBATCH line in both scripts, e.g. account=X, qos=X, mem=8G, constraint=X "
                  "(repeatable)")
      ->type_name("KEY=VALUE")->allow_extra_args(false)->needs(slurm);
  sub->add_option("--max-parallel", args->slurm.max_parallel, "--slurm: at most this many tasks at once (0: no limit)")
      ->check(at_least(0))->capture_default_str()->needs(slurm);
  sub->add_flag("--force", args->slurm.force, "--slurm: replace the scripts if they exist")->needs(slurm);
  sub->add_flag("--submit", args->slurm.submit, "--slurm: submit both jobs with sbatch and print their ids")->needs(slurm);
  return [sub, args]() { return sub->parsed() ? experiment(*args) : -1; };
}

Action add_merge(CLI::App& app) {
  auto* sub = app.add_subcommand("merge", "combine the databases of an experiment's shards (experiment --shard i/N) into one");
  auto out = std::make_shared<std::string>();
  auto ins = std::make_shared<std::vector<std::string>>();
  sub->add_option("out", *out, "the merged database to write (must not exist)")->required();
  sub->add_option("shards", *ins, "the shards' databases")->required();
  return [sub, out, ins]() {
    if (!sub->parsed()) return -1;
    const ResultStore::MergeReport r = ResultStore::merge(*out, *ins);
    fmt::print("keepout merge: {} runs of {} shards into {}{}\n", r.runs, r.shards, *out,
               r.duplicates > 0 ? fmt::format(" ({} runs found twice, with the same results, taken once)", r.duplicates)
                                : "");
    return 0;
  };
}

}  // namespace keepout::cli
