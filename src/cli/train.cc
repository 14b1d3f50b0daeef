// keepout train: learn for many trials, print the learning curve, save checkpoints
#include <array>
#include <filesystem>
#include <memory>

#include <fmt/format.h>

#include "cli.h"
#include "keepout/learn.h"

namespace keepout::cli {

namespace {

struct TrainArgs {
  ConfigArgs config;
  std::string attacker = "grawolf";
  std::string defender = "random";
  std::int64_t trials = 20000;
  std::int64_t block = 1000;
  std::uint64_t seed = 1;
  std::string save;
  bool json = false;
};

int train(const TrainArgs& a) {
  const Config cfg = a.config.build();
  Match match(cfg, a.attacker, a.defender, a.seed, true);
  const std::array<LearningAgent*, 2> learners = {dynamic_cast<LearningAgent*>(&match.attacker()),
                                                 dynamic_cast<LearningAgent*>(&match.defender())};
  if (learners[0] == nullptr && learners[1] == nullptr)
    throw std::invalid_argument("keepout train: neither agent learns (use grawolf, pg, sarsa or ckpt:PATH)");

  if (!a.json)
    fmt::print("keepout train: attacker {} v defender {}, {} trials in blocks of {}, seed {}\n\n"
               "{:>8} {:>9}  {:<16} {:>10}\n",
               a.attacker, a.defender, a.trials, a.block, a.seed, "trials", "attacker", "95% interval",
               "mean trial");
  std::string curve;
  WinTable block;
  for (std::int64_t i = 1; i <= a.trials; ++i) {
    block.add(match.run());
    if (block.trials < a.block && i < a.trials) continue;
    const Interval ci = wilson(block.attacker_wins, block.trials);
    const double f = block.fraction(block.attacker_wins);
    if (a.json)
      curve += fmt::format(R"({}{{"trials":{},"block_trials":{},"attacker_wins":{},"fraction":{},"ci95":[{},{}],"mean_trial_seconds":{}}})",
                           curve.empty() ? "" : ",", i, block.trials, block.attacker_wins, f, ci.lo,
                           ci.hi, block.mean_trial_seconds());
    else
      fmt::print("{:>8} {:>9.3f}  [{:.3f}, {:.3f}]   {:>8.3f} s\n", i, f, ci.lo, ci.hi,
                 block.mean_trial_seconds());
    block = WinTable{};
  }

  std::string saved;
  if (!a.save.empty()) {
    std::filesystem::create_directories(a.save);
    for (LearningAgent* l : {learners[0], learners[1]}) {
      if (l == nullptr) continue;
      const std::string path = (std::filesystem::path(a.save) / (std::string(to_string(l->role())) + ".ckpt")).string();
      save_checkpoint(*l, path);
      saved += fmt::format("{}\"{}\"", saved.empty() ? "" : ",", path);
      if (!a.json) fmt::print("saved {}\n", path);
    }
  }
  if (a.json)
    fmt::print(R"({{"attacker":"{}","defender":"{}","seed":{},"trials":{},"block":{},"curve":[{}],"saved":[{}]}})" "\n",
               a.attacker, a.defender, a.seed, a.trials, a.block, curve, saved);
  return 0;
}

}  // namespace

Action add_train(CLI::App& app) {
  auto* sub = app.add_subcommand("train", "train learners, print the learning curve, save checkpoints");
  auto args = std::make_shared<TrainArgs>();
  args->config.add_to(*sub);
  sub->add_option("--attacker", args->attacker, "attacker agent: " + agent_list())->capture_default_str();
  sub->add_option("--defender", args->defender, "defender agent: " + agent_list())->capture_default_str();
  sub->add_option("--trials", args->trials, "training trials")->check(CLI::PositiveNumber)->capture_default_str();
  sub->add_option("--block", args->block, "trials per point of the learning curve")
      ->check(CLI::PositiveNumber)->capture_default_str();
  sub->add_option("--seed", args->seed, "seed of every generator in the run")->capture_default_str();
  sub->add_option("--save", args->save, "write DIR/attacker.ckpt and DIR/defender.ckpt for the learners");
  sub->add_flag("--json", args->json, "print the curve as one JSON object");
  return [sub, args]() { return sub->parsed() ? train(*args) : -1; };
}

}  // namespace keepout::cli
