// the hindsight oracle: every route of a lattice, against the same opponent future
#include <stdexcept>

#include <fmt/format.h>

#include "keepout/experiment.h"

namespace keepout {

OracleResult hindsight_oracle(const Config& cfg, Role role, std::string_view opponent, std::uint64_t seed,
                              int trials, int grid) {
  const GameConfig& g = cfg.game;
  if (g.attackers != 1 || g.defenders != 1)
    throw std::invalid_argument("oracle: 1 v 1 only (teams.attackers = teams.defenders = 1)");
  const int k = g.actions.count;
  const AgentName::Kind kind = parse_agent_name(opponent, k).kind;  // checks the name (fixed:K's K) before anything runs
  if (kind == AgentName::Kind::kLearner || kind == AgentName::Kind::kCheckpoint)
    throw std::invalid_argument(fmt::format(
        "oracle: the opponent must not learn: random, still, heuristic or fixed:K, not '{}'", opponent));
  if (trials < 1) throw std::invalid_argument("oracle: at least one trial");
  if (grid < 1 || grid > 64) throw std::invalid_argument("oracle: the grid must be 1 to 64 points a side");
  const Role opponent_role = other(role);

  // the lattice of via points over the part of the arena a robot's centre may reach
  const double r = g.sim.robot_radius_mm;
  std::vector<Vec2> via;
  for (int ix = 0; ix < grid; ++ix)
    for (int iy = 0; iy < grid; ++iy) {
      const double fx = grid == 1 ? 0.5 : static_cast<double>(ix) / (grid - 1);
      const double fy = grid == 1 ? 0.5 : static_cast<double>(iy) / (grid - 1);
      via.push_back({r + fx * (g.sim.arena_width_mm - 2 * r), r + fy * (g.sim.arena_height_mm - 2 * r)});
    }
  const Vec2 ball = g.sim.target();
  const auto wins = [&](const TrialResult& t) {
    return (t.outcome == Outcome::kAttackerWins) == (role == Role::kAttacker);
  };

  OracleResult out;
  out.trials = trials;
  out.routes = static_cast<int>(via.size()) + 1;
  for (int i = 0; i < trials; ++i) {
    const std::uint64_t start_seed = derive_seed(seed, 2 * static_cast<std::uint64_t>(i));
    const std::uint64_t opponent_seed = derive_seed(seed, 2 * static_cast<std::uint64_t>(i) + 1);
    // the start, once, for the direct route of a defender (it stays where it starts)
    Rng probe(start_seed);
    const World start = start_world(g, probe);
    const Vec2 self = start.robots[role == Role::kAttacker ? 0 : 1].pos;
    bool won = false;
    for (int c = -1; c < static_cast<int>(via.size()) && !won; ++c) {
      std::vector<Vec2> route;
      if (c < 0)
        route = role == Role::kAttacker ? std::vector<Vec2>{ball} : std::vector<Vec2>{self};
      else
        route = role == Role::kAttacker ? std::vector<Vec2>{via[static_cast<std::size_t>(c)], ball}
                                        : std::vector<Vec2>{via[static_cast<std::size_t>(c)]};
      RouteAgent mine(std::move(route));
      auto theirs = make_agent(opponent, opponent_role, cfg.learn, k, opponent_seed);
      Agent* agents[2];
      agents[role == Role::kAttacker ? 0 : 1] = &mine;
      agents[role == Role::kAttacker ? 1 : 0] = theirs.get();
      Trial trial(g, agents);
      Rng rng(start_seed);
      won = wins(trial.run(rng));
      ++out.routes_played;
      if (c < 0 && won) ++out.direct_wins;
    }
    out.oracle_wins += won;
  }
  return out;
}

}  // namespace keepout
