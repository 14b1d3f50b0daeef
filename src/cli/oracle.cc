// keepout oracle: the hindsight oracle's ceiling for one role against a fixed opponent
#include <memory>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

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
  const Role role = *value_in(kRoleNames, a.role);  // --role is checked against the table
  const OracleResult r = hindsight_oracle(cfg, role, a.opponent, a.seed, a.trials, a.grid);
  const Interval oi = wilson(r.oracle_wins, r.trials), di = wilson(r.direct_wins, r.trials);
  const double of = static_cast<double>(r.oracle_wins) / r.trials, df = static_cast<double>(r.direct_wins) / r.trials;
  if (a.json) {
    const nlohmann::ordered_json out = {{"role", a.role},
                                        {"opponent", a.opponent},
                                        {"trials", r.trials},
                                        {"grid", a.grid},
                                        {"routes", r.routes},
                                        {"seed", a.seed},
                                        {"oracle_wins", r.oracle_wins},
                                        {"oracle_wins_fraction", of},
                                        {"oracle_wins_ci95", {oi.lo, oi.hi}},
                                        {"direct_wins", r.direct_wins},
                                        {"direct_wins_fraction", df},
                                        {"direct_wins_ci95", {di.lo, di.hi}},
                                        {"routes_played", r.routes_played}};
    fmt::print("{}\n", out.dump());
    return 0;
  }
  fmt::print("keepout oracle: the {} against the {} {}, {} starts, {} routes each ({} x {} via points and the direct "
             "one), seed {}\n\n",
             a.role, a.opponent, to_string(other(role)), r.trials, r.routes, a.grid, a.grid,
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
  sub->add_option("--role", args->role, "the oracle's role")->check(CLI::IsMember(table_names(kRoleNames)))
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
