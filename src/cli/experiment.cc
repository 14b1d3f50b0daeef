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
  std::string file;
  std::vector<std::string> configs;  // game configs applied over the experiment file
  std::vector<std::string> sets;
  bool quick = false;
  bool json = false;
  bool resume = false;
  bool status = false;
  std::string db;
  std::string shard;  // "i/N", or empty for the whole experiment
  int threads = 0;
  SlurmArgs slurm;
};

std::string grid_text(const Cell& c) {
  std::string s;
  for (const auto& g : c.grid) s += (s.empty() ? "" : " ") + g;
  return s;
}

std::string verdict(const CellSummary& s) {
  if (std::isnan(s.report)) return "";
  return std::abs(s.z) > 1.959964 ? fmt::format("differs (z = {:+.1f})", s.z)
                                  : fmt::format("consistent (z = {:+.1f})", s.z);
}

std::string duration(double s) {
  if (s < 100) return fmt::format("{:.0f} s", s);
  if (s < 6000) return fmt::format("{:.0f} min", s / 60);
  return fmt::format("{:.1f} h", s / 3600);
}

void print_progress(const Progress& p, bool tty) {
  const double rate = p.seconds > 0 ? static_cast<double>(p.trials) / p.seconds : 0.0;
  // the ETA is of the trials left to play, not of the runs left: runs differ a hundredfold
  const std::string line =
      fmt::format("  {}/{} runs ({:.0f}% of the trials), {:.0f} trials/s, ETA {}", p.done, p.total,
                  p.work_total > 0 ? 100.0 * static_cast<double>(p.work_done) / static_cast<double>(p.work_total) : 100.0,
                  rate, p.done == p.total ? "0 s" : duration(p.eta_seconds()));
  if (tty)
    fmt::print(stderr, "\r{:<60}{}", line, p.done == p.total ? "\n" : "");
  else
    fmt::print(stderr, "{}\n", line);
}

