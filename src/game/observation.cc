// the one observation spec and its writer (observation.h)
#include "keepout/observation.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

namespace keepout {

namespace {

int team_size(const GameConfig& g, Role r) { return r == Role::kAttacker ? g.attackers : g.defenders; }
double top_speed(const GameConfig& g, Role r) { return g.sim.limits(r).max_speed_mm_s; }

}  // namespace

int observation_width(const GameConfig& game, ObservationType type, Role role) {
  if (type == ObservationType::kRaw) return 4 * (game.attackers + game.defenders) + 3;
  return kNumFeatures + (team_size(game, role) > 1 ? kMateFeatures : 0);
}

ObservationSpec feature_spec(const GameConfig& game, Role role, bool mate) {
  const double diagonal = std::hypot(game.sim.arena_width_mm, game.sim.arena_height_mm);
  const double attacker = top_speed(game, Role::kAttacker), defender = top_speed(game, Role::kDefender);
  const double faster = std::max(attacker, defender);
  auto distance = [&](const char* name) { return ObservationField{name, 0.0, diagonal, diagonal}; };
  auto angle = [&](const char* name) { return ObservationField{name, -kPi, kPi, kPi}; };
  auto speed = [&](const char* name, double top) { return ObservationField{name, 0.0, top, faster}; };
  ObservationSpec s;
  s.type = ObservationType::kFeatures;
  // in the order of game.h's Feature and MateFeature
  s.fields = {distance("attacker_distance"),         distance("defender_distance"), angle("separation"),
              speed("attacker_speed", attacker),      angle("attacker_heading"),     speed("defender_speed", defender),
              angle("defender_heading")};
  if (mate)
    for (ObservationField f : {distance("mate_distance"), angle("mate_angle"), speed("mate_speed", top_speed(game, role)),
                               angle("mate_heading")})
      s.fields.push_back(std::move(f));
  return s;
}

ObservationSpec observation_spec(const GameConfig& game, ObservationType type, int agent) {
  const int n = game.attackers + game.defenders;
  if (agent < 0 || agent >= n)
    throw std::invalid_argument(fmt::format("agent {}: the game has {} robots (0 to {})", agent, n, n - 1));
  auto role_of = [&](int i) { return i < game.attackers ? Role::kAttacker : Role::kDefender; };
  const Role role = role_of(agent);
  if (type == ObservationType::kFeatures) return feature_spec(game, role, team_size(game, role) > 1);
  const double w = game.sim.arena_width_mm, h = game.sim.arena_height_mm;
  const double faster = std::max(top_speed(game, Role::kAttacker), top_speed(game, Role::kDefender));
  ObservationSpec s;
  s.type = ObservationType::kRaw;
  auto robot = [&](int j, const std::string& who) {
    const double v = top_speed(game, role_of(j));
    s.fields.push_back({who + "_x", 0.0, w, w});
    s.fields.push_back({who + "_y", 0.0, h, h});
    s.fields.push_back({who + "_vx", -v, v, faster});
    s.fields.push_back({who + "_vy", -v, v, faster});
  };
  robot(agent, "self");
  for (int j = 0; j < n; ++j)
    if (j != agent) robot(j, fmt::format("robot{}", j));
  s.fields.push_back({"ball_x", 0.0, w, w});
  s.fields.push_back({"ball_y", 0.0, h, h});
  s.fields.push_back({"time", 0.0, game.sim.time_limit_s, game.sim.time_limit_s});
  return s;
}

void write_features(const Observation& obs, std::span<double> out) {
  const std::size_t own = std::min(out.size(), obs.features.size());
  std::copy_n(obs.features.begin(), own, out.begin());
  const std::size_t mate = std::min(out.size() - own, obs.mate.size());
  std::copy_n(obs.mate.begin(), mate, out.begin() + static_cast<std::ptrdiff_t>(own));
  std::fill(out.begin() + static_cast<std::ptrdiff_t>(own + mate), out.end(), 0.0);
}

void write_observation(const Env& env, ObservationType type, int agent, std::span<double> out) {
  if (type == ObservationType::kFeatures) {
    const Observation& o = env.observation(agent);
    write_features(o, out.first(static_cast<std::size_t>(observation_width(env.config(), type, o.role))));
    return;
  }
  // raw: this agent's robot first, then the others in index order; the ball; the time
  const auto& robots = env.world().robots;
  auto it = out.begin();
  const auto put = [&](const Robot& r) {
    *it++ = r.pos.x;
    *it++ = r.pos.y;
    *it++ = r.vel.x;
    *it++ = r.vel.y;
  };
  put(robots[static_cast<std::size_t>(agent)]);
  for (std::size_t i = 0; i < robots.size(); ++i)
    if (static_cast<int>(i) != agent) put(robots[i]);
  const Vec2 t = env.config().sim.target();
  *it++ = t.x;
  *it++ = t.y;
  *it = env.world().time_s(env.config().sim);
}

}  // namespace keepout
