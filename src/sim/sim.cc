#include "keepout/sim.h"

#include "keepout/plan.h"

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
  if (!ok) throw InvalidConfig(std::string(field), std::string(allowed));
}

// a duration that the simulation can count in ticks: a whole number of them
// (to a millionth of a tick), at least `min_ticks` and at most kMaxTrialTicks
void require_whole_ticks(double seconds, double tick_s, std::string_view field, double min_ticks) {
  const double ticks = seconds / tick_s;
  if (seconds > 0.0) min_ticks = std::max(min_ticks, 1.0);  // a positive time is not rounded to none
  require(std::isfinite(ticks) && ticks <= static_cast<double>(kMaxTrialTicks), field,
          fmt::format("must be at most {} ticks of timing.tick_s = {} s (a trial longer than that "
                      "cannot be simulated)", kMaxTrialTicks, tick_s));
  require(std::abs(ticks - std::round(ticks)) < 1e-6, field,
          fmt::format("must be a whole number of ticks of timing.tick_s = {} s", tick_s));
  require(std::round(ticks) >= min_ticks, field,
          fmt::format("must be at least {} tick{} of timing.tick_s = {} s", min_ticks, min_ticks == 1.0 ? "" : "s", tick_s));
}

// the point-to-point controller: aim for the largest speed from which the robot
// can still stop at the point (sqrt(2 a d)), no faster than the limit and no
// further than the point in one tick; move the velocity toward that aim by at
// most a_max * dt. Semi-implicit Euler: position moves with the new velocity.
void drive_car(const SimConfig& cfg, const RobotLimits& lim, Vec2 wanted, Robot& r);

void drive(const SimConfig& cfg, const RobotLimits& lim, Robot& r) {
  const double dt = cfg.tick_s;
  // with a planned path: aim at the next waypoint, taken once within a tick of
  // it, at a speed from which the robot can slow to what the turn there allows
  // (the cosine of the turn times the top speed; 0 at the last one)
  Vec2 aim = r.nav_point;
  double corner_speed = 0.0;
  if (!r.path.empty()) {
    while (r.next_waypoint + 1 < r.path.size() &&
           distance(r.pos, r.path[r.next_waypoint]) <= lim.max_speed_mm_s * dt)
      ++r.next_waypoint;
    aim = r.path[r.next_waypoint];
    if (r.next_waypoint + 1 < r.path.size()) {
      const Vec2 in = unit_or(aim - r.pos, {});
      const Vec2 out = unit_or(r.path[r.next_waypoint + 1] - aim, {});
      corner_speed = lim.max_speed_mm_s * std::max(0.0, dot(in, out));
    }
  }
  const Vec2 to_point = aim - r.pos;
  const double dist = norm(to_point);
  Vec2 wanted;
  if (dist > 0.0) {
    double speed = std::min({lim.max_speed_mm_s, std::sqrt(2.0 * lim.max_accel_mm_s2 * dist), dist / dt});
    if (corner_speed > 0.0)
      speed = std::min(lim.max_speed_mm_s,
                       std::max(speed, std::sqrt(corner_speed * corner_speed + 2.0 * lim.max_accel_mm_s2 * dist)));
    wanted = to_point * (speed / dist);
  }
  if (cfg.drive == DriveModel::kDifferential) {
    drive_car(cfg, lim, wanted, r);
    return;
  }
  Vec2 dv = wanted - r.vel;
  const double dv_len = norm(dv);
  const double dv_max = lim.max_accel_mm_s2 * dt;
  if (dv_len > dv_max) dv *= dv_max / dv_len;
  r.vel += dv;
  r.pos += r.vel * dt;
}

