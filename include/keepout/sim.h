// sim: the Keepout arena, robots as discs with bounded speed and acceleration,
// and one deterministic step function over a const config and a mutable world.
// Knows nothing of learning, drawing or files.
#pragma once

#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

#include "keepout/geom.h"

namespace keepout {

enum class Role : std::uint8_t { kAttacker, kDefender };
std::string_view to_string(Role role);

struct RobotLimits {
  double max_speed_mm_s = 0.0;
  double max_accel_mm_s2 = 0.0;
};

// static description of the game's physics; defaults are DESIGN.md section 1
struct SimConfig {
  double arena_width_mm = 2800.0;
  double arena_height_mm = 2300.0;
  double ball_radius_mm = 21.0;
  double zone_radius_mm = 300.0;
  double robot_radius_mm = 90.0;
  RobotLimits attacker{1500.0, 3000.0};
  RobotLimits defender{1000.0, 3000.0};
  double tick_s = 0.010;
  double latency_s = 0.010;          // command latency, in simulated time
  double decision_period_s = 0.100;  // agents choose an action point this often
  double time_limit_s = 10.0;        // T0: then the trial is aborted, defender wins
  bool defender_may_enter_zone = false;

  // the target point T, the ball centre, at the arena centre
  Vec2 target() const { return {0.5 * arena_width_mm, 0.5 * arena_height_mm}; }
  const RobotLimits& limits(Role role) const {
    return role == Role::kAttacker ? attacker : defender;
  }
  // the times above as whole numbers of ticks (validate() checks they are whole)
  std::int64_t latency_ticks() const;
  std::int64_t decision_ticks() const;
  std::int64_t time_limit_ticks() const;
};

// throws std::invalid_argument naming the offending field and what is allowed
void validate(const SimConfig& cfg);

enum class Outcome : std::uint8_t {
  kRunning,
  kAttackerWins,  // an attacker touched the ball
  kImpeded,       // an attacker and a defender touched: defender wins
  kTimeout,       // T0 elapsed: defender wins
};
std::string_view to_string(Outcome outcome);
inline bool defender_won(Outcome o) { return o == Outcome::kImpeded || o == Outcome::kTimeout; }

struct Robot {
  Role role = Role::kAttacker;
  Vec2 pos;
  Vec2 vel;
  Vec2 nav_point;  // where the drive controller is heading now
  // a command in flight: it becomes nav_point at tick pending_tick (-1: none)
  Vec2 pending_point;
  std::int64_t pending_tick = -1;
  // a wall or the zone rule stopped this robot during the last tick
  bool constrained = false;
};

// a new navigation point for one robot, issued now and obeyed after the latency
struct Command {
  int robot = 0;
  Vec2 nav_point;
};

// the mutable state of one trial
struct World {
  std::vector<Robot> robots;
  std::int64_t tick = 0;
  Outcome outcome = Outcome::kRunning;

  double time_s(const SimConfig& cfg) const { return static_cast<double>(tick) * cfg.tick_s; }
};

// a world with robots at rest at the given positions, each heading for where it stands
World make_world(std::span<const Role> roles, std::span<const Vec2> positions);

// advances the world by one tick: schedules `commands`, moves every robot with
// the drive controller, applies walls and the zone rule, then checks the
// outcome rules in order (ball touched, robots touched, time-out). Returns the
// outcome; a world whose trial has ended no longer moves.
Outcome step(const SimConfig& cfg, World& world, std::span<const Command> commands = {});

// the outcome rules alone, on the world as it stands
Outcome judge(const SimConfig& cfg, const World& world);

// true when a defender's disc overlaps the target zone
bool inside_zone(const SimConfig& cfg, Vec2 pos);

}  // namespace keepout
