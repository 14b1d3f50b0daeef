#include "keepout/sim.h"

#include <array>
#include <stdexcept>

#include <gtest/gtest.h>

namespace keepout {
namespace {

constexpr std::array<Role, 2> kOneVOne = {Role::kAttacker, Role::kDefender};

class SimTest : public ::testing::Test {
 protected:
  SimConfig cfg;
  Vec2 t = cfg.target();  // (1400, 1150)
  World scene(Vec2 attacker, Vec2 defender) {
    const std::array<Vec2, 2> pos = {attacker, defender};
    return make_world(kOneVOne, pos);
  }
  Vec2 far_away() const { return {200.0, 200.0}; }
};

TEST_F(SimTest, TargetIsArenaCentre) {
  EXPECT_EQ(t, (Vec2{1400.0, 1150.0}));
  EXPECT_EQ(cfg.decision_ticks(), 10);
  EXPECT_EQ(cfg.latency_ticks(), 1);
  EXPECT_EQ(cfg.time_limit_ticks(), 1000);
}

TEST_F(SimTest, AttackerTouchingBallWins) {
  // touching: centre distance <= 90 + 21
  EXPECT_EQ(judge(cfg, scene(t + Vec2{111.0, 0.0}, far_away())), Outcome::kAttackerWins);
  EXPECT_EQ(judge(cfg, scene(t + Vec2{111.01, 0.0}, far_away())), Outcome::kRunning);
}

TEST_F(SimTest, RobotsTouchingIsImpeded) {
  const Vec2 a{600.0, 600.0};
  EXPECT_EQ(judge(cfg, scene(a, a + Vec2{0.0, 180.0})), Outcome::kImpeded);
  EXPECT_EQ(judge(cfg, scene(a, a + Vec2{0.0, 180.01})), Outcome::kRunning);
}

TEST_F(SimTest, BallBeforeImpedingInTheSameTick) {
  const Vec2 a = t + Vec2{-111.0, 0.0};
  EXPECT_EQ(judge(cfg, scene(a, a + Vec2{0.0, -150.0})), Outcome::kAttackerWins);
}

TEST_F(SimTest, AttackerDrivesIntoBallAndStepReportsIt) {
  World w = scene(t + Vec2{500.0, 0.0}, far_away());
  const std::array<Command, 1> go = {Command{0, t}};
  Outcome o = step(cfg, w, go);
  int ticks = 1;
  while (o == Outcome::kRunning && ticks < 1000) {
    o = step(cfg, w);
    ++ticks;
  }
  EXPECT_EQ(o, Outcome::kAttackerWins);
  // from rest, 389 mm with 3000 mm/s^2 and one tick of latency: well under a second
  EXPECT_LT(ticks, 100);
  EXPECT_LE(distance(w.robots[0].pos, t), 111.0 + 1e-6);
  EXPECT_GT(distance(w.robots[0].pos, t), 111.0 - 15.0 - 1e-6);  // at most one tick's travel past
}

TEST_F(SimTest, TimeOutAtT0) {
  World w = scene(t + Vec2{800.0, 0.0}, far_away());
  w.tick = cfg.time_limit_ticks() - 2;
  EXPECT_EQ(step(cfg, w), Outcome::kRunning);
  EXPECT_EQ(step(cfg, w), Outcome::kTimeout);
  EXPECT_EQ(w.tick, 1000);
  EXPECT_DOUBLE_EQ(w.time_s(cfg), 10.0);
}

TEST_F(SimTest, EndedWorldDoesNotMove) {
  World w = scene(t + Vec2{111.0, 0.0}, far_away());
  w.robots[1].vel = {500.0, 0.0};
  w.outcome = judge(cfg, w);
  const Vec2 before = w.robots[1].pos;
  EXPECT_EQ(step(cfg, w), Outcome::kAttackerWins);
  EXPECT_EQ(w.robots[1].pos, before);
  EXPECT_EQ(w.tick, 0);
}

TEST_F(SimTest, WallsClampWithoutBounce) {
  World w = scene({300.0, 1000.0}, {2000.0, 2000.0});
  const std::array<Command, 2> go = {Command{0, {-2000.0, 1000.0}}, Command{1, {2000.0, 5000.0}}};
  step(cfg, w, go);
  bool touched = false;
  for (int i = 0; i < 300; ++i) {
    step(cfg, w);
    ASSERT_GE(w.robots[0].pos.x, cfg.robot_radius_mm);
    ASSERT_LE(w.robots[1].pos.y, cfg.arena_height_mm - cfg.robot_radius_mm);
    touched |= w.robots[0].constrained;
  }
  EXPECT_TRUE(touched);
  EXPECT_DOUBLE_EQ(w.robots[0].pos.x, 90.0);
  EXPECT_DOUBLE_EQ(w.robots[0].vel.x, 0.0);
  EXPECT_DOUBLE_EQ(w.robots[1].pos.y, 2210.0);
  EXPECT_DOUBLE_EQ(w.robots[1].vel.y, 0.0);
  EXPECT_DOUBLE_EQ(w.robots[1].pos.x, 2000.0);  // no sideways drift
}

TEST_F(SimTest, DefenderKeptOutOfZone) {
  World w = scene(far_away(), t + Vec2{0.0, 700.0});
  const std::array<Command, 1> go = {Command{1, t}};
  step(cfg, w, go);
  bool held = false;
  for (int i = 0; i < 300; ++i) {
    step(cfg, w);
    ASSERT_FALSE(inside_zone(cfg, w.robots[1].pos)) << "tick " << w.tick;
    held |= w.robots[1].constrained;
  }
  EXPECT_TRUE(held);
  EXPECT_NEAR(distance(w.robots[1].pos, t), 390.0, 1e-6);
  EXPECT_NEAR(norm(w.robots[1].vel), 0.0, 1e-9);
}

TEST_F(SimTest, DefenderMayEnterZoneWhenAllowed) {
  cfg.defender_may_enter_zone = true;
  World w = scene(far_away(), t + Vec2{0.0, 700.0});
  const std::array<Command, 1> go = {Command{1, t + Vec2{0.0, 150.0}}};
  step(cfg, w, go);
  for (int i = 0; i < 300; ++i) step(cfg, w);
  EXPECT_NEAR(distance(w.robots[1].pos, t), 150.0, 1e-6);
  EXPECT_TRUE(inside_zone(cfg, w.robots[1].pos));
}

TEST_F(SimTest, CommandObeyedAfterLatency) {
  World w = scene({500.0, 500.0}, far_away());
  const std::array<Command, 1> go = {Command{0, {1500.0, 500.0}}};
  step(cfg, w, go);
  EXPECT_EQ(w.robots[0].pos, (Vec2{500.0, 500.0}));  // still the old point during the latency
  EXPECT_EQ(w.robots[0].pending_tick, 1);
  step(cfg, w);
  EXPECT_EQ(w.robots[0].nav_point, (Vec2{1500.0, 500.0}));
  EXPECT_NEAR(w.robots[0].vel.x, 30.0, 1e-12);  // a_max * dt
  EXPECT_NEAR(w.robots[0].pos.x, 500.3, 1e-12);

  cfg.latency_s = 0.0;
  World now = scene({500.0, 500.0}, far_away());
  step(cfg, now, go);
  EXPECT_NEAR(now.robots[0].pos.x, 500.3, 1e-12);
}

TEST_F(SimTest, SpeedAndAccelerationBounded) {
  // along y = 500, clear of the ball and of the defender
  World w = scene({200.0, 500.0}, {200.0, 2000.0});
  const std::array<Command, 1> go = {Command{0, {2600.0, 500.0}}};
  step(cfg, w, go);
  double top = 0.0;
  Vec2 prev = w.robots[0].vel;
  for (int i = 0; i < 400; ++i) {
    ASSERT_EQ(step(cfg, w), Outcome::kRunning);
    const Vec2 v = w.robots[0].vel;
    ASSERT_LE(norm(v), cfg.attacker.max_speed_mm_s + 1e-9);
    ASSERT_LE(norm(v - prev), cfg.attacker.max_accel_mm_s2 * cfg.tick_s + 1e-9);
    top = std::max(top, norm(v));
    prev = v;
  }
  EXPECT_DOUBLE_EQ(top, 1500.0);
  // and it stops at the point
  EXPECT_NEAR(w.robots[0].pos.x, 2600.0, 1e-6);
  EXPECT_NEAR(norm(w.robots[0].vel), 0.0, 1e-6);
}

TEST_F(SimTest, ValidateNamesTheKey) {
  SimConfig bad = cfg;
  bad.decision_period_s = 0.105;
  try {
    validate(bad);
    FAIL() << "accepted a decision period of 10.5 ticks";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("timing.decision_period_s"), std::string::npos);
  }
  bad = cfg;
  bad.defender.max_speed_mm_s = 0.0;
  EXPECT_THROW(validate(bad), std::invalid_argument);
  bad = cfg;
  bad.latency_s = 0.1;
  EXPECT_THROW(validate(bad), std::invalid_argument);
  EXPECT_NO_THROW(validate(cfg));
}

// durations that round to no tick, or to more ticks than a trial may hold, are
// refused with the key that is wrong (they used to divide by zero or run for ever)
TEST_F(SimTest, ValidateRefusesWhatCannotBeSimulated) {
  const auto refused = [](SimConfig c, std::string_view key) {
    try {
      validate(c);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what()).starts_with(key);
    }
    return false;
  };
  SimConfig c = cfg;
  c.latency_s = 0.0;
  c.decision_period_s = 1e-9;
  EXPECT_TRUE(refused(c, "timing.decision_period_s"));
  c = cfg;
  c.latency_s = 0.0;
  c.tick_s = 1e9;
  EXPECT_TRUE(refused(c, "timing.decision_period_s"));
  c = cfg;
  c.time_limit_s = 1e-9;
  EXPECT_TRUE(refused(c, "rules.time_limit_s"));
  c = cfg;
  c.latency_s = 0.0;
  c.tick_s = 1e-9;
  c.decision_period_s = 1e-9;
  EXPECT_TRUE(refused(c, "rules.time_limit_s"));
  c = cfg;
  c.time_limit_s = 1e300;
  EXPECT_TRUE(refused(c, "rules.time_limit_s"));
  // the bound itself is accepted
  c = cfg;
  c.time_limit_s = static_cast<double>(kMaxTrialTicks) * c.tick_s;
  EXPECT_NO_THROW(validate(c));
}

