// keepout play: run trials between two named agents and print the win table
#include <chrono>
#include <memory>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "cli.h"
#include "keepout/learn.h"

namespace keepout::cli {

namespace {

struct PlayArgs {
  ConfigArgs config;
  std::string attacker = "random";
  std::string defender = "random";
  std::int64_t trials = 1000;
  std::uint64_t seed = 1;
  bool json = false;
  std::string record;
};

struct Row {
  std::string_view label;
  std::string_view key;
  std::int64_t count;
};

int play(const PlayArgs& a) {
  const Config cfg = a.config.build();
  Match match(cfg, a.attacker, a.defender, a.seed);

  std::unique_ptr<AtomicFile> file;
  std::unique_ptr<ReplayWriter> writer;
  if (!a.record.empty()) {
    file = std::make_unique<AtomicFile>(a.record);
    writer = std::make_unique<ReplayWriter>(file->stream());
  }

  WinTable table;
  const auto t0 = std::chrono::steady_clock::now();
  for (std::int64_t i = 0; i < a.trials; ++i) table.add(match.run(writer.get()));
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (file) file->commit();
  const double per_second = wall > 0.0 ? static_cast<double>(table.trials) / wall : 0.0;

  const Row rows[] = {{"attacker wins", "attacker_wins", table.attacker_wins},
                      {"defender wins", "defender_wins", table.defender_wins()},
                      {"  by impeding", "impeded", table.impeded},
                      {"  by time-out", "timeouts", table.timeouts}};
  if (a.json) {
    nlohmann::ordered_json out = {{"attacker", a.attacker},
                                  {"defender", a.defender},
                                  {"seed", a.seed},
                                  {"reward", to_string(cfg.game.reward.kind)},
                                  {"trials", table.trials}};
    for (const Row& r : rows) {
      const Interval ci = wilson(r.count, table.trials);
      const std::string key(r.key);
      out[key] = r.count;
      out[key + "_fraction"] = table.fraction(r.count);
      out[key + "_ci95"] = {ci.lo, ci.hi};
    }
    out["mean_trial_seconds"] = table.mean_trial_seconds();
    out["trials_per_second"] = per_second;
    fmt::print("{}\n", out.dump(-1, ' ', false, nlohmann::ordered_json::error_handler_t::replace));
    return 0;
  }
  const std::string teams = cfg.game.attackers == 1 && cfg.game.defenders == 1
                                ? std::string()
                                : fmt::format(" ({} v {})", cfg.game.attackers, cfg.game.defenders);
  fmt::print("keepout play: attacker {} v defender {}{}, {} trials, seed {}, {} reward\n\n",
             a.attacker, a.defender, teams, table.trials, a.seed, to_string(cfg.game.reward.kind));
  fmt::print("{:<16} {:>8} {:>9}  {}\n", "outcome", "trials", "fraction", "95% interval (Wilson)");
  for (const Row& r : rows) {
    const Interval ci = wilson(r.count, table.trials);
    fmt::print("{:<16} {:>8} {:>9.3f}  [{:.3f}, {:.3f}]\n", r.label, r.count,
               table.fraction(r.count), ci.lo, ci.hi);
  }
  fmt::print("\nmean trial length {:.3f} s simulated; {:.0f} trials/s wall clock\n",
             table.mean_trial_seconds(), per_second);
  if (!a.record.empty()) fmt::print("replay written to {}\n", a.record);
  return 0;
}

}  // namespace

std::string agent_list() {
  std::string s;
  for (auto n : agent_names()) s += (s.empty() ? "" : ", ") + std::string(n);
  return s + " (learners learn online; a checkpoint plays frozen)";
}

std::vector<std::string> agent_words() {
  std::vector<std::string> words;
  for (auto n : agent_names())
    if (n.find(':') == std::string_view::npos) words.emplace_back(n);  // not fixed:K, ckpt:PATH
  return words;
}

Action add_play(CLI::App& app) {
  auto* sub = app.add_subcommand("play", "run trials between two agents and print the win table");
  auto args = std::make_shared<PlayArgs>();
  args->config.add_to(*sub);
  complete_with(sub->add_option("--attacker", args->attacker, "attacker agent: " + agent_list()), agent_words())
      ->capture_default_str();
  complete_with(sub->add_option("--defender", args->defender, "defender agent: " + agent_list()), agent_words())
      ->capture_default_str();
  sub->add_option("--trials", args->trials, "number of trials")
      ->check(at_least(1))
      ->capture_default_str();
  sub->add_option("--seed", args->seed, "seed of every generator in the run")->capture_default_str();
  sub->add_flag("--json", args->json, "print the summary as one JSON object");
  sub->add_option("--record", args->record, "write a replay (JSON lines) to this file");
  return [sub, args]() { return sub->parsed() ? play(*args) : -1; };
}

}  // namespace keepout::cli
