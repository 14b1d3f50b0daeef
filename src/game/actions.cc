#include <stdexcept>

#include "keepout/game.h"

namespace keepout {

void action_points(const ActionConfig& cfg, Vec2 target, Vec2 attacker, std::span<Vec2> out) {
  if (static_cast<int>(out.size()) != cfg.count)
    throw std::invalid_argument("action_points: out must hold actions.count points");
  const Vec2 radial = attacker - target;
  const double d = norm(radial);
  // the line is perpendicular to (A - T); at A == T it has zero length anyway
  const Vec2 u = perp_ccw(unit_or(radial, {1.0, 0.0}));
  const double length = cfg.line_length_factor * d;
  const int last = cfg.count - 1;
  for (int k = 0; k <= last; ++k) {
    const double s = last == 0 ? 0.0 : static_cast<double>(k) / last - 0.5;
    out[static_cast<std::size_t>(k)] = target + u * (s * length);
  }
}

void navigation_points(const ActionConfig& cfg, Role role, Vec2 target, Vec2 attacker,
                       std::span<Vec2> out) {
  action_points(cfg, target, attacker, out);
  if (role == Role::kDefender)
    for (Vec2& p : out) p = defender_point(p, attacker);
}

}  // namespace keepout