// a differential-drive car (robots.drive = "differential"): it turns on the
// spot towards a point behind it, then drives along its heading, never
// sideways, and no wheel exceeds its top speed
TEST_F(SimTest, ADifferentialDriveCarTurnsBeforeItDrivesAndDrivesAlongItsHeading) {
  cfg.drive = DriveModel::kDifferential;
  cfg.attacker = {400.0, 1500.0};
  cfg.defender = {267.0, 1500.0};
  validate(cfg);
  const Vec2 start{600.0, 600.0};
  World w = scene(start, far_away());
  w.robots[0].heading = 0.0;  // facing +x; the point is straight behind it
  const std::array<Command, 1> go = {Command{0, start + Vec2{-400.0, 0.0}}};
  step(cfg, w, go);
  const double max_spin = 2.0 * cfg.car.wheel_speed_mm_s / cfg.car.wheel_base_mm;
  double last_heading = w.robots[0].heading;
  int turning_ticks = 0;
  for (int k = 0; k < 300; ++k) {
    step(cfg, w);
    const Robot& r = w.robots[0];
    const double speed = norm(r.vel);
    const Vec2 along{std::cos(r.heading), std::sin(r.heading)};
    EXPECT_NEAR(cross(along, r.vel), 0.0, 1e-9) << "tick " << k << ": a car does not drive sideways";
    const double turn = std::abs(wrap_angle(r.heading - last_heading)) / cfg.tick_s;
    EXPECT_LE(std::abs(dot(along, r.vel)) + 0.5 * turn * cfg.car.wheel_base_mm, cfg.car.wheel_speed_mm_s + 1e-6)
        << "tick " << k << ": a wheel is faster than its top speed";
    EXPECT_LE(turn, max_spin + 1e-9);
    if (speed < 1e-9 && turn > 0.0) ++turning_ticks;
    last_heading = r.heading;
  }
  // more than 90 degrees off, it spins on the spot: from 180 degrees at
  // 2.5 /s (capped at the wheels' 7.8 rad/s) that takes about 0.28 s
  EXPECT_GE(turning_ticks, 20);
  EXPECT_LE(turning_ticks, 40);
  EXPECT_LT(distance(w.robots[0].pos, start + Vec2{-400.0, 0.0}), 30.0) << "it gets there in 3 s";
  // the same start as a disc: it sets off at once
  cfg.drive = DriveModel::kHolonomic;
  World d = scene(start, far_away());
  step(cfg, d, go);
  for (int k = 0; k < 5; ++k) step(cfg, d);
  EXPECT_GT(norm(d.robots[0].vel), 50.0);
}

TEST_F(SimTest, ADifferentialDriveGameIsRefusedWhereACarCannotPlayIt) {
  cfg.drive = DriveModel::kDifferential;
  EXPECT_THROW(
      {
        try {
          validate(cfg);  // the open game's 1,500 mm/s attacker on 469 mm/s wheels
        } catch (const InvalidConfig& e) {
          EXPECT_EQ(e.key(), "attacker.max_speed_mm_s");
          throw;
        }
      },
      InvalidConfig);
  cfg.attacker.max_speed_mm_s = cfg.defender.max_speed_mm_s = 400.0;
  validate(cfg);
  cfg.car.turn_gain_per_s = 500.0;  // past 1 / tick
  EXPECT_THROW(validate(cfg), InvalidConfig);
  cfg.car.turn_gain_per_s = 2.5;
  cfg.car.wheel_base_mm = 0.0;
  EXPECT_THROW(validate(cfg), InvalidConfig);
}

}  // namespace
}  // namespace keepout
