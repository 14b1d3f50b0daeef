#include "keepout/game.h"

#include <array>
#include <stdexcept>

#include <gtest/gtest.h>

namespace keepout {
namespace {

void expect_near(Vec2 got, Vec2 want, double tol = 1e-9) {
  EXPECT_NEAR(got.x, want.x, tol);
  EXPECT_NEAR(got.y, want.y, tol);
}

const Vec2 kT{1400.0, 1150.0};

TEST(ActionLine, SevenPointsPerpendicularThroughTarget) {
  // A due east of T at d = 1000: u points north, spacing d/2 = 500, ends at +-1.5 d
  std::array<Vec2, 7> p;
  action_points(ActionConfig{}, kT, kT + Vec2{1000.0, 0.0}, p);
  for (int k = 0; k < 7; ++k) expect_near(p[k], kT + Vec2{0.0, (k - 3) * 500.0});
  expect_near(p[3], kT);
}

TEST(ActionLine, RotatesWithTheAttacker) {
  // A due north at d = 400: u = perp_ccw(0, 1) = (-1, 0), so P_0 lies east
  std::array<Vec2, 7> p;
  action_points(ActionConfig{}, kT, kT + Vec2{0.0, 400.0}, p);
  expect_near(p[0], kT + Vec2{600.0, 0.0});
  expect_near(p[1], kT + Vec2{400.0, 0.0});
  expect_near(p[6], kT + Vec2{-600.0, 0.0});
  // diagonal attacker: every point is perpendicular to A - T and the line is 3 d long
  const Vec2 a = kT + Vec2{-300.0, 400.0};
  action_points(ActionConfig{}, kT, a, p);
  for (const Vec2& q : p) EXPECT_NEAR(dot(q - kT, a - kT), 0.0, 1e-9);
  EXPECT_NEAR(distance(p[0], p[6]), 3.0 * 500.0, 1e-9);
}

TEST(ActionLine, CountAndLengthAreConfigurable) {
  ActionConfig cfg{5, 2.0};
  std::array<Vec2, 5> p;
  action_points(cfg, kT, kT + Vec2{1000.0, 0.0}, p);
  for (int k = 0; k < 5; ++k) expect_near(p[k], kT + Vec2{0.0, (k - 2) * 500.0});
  std::array<Vec2, 1> one;
  action_points(ActionConfig{1, 3.0}, kT, kT + Vec2{1000.0, 0.0}, one);
  expect_near(one[0], kT);
  std::array<Vec2, 3> wrong;
  EXPECT_THROW(action_points(ActionConfig{}, kT, kT, wrong), std::invalid_argument);
}

TEST(ActionLine, DefenderHeadsForMidpointOfPointAndAttacker) {
  const Vec2 a = kT + Vec2{1000.0, 0.0};
  std::array<Vec2, 7> nav;
  navigation_points(ActionConfig{}, Role::kDefender, kT, a, nav);
  expect_near(nav[0], kT + Vec2{500.0, -750.0});
  expect_near(nav[3], kT + Vec2{500.0, 0.0});  // the middle of the attacker-ball segment
  expect_near(nav[6], kT + Vec2{500.0, 750.0});
  navigation_points(ActionConfig{}, Role::kAttacker, kT, a, nav);
  expect_near(nav[6], kT + Vec2{0.0, 1500.0});
}

Robot at(Vec2 pos, Vec2 vel = {}) {
  Robot r;
  r.pos = pos;
  r.vel = vel;
  return r;
}

TEST(Features, HandComputed) {
  const Features f = features(kT, at(kT + Vec2{1000.0, 0.0}, {-300.0, 400.0}),
                              at(kT + Vec2{0.0, 500.0}));
  EXPECT_DOUBLE_EQ(f[kAttackerDistance], 1000.0);
  EXPECT_DOUBLE_EQ(f[kDefenderDistance], 500.0);
  EXPECT_NEAR(f[kSeparation], kPi / 2, 1e-15);  // D is 90 degrees counter-clockwise of A
  EXPECT_DOUBLE_EQ(f[kAttackerSpeed], 500.0);
  // inward direction is (-1, 0); v = (-0.6, 0.8) * 500 turns clockwise from it: -53.13 degrees
  EXPECT_NEAR(f[kAttackerHeading], -std::atan2(0.8, 0.6), 1e-15);
  EXPECT_EQ(f[kDefenderSpeed], 0.0);
  EXPECT_EQ(f[kDefenderHeading], 0.0);  // at rest
}

TEST(Features, HeadingAtTheBallIsZeroAndAwayIsPi) {
  const Features f = features(kT, at(kT + Vec2{0.0, -800.0}, {0.0, 900.0}),
                              at(kT + Vec2{-600.0, 0.0}, {-100.0, 0.0}));
  EXPECT_EQ(f[kAttackerHeading], 0.0);
  EXPECT_DOUBLE_EQ(f[kDefenderHeading], kPi);  // moving straight out: +180, never -180
  EXPECT_NEAR(f[kSeparation], -kPi / 2, 1e-15);
}

TEST(Features, SeparationWrapsAcrossTheBackLine) {
  // A and D just either side of the -x axis: 0.11 degrees apart, not 359.89
  const Features f = features(kT, at(kT + Vec2{-1000.0, 1.0}), at(kT + Vec2{-1000.0, -1.0}));
  EXPECT_NEAR(f[kSeparation], 2.0 * std::atan2(1.0, 1000.0), 1e-12);
  const Features g = features(kT, at(kT + Vec2{1000.0, 0.0}), at(kT + Vec2{-700.0, 0.0}));
  EXPECT_DOUBLE_EQ(g[kSeparation], kPi);
}

TEST(Rewards, TerminalIsZeroSumPlusMinusOne) {
  const GameConfig cfg;
  EXPECT_EQ(final_reward(cfg, Role::kAttacker, Outcome::kAttackerWins, 1000, 111, 2), 1.0);
  EXPECT_EQ(final_reward(cfg, Role::kDefender, Outcome::kAttackerWins, 1000, 111, 2), -1.0);
  EXPECT_EQ(final_reward(cfg, Role::kAttacker, Outcome::kImpeded, 1000, 500, 2), -1.0);
  EXPECT_EQ(final_reward(cfg, Role::kDefender, Outcome::kTimeout, 1000, 500, 10), 1.0);
  EXPECT_EQ(final_reward(cfg, Role::kAttacker, Outcome::kRunning, 1000, 500, 1), 0.0);
}

TEST(Rewards, ShapedAddsDistanceAndTimePotentials) {
  GameConfig cfg;
  cfg.reward.kind = RewardKind::kShaped;
  // f = (1000 - 250) / 1000 = 0.75, g = 2.5 / 10 = 0.25
  EXPECT_DOUBLE_EQ(final_reward(cfg, Role::kAttacker, Outcome::kAttackerWins, 1000, 250, 2.5), 1.5);
  EXPECT_DOUBLE_EQ(final_reward(cfg, Role::kDefender, Outcome::kAttackerWins, 1000, 250, 2.5), -1.5);
  EXPECT_DOUBLE_EQ(final_reward(cfg, Role::kAttacker, Outcome::kImpeded, 1000, 250, 2.5), -0.5);
  EXPECT_DOUBLE_EQ(final_reward(cfg, Role::kDefender, Outcome::kImpeded, 1000, 250, 2.5), 0.5);
  // an attacker that backed off is punished further
  EXPECT_DOUBLE_EQ(final_reward(cfg, Role::kAttacker, Outcome::kTimeout, 1000, 1500, 10), -2.5);
}

TEST(StartPositions, DefenderCloserOutsideZoneNotTouching) {
  const GameConfig cfg;
  Rng rng(11);
  const Vec2 t = cfg.sim.target();
  double min_a = 1e9, max_a = 0.0;
  for (int i = 0; i < 5000; ++i) {
    const World w = start_world(cfg, rng);
    ASSERT_EQ(w.robots.size(), 2u);
    const Robot& a = w.robots[0];
    const Robot& d = w.robots[1];
    ASSERT_EQ(a.role, Role::kAttacker);
    ASSERT_EQ(d.role, Role::kDefender);
    const double da = distance(a.pos, t), dd = distance(d.pos, t);
    ASSERT_LT(dd, da);
    ASSERT_GE(dd, 390.0);
    ASSERT_GT(distance(a.pos, d.pos), 180.0);
    for (const Robot& r : w.robots) {
      ASSERT_GE(r.pos.x, 90.0);
      ASSERT_LE(r.pos.x, 2710.0);
      ASSERT_GE(r.pos.y, 90.0);
      ASSERT_LE(r.pos.y, 2210.0);
      ASSERT_EQ(r.vel, (Vec2{}));
    }
    ASSERT_EQ(judge(cfg.sim, w), Outcome::kRunning);
    min_a = std::min(min_a, da);
    max_a = std::max(max_a, da);
  }
  // the attacker covers the arena, from near the zone to near the corners
  EXPECT_LT(min_a, 600.0);
  EXPECT_GT(max_a, 1500.0);
}

TEST(StartPositions, RangesAreObeyed) {
  GameConfig cfg;
  cfg.start.attacker_distance_mm = {1000.0, 1000.0};
  cfg.start.defender_distance_mm = {500.0, 700.0};
  cfg.start.angular_separation_deg = {90.0, 90.0};
  Rng rng(5);
  const Vec2 t = cfg.sim.target();
  int positive = 0;
  for (int i = 0; i < 1000; ++i) {
    const World w = start_world(cfg, rng);
    EXPECT_NEAR(distance(w.robots[0].pos, t), 1000.0, 1e-9);
    const double dd = distance(w.robots[1].pos, t);
    EXPECT_GE(dd, 500.0 - 1e-9);
    EXPECT_LE(dd, 700.0 + 1e-9);
    const double sep = signed_angle(w.robots[0].pos - t, w.robots[1].pos - t);
    EXPECT_NEAR(std::abs(sep), kPi / 2, 1e-9);
    positive += sep > 0;
  }
  EXPECT_GT(positive, 400);  // both sides
  EXPECT_LT(positive, 600);
}

TEST(StartPositions, DefenderDistanceFractionPutsItOnTheAttackersPath) {
  GameConfig cfg;
  cfg.start.angular_separation_deg = {0.0, 0.0};
  cfg.start.defender_distance_fraction = {0.4, 0.6};
  Rng rng(7);
  const Vec2 t = cfg.sim.target();
  for (int i = 0; i < 1000; ++i) {
    const World w = start_world(cfg, rng);
    const Vec2 a = w.robots[0].pos, d = w.robots[1].pos;
    const double f = distance(d, t) / distance(a, t);
    EXPECT_GE(f, 0.4 - 1e-12);
    EXPECT_LE(f, 0.6 + 1e-12);
    // on the segment from T to A: between the attacker and the ball
    EXPECT_NEAR(std::abs(signed_angle(a - t, d - t)), 0.0, 1e-9);
  }
  // the default range [0, 1] draws exactly what the game drew before the key existed
  GameConfig open;
  Rng r1(3), r2(3);
  GameConfig same = open;
  same.start.defender_distance_fraction = {0.0, 1.0};
  for (int i = 0; i < 100; ++i) EXPECT_EQ(start_world(open, r1).robots[1].pos, start_world(same, r2).robots[1].pos);
  cfg.start.defender_distance_fraction = {0.7, 1.5};
  EXPECT_THROW(validate(cfg), std::invalid_argument);
}

TEST(StartPositions, ImpossibleRangesAreAnError) {
  GameConfig cfg;
  cfg.start.attacker_distance_mm = {0.0, 200.0};  // inside the zone
  Rng rng(1);
  try {
    start_world(cfg, rng);
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("start.attacker_distance_mm"), std::string::npos);
  }
}

TEST(GameConfig, ValidateNamesTheKey) {
  GameConfig cfg;
  cfg.actions.count = 0;
  EXPECT_THROW(validate(cfg), std::invalid_argument);
  cfg = GameConfig{};
  cfg.start.angular_separation_deg = {10.0, 200.0};
  try {
    validate(cfg);
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("start.angular_separation_deg"), std::string::npos);
  }
}

}  // namespace
}  // namespace keepout
