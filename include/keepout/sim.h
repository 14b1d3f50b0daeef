// sim: the Keepout arena, robots as discs with bounded speed and acceleration,
// and one deterministic step function over a const config and a mutable world.
// Knows nothing of learning, drawing or files.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "keepout/geom.h"
#include "keepout/names.h"

namespace keepout {

enum class Role : std::uint8_t { kAttacker, kDefender };
inline constexpr Name<Role> kRoleNames[] = {{"attacker", Role::kAttacker}, {"defender", Role::kDefender}};
std::string_view to_string(Role role);
// the other side
constexpr Role other(Role role) { return role == Role::kAttacker ? Role::kDefender : Role::kAttacker; }

struct RobotLimits {
  double max_speed_mm_s = 0.0;
  double max_accel_mm_s2 = 0.0;
};

// a static obstacle: robots collide with it (no bounce, they slide along) and
// never pass through it
struct Obstacle {
  enum class Kind : std::uint8_t { kCircle, kRect, kWall };
  Kind kind = Kind::kCircle;
  Vec2 a;             // circle: centre; rect: lower-left corner; wall: one end
  Vec2 b;             // rect: upper-right corner; wall: the other end
  double size = 0.0;  // circle: radius; wall: thickness (a capsule round the segment)
};
inline constexpr Name<Obstacle::Kind> kObstacleKindNames[] = {
    {"circle", Obstacle::Kind::kCircle}, {"rect", Obstacle::Kind::kRect}, {"wall", Obstacle::Kind::kWall}};
std::string_view to_string(Obstacle::Kind kind);

// the distance from p to the obstacle's surface, negative inside, and the
// outward unit normal at the nearest surface point
double signed_distance(const Obstacle& o, Vec2 p, Vec2* normal = nullptr);

// what every validate() throws: the config key that is wrong and what it
// should be, as data (what() is "key: message"). The config reader adds where
// the key was set (file:line:col); callers that build configs in code see the key.
class InvalidConfig : public std::invalid_argument {
 public:
  InvalidConfig(std::string key, std::string message);
  const std::string& key() const { return key_; }
  const std::string& message() const { return message_; }

 private:
  std::string key_, message_;
};

// the longest trial validate() accepts, in ticks: a bound on the work of one
// trial (at about 10 million ticks a second, a second or so of simulation)
inline constexpr std::int64_t kMaxTrialTicks = 10'000'000;

// how a robot moves (docs/MODEL.md, "Robots"): the report's disc, which accelerates in
// any direction, or a differential-drive car (ours: a rig's LEGO NXT cars), which
// drives along its heading and turns as its two wheels allow
enum class DriveModel : std::uint8_t { kHolonomic, kDifferential };
inline constexpr Name<DriveModel> kDriveModelNames[] = {{"holonomic", DriveModel::kHolonomic},
                                                        {"differential", DriveModel::kDifferential}};
std::string_view to_string(DriveModel model);

// a differential-drive car's wheels and heading controller (used when
// SimConfig::drive is kDifferential): the robot loop's drive controller for
// NXT cars, the same numbers as its drive.* keys (the session refuses a rig
// whose drive.* keys give another car than the game's robots.* keys)
struct CarConfig {
  double wheel_speed_mm_s = 469.0;  // a wheel's top speed: the NXT kit's 56 mm wheel at 160 rpm
  double wheel_base_mm = 120.0;     // between the wheels: spinning on the spot turns at 2 wheel speed / base
  double turn_gain_per_s = 2.5;     // rad/s of turn per rad of heading error
};

// --- the car: the one differential-drive model --------------------------------
//
// The simulator's car (SimConfig::drive kDifferential), the robot loop's drive
// controller for NXT cars (robot::velocity_powers, drive_to) and the simulated
// NXT car (robot::SimBrick) are this one model (docs/MODEL.md, "Robots"):
// car_steer turns a wanted velocity into a forward speed and a turn rate,
// car_wheel_limit keeps them within the wheels' top speed, car_wheels and
// car_of_wheels go between a motion and the two wheels' speeds, and car_move
// moves the body.

// a car's motion: its forward speed (mm/s, along its heading) and turn rate (rad/s, anticlockwise)
struct CarMotion {
  double forward_mm_s = 0.0;
  double turn_rad_s = 0.0;
};
// a car asked to go slower than this share of its wheels' top speed stands
// (as the rig's NXT cars do: their motors do not turn a loaded wheel so slowly)
inline constexpr double kCarStandStillShare = 0.05;

// The heading controller: a wanted velocity to a motion. Slower than
// kCarStandStillShare of the wheel speed it stands; a wanted direction more
// than 90 degrees off the heading turns the car on the spot, otherwise it
// drives at the wanted speed (at most the wheels') times the cosine of the
// error; the turn rate is turn_gain_per_s times the error.
CarMotion car_steer(const CarConfig& car, double heading, Vec2 wanted);
// the same law without the stand-still rule: a car driven to a point (the
// robot loop's resets) slows near it and stops where it arrives
CarMotion car_heading_law(const CarConfig& car, double heading, Vec2 wanted);
// the motion slowed, speed and turn together (the arc is kept), when a wheel
// would exceed its top speed
CarMotion car_wheel_limit(const CarConfig& car, CarMotion m);
// the two wheels' speeds (mm/s) of a motion, and the motion of two wheels' speeds
struct CarWheels {
  double left_mm_s = 0.0;
  double right_mm_s = 0.0;
};
CarWheels car_wheels(const CarConfig& car, CarMotion m);
CarMotion car_of_wheels(const CarConfig& car, CarWheels w);
// the body after dt seconds of the motion: it turns, then moves along its new
// heading (the simulator's tick); returns the velocity it moves with
Vec2 car_move(CarMotion m, double dt_s, Vec2& pos, double& heading);

// static description of the game's physics; the defaults and where each comes from are in docs/MODEL.md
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
  std::vector<Obstacle> obstacles;  // none in the report's arena
  double plan_cell_mm = 25.0;       // the path planner's grid, used when there are obstacles
  DriveModel drive = DriveModel::kHolonomic;
  CarConfig car;                    // with DriveModel::kDifferential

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
  kImpeded,       // every attacker was touched by a defender: defender wins
  kTimeout,       // T0 elapsed: defender wins
};
inline constexpr Name<Outcome> kOutcomeNames[] = {{"running", Outcome::kRunning},
                                                  {"attacker_wins", Outcome::kAttackerWins},
                                                  {"impeded", Outcome::kImpeded},
                                                  {"timeout", Outcome::kTimeout}};