int experiment(const ExperimentArgs& a) {
  ConfigBuilder builder;
  builder.file(a.file);
  std::string stems;  // results/<name>.<config stems>[.quick].db
  for (const auto& c : a.configs) {
    builder.file(c);
    stems += "." + std::filesystem::path(c).stem().string();
  }
  for (const auto& s : a.sets) builder.set(s);
  Plan plan = plan_experiment(builder, a.quick);
  if (!a.shard.empty()) std::tie(plan.shard, plan.shards) = parse_shard(a.shard);
  const std::string shard_stem = plan.shards > 1 ? fmt::format(".shard-{}-of-{}", plan.shard, plan.shards) : "";
  const std::string db = !a.db.empty() ? a.db
                                       : fmt::format("results/{}{}{}{}.db", plan.name, stems, a.quick ? ".quick" : "",
                                                     shard_stem);
  if (a.slurm.enabled) return write_slurm(a.slurm, plan, db, a.quick);
  if (a.status) return experiment_status(plan, db, a.json);
  if (const auto dir = std::filesystem::path(db).parent_path(); !dir.empty())
    std::filesystem::create_directories(dir);
  std::error_code ec;
  const bool existed = std::filesystem::exists(db, ec);
  ResultStore store(db);
  const std::int64_t id = store.open_experiment(plan, a.resume);

  const bool tty = isatty(STDERR_FILENO) != 0;
  const auto in_shard = std::count_if(plan.runs.begin(), plan.runs.end(), [&](const RunSpec& r) { return plan.in_shard(r); });
  if (!a.json)
    fmt::print("keepout experiment {} ({}{}){}: {} cells x {} seeds = {} runs{}\nresults: {}\n\n", plan.name,
               a.file, a.configs.empty() ? "" : fmt::format(" in the game of {}", fmt::join(a.configs, ", ")),
               a.quick ? ", --quick" : "", plan.cells.size(), plan.seeds, plan.runs.size(),
               plan.shards > 1 ? fmt::format("; shard {}/{}: {} of them (merge the shards with keepout merge)",
                                             plan.shard, plan.shards, in_shard)
                               : "",
               db);
  // what --resume found (the Slurm scripts resume a shard that may not have begun, so a missing database is a note)
  if (a.resume) {
    const int kept = store.finished_count(id);
    const std::string msg =
        !existed ? fmt::format("--resume: {} did not exist: the experiment starts from the beginning\n", db)
                 : fmt::format("--resume: {} of the {} runs are finished and kept; {} to run\n", kept, in_shard,
                               in_shard - kept);
    if (a.json)
      fmt::print(stderr, "keepout experiment: {}", msg);
    else
      fmt::print("{}\n", msg);
  }
  std::fflush(stdout);
  int last_report = -1;
  auto started = std::chrono::steady_clock::now();
  const auto results = run_experiment(plan, a.threads, &store, id, [&](const Progress& p) {
    const auto now = std::chrono::steady_clock::now();
    const bool due = tty || p.done == p.total ||
                     std::chrono::duration<double>(now - started).count() > 10.0 ||
                     p.done * 10 / p.total != last_report;
    if (!due) return;
    started = now;
    last_report = p.done * 10 / p.total;
    print_progress(p, tty);
  });
  const auto summary = summarize(plan, results);

  if (a.json) {
    // through nlohmann, so that a name or a path with a quote or a backslash stays JSON
    nlohmann::ordered_json cells = nlohmann::ordered_json::array();
    for (const CellSummary& s : summary) {
      const auto [lo, hi] = bounds(s.attacker);
      nlohmann::ordered_json c = {{"attacker", s.cell->attacker},
                                  {"defender", s.cell->defender},
                                  {"protocol", to_string(s.cell->protocol)},
                                  {"grid", s.cell->grid},
                                  {"runs", s.attacker.n},
                                  {"planned_runs", plan.seeds},
                                  {"complete", s.attacker.n >= plan.seeds},
                                  {"trials", s.total.trials},
                                  {"attacker_win_mean", s.attacker.mean},
                                  {"attacker_win_ci95", {lo, hi}},
                                  {"pooled_ci95", {s.pooled.lo, s.pooled.hi}},
                                  {"defender_win_mean", 1.0 - s.attacker.mean},
                                  {"impeded", s.total.impeded},
                                  {"timeouts", s.total.timeouts},
                                  {"mean_trial_seconds", s.total.mean_trial_seconds()}};
      if (!std::isnan(s.report)) {
        c["report"] = s.report;
        c["z"] = s.z;
      }
      if (s.other_evaluation.n > 0) {
        c["evaluation"] = to_string(s.cell->config.learn.evaluation);
        c["other_evaluation"] = {{"policy", to_string(other_evaluation(s.cell->config.learn.evaluation))},
                                 {"attacker_win_mean", s.other_evaluation.mean},
                                 {"attacker_win_ci95", {bounds(s.other_evaluation).lo, bounds(s.other_evaluation).hi}}};
      }
      cells.push_back(std::move(c));
    }
    const nlohmann::ordered_json out = {{"experiment", plan.name}, {"quick", a.quick},   {"db", db},
                                        {"seeds", plan.seeds},     {"trials", plan.trials},
                                        {"train_trials", plan.train_trials}, {"eval_trials", plan.eval_trials},
                                        {"cells", std::move(cells)}};
    fmt::print("{}\n", out.dump());
    return 0;
  }
  const EvalPolicy counted = plan.cells.front().config.learn.evaluation;
  const bool any_other = std::any_of(summary.begin(), summary.end(),
                                     [](const CellSummary& s) { return s.other_evaluation.n > 0; });
  // a cell with fewer runs than seeds (a shard's) says how many it has
  const bool partial = std::any_of(summary.begin(), summary.end(),
                                   [&](const CellSummary& s) { return s.attacker.n < plan.seeds; });
  if (partial)
    fmt::print("NOT COMPLETE: the cells below hold only the runs of this shard (the 'runs' column); merge the "
               "shards (keepout merge) for the experiment's results\n\n");
  fmt::print("{:<11} {:<22} {:<22} {}{:<13} {:>17} {:>8}  {}{}\n", "protocol", "attacker", "defender",
             partial ? fmt::format("{:<11}", "runs") : "", "attacker wins", "95% (t, seeds)", "report",
             any_other ? fmt::format("{:<24}  ", fmt::format("frozen, {}", to_string(other_evaluation(counted)))) : "",
             "");
  for (const CellSummary& s : summary) {
    if (!s.cell->grid.empty() && (&s == &summary.front() || (&s)[-1].cell->grid != s.cell->grid))
      fmt::print("{}\n", grid_text(*s.cell));
    const MeanInterval& o = s.other_evaluation;
    const std::string other =
        !any_other ? ""
        : o.n > 0  ? fmt::format("{:<24}  ", fmt::format("{:.3f} [{:.3f}, {:.3f}]", o.mean, bounds(o).lo,
                                                          bounds(o).hi))
                   : fmt::format("{:<24}  ", "");
    const bool none = s.attacker.n == 0;
    fmt::print("{:<11} {:<22} {:<22} {}{:>13} {:>17} {:>8}  {}{}\n", to_string(s.cell->protocol), s.cell->attacker,
               s.cell->defender, partial ? fmt::format("{:<11}", fmt::format("{} of {}", s.attacker.n, plan.seeds)) : "",
               none ? "-" : fmt::format("{:.3f}", s.attacker.mean),
               none ? "-" : fmt::format("[{:.3f}, {:.3f}]", bounds(s.attacker).lo, bounds(s.attacker).hi),
               std::isnan(s.report) ? "" : fmt::format("{:.2f}", s.report), other, verdict(s));
  }
  const ExperimentConfig& e = plan.cells.front().config.experiment;
  std::string note = partial ? fmt::format("\nattacker win fraction: mean over the cell's runs in this database (of "
                                           "{} seeds) with its 95% Student-t interval", plan.seeds)
                             : fmt::format("\nattacker win fraction: mean over {} seeds with its 95% Student-t interval",
                                           plan.seeds);
  for (const auto& p : e.protocols)
    note += p == Protocol::kOnline ? fmt::format("; online: {} trials a run from scratch", plan.trials)
                          : fmt::format("; train-eval: {} learning trials, then {} frozen (learners: {}; "
                                        "then {} more, {})", plan.train_trials, plan.eval_trials, to_string(counted),
                                        plan.eval_trials, to_string(other_evaluation(counted)));
  if (!e.report_attacker_wins.empty())
    note += fmt::format(". 'report' is the report's figure (one run of {} trials); z compares the two",
                        e.report_trials);
  fmt::print("{}.\n", note);
  return 0;
}

}  // namespace

