// the car: the one differential-drive model (sim.h), used by the simulator,
// the robot loop's drive controller and the simulated NXT car
#include <algorithm>
#include <cmath>

#include "keepout/sim.h"

namespace keepout {

CarMotion car_heading_law(const CarConfig& car, double heading, Vec2 wanted) {
  CarMotion m;
  // no faster than the wheels go (a game's roles never ask more: validate)
  const double speed = std::min(norm(wanted), car.wheel_speed_mm_s);
  if (!(speed > 0.0)) return m;
  const double err = wrap_angle(std::atan2(wanted.y, wanted.x) - heading);
  m.turn_rad_s = car.turn_gain_per_s * err;
  if (std::abs(err) <= 0.5 * kPi) m.forward_mm_s = speed * std::cos(err);
  return m;
}

CarMotion car_steer(const CarConfig& car, double heading, Vec2 wanted) {
  if (!(norm(wanted) >= kCarStandStillShare * car.wheel_speed_mm_s)) return {};
  return car_heading_law(car, heading, wanted);
}

CarMotion car_wheel_limit(const CarConfig& car, CarMotion m) {
  const double top = std::abs(m.forward_mm_s) + 0.5 * std::abs(m.turn_rad_s) * car.wheel_base_mm;
  if (top > car.wheel_speed_mm_s) {
    m.forward_mm_s *= car.wheel_speed_mm_s / top;
    m.turn_rad_s *= car.wheel_speed_mm_s / top;
  }
  return m;
}

CarWheels car_wheels(const CarConfig& car, CarMotion m) {
  const double half = 0.5 * m.turn_rad_s * car.wheel_base_mm;
  return {m.forward_mm_s - half, m.forward_mm_s + half};
}

CarMotion car_of_wheels(const CarConfig& car, CarWheels w) {
  return {0.5 * (w.left_mm_s + w.right_mm_s), (w.right_mm_s - w.left_mm_s) / car.wheel_base_mm};
}

Vec2 car_move(CarMotion m, double dt_s, Vec2& pos, double& heading) {
  heading = wrap_angle(heading + m.turn_rad_s * dt_s);
  const Vec2 vel = Vec2{std::cos(heading), std::sin(heading)} * m.forward_mm_s;
  pos += vel * dt_s;
  return vel;
}

}  // namespace keepout
