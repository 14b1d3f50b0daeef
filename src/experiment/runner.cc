// experiments: the plan, one run, the thread pool, and the summary
#include <algorithm>
#include <charconv>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <thread>
#include <tuple>

#include <fmt/format.h>

#include "keepout/experiment.h"

namespace keepout {

std::pair<std::string, std::string> split_pairing(std::string_view p) {
  std::size_t at = p.find(":ckpt:");  // the colon before a defender checkpoint
  if (at == std::string_view::npos)
    at = p.starts_with("ckpt:")    ? p.rfind(':')
         : p.starts_with("fixed:") ? p.find(':', 6)  // fixed:K's own colon is not the split
                                   : p.find(':');
  if (at == std::string_view::npos || at == 0 || at + 1 >= p.size() || (p.starts_with("ckpt:") && at < 5))
    throw std::invalid_argument(fmt::format("\"{}\" is not \"attacker:defender\"", p));
  std::pair<std::string, std::string> out{std::string(p.substr(0, at)), std::string(p.substr(at + 1))};
  for (const std::string& name : {out.first, out.second})
    if (name.empty() || name == "ckpt:" || name == "ckpt")
      throw std::invalid_argument(fmt::format("\"{}\" is not \"attacker:defender\"", p));
  return out;
}

std::pair<int, int> parse_shard(std::string_view text) {
  const auto slash = text.find('/');
  int i = -1, n = -1;
  const auto whole = [](std::string_view t, int& v) {
    const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
    return ec == std::errc{} && end == t.data() + t.size() && !t.empty();
  };
  if (slash == std::string_view::npos || !whole(text.substr(0, slash), i) || !whole(text.substr(slash + 1), n))
    throw std::invalid_argument(fmt::format("{}: expected i/N, e.g. 0/4 (shard i of N, counted from 0)", text));
  if (n < 1 || i < 0 || i >= n)
    throw std::invalid_argument(fmt::format("{}: expected 0 <= i < N and N >= 1", text));
  return {i, n};
}

namespace {

// a cell's agents as a match builds them, checked before anything runs (no
// fresh learner is built; each checkpoint is loaded once to check it): a
// ConfigError at experiment.pairings
void check_cell(const ConfigBuilder& builder, const Cell& c, const std::string& pairing,
                const ExternalAgents* external) {
  const Config& cfg = c.config;
  const std::string at = builder.source_of("experiment.pairings");
  try {
    std::vector<std::string> agents(static_cast<std::size_t>(cfg.game.attackers), c.attacker);
    agents.resize(static_cast<std::size_t>(cfg.game.attackers + cfg.game.defenders), c.defender);
    check_match_agents(cfg, agents, false, external);
    for (Role role : {Role::kAttacker, Role::kDefender})
      if (const std::string& name = role == Role::kAttacker ? c.attacker : c.defender; name.starts_with("ckpt:"))
        load_agent(name, role, cfg, 0, false);
  } catch (const std::exception& e) {
    throw ConfigError(fmt::format("{}: experiment.pairings: \"{}\": {}", at.empty() ? "config (default value)" : at,
                                  pairing, e.what()));
  }
}

}  // namespace

Plan plan_experiment(const ConfigBuilder& builder, bool quick, std::shared_ptr<const ExternalAgents> external) {
  const Config base = builder.build();
  const ExperimentConfig& e = base.experiment;
  Plan plan;
  if (external)
    for (const auto& [name, agent] : *external) {
      check_external_name(name);
      if (!agent.make) throw std::invalid_argument(fmt::format("agent '{}': no factory", name));
    }
  plan.external = std::move(external);
  plan.name = e.name;
  plan.quick = quick;
  plan.seeds = quick ? e.quick_seeds : e.seeds;
  plan.trials = quick ? e.quick_trials : e.trials;
  plan.train_trials = quick ? e.quick_train_trials : e.train_trials;
  plan.eval_trials = quick ? e.quick_eval_trials : e.eval_trials;
  plan.block = e.block;
  plan.config_toml = dump_config(base);

  // a --set of a swept key would be overridden at every grid point
  for (const SweepAxis& axis : base.sweep)
    if (const std::string src = builder.source_of(axis.key); src.starts_with("--set"))
      throw ConfigError(fmt::format("{}: {} is swept by the experiment's [sweep] ({} values); the sweep would "
                                    "override it at every point: drop the --set, or sweep other values in a "
                                    "config file", src, axis.key, axis.values.size()));
  // the grid: every combination of the sweep axes, the last axis fastest
  std::vector<std::vector<std::string>> grid{{}};
  for (const SweepAxis& axis : base.sweep) {
    std::vector<std::vector<std::string>> next;
    for (const auto& point : grid)
      for (const auto& v : axis.values) {
        next.push_back(point);
        next.back().push_back(axis.key + "=" + v);
      }
    grid = std::move(next);
  }
  for (const auto& point : grid) {
    ConfigBuilder b = builder;
    for (const auto& set : point) b.set(set);
    const Config cfg = b.build();
    for (const auto& protocol : e.protocols)
      for (const auto& pairing : e.pairings) {
        Cell c;
        c.index = static_cast<int>(plan.cells.size());
        std::tie(c.attacker, c.defender) = split_pairing(pairing);
        c.protocol = protocol;
        c.grid = point;
        c.config = cfg;
        // the check is of the grid point's config and the pairing, the same under every protocol
        if (&protocol == &e.protocols.front()) check_cell(builder, c, pairing, plan.external.get());
        plan.cells.push_back(std::move(c));
      }
  }
  for (const Cell& c : plan.cells)
    for (int s = 0; s < plan.seeds; ++s) {
      RunSpec r;
      r.index = static_cast<int>(plan.runs.size());
      r.cell = c.index;
      r.seed_index = s;
      r.seed = derive_seed(static_cast<std::uint64_t>(e.seed), static_cast<std::uint64_t>(r.index));
      plan.runs.push_back(r);
    }
  return plan;
}

namespace {

// thrown out of a run that was asked to stop (run_experiment's cancellation)
struct Cancelled {};

void play_blocks(Match& match, int trials, int block, const std::string& phase, RunResult& out,
                 bool counted, const std::atomic<bool>* stop) {
  Block b;
  for (int i = 0; i < trials; ++i) {
    if (stop != nullptr && stop->load(std::memory_order_relaxed)) throw Cancelled{};
    if (b.table.trials == 0) {
      b = Block{};
      b.phase = phase;
      b.index = static_cast<int>(std::count_if(out.blocks.begin(), out.blocks.end(),
                                               [&](const Block& x) { return x.phase == phase; }));
      b.first_trial = i;
    }
    const TrialResult& r = match.run();
    b.table.add(r);
    const double att = team_return(r, Role::kAttacker, match.attackers);
    const double def = team_return(r, Role::kDefender, match.attackers);
    b.attacker_return += att;
    b.defender_return += def;
    if (counted) {
      out.counted.add(r);
      out.attacker_return += att;
      out.defender_return += def;
    }
    if (b.table.trials == block || i + 1 == trials) {
      out.blocks.push_back(b);
      b.table = WinTable{};
    }
  }
}

}  // namespace

RunResult execute_run(const Plan& plan, const RunSpec& run) { return execute_run(plan, run, nullptr); }

RunResult execute_run(const Plan& plan, const RunSpec& run, const std::atomic<bool>* stop) {
  const Cell& cell = plan.cells.at(static_cast<std::size_t>(run.cell));
  const Config& cfg = cell.config;
  Match m(cfg, cell.attacker, cell.defender, run.seed, false, plan.external.get(),
          cell.protocol == Protocol::kOnline ? plan.trials : plan.train_trials);
  RunResult out;
  out.run = run.index;
  if (cell.protocol == Protocol::kOnline) {
    play_blocks(m, plan.trials, plan.block, "online", out, true, stop);
  } else {
    play_blocks(m, plan.train_trials, plan.block, "train", out, false, stop);
    FrozenPlay frozen(m.agents);  // each by its own policy, the config's learn.evaluation
    play_blocks(m, plan.eval_trials, plan.block, "eval", out, true, stop);
    // the same frozen learners under the other evaluation policy, recorded
    // beside the counted one (so every learner is also seen as the others are)
    if (frozen.learners()) {
      const EvalPolicy other = other_evaluation(cfg.learn.evaluation);
      frozen.set_policy(other);
      play_blocks(m, plan.eval_trials, plan.block, eval_phase(other), out, false, stop);
    }
  }
  return out;
}

std::int64_t planned_trials(const Plan& plan, const RunSpec& run) {
  const Cell& cell = plan.cells.at(static_cast<std::size_t>(run.cell));
  return cell.protocol == Protocol::kOnline ? plan.trials
                                            : std::int64_t{plan.train_trials} + 2 * std::int64_t{plan.eval_trials};
}

double Progress::eta_seconds() const {
  const std::int64_t fresh = work_done - work_kept;
  return fresh > 0 && work_done < work_total ? seconds / static_cast<double>(fresh) *
                                                   static_cast<double>(work_total - work_done)
                                             : 0.0;
}

std::vector<RunResult> run_experiment(const Plan& plan, int threads, ResultStore* store,
                                      std::int64_t experiment,
                                      const std::function<void(const Progress&)>& progress,
                                      RunCounts* counts) {
  std::vector<RunResult> results(plan.runs.size());
  std::vector<int> todo;
  if (store != nullptr)
    for (RunResult& r : store->finished(experiment)) {
      const auto i = static_cast<std::size_t>(r.run);
      results.at(i) = std::move(r);
    }
  Progress p;
  for (const RunSpec& r : plan.runs) {
    if (!plan.in_shard(r)) continue;
    ++p.total;
    p.work_total += planned_trials(plan, r);
    if (results[static_cast<std::size_t>(r.index)].run < 0)
      todo.push_back(r.index);
    else
      p.work_done += planned_trials(plan, r);
  }
  p.kept = p.total - static_cast<int>(todo.size());
  p.done = p.kept;
  p.work_kept = p.work_done;

  if (threads <= 0) threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  threads = std::min<int>(threads, std::max<std::size_t>(1, todo.size()));
  // guarded by m: the next run to take, the results ready to save, the first
  // failure and the counts. A worker takes a run and the first failure is
  // recorded under it, so no run starts after the failure is seen
  std::mutex m;
  std::size_t next = 0;
  std::condition_variable cv;
  std::deque<RunResult> ready;
  std::exception_ptr failure;
  RunCounts c;
  // set with the first failure on any thread: the runs under way stop at their
  // next trial (execute_run reads it without the lock)
  std::atomic<bool> stop{false};
  const auto fail = [&](std::exception_ptr e) {  // with m held
    if (!failure) {
      failure = std::move(e);
      c.started_at_failure = c.started;
      c.finished_at_failure = c.finished;
    }
    stop = true;
  };
  auto worker = [&] {
    while (true) {
      std::size_t k = 0;
      {
        std::lock_guard lock(m);
        if (failure || next >= todo.size()) return;
        k = next++;
        ++c.started;
      }
      try {
        RunResult r = execute_run(plan, plan.runs[static_cast<std::size_t>(todo[k])], &stop);
        std::lock_guard lock(m);
        ready.push_back(std::move(r));
        ++c.finished;
      } catch (const Cancelled&) {
        std::lock_guard lock(m);
        ++c.cancelled;
        return;
      } catch (...) {
        std::lock_guard lock(m);
        ++c.failed;
        fail(std::current_exception());
      }
      cv.notify_one();
    }
  };
  std::vector<std::jthread> pool;
  for (int t = 0; t < threads; ++t) pool.emplace_back(worker);

  // the main thread's own failure (the store's save, the progress callback)
  // is recorded as a worker's is, and the workers stop before it leaves
  try {
    const auto t0 = std::chrono::steady_clock::now();
    while (p.done - p.kept < static_cast<int>(todo.size())) {
      std::unique_lock lock(m);
      cv.wait(lock, [&] { return !ready.empty() || failure; });
      if (failure && ready.empty()) break;  // what finished before a run failed is still saved
      RunResult r = std::move(ready.front());
      ready.pop_front();
      lock.unlock();
      if (store != nullptr) store->save(experiment, plan, r);  // the main thread is the only writer
      for (const Block& b : r.blocks) p.trials += b.table.trials;
      p.work_done += planned_trials(plan, plan.runs[static_cast<std::size_t>(r.run)]);
      results[static_cast<std::size_t>(r.run)] = std::move(r);
      ++p.done;
      p.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      if (progress) progress(p);
    }
  } catch (...) {
    std::lock_guard lock(m);
    fail(std::current_exception());
  }
  pool.clear();  // joins: every worker has stopped
  if (counts != nullptr) *counts = c;
  if (failure) std::rethrow_exception(failure);
  return results;
}

EvalPolicy other_evaluation(EvalPolicy e) {
  return e == EvalPolicy::kSample ? EvalPolicy::kGreedy : EvalPolicy::kSample;
}

std::string eval_phase(EvalPolicy e) { return fmt::format("eval-{}", to_string(e)); }

std::vector<CellSummary> summarize(const Plan& plan, std::span<const RunResult> results) {
  std::vector<CellSummary> out(plan.cells.size());
  std::vector<std::vector<double>> fractions(plan.cells.size()), others(plan.cells.size());
  for (const RunResult& r : results) {
    if (r.run < 0) continue;
    const auto c = static_cast<std::size_t>(plan.runs.at(static_cast<std::size_t>(r.run)).cell);
    fractions[c].push_back(r.counted.fraction(r.counted.attacker_wins));
    const std::string other = eval_phase(other_evaluation(plan.cells[c].config.learn.evaluation));
    WinTable o;
    for (const Block& b : r.blocks)
      if (b.phase == other) {
        o.trials += b.table.trials;
        o.attacker_wins += b.table.attacker_wins;
      }
    if (o.trials > 0) others[c].push_back(o.fraction(o.attacker_wins));
    WinTable& t = out[c].total;
    t.trials += r.counted.trials;
    t.attacker_wins += r.counted.attacker_wins;
    t.impeded += r.counted.impeded;
    t.timeouts += r.counted.timeouts;
    t.total_seconds += r.counted.total_seconds;
  }
  for (std::size_t c = 0; c < out.size(); ++c) {
    const Cell& cell = plan.cells[c];
    CellSummary& s = out[c];
    s.cell = &cell;
    s.attacker = mean_interval(fractions[c]);
    s.other_evaluation = mean_interval(others[c]);
    s.pooled = wilson(s.total.attacker_wins, s.total.trials);
    const ExperimentConfig& e = cell.config.experiment;
    const std::string pairing = cell.attacker + ":" + cell.defender;
    const bool at_point = e.report_grid.empty() ||
                          std::find(cell.grid.begin(), cell.grid.end(), e.report_grid) != cell.grid.end();
    for (std::size_t i = 0; at_point && i < e.pairings.size() && i < e.report_attacker_wins.size(); ++i)
      if (e.pairings[i] == pairing) s.report = e.report_attacker_wins[i];
    if (!std::isnan(s.report)) {
      // our mean's standard error and the binomial error of the report's single run
      const double se_ours = s.attacker.n > 1 ? s.attacker.half_width / t_quantile_975(s.attacker.n - 1) : 0.0;
      const double se = std::sqrt(se_ours * se_ours + s.report * (1 - s.report) / e.report_trials);
      s.z = se > 0 ? (s.attacker.mean - s.report) / se : 0.0;
    }
  }
  return out;
}

}  // namespace keepout