Action add_experiment(CLI::App& app) {
  auto* sub = app.add_subcommand("experiment", "run an experiment of the report from its config file");
  auto args = std::make_shared<ExperimentArgs>();
  sub->add_option("file", args->file, "the experiment's TOML file, e.g. configs/table1.toml")->required();
  sub->add_option("--config", args->configs,
                  "a game config applied over the experiment file, e.g. configs/report.toml (repeatable; "
                  "the default database name gets its name: results/<name>.report.db)")
      ->allow_extra_args(false);
  sub->add_option("--set", args->sets, "override one key (repeatable)")->type_name("KEY=VALUE")->allow_extra_args(false);
  sub->add_flag("--quick", args->quick, "the same experiment at demo scale (the file's quick_* keys)");
  sub->add_flag("--json", args->json, "print the results as one JSON object");
  sub->add_flag("--resume", args->resume, "go on with the experiment already in the database, skipping finished runs");
  sub->add_option("--db", args->db, "results database (default results/<name>[.quick].db)");
  // more threads than cores only hold more runs in memory at once (the results do not depend on the number)
  const int most = 4 * static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  sub->add_option("--threads", args->threads, fmt::format("worker threads (0: every core; at most {}, 4 a core)", most))
      ->check(CLI::Range(0, most))->capture_default_str();
  sub->add_option("--shard", args->shard,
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