// a differential-drive car after the velocity the disc controller wants: the
// car's heading controller (car_steer), its forward speed changed by at most
// a_max dt a tick, within its wheels' top speed (car_wheel_limit), moved along
// its new heading (car_move); its velocity is along it (walls and contacts may
// cut it; the next tick drives on with what is left along the heading)
void drive_car(const SimConfig& cfg, const RobotLimits& lim, Vec2 wanted, Robot& r) {
  const double dt = cfg.tick_s;
  CarMotion m = car_steer(cfg.car, r.heading, wanted);
  const double v0 = dot(r.vel, Vec2{std::cos(r.heading), std::sin(r.heading)});
  const double dv_max = lim.max_accel_mm_s2 * dt;
  m.forward_mm_s = v0 + std::clamp(m.forward_mm_s - v0, -dv_max, dv_max);
  m = car_wheel_limit(cfg.car, m);
  r.vel = car_move(m, dt, r.pos, r.heading);
}

// obstacles stop a robot like walls: it is put back on the surface and loses
// the part of its velocity into the obstacle
void push_out_of_obstacles(const SimConfig& cfg, Robot& r) {
  for (int pass = 0; pass < 2; ++pass)
    for (const Obstacle& o : cfg.obstacles) {
      Vec2 n;
      const double d = signed_distance(o, r.pos, &n);
      if (d >= cfg.robot_radius_mm) continue;
      r.pos += n * (cfg.robot_radius_mm - d);
      const double inward = dot(r.vel, n);
      if (inward < 0.0) r.vel -= n * inward;
      r.constrained = true;
    }
}

// team-mates do not pass through each other: overlapping pairs are moved apart
// equally along the line between them and lose their speed toward each other; true if any overlapped
bool separate_team_mates(const SimConfig& cfg, World& w) {
  bool any = false;
  for (std::size_t i = 0; i < w.robots.size(); ++i)
    for (std::size_t j = i + 1; j < w.robots.size(); ++j) {
      Robot& a = w.robots[i];
      Robot& b = w.robots[j];
      if (a.role != b.role || a.impeded || b.impeded) continue;
      any |= separate(cfg, a, b);
    }
  return any;
}

}  // namespace

bool separate(const SimConfig& cfg, Robot& a, Robot& b, double share_a) {
  const double gap = 2.0 * cfg.robot_radius_mm;
  const Vec2 ab = b.pos - a.pos;
  const double d2 = norm2(ab);
  if (d2 >= gap * gap) return false;
  const double d = std::sqrt(d2);
  const Vec2 n = d > 0.0 ? ab * (1.0 / d) : Vec2{1.0, 0.0};
  const double push = (gap - d) + 2.0 * kContactTolerance_mm;  // a hair more, so that rounds settle
  a.pos -= n * (push * share_a);
  b.pos += n * (push * (1.0 - share_a));
  // each loses its own speed toward the other, as against a wall (so no robot speeds up)
  const double a_in = dot(a.vel, n), b_in = dot(b.vel, n);
  if (a_in > 0.0) a.vel -= n * a_in;
  if (b_in < 0.0) b.vel -= n * b_in;
  a.constrained = b.constrained = true;
  return true;
}

namespace {

// walls clamp: the robot stops against the wall, no bounce (inline in the tick)
inline void clamp(const SimConfig& cfg, Robot& r) {
  const double rr = cfg.robot_radius_mm;
  const double hi_x = cfg.arena_width_mm - rr, hi_y = cfg.arena_height_mm - rr;
  if (r.pos.x < rr) { r.pos.x = rr; r.vel.x = std::max(r.vel.x, 0.0); r.constrained = true; }
  if (r.pos.x > hi_x) { r.pos.x = hi_x; r.vel.x = std::min(r.vel.x, 0.0); r.constrained = true; }
  if (r.pos.y < rr) { r.pos.y = rr; r.vel.y = std::max(r.vel.y, 0.0); r.constrained = true; }
  if (r.pos.y > hi_y) { r.pos.y = hi_y; r.vel.y = std::min(r.vel.y, 0.0); r.constrained = true; }
}

}  // namespace

void clamp_to_arena(const SimConfig& cfg, Robot& r) { clamp(cfg, r); }

