#include "keepout/sim.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include <fmt/format.h>

namespace keepout {

namespace {

// contacts and the zone boundary are decided to within a nanometre, so that a
// robot placed exactly on a boundary by a constraint is not counted across it
constexpr double kContactTolerance_mm = 1e-6;

std::int64_t whole_ticks(double seconds, double tick_s) {
  return static_cast<std::int64_t>(std::llround(seconds / tick_s));
}

void require(bool ok, std::string_view field, std::string_view allowed) {
  if (!ok) throw std::invalid_argument(fmt::format("{}: {}", field, allowed));
}

void require_whole_ticks(double seconds, double tick_s, std::string_view field) {
  const double ticks = seconds / tick_s;
  require(std::abs(ticks - std::round(ticks)) < 1e-6, field,
          fmt::format("must be a whole number of ticks of {} s", tick_s));
}

// the point-to-point controller: aim for the largest speed from which the robot
// can still stop at the point (sqrt(2 a d)), no faster than the limit and no
// further than the point in one tick; move the velocity toward that aim by at
// most a_max * dt. Semi-implicit Euler: position moves with the new velocity.
void drive(const RobotLimits& lim, double dt, Robot& r) {
  const Vec2 to_point = r.nav_point - r.pos;
  const double dist = norm(to_point);
  Vec2 wanted;
  if (dist > 0.0) {
    const double speed =
        std::min({lim.max_speed_mm_s, std::sqrt(2.0 * lim.max_accel_mm_s2 * dist), dist / dt});
    wanted = to_point * (speed / dist);
  }
  Vec2 dv = wanted - r.vel;
  const double dv_len = norm(dv);
  const double dv_max = lim.max_accel_mm_s2 * dt;
  if (dv_len > dv_max) dv *= dv_max / dv_len;
  r.vel += dv;
  r.pos += r.vel * dt;
}

// walls clamp: the robot stops against the wall, no bounce
void clamp_to_arena(const SimConfig& cfg, Robot& r) {
  const double rr = cfg.robot_radius_mm;
  const double hi_x = cfg.arena_width_mm - rr, hi_y = cfg.arena_height_mm - rr;
  if (r.pos.x < rr) { r.pos.x = rr; r.vel.x = std::max(r.vel.x, 0.0); r.constrained = true; }
  if (r.pos.x > hi_x) { r.pos.x = hi_x; r.vel.x = std::min(r.vel.x, 0.0); r.constrained = true; }
  if (r.pos.y < rr) { r.pos.y = rr; r.vel.y = std::max(r.vel.y, 0.0); r.constrained = true; }
  if (r.pos.y > hi_y) { r.pos.y = hi_y; r.vel.y = std::min(r.vel.y, 0.0); r.constrained = true; }
}

// a defender may not enter the zone: it is held on the boundary and loses the
// inward part of its velocity, sliding along the circle
void keep_out_of_zone(const SimConfig& cfg, Robot& r) {
  const Vec2 t = cfg.target();
  const double keep = cfg.zone_radius_mm + cfg.robot_radius_mm;
  const Vec2 out = r.pos - t;
  if (norm2(out) >= keep * keep) return;
  const Vec2 n = unit_or(out, {1.0, 0.0});
  r.pos = t + n * keep;
  const double inward = dot(r.vel, n);
  if (inward < 0.0) r.vel -= n * inward;
  r.constrained = true;
}

}  // namespace

std::string_view to_string(Role role) {
  return role == Role::kAttacker ? "attacker" : "defender";
}

std::string_view to_string(Outcome o) {
  switch (o) {
    case Outcome::kRunning: return "running";
    case Outcome::kAttackerWins: return "attacker_wins";
    case Outcome::kImpeded: return "impeded";
    case Outcome::kTimeout: return "timeout";
  }
  return "unknown";
}

std::int64_t SimConfig::latency_ticks() const { return whole_ticks(latency_s, tick_s); }
std::int64_t SimConfig::decision_ticks() const { return whole_ticks(decision_period_s, tick_s); }
std::int64_t SimConfig::time_limit_ticks() const { return whole_ticks(time_limit_s, tick_s); }

void validate(const SimConfig& c) {
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  require(positive(c.arena_width_mm), "arena.width_mm", "must be a positive number");
  require(positive(c.arena_height_mm), "arena.height_mm", "must be a positive number");
  require(positive(c.robot_radius_mm), "robots.radius_mm", "must be a positive number");
  require(positive(c.ball_radius_mm), "arena.ball_radius_mm", "must be a positive number");
  require(std::isfinite(c.zone_radius_mm) && c.zone_radius_mm >= c.ball_radius_mm,
          "arena.zone_radius_mm", "must be at least the ball radius");
  const double half_min = 0.5 * std::min(c.arena_width_mm, c.arena_height_mm);
  require(c.zone_radius_mm + 2.0 * c.robot_radius_mm < half_min, "arena.zone_radius_mm",
          fmt::format("a defender must fit between the zone and the walls: zone radius plus a "
                      "robot diameter below half the smaller arena side "
                      "({} mm)", half_min));
  for (auto [lim, name] : {std::pair{&c.attacker, "attacker"}, std::pair{&c.defender, "defender"}}) {
    require(positive(lim->max_speed_mm_s), fmt::format("{}.max_speed_mm_s", name),
            "must be a positive number");
    require(positive(lim->max_accel_mm_s2), fmt::format("{}.max_accel_mm_s2", name),
            "must be a positive number");
  }
  require(positive(c.tick_s), "timing.tick_s", "must be a positive number");
  require(std::isfinite(c.latency_s) && c.latency_s >= 0.0, "timing.latency_s",
          "must be zero or positive");
  require_whole_ticks(c.latency_s, c.tick_s, "timing.latency_s");
  require(positive(c.decision_period_s), "timing.decision_period_s", "must be a positive number");
  require_whole_ticks(c.decision_period_s, c.tick_s, "timing.decision_period_s");
  require(c.latency_s < c.decision_period_s, "timing.latency_s",
          "must be shorter than the decision period (one command in flight per robot)");
  require(positive(c.time_limit_s), "rules.time_limit_s", "must be a positive number");
  require_whole_ticks(c.time_limit_s, c.tick_s, "rules.time_limit_s");
}

World make_world(std::span<const Role> roles, std::span<const Vec2> positions) {
  if (roles.size() != positions.size())
    throw std::invalid_argument("make_world: one position per robot");
  World w;
  w.robots.reserve(roles.size());
  for (std::size_t i = 0; i < roles.size(); ++i) {
    Robot r;
    r.role = roles[i];
    r.pos = positions[i];
    r.nav_point = positions[i];
    w.robots.push_back(r);
  }
  return w;
}

bool inside_zone(const SimConfig& cfg, Vec2 pos) {
  const double keep = cfg.zone_radius_mm + cfg.robot_radius_mm - kContactTolerance_mm;
  return norm2(pos - cfg.target()) < keep * keep;
}

Outcome judge(const SimConfig& cfg, const World& world) {
  const Vec2 t = cfg.target();
  const double ball_touch = cfg.robot_radius_mm + cfg.ball_radius_mm + kContactTolerance_mm;
  for (const Robot& r : world.robots)
    if (r.role == Role::kAttacker && norm2(r.pos - t) <= ball_touch * ball_touch)
      return Outcome::kAttackerWins;
  const double robot_touch = 2.0 * cfg.robot_radius_mm + kContactTolerance_mm;
  for (const Robot& a : world.robots) {
    if (a.role != Role::kAttacker) continue;
    for (const Robot& d : world.robots)
      if (d.role == Role::kDefender && norm2(a.pos - d.pos) <= robot_touch * robot_touch)
        return Outcome::kImpeded;
  }
  // tick >= T0 / dt without a division per tick (validate() makes T0 a whole number of ticks)
  if (static_cast<double>(world.tick) * cfg.tick_s >= cfg.time_limit_s - 0.5 * cfg.tick_s)
    return Outcome::kTimeout;
  return Outcome::kRunning;
}

Outcome step(const SimConfig& cfg, World& world, std::span<const Command> commands) {
  if (world.outcome != Outcome::kRunning) return world.outcome;
  const std::int64_t latency = commands.empty() ? 0 : cfg.latency_ticks();
  for (const Command& c : commands) {
    Robot& r = world.robots.at(static_cast<std::size_t>(c.robot));
    r.pending_point = c.nav_point;
    r.pending_tick = world.tick + latency;
  }
  for (Robot& r : world.robots) {
    if (r.pending_tick >= 0 && r.pending_tick <= world.tick) {
      r.nav_point = r.pending_point;
      r.pending_tick = -1;
    }
    r.constrained = false;
    drive(cfg.limits(r.role), cfg.tick_s, r);
    clamp_to_arena(cfg, r);
    if (r.role == Role::kDefender && !cfg.defender_may_enter_zone) keep_out_of_zone(cfg, r);
  }
  ++world.tick;
  world.outcome = judge(cfg, world);
  return world.outcome;
}

}  // namespace keepout
