// an experiment run as `keepout experiment` runs it: its plan, its database,
// the progress, the results table and its JSON (the command line and Python's
// keepout.experiment both run jobs through here)
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <tuple>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <nlohmann/json.hpp>

#include "keepout/experiment.h"

namespace keepout {

namespace {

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

}  // namespace

Plan plan_job(const ExperimentJob& job) {
  ConfigBuilder builder;
  if (job.external) {
    std::vector<std::string> names;
    for (const auto& [name, _] : *job.external) names.push_back(name);
    builder.external_agents(std::move(names));
  }
  builder.file(job.file);
  for (const auto& c : job.configs) builder.file(c);
  for (const auto& s : job.sets) builder.set(s);
  Plan plan = plan_experiment(builder, job.quick, job.external);
  if (!job.shard.empty()) std::tie(plan.shard, plan.shards) = parse_shard(job.shard);
  return plan;
}

std::string default_db(const Plan& plan, const ExperimentJob& job) {
  if (!job.db.empty()) return job.db;
  std::string stems;
  for (const auto& c : job.configs) {
    stems += '.';
    stems += std::filesystem::path(c).stem().string();
  }
  const std::string shard = plan.shards > 1 ? fmt::format(".shard-{}-of-{}", plan.shard, plan.shards) : "";
  return fmt::format("results/{}{}{}{}.db", plan.name, stems, job.quick ? ".quick" : "", shard);
}

JobResult run_job(const ExperimentJob& job) {
  JobResult out;
  out.plan = plan_job(job);
  const Plan& plan = out.plan;
  out.db = default_db(plan, job);
  const std::string& db = out.db;
  if (const auto dir = std::filesystem::path(db).parent_path(); !dir.empty()) std::filesystem::create_directories(dir);
  std::error_code ec;
  const bool existed = std::filesystem::exists(db, ec);
  ResultStore store(db);
  const std::int64_t id = store.open_experiment(plan, job.resume);

  const bool tty = isatty(STDERR_FILENO) != 0;
  const auto in_shard =
      std::count_if(plan.runs.begin(), plan.runs.end(), [&](const RunSpec& r) { return plan.in_shard(r); });
  if (!job.json)
    fmt::print("keepout experiment {} ({}{}){}: {} cells x {} seeds = {} runs{}\nresults: {}\n\n", plan.name,
               job.file, job.configs.empty() ? "" : fmt::format(" in the game of {}", fmt::join(job.configs, ", ")),
               job.quick ? ", --quick" : "", plan.cells.size(), plan.seeds, plan.runs.size(),
               plan.shards > 1 ? fmt::format("; shard {}/{}: {} of them (merge the shards with keepout merge)",
                                             plan.shard, plan.shards, in_shard)
                               : "",
               db);
  // what --resume found (the Slurm scripts resume a shard that may not have begun, so a missing database is a note)
  if (job.resume) {
    const int kept = store.finished_count(id);
    const std::string msg =
        !existed ? fmt::format("--resume: {} did not exist: the experiment starts from the beginning\n", db)
                 : fmt::format("--resume: {} of the {} runs are finished and kept; {} to run\n", kept, in_shard,
                               in_shard - kept);
    if (job.json)
      fmt::print(stderr, "keepout experiment: {}", msg);
    else
      fmt::print("{}\n", msg);
  }
  std::fflush(stdout);
  int last_report = -1;
  auto started = std::chrono::steady_clock::now();
  const auto results = run_experiment(plan, job.threads, &store, id, [&](const Progress& p) {
    if (job.interrupt != nullptr && job.interrupt->load()) throw JobInterrupted();
    const auto now = std::chrono::steady_clock::now();
    const bool due = tty || p.done == p.total || std::chrono::duration<double>(now - started).count() > 10.0 ||
                     p.done * 10 / p.total != last_report;
    if (!due) return;
    started = now;
    last_report = p.done * 10 / p.total;
    print_progress(p, tty);
  });
  out.summary = summarize(plan, results);
  fmt::print("{}", job.json ? summary_json(plan, out.summary, db) + "\n" : summary_text(plan, out.summary));
  std::fflush(stdout);
  return out;
}

std::string summary_json(const Plan& plan, std::span<const CellSummary> summary, std::string_view db) {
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
  const nlohmann::ordered_json out = {{"experiment", plan.name},
                                      {"quick", plan.quick},
                                      {"db", db},
                                      {"seeds", plan.seeds},
                                      {"trials", plan.trials},
                                      {"train_trials", plan.train_trials},
                                      {"eval_trials", plan.eval_trials},
                                      {"cells", std::move(cells)}};
  return out.dump(-1, ' ', false, nlohmann::ordered_json::error_handler_t::replace);
}

std::string summary_text(const Plan& plan, std::span<const CellSummary> summary) {
  std::string out;
  const EvalPolicy counted = plan.cells.front().config.learn.evaluation;
  const bool any_other =
      std::any_of(summary.begin(), summary.end(), [](const CellSummary& s) { return s.other_evaluation.n > 0; });
  // a cell with fewer runs than seeds (a shard's) says how many it has
  const bool partial =
      std::any_of(summary.begin(), summary.end(), [&](const CellSummary& s) { return s.attacker.n < plan.seeds; });
  if (partial)
    out += "NOT COMPLETE: the cells below hold only the runs of this shard (the 'runs' column); merge the "
           "shards (keepout merge) for the experiment's results\n\n";
  out += fmt::format("{:<11} {:<22} {:<22} {}{:<13} {:>17} {:>8}  {}{}\n", "protocol", "attacker", "defender",
                     partial ? fmt::format("{:<11}", "runs") : "", "attacker wins", "95% (t, seeds)", "report",
                     any_other ? fmt::format("{:<24}  ", fmt::format("frozen, {}", to_string(other_evaluation(counted))))
                               : "",
                     "");
  for (const CellSummary& s : summary) {
    if (!s.cell->grid.empty() && (&s == &summary.front() || (&s)[-1].cell->grid != s.cell->grid))
      out += grid_text(*s.cell) + "\n";
    const MeanInterval& o = s.other_evaluation;
    const std::string other =
        !any_other ? ""
        : o.n > 0  ? fmt::format("{:<24}  ", fmt::format("{:.3f} [{:.3f}, {:.3f}]", o.mean, bounds(o).lo, bounds(o).hi))
                   : fmt::format("{:<24}  ", "");
    const bool none = s.attacker.n == 0;
    out += fmt::format("{:<11} {:<22} {:<22} {}{:>13} {:>17} {:>8}  {}{}\n", to_string(s.cell->protocol),
                       s.cell->attacker, s.cell->defender,
                       partial ? fmt::format("{:<11}", fmt::format("{} of {}", s.attacker.n, plan.seeds)) : "",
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
    note += p == Protocol::kOnline
                ? fmt::format("; online: {} trials a run from scratch", plan.trials)
                : fmt::format("; train-eval: {} learning trials, then {} frozen (learners: {}; then {} more, {})",
                              plan.train_trials, plan.eval_trials, to_string(counted), plan.eval_trials,
                              to_string(other_evaluation(counted)));
  if (!e.report_attacker_wins.empty())
    note += fmt::format(". 'report' is the report's figure (one run of {} trials); z compares the two",
                        e.report_trials);
  out += note + ".\n";
  return out;
}

}  // namespace keepout