namespace {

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

InvalidConfig::InvalidConfig(std::string key, std::string message)
    : std::invalid_argument(fmt::format("{}: {}", key, message)), key_(std::move(key)), message_(std::move(message)) {}

std::string_view to_string(Role role) { return name_in(kRoleNames, role); }

std::string_view to_string(Outcome o) { return name_in(kOutcomeNames, o); }

std::string_view to_string(DriveModel m) { return name_in(kDriveModelNames, m); }

std::int64_t SimConfig::latency_ticks() const { return whole_ticks(latency_s, tick_s); }
std::int64_t SimConfig::decision_ticks() const { return whole_ticks(decision_period_s, tick_s); }
std::int64_t SimConfig::time_limit_ticks() const { return whole_ticks(time_limit_s, tick_s); }

void validate(const SimConfig& c) {
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  // at most a kilometre: beyond it distances squared lose the millimetre, and 1e308 overflows them
  require(positive(c.arena_width_mm) && c.arena_width_mm <= 1e6, "arena.width_mm",
          "must be a positive number of mm, at most 1000000 (a kilometre)");
  require(positive(c.arena_height_mm) && c.arena_height_mm <= 1e6, "arena.height_mm",
          "must be a positive number of mm, at most 1000000 (a kilometre)");
  require(positive(c.robot_radius_mm), "robots.radius_mm", "must be a positive number");
  require(positive(c.ball_radius_mm), "arena.ball_radius_mm", "must be a positive number");
  require(std::isfinite(c.zone_radius_mm) && c.zone_radius_mm >= c.ball_radius_mm,
          "arena.zone_radius_mm", "must be at least the ball radius");
  const double half_min = 0.5 * std::min(c.arena_width_mm, c.arena_height_mm);
  require(c.zone_radius_mm + 2.0 * c.robot_radius_mm < half_min, "arena.zone_radius_mm",
          fmt::format("a defender must fit between the zone and the walls: zone radius plus a "
                      "robot diameter (robots.radius_mm) below half the smaller arena side "
                      "(arena.width_mm, arena.height_mm: {} mm)", half_min));
  for (auto [lim, name] : {std::pair{&c.attacker, "attacker"}, std::pair{&c.defender, "defender"}}) {
    require(positive(lim->max_speed_mm_s), fmt::format("{}.max_speed_mm_s", name),
            "must be a positive number");
    require(positive(lim->max_accel_mm_s2), fmt::format("{}.max_accel_mm_s2", name),
            "must be a positive number");
  }
  require(positive(c.tick_s), "timing.tick_s", "must be a positive number");
  require(std::isfinite(c.latency_s) && c.latency_s >= 0.0, "timing.latency_s",
          "must be zero or positive");
  require_whole_ticks(c.latency_s, c.tick_s, "timing.latency_s", 0.0);
  require(positive(c.decision_period_s), "timing.decision_period_s", "must be a positive number");
  require_whole_ticks(c.decision_period_s, c.tick_s, "timing.decision_period_s", 1.0);
  require(c.latency_s < c.decision_period_s, "timing.latency_s",
          "must be shorter than timing.decision_period_s (one command in flight per robot)");
  require(positive(c.time_limit_s), "rules.time_limit_s", "must be a positive number");
  require_whole_ticks(c.time_limit_s, c.tick_s, "rules.time_limit_s", 1.0);
  require(positive(c.plan_cell_mm) && c.plan_cell_mm <= c.robot_radius_mm, "arena.plan_cell_mm",
          "must be positive and at most the robot radius (robots.radius_mm)");
  for (auto [lim, name] : {std::pair{&c.attacker, "attacker"}, std::pair{&c.defender, "defender"}})
    require(c.obstacles.empty() || lim->max_speed_mm_s * c.tick_s < c.robot_radius_mm,
            fmt::format("{}.max_speed_mm_s", name),
            "with obstacles, a robot must move less than its radius (robots.radius_mm) in a tick "
            "(timing.tick_s), or it could pass through a wall");
  if (c.drive == DriveModel::kDifferential) {
    const CarConfig& k = c.car;
    require(positive(k.wheel_speed_mm_s), "robots.wheel_speed_mm_s", "must be a positive number");
    require(positive(k.wheel_base_mm), "robots.wheel_base_mm", "must be a positive number");
    require(positive(k.turn_gain_per_s) && k.turn_gain_per_s * c.tick_s <= 1.0, "robots.turn_gain_per_s",
            fmt::format("must be positive and at most 1 / timing.tick_s = {} (a larger gain turns past the "
                        "heading it aims at within a tick)", 1.0 / c.tick_s));
    for (auto [lim, name] : {std::pair{&c.attacker, "attacker"}, std::pair{&c.defender, "defender"}})
      require(lim->max_speed_mm_s <= k.wheel_speed_mm_s, fmt::format("{}.max_speed_mm_s", name),
              fmt::format("must be at most robots.wheel_speed_mm_s = {} mm/s (a car drives no faster than its "
                          "wheels)", k.wheel_speed_mm_s));
  }
  for (std::size_t i = 0; i < c.obstacles.size(); ++i) {
    const Obstacle& o = c.obstacles[i];
    const std::string key = fmt::format("arena.obstacles[{}]", i);
    const bool finite = std::isfinite(o.a.x) && std::isfinite(o.a.y) && std::isfinite(o.b.x) &&
                        std::isfinite(o.b.y) && std::isfinite(o.size);
    require(finite, key, "coordinates and sizes must be finite numbers");
    switch (o.kind) {
      case Obstacle::Kind::kCircle: require(o.size > 0.0, key + ".radius_mm", "must be positive"); break;
      case Obstacle::Kind::kRect:
        require(o.a.x < o.b.x && o.a.y < o.b.y, key, "min_mm must be below max_mm in x and in y");
        break;
      case Obstacle::Kind::kWall:
        require(o.size > 0.0, key + ".thickness_mm", "must be positive");
        require(distance(o.a, o.b) > 0.0, key, "from_mm and to_mm must differ");
        break;
    }
    require(signed_distance(o, c.target()) > c.zone_radius_mm, key,
            "must leave the target zone free (the ball must stay reachable)");
  }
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

World make_world(const SimConfig& cfg, std::span<const Role> roles, std::span<const Vec2> positions) {
  World w = make_world(roles, positions);
  if (!cfg.obstacles.empty()) {
    w.planner = std::make_shared<const Planner>(cfg);
  }
  return w;
}

bool inside_zone(const SimConfig& cfg, Vec2 pos) {
  const double keep = cfg.zone_radius_mm + cfg.robot_radius_mm - kContactTolerance_mm;
  return norm2(pos - cfg.target()) < keep * keep;
}

namespace {

// the outcome rules; with `mark` non-null (the same world), attackers touched by a defender are marked impeded
// an attacker touched by a defender leaves play: it stops from the next tick on
void impede(Robot& m) {
  m.impeded = true;
  m.nav_point = m.pos;
  m.pending_tick = -1;
  m.path.clear();
}

Outcome rules(const SimConfig& cfg, const World& world, World* mark) {
  const Vec2 t = cfg.target();
  const double ball_touch = cfg.robot_radius_mm + cfg.ball_radius_mm + kContactTolerance_mm;
  const double robot_touch = 2.0 * cfg.robot_radius_mm + kContactTolerance_mm;
  // tick >= T0 / dt without a division per tick (validate() makes T0 a whole number of ticks)
  auto running_or_timeout = [&] {
    return static_cast<double>(world.tick) * cfg.tick_s >= cfg.time_limit_s - 0.5 * cfg.tick_s ? Outcome::kTimeout
                                                                                               : Outcome::kRunning;
  };
  // one attacker and one defender (the report's game): the same rules, the
  // same arithmetic, without the loops
  if (world.robots.size() == 2 && world.robots[0].role == Role::kAttacker &&
      world.robots[1].role == Role::kDefender) {
    const Robot& a = world.robots[0];
    const Robot& d = world.robots[1];
    if (a.impeded) return Outcome::kImpeded;
    if (norm2(a.pos - t) <= ball_touch * ball_touch) return Outcome::kAttackerWins;
    if (norm2(a.pos - d.pos) <= robot_touch * robot_touch) {
      if (mark != nullptr) impede(mark->robots[0]);
      return Outcome::kImpeded;
    }
    return running_or_timeout();
  }
  for (const Robot& r : world.robots)
    if (r.role == Role::kAttacker && !r.impeded && norm2(r.pos - t) <= ball_touch * ball_touch)
      return Outcome::kAttackerWins;
  bool any_left = false;
  for (std::size_t i = 0; i < world.robots.size(); ++i) {
    const Robot& a = world.robots[i];
    if (a.role != Role::kAttacker || a.impeded) continue;
    bool touched = false;
    for (const Robot& d : world.robots)
      if (d.role == Role::kDefender && norm2(a.pos - d.pos) <= robot_touch * robot_touch) touched = true;
    if (!touched) {
      any_left = true;
    } else if (mark != nullptr) {
      impede(mark->robots[i]);
    }
  }
  if (!any_left) return Outcome::kImpeded;
  return running_or_timeout();
}

// a new navigation point: planned round the obstacles, or straight there
void head_for(World& world, Robot& r, Vec2 point) {
  r.nav_point = point;
  r.next_waypoint = 0;
  r.path.clear();
  if (world.planner == nullptr) return;
  // the planner's working memory: one per thread, reused from plan to plan
  // (plans do not depend on what it held before)
  thread_local PlanScratch scratch;
  if (!world.planner->plan(r.pos, point, scratch, r.path)) {
    r.path.clear();
    r.nav_point = r.pos;  // no way there: hold position
    return;
  }
  r.nav_point = r.path.back();
}

}  // namespace

Outcome judge(const SimConfig& cfg, const World& world) { return rules(cfg, world, nullptr); }

Outcome judge_and_mark(const SimConfig& cfg, World& world) { return rules(cfg, world, &world); }

Outcome step(const SimConfig& cfg, World& world, std::span<const Command> commands) {
  if (world.outcome != Outcome::kRunning) return world.outcome;
  move_robots(cfg, world, commands);
  world.outcome = rules(cfg, world, &world);
  return world.outcome;
}

void move_robots(const SimConfig& cfg, World& world, std::span<const Command> commands) {
  const std::int64_t latency = commands.empty() ? 0 : cfg.latency_ticks();
  for (const Command& c : commands) {
    Robot& r = world.robots.at(static_cast<std::size_t>(c.robot));
    if (r.impeded) continue;
    r.pending_point = c.nav_point;
    r.pending_tick = world.tick + latency;
  }
  const bool obstacles = !cfg.obstacles.empty();
  for (Robot& r : world.robots) {
    r.constrained = false;
    if (r.impeded) {
      r.vel = {};
      continue;
    }
    if (r.pending_tick >= 0 && r.pending_tick <= world.tick) {
      head_for(world, r, r.pending_point);
      r.pending_tick = -1;
    } else if (obstacles && !r.path.empty() && r.next_waypoint < r.path.size() &&
               !world.planner->line_clear(r.pos, r.path[r.next_waypoint])) {
      head_for(world, r, r.nav_point);  // pushed off the path: plan again
    }
    drive(cfg, cfg.limits(r.role), r);
    clamp(cfg, r);
    if (obstacles) push_out_of_obstacles(cfg, r);
    if (r.role == Role::kDefender && !cfg.defender_may_enter_zone) keep_out_of_zone(cfg, r);
  }
  if (world.robots.size() > 2) {
    // contacts and the fixed constraints, a few rounds: a wall or the zone may
    // push a robot back into its team-mate
    for (int round = 0; round < 16 && separate_team_mates(cfg, world); ++round)
      for (Robot& r : world.robots) {
        if (r.impeded || !r.constrained) continue;
        clamp(cfg, r);
        if (obstacles) push_out_of_obstacles(cfg, r);
        if (r.role == Role::kDefender && !cfg.defender_may_enter_zone) keep_out_of_zone(cfg, r);
      }
  }
  ++world.tick;
}

}  // namespace keepout
