// the differential-drive controller: a navigation point to two motor powers
#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "keepout/robot.h"
#include "keepout/sim.h"

namespace keepout::robot {

double DriveConfig::max_wheel_speed_mm_s() const { return max_rpm / 60.0 * 2.0 * kPi * wheel_radius_mm; }

void validate(const DriveConfig& c) {
  auto positive = [](double v, const char* key) {
    if (!(v > 0.0) || !std::isfinite(v)) throw InvalidConfig(key, "must be a positive number");
  };
  positive(c.wheel_base_mm, "drive.wheel_base_mm");
  positive(c.wheel_radius_mm, "drive.wheel_radius_mm");
  positive(c.max_rpm, "drive.max_rpm");
  positive(c.turn_gain, "drive.turn_gain");
  positive(c.slow_radius_mm, "drive.slow_radius_mm");
  if (!(c.arrive_mm >= 0.0)) throw InvalidConfig("drive.arrive_mm", "must be 0 or more");
  for (auto [port, key] : {std::pair{c.left_port, "drive.left_port"}, std::pair{c.right_port, "drive.right_port"}})
    if (port < 0 || port > 2) throw InvalidConfig(key, "must be 0 (A), 1 (B) or 2 (C)");
  if (c.left_port == c.right_port) throw InvalidConfig("drive.right_port", "must differ from drive.left_port");
  if (c.min_power < 0 || c.min_power > 100) throw InvalidConfig("drive.min_power", "must be in [0, 100]");
  if (!(c.follow_gain >= 0.0) || !std::isfinite(c.follow_gain) || c.follow_gain > 1000.0)
    throw InvalidConfig("drive.follow_gain", "must be in [0, 1000] (1/s)");
  if (!(c.lead_s >= 0.0) || !(c.lead_s <= 1.0)) throw InvalidConfig("drive.lead_s", "must be in [0, 1] s");
  if (!(c.catch_up >= 1.0) || !(c.catch_up <= 4.0)) throw InvalidConfig("drive.catch_up", "must be in [1, 4]");
  if (!(c.leash_mm > 0.0) || !std::isfinite(c.leash_mm)) throw InvalidConfig("drive.leash_mm", "must be a positive number");
}

CarConfig DriveConfig::car() const { return {max_wheel_speed_mm_s(), wheel_base_mm, turn_gain}; }

namespace {

// wheel powers for a motion, slowed within the wheels' top speed (the car's
// car_wheel_limit, the arc kept)
WheelPowers powers(const DriveConfig& c, CarMotion m) {
  const CarConfig car = c.car();
  const CarWheels w = car_wheels(car, car_wheel_limit(car, m));
  auto power = [&](double s) {
    int p = static_cast<int>(std::lround(100.0 * s / car.wheel_speed_mm_s));
    if (p != 0 && std::abs(p) < c.min_power) p = p > 0 ? c.min_power : -c.min_power;
    p = std::clamp(p, -100, 100);
    return c.reverse ? -p : p;
  };
  return {power(w.left_mm_s), power(w.right_mm_s)};
}

}  // namespace

WheelPowers drive_to(const DriveConfig& c, const Pose& pose, Vec2 point, double max_speed_mm_s) {
  const Vec2 d = point - pose.pos;
  const double dist = norm(d);
  if (dist <= c.arrive_mm) return {};
  const double speed = std::min(max_speed_mm_s, c.max_wheel_speed_mm_s()) * std::min(1.0, dist / c.slow_radius_mm);
  return powers(c, car_heading_law(c.car(), pose.heading, d * (speed / dist)));
}

WheelPowers turn_powers(const DriveConfig& c, const Pose& pose, Vec2 point) {
  const Vec2 d = point - pose.pos;
  return powers(c, {0.0, c.turn_gain * wrap_angle(std::atan2(d.y, d.x) - pose.heading)});
}

Vec2 velocity_to(const DriveConfig& c, Vec2 pos, Vec2 point, double max_speed_mm_s) {
  const Vec2 d = point - pos;
  const double dist = norm(d);
  if (dist <= c.arrive_mm) return {};
  return d * (max_speed_mm_s * std::min(1.0, dist / c.slow_radius_mm) / dist);
}

Vec2 follow_velocity(const DriveConfig& c, Vec2 pos, const Reference& ref, double max_speed_mm_s) {
  Vec2 v = ref.vel + (ref.pos - pos) * c.follow_gain;
  const double speed = norm(v);
  if (speed > max_speed_mm_s) v *= max_speed_mm_s / speed;
  return v;
}

WheelPowers velocity_powers(const DriveConfig& c, const Pose& pose, Vec2 velocity) {
  return powers(c, car_steer(c.car(), pose.heading, velocity));
}

HolonomicCommand holonomic_velocity(const DriveConfig& c, const Pose& pose, Vec2 velocity, Vec2 face,
                                    double max_turn_rad_s, double hold_s) {
  const Vec2 to_face = face - pose.pos;
  const double err = norm(to_face) > 1e-9 ? wrap_angle(std::atan2(to_face.y, to_face.x) - pose.heading) : 0.0;
  const double angular = std::clamp(c.turn_gain * err, -max_turn_rad_s, max_turn_rad_s);
  const double mid = pose.heading + angular * hold_s / 2;  // the robot's heading half way through the hold
  const Vec2 fwd{std::cos(mid), std::sin(mid)};
  const Vec2 left{-fwd.y, fwd.x};
  return {dot(velocity, fwd), dot(velocity, left), angular};
}

namespace {

// the part of v along the unit normal -n (towards a boundary at distance d
// ahead) cut to sqrt(2 a (d - v delay)): what lets a robot stop there
Vec2 brake_towards(Vec2 v, Vec2 n, double d, double brake, double delay) {
  const double in = -dot(v, n);
  if (in <= 0.0) return v;
  const double room = std::max(0.0, d - in * delay);
  const double allowed = std::sqrt(2.0 * brake * room);
  return in > allowed ? v + n * (in - allowed) : v;
}

}  // namespace

Vec2 brake_for_rules(const SimConfig& game, Role role, Vec2 pos, Vec2 v, double brake, double delay) {
  const double r = game.robot_radius_mm;
  v = brake_towards(v, {1, 0}, pos.x - r, brake, delay);
  v = brake_towards(v, {-1, 0}, game.arena_width_mm - r - pos.x, brake, delay);
  v = brake_towards(v, {0, 1}, pos.y - r, brake, delay);
  v = brake_towards(v, {0, -1}, game.arena_height_mm - r - pos.y, brake, delay);
  if (role == Role::kDefender && !game.defender_may_enter_zone) {
    const Vec2 out = pos - game.target();
    const double d = norm(out);
    if (d > 0.0) v = brake_towards(v, out * (1.0 / d), d - game.zone_radius_mm - r, brake, delay);
  }
  return v;
}

HolonomicCommand holonomic_to(const DriveConfig& c, const Pose& pose, Vec2 point, Vec2 face, double max_speed_mm_s,
                              double max_turn_rad_s, double hold_s) {
  return holonomic_velocity(c, pose, velocity_to(c, pose.pos, point, max_speed_mm_s), face, max_turn_rad_s, hold_s);
}

void move(const DriveConfig& c, const WheelPowers& p, double dt_s, Pose& pose, Vec2* velocity) {
  const double vmax = c.max_wheel_speed_mm_s();
  const double sign = c.reverse ? -1.0 : 1.0;
  const CarMotion m = car_of_wheels(c.car(), {sign * vmax * p.left / 100.0, sign * vmax * p.right / 100.0});
  const Vec2 v = car_move(m, dt_s, pose.pos, pose.heading);
  if (velocity) *velocity = v;
}

}  // namespace keepout::robot
