#include "keepout/game.h"

namespace keepout {

Features features(Vec2 target, const Robot& attacker, const Robot& defender) {
  Features f;
  f[kAttackerDistance] = distance(attacker.pos, target);
  f[kDefenderDistance] = distance(defender.pos, target);
  f[kSeparation] = signed_angle(attacker.pos - target, defender.pos - target);
  f[kAttackerSpeed] = norm(attacker.vel);
  // signed_angle is 0 for a zero vector: the at-rest convention
  f[kAttackerHeading] = signed_angle(target - attacker.pos, attacker.vel);
  f[kDefenderSpeed] = norm(defender.vel);
  f[kDefenderHeading] = signed_angle(target - defender.pos, defender.vel);
  return f;
}

MateFeatures mate_features(Vec2 target, const Robot& self, const Robot* mate) {
  MateFeatures m{};
  if (mate == nullptr) return m;
  m[kMateDistance] = distance(mate->pos, target);
  m[kMateAngle] = signed_angle(self.pos - target, mate->pos - target);
  m[kMateSpeed] = norm(mate->vel);
  m[kMateHeading] = signed_angle(target - mate->pos, mate->vel);
  return m;
}

}  // namespace keepout
