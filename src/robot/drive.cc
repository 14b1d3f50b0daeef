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
}

WheelPowers drive_to(const DriveConfig& c, const Pose& pose, Vec2 point, double max_speed_mm_s) {
  const Vec2 d = point - pose.pos;
  const double dist = norm(d);
  if (dist <= c.arrive_mm) return {};
  const double vmax = c.max_wheel_speed_mm_s();
  const double speed = std::min(max_speed_mm_s, vmax) * std::min(1.0, dist / c.slow_radius_mm);
  const double err = wrap_angle(std::atan2(d.y, d.x) - pose.heading);
  double v, w;
  if (std::abs(err) > 0.5 * kPi) {
    v = 0.0;  // well behind: turn on the spot first
    w = c.turn_gain * err;
  } else {
    v = speed * std::cos(err);
    w = c.turn_gain * err;
  }
  double vl = v - 0.5 * w * c.wheel_base_mm, vr = v + 0.5 * w * c.wheel_base_mm;
  const double top = std::max(std::abs(vl), std::abs(vr));
  if (top > vmax) {  // keep the arc, slow down
    vl *= vmax / top;
    vr *= vmax / top;
  }
  auto power = [&](double s) {
    int p = static_cast<int>(std::lround(100.0 * s / vmax));
    if (p != 0 && std::abs(p) < c.min_power) p = p > 0 ? c.min_power : -c.min_power;
    p = std::clamp(p, -100, 100);
    return c.reverse ? -p : p;
  };
  return {power(vl), power(vr)};
}

Vec2 velocity_to(const DriveConfig& c, Vec2 pos, Vec2 point, double max_speed_mm_s) {
  const Vec2 d = point - pos;
  const double dist = norm(d);
  if (dist <= c.arrive_mm) return {};
  return d * (max_speed_mm_s * std::min(1.0, dist / c.slow_radius_mm) / dist);
}

HolonomicCommand holonomic_to(const DriveConfig& c, const Pose& pose, Vec2 point, Vec2 face, double max_speed_mm_s,
                              double max_turn_rad_s) {
  const Vec2 v = velocity_to(c, pose.pos, point, max_speed_mm_s);
  const Vec2 fwd{std::cos(pose.heading), std::sin(pose.heading)};
  const Vec2 left{-fwd.y, fwd.x};
  const Vec2 to_face = face - pose.pos;
  const double err = norm(to_face) > 1e-9 ? wrap_angle(std::atan2(to_face.y, to_face.x) - pose.heading) : 0.0;
  return {dot(v, fwd), dot(v, left), std::clamp(c.turn_gain * err, -max_turn_rad_s, max_turn_rad_s)};
}

void move(const DriveConfig& c, const WheelPowers& p, double dt_s, Pose& pose, Vec2* velocity) {
  const double vmax = c.max_wheel_speed_mm_s();
  const double sign = c.reverse ? -1.0 : 1.0;
  const double vl = sign * vmax * p.left / 100.0, vr = sign * vmax * p.right / 100.0;
  const double v = 0.5 * (vl + vr), w = (vr - vl) / c.wheel_base_mm;
  const double h0 = pose.heading, h1 = h0 + w * dt_s;
  if (std::abs(w) < 1e-9) {
    pose.pos = pose.pos + Vec2{std::cos(h0), std::sin(h0)} * (v * dt_s);
  } else {  // the exact arc
    pose.pos = pose.pos + Vec2{std::sin(h1) - std::sin(h0), std::cos(h0) - std::cos(h1)} * (v / w);
  }
  pose.heading = wrap_angle(h1);
  if (velocity) *velocity = Vec2{std::cos(pose.heading), std::sin(pose.heading)} * v;
}

}  // namespace keepout::robot
