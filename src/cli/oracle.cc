// keepout oracle: the hindsight oracle's ceiling for one role against a fixed opponent
#include <memory>

#include <fmt/format.h>

#include "cli.h"

namespace keepout::cli {

namespace {

struct OracleArgs {
  ConfigArgs config;
  std::string role = "defender";
  std::string opponent = "random";
  int trials = 2000;
  int grid = 16;
  std::uint64_t seed = 1;
  bool json = false;
};

int oracle(const OracleArgs& a) {
  const Config cfg = a.config.build();
  const Role role = a.role == "attacker" ? Role::kAttacker : Role::kDefender;
  const OracleResult r = hindsight_oracle(cfg, role, a.opponent, a.seed, a.trials, a.grid);
  const Interval oi = wilson(r.oracle_wins, r.trials), di = wilson(r.direct_wins, r.trials);
  const double of = static_cast<double>(r.oracle_wins) / r.trials, df = static_cast<double>(r.direct_wins) / r.trials;
  if (a.json) {
    fmt::print(R"({{"role":"{}","opponent":"{}","trials":{},"grid":{},"routes":{},"seed":{},"oracle_wins":{},)"
               R"("oracle_wins_fraction":{},"oracle_wins_ci95":[{},{}],"direct_wins":{},"direct_wins_fraction":{},)"
               R"("direct_wins_ci95":[{},{}],"routes_played":{}}})" "\n",
               a.role, a.opponent, r.trials, a.grid, r.routes, a.seed, r.oracle_wins, of, oi.lo, oi.hi, r.direct_wins,
               df, di.lo, di.hi, r.routes_played);
    return 0;
  }
  fmt::print("keepout oracle: the {} against the {} {}, {} starts, {} routes each ({} x {} via points and the direct "
             "one), seed {}\n\n",
             a.role, a.opponent, role == Role::kAttacker ? "defender" : "attacker", r.trials, r.routes, a.grid, a.grid,
             a.seed);
  fmt::print("{:<50} {:>9}  {}\n", "", "wins", "95% interval (Wilson)");
  fmt::print("{:<50} {:>9.3f}  [{:.3f}, {:.3f}]\n",
             role == Role::kAttacker ? "direct route (straight at the ball)" : "direct route (stays where it starts)",
             df, di.lo, di.hi);
  fmt::print("{:<50} {:>9.3f}  [{:.3f}, {:.3f}]\n", "hindsight oracle (the best route of each start)", of, oi.lo,
             oi.hi);
  fmt::print("\nThe oracle knows the opponent's future: an upper bound on routes of this kind, not a policy.\n");
  return 0;
}

}  // namespace

Action add_oracle(CLI::App& app) {
  auto* sub = app.add_subcommand(
      "oracle", "a ceiling: the best of many fixed routes for each start, knowing the opponent's future");
  auto args = std::make_shared<OracleArgs>();
  args->config.add_to(*sub);
  sub->add_option("--role", args->role, "the oracle's role")->check(CLI::IsMember({"attacker", "defender"}))
      ->capture_default_str();
  complete_with(sub->add_option("--opponent", args->opponent, "the fixed opponent: random, still, heuristic or fixed:K"), {"random", "still", "heuristic"})
      ->capture_default_str();
  sub->add_option("--trials", args->trials, "starts")->check(at_least(1))->capture_default_str();
  sub->add_option("--grid", args->grid, "via points a side of the lattice over the arena")
      ->check(CLI::Range(1, 64))->capture_default_str();
  sub->add_option("--seed", args->seed, "seed")->capture_default_str();
  sub->add_flag("--json", args->json, "print the result as one JSON object");
  return [sub, args]() { return sub->parsed() ? oracle(*args) : -1; };
}

}  // namespace keepout::cli
