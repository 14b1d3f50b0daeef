// keepout challenge: how far can a fresh learner exploit a frozen policy? (Bowling & Veloso)
#include <memory>
#include <optional>
#include <span>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "cli.h"
#include "keepout/learn.h"

namespace keepout::cli {

namespace {

struct ChallengeArgs {
  ConfigArgs config;
  std::string policy;
  std::string challenger = "grawolf";
  std::int64_t trials = 20000;
  std::int64_t eval = 2000;
  std::uint64_t seed = 1;
  std::string challenger_evaluation;  // empty: evaluation.policy, like the frozen policy
  bool json = false;
};

int challenge(const ChallengeArgs& a) {
  const Config cfg = a.config.build();
  if (!a.policy.starts_with("ckpt:"))
    throw std::invalid_argument("keepout challenge: --policy takes ckpt:PATH, a saved learner");
  const Checkpoint probe = read_checkpoint(a.policy.substr(5));
  const Role policy_role = probe.role();
  const Role challenger_role = other(policy_role);
  const bool attacks = challenger_role == Role::kAttacker;
  if (!value_in(kLearnerKindNames, a.challenger))
    throw std::invalid_argument("keepout challenge: the challenger must be a fresh learner (grawolf, pg or sarsa)");
  // the checkpoint stays frozen; the fresh challenger learns
  Match match(cfg, attacks ? a.challenger : a.policy, attacks ? a.policy : a.challenger, a.seed);
  WinTable train, eval;
  for (std::int64_t i = 0; i < a.trials; ++i) train.add(match.run());
  // every member of the challenger's team (the agents are the attackers first)
  const auto team = std::span(match.agents).subspan(attacks ? 0 : cfg.game.attackers,
                                                     attacks ? cfg.game.attackers : cfg.game.defenders);
  std::optional<FrozenPlay> frozen;
  if (a.challenger_evaluation.empty())
    frozen.emplace(team);
  else
    frozen.emplace(team, *value_in(kEvalPolicyNames, a.challenger_evaluation));
  for (std::int64_t i = 0; i < a.eval; ++i) eval.add(match.run());
  const std::int64_t wins = attacks ? eval.attacker_wins : eval.defender_wins();
  const Interval ci = wilson(wins, eval.trials);
  const double f = eval.fraction(wins);
  if (a.json) {
    const nlohmann::ordered_json out = {
        {"policy", a.policy},
        {"policy_role", to_string(policy_role)},
        {"challenger", a.challenger},
        {"trials", a.trials},
        {"eval_trials", a.eval},
        {"challenger_wins", wins},
        {"challenger_wins_fraction", f},
        {"challenger_wins_ci95", {ci.lo, ci.hi}},
        {"policy_evaluation", to_string(cfg.learn.evaluation)},
        {"challenger_evaluation",
         a.challenger_evaluation.empty() ? std::string(to_string(cfg.learn.evaluation)) : a.challenger_evaluation}};
    fmt::print("{}\n", out.dump());
    return 0;
  }
  fmt::print("keepout challenge: a fresh {} {} trained {} trials against the frozen {} {}, then {} frozen trials\n"
             "the challenger wins {:.3f} [{:.3f}, {:.3f}] (95% Wilson) of the evaluation trials\n",
             a.challenger, to_string(challenger_role), a.trials, to_string(policy_role), a.policy, a.eval, f,
             ci.lo, ci.hi);
  return 0;
}

}  // namespace

Action add_challenge(CLI::App& app) {
  auto* sub = app.add_subcommand("challenge", "train a fresh learner against a frozen policy: how far can it exploit it?");
  auto args = std::make_shared<ChallengeArgs>();
  args->config.add_to(*sub);
  sub->add_option("--policy", args->policy, "the frozen policy: ckpt:PATH")->required();
  complete_with(sub->add_option("--challenger", args->challenger, "the learner that challenges it"), agent_words())->capture_default_str();
  sub->add_option("--trials", args->trials, "challenger's training trials")->check(at_least(1))->capture_default_str();
  sub->add_option("--eval", args->eval, "frozen evaluation trials")->check(at_least(1))->capture_default_str();
  sub->add_option("--seed", args->seed, "seed")->capture_default_str();
  sub->add_option("--challenger-evaluation", args->challenger_evaluation,
                  "how the frozen challenger acts: sample or greedy (default: evaluation.policy, as the policy)")
      ->check(CLI::IsMember(table_names(kEvalPolicyNames)));
  sub->add_flag("--json", args->json, "print the result as one JSON object");
  return [sub, args]() { return sub->parsed() ? challenge(*args) : -1; };
}

}  // namespace keepout::cli