std::string_view to_string(Outcome outcome);

struct Robot {
  Role role = Role::kAttacker;
  Vec2 pos;
  Vec2 vel;
  // radians from +x; a differential-drive car drives along it (a disc ignores it).
  // A trial starts with every robot facing the ball (Env::reset).
  double heading = 0.0;
  Vec2 nav_point;  // where the drive controller is heading now
  // a command in flight: it becomes nav_point at tick pending_tick (-1: none)
  Vec2 pending_point;
  std::int64_t pending_tick = -1;
  // a wall, an obstacle, a team-mate or the zone rule stopped this robot during the last tick
  bool constrained = false;
  // an attacker touched by a defender leaves play: it stops where it was
  // touched and no longer moves, collides, impedes or wins
  bool impeded = false;
  // the planned way to nav_point round obstacles (empty: straight there)
  std::vector<Vec2> path;
  std::size_t next_waypoint = 0;
};

// a new navigation point for one robot, issued now and obeyed after the latency
struct Command {
  int robot = 0;
  Vec2 nav_point;
};

class Planner;

// the mutable state of one trial
struct World {
  std::vector<Robot> robots;
  // with obstacles: the planner built from the config, shared and read-only, so
  // a copy of a world is independent of its original (the planner's working
  // memory is the stepping thread's own)
  std::shared_ptr<const Planner> planner;
  std::int64_t tick = 0;
  Outcome outcome = Outcome::kRunning;

  double time_s(const SimConfig& cfg) const { return static_cast<double>(tick) * cfg.tick_s; }
};

// the index of the robot of `role` nearest to p, skipping robot `skip`, among
// those still in play (not impeded) when in_play_only; ties go to the lower
// index; -1 when there is none. Robots: a range of anything with role, pos and
// impeded (World::robots, a replay's frame).
template <class Robots>
std::ptrdiff_t nearest_robot(const Robots& robots, Vec2 p, Role role, std::size_t skip, bool in_play_only) {
  std::ptrdiff_t best = -1;
  double best_d2 = 0.0;
  std::size_t i = 0;
  for (const auto& r : robots) {
    if (i != skip && r.role == role && !(in_play_only && r.impeded)) {
      const double d2 = norm2(r.pos - p);
      if (best < 0 || d2 < best_d2) {
        best = static_cast<std::ptrdiff_t>(i);
        best_d2 = d2;
      }
    }
    ++i;
  }
  return best;
}

// a world with robots at rest at the given positions, each heading for where it
// stands; with obstacles in cfg, also its planner
World make_world(std::span<const Role> roles, std::span<const Vec2> positions);
World make_world(const SimConfig& cfg, std::span<const Role> roles, std::span<const Vec2> positions);

// advances the world by one tick: schedules `commands` (a new navigation point
// is planned round obstacles when it takes effect), moves every robot in play
// with the drive controller, applies walls, obstacles, team-mate contacts and
// the zone rule, then the outcome rules in order: an attacker touching the ball
// wins; an attacker touching a defender is impeded and leaves play, and when no
// attacker is left the defenders win; then the time-out. Returns the outcome; a
// world whose trial has ended no longer moves.
Outcome step(const SimConfig& cfg, World& world, std::span<const Command> commands = {});

// step() without the outcome rules: the robots move for one tick (commands
// scheduled, the drive controller, walls, obstacles, team-mates, the zone
// rule) and the tick advances, whatever the outcome. The robot loop's
// reference robots move by it, so that a rig's robots are driven as the
// simulator's would be (docs/ROBOTS.md, "From the simulator to the robots").
void move_robots(const SimConfig& cfg, World& world, std::span<const Command> commands = {});

// step()'s contact rules, for a world of robots that are not simulated here
// (the robot loop's stand-in rig, where robots of both teams are bodies that
// collide). separate: when a and b overlap they are moved apart along the line
// between them, a by share_a of the overlap and b by the rest (0.5 each in
// step(); 1 or 0 when the other cannot move), and each loses its speed toward
// the other; true if they overlapped. clamp_to_arena: a robot past a wall is
// put back against it and stops there, no bounce.
bool separate(const SimConfig& cfg, Robot& a, Robot& b, double share_a = 0.5);
void clamp_to_arena(const SimConfig& cfg, Robot& r);

// the outcome rules alone, on the world as it stands
Outcome judge(const SimConfig& cfg, const World& world);

// judge, and mark every attacker a defender touches impeded (it leaves play):
// the rules step applies, for a world whose robots were measured, not simulated
Outcome judge_and_mark(const SimConfig& cfg, World& world);

// true when a defender's disc overlaps the target zone
bool inside_zone(const SimConfig& cfg, Vec2 pos);

// true when a disc of `radius` at p overlaps an obstacle
bool hits_obstacle(const SimConfig& cfg, Vec2 p, double radius);

}  // namespace keepout
