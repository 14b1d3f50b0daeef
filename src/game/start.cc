// start positions, rewards and the game-level validation
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

#include "keepout/game.h"
#include "keepout/plan.h"

namespace keepout {

namespace {

// the randomised keys, in the order they are drawn: f(range of `ranges`, its
// name under randomize., the key it replaces in `game`)
template <class F>
void visit_randomized(const GameConfig& ranges, GameConfig& game, F&& f) {
  const RandomizeConfig& z = ranges.randomize;
  f(z.attacker_max_accel_mm_s2, "attacker_max_accel_mm_s2", game.sim.attacker.max_accel_mm_s2);
  f(z.defender_max_accel_mm_s2, "defender_max_accel_mm_s2", game.sim.defender.max_accel_mm_s2);
  f(z.latency_s, "latency_s", game.sim.latency_s);
  f(z.turn_gain_per_s, "turn_gain_per_s", game.sim.car.turn_gain_per_s);
  f(z.position_noise_mm, "position_noise_mm", game.observation.position_noise_mm);
  f(z.velocity_noise_mm_s, "velocity_noise_mm_s", game.observation.velocity_noise_mm_s);
}

void require(bool ok, std::string_view key, std::string_view allowed) {
  if (!ok) throw InvalidConfig(std::string(key), std::string(allowed));
}

void require_range(const std::array<double, 2>& r, std::string_view key, double lo, double hi) {
  require(!std::isnan(r[0]) && !std::isnan(r[1]) && r[0] >= lo && r[1] <= hi && r[0] <= r[1], key,
          fmt::format("must be [min, max] with {} <= min <= max <= {}", lo, hi));
}

// a radius drawn so that points are uniform over the annulus lo..hi
double annulus_radius(Rng& rng, double lo, double hi) {
  return std::sqrt(rng.uniform(lo * lo, hi * hi));
}

bool inside_arena(const SimConfig& c, Vec2 p) {
  const double r = c.robot_radius_mm;
  return p.x >= r && p.x <= c.arena_width_mm - r && p.y >= r && p.y <= c.arena_height_mm - r;
}

bool clear_of(const SimConfig& c, const World& w, std::size_t placed, Vec2 p) {
  if (hits_obstacle(c, p, c.robot_radius_mm)) return false;
  const double gap = 2.0 * c.robot_radius_mm;
  for (std::size_t i = 0; i < placed; ++i)
    if (norm2(w.robots[i].pos - p) <= gap * gap) return false;
  return true;
}

constexpr int kAttackerTries = 10000;
constexpr int kDefenderTries = 64;  // per attacker placement, before the attacker is redrawn

}  // namespace

std::string_view to_string(RewardKind kind) { return name_in(kRewardKindNames, kind); }

void validate(const GameConfig& c) {
  validate(c.sim);
  require(c.actions.count >= 1 && c.actions.count <= 64, "actions.count", "must be in [1, 64]");
  require(std::isfinite(c.actions.line_length_factor) && c.actions.line_length_factor > 0.0,
          "actions.line_length_factor", "must be a positive number");
  require_range(c.start.attacker_distance_mm, "start.attacker_distance_mm", 0.0, StartConfig::kInf);
  require_range(c.start.defender_distance_mm, "start.defender_distance_mm", 0.0, StartConfig::kInf);
  require_range(c.start.angular_separation_deg, "start.angular_separation_deg", 0.0, 180.0);
  require_range(c.start.defender_distance_fraction, "start.defender_distance_fraction", 0.0, 1.0);
  require(std::isfinite(c.reward.r0) && c.reward.r0 >= 0.0, "reward.r0",
          "must be zero or positive");
  require(std::isfinite(c.observation.position_noise_mm) && c.observation.position_noise_mm >= 0.0 &&
              c.observation.position_noise_mm <= 1000.0,
          "observation.position_noise_mm", "must be in [0, 1000] mm");
  require(std::isfinite(c.observation.velocity_noise_mm_s) && c.observation.velocity_noise_mm_s >= 0.0 &&
              c.observation.velocity_noise_mm_s <= 10000.0,
          "observation.velocity_noise_mm_s", "must be in [0, 10000] mm/s");
  require(std::isfinite(c.observation.velocity_lag_s) && c.observation.velocity_lag_s >= 0.0 &&
              c.observation.velocity_lag_s <= 10.0,
          "observation.velocity_lag_s", "must be in [0, 10] s");
  // each range: lo <= hi, and the game valid with its key at either end (the other ranges off)
  GameConfig at = c;
  at.randomize = {};
  visit_randomized(c, at, [&](const RandomizeConfig::Range& r, std::string_view key, double& field) {
    if (!RandomizeConfig::on(r)) return;
    const std::string k = fmt::format("randomize.{}", key);
    require(std::isfinite(r[0]) && std::isfinite(r[1]) && r[0] <= r[1], k,
            "must be [lo, hi], finite numbers with lo <= hi ([0, 0]: not randomised)");
    const double keep = field;
    for (double v : r) {
      field = v;
      try {
        validate(at);
      } catch (const InvalidConfig& err) {
        throw InvalidConfig(k, fmt::format("at {}: {}: {}", v, err.key(), err.message()));
      }
    }
    field = keep;
  });
  const RandomizeConfig& z = c.randomize;
  require(!RandomizeConfig::on(z.turn_gain_per_s) || c.sim.drive == DriveModel::kDifferential,
          "randomize.turn_gain_per_s", "only a differential-drive game (robots.drive = \"differential\") turns by a gain");
  require(c.attackers >= 1 && c.attackers <= 8, "teams.attackers", "must be in [1, 8]");
  require(c.defenders >= 1 && c.defenders <= 8, "teams.defenders", "must be in [1, 8]");
}

void draw_dynamics(GameConfig& c, Rng& rng) {
  visit_randomized(c, c, [&](const RandomizeConfig::Range& r, std::string_view, double& field) {
    if (!RandomizeConfig::on(r)) return;
    if (&field != &c.sim.latency_s) {
      field = rng.uniform(r[0], r[1]);
      return;
    }
    // the latency in whole ticks, each equally likely
    const auto lo = static_cast<std::uint32_t>(std::ceil(r[0] / c.sim.tick_s - 1e-6));
    const auto hi = static_cast<std::uint32_t>(std::floor(r[1] / c.sim.tick_s + 1e-6));
    field = static_cast<double>(hi >= lo ? lo + rng.below(hi - lo + 1) : lo) * c.sim.tick_s;
  });
}

double final_reward(const GameConfig& cfg, Role role, Outcome outcome, double attacker_start_mm,
                    double attacker_end_mm, double elapsed_s) {
  if (outcome == Outcome::kRunning) return 0.0;
  const double win = outcome == Outcome::kAttackerWins ? cfg.reward.r0 : -cfg.reward.r0;
  double attacker = win;
  if (cfg.reward.kind == RewardKind::kShaped) {
    const double f = attacker_start_mm > 0.0
                         ? (attacker_start_mm - attacker_end_mm) / attacker_start_mm
                         : 0.0;
    const double g = elapsed_s / cfg.sim.time_limit_s;
    attacker += f - g;
  }
  return role == Role::kAttacker ? attacker : -attacker;
}

std::uint64_t draw_trial_start(const GameConfig& base, Rng& start_rng, const std::shared_ptr<const Planner>& planner,
                               World& world, GameConfig& trial) {
  world = start_world(base, start_rng, planner);
  if (base.randomize.any()) {
    Rng dynamics(start_rng.next_u64());
    trial = base;  // the same sizes every trial: no allocation after the first
    draw_dynamics(trial, dynamics);
  }
  const GameConfig& now = base.randomize.any() ? trial : base;
  return now.observation.exact() ? 0 : start_rng.next_u64();
}

World start_world(const GameConfig& cfg, Rng& rng, std::shared_ptr<const Planner> planner) {
  const SimConfig& s = cfg.sim;
  const Vec2 t = s.target();
  const double outside_zone = s.zone_radius_mm + s.robot_radius_mm;
  const double farthest = std::hypot(0.5 * s.arena_width_mm - s.robot_radius_mm,
                                     0.5 * s.arena_height_mm - s.robot_radius_mm);
  const auto& sr = cfg.start;
  const double a_lo = std::max(sr.attacker_distance_mm[0], outside_zone);
  const double a_hi = std::min(sr.attacker_distance_mm[1], farthest);
  const double sep_lo = deg_to_rad(sr.angular_separation_deg[0]);
  const double sep_hi = deg_to_rad(sr.angular_separation_deg[1]);

  std::vector<Role> roles(static_cast<std::size_t>(cfg.attackers), Role::kAttacker);
  roles.resize(static_cast<std::size_t>(cfg.attackers + cfg.defenders), Role::kDefender);
  std::vector<Vec2> positions(roles.size());
  World w = make_world(roles, positions);

  const auto n_att = static_cast<std::size_t>(cfg.attackers);
  std::size_t placed = 0;
  for (int attempt = 0; attempt < kAttackerTries && placed < roles.size(); ++attempt) {
    if (placed < n_att) {
      if (a_lo > a_hi) break;
      // the draws one statement each: in one expression their order would be
      // the compiler's (g++ and clang++ differ), and so would the starts
      const double angle = rng.uniform(-kPi, kPi);
      const Vec2 p = t + polar(annulus_radius(rng, a_lo, a_hi), angle);
      if (!inside_arena(s, p) || !clear_of(s, w, placed, p)) continue;
      w.robots[placed++].pos = p;
      continue;
    }
    // defender j keeps attacker j mod n closer to the ball than it is
    const Vec2 a = w.robots[(placed - n_att) % n_att].pos;
    const double d_a = distance(a, t);
    const double d_lo =
        std::max({sr.defender_distance_mm[0], outside_zone, sr.defender_distance_fraction[0] * d_a});
    const double d_hi = std::min({sr.defender_distance_mm[1], d_a, sr.defender_distance_fraction[1] * d_a});
    bool ok = false;
    for (int k = 0; k < kDefenderTries && d_lo < d_hi && !ok; ++k) {
      const double sep_abs = rng.uniform(sep_lo, sep_hi);
      const double sep = sep_abs * (rng.below(2) == 0 ? 1.0 : -1.0);
      const double d = annulus_radius(rng, d_lo, d_hi);
      const Vec2 p = t + rotate(unit_or(a - t, {1.0, 0.0}), sep) * d;
      if (d >= d_a || !inside_arena(s, p) || !clear_of(s, w, placed, p)) continue;
      w.robots[placed++].pos = p;
      ok = true;
    }
    if (!ok) placed = 0;  // this attacker leaves no room: draw everything again
  }
  if (placed < roles.size())
    throw std::runtime_error(fmt::format(
        "start: no start position meets start.attacker_distance_mm = [{}, {}], "
        "start.defender_distance_mm = [{}, {}], start.angular_separation_deg = [{}, {}], "
        "start.defender_distance_fraction = [{}, {}] in this arena (the attacker must be outside the zone, the defender closer to the ball, and both clear "
        "of the obstacles)",
        sr.attacker_distance_mm[0], sr.attacker_distance_mm[1], sr.defender_distance_mm[0],
        sr.defender_distance_mm[1], sr.angular_separation_deg[0], sr.angular_separation_deg[1],
        sr.defender_distance_fraction[0], sr.defender_distance_fraction[1]));
  for (Robot& r : w.robots) r.nav_point = r.pos;
  if (!s.obstacles.empty()) {
    w.planner = planner ? std::move(planner) : std::make_shared<const Planner>(s);
  }
  return w;
}

}  // namespace keepout
