// Env: the game as an environment (reset, step, observations, rewards), the
// seam that Trial, the robot loop and the Python module share
#include <algorithm>
#include <cmath>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "keepout/env.h"
#include "keepout/learn.h"
#include "keepout/observation.h"

namespace keepout {
namespace {

GameConfig with_obstacles() {
  GameConfig cfg;
  cfg.sim.obstacles = {{Obstacle::Kind::kCircle, {700, 600}, {}, 150},
                       {Obstacle::Kind::kWall, {1400, 1700}, {1400, 2300}, 40},
                       {Obstacle::Kind::kRect, {1900, 1500}, {2200, 1800}, 0}};
  return cfg;
}

// the actions of agents that always choose one point: attacker k_a, defender k_d
std::vector<Action> fixed(int k_a, int k_d) { return {Action::discrete(k_a), Action::discrete(k_d)}; }

// Driving an Env by hand gives what a Trial of the same agents gives: the same
// worlds tick for tick, the same result
TEST(Env, StepByHandEqualsATrialOfTheSameAgents) {
  for (const GameConfig& cfg : {GameConfig{}, with_obstacles()}) {
    auto a = make_agent("fixed:2", 1, Role::kAttacker);
    auto d = make_agent("fixed:5", 2, Role::kDefender);
    Agent* agents[] = {a.get(), d.get()};
    Trial trial(cfg, agents);
    Env env(cfg);
    Rng trial_rng(7), env_rng(7);
    int trials_that_ran = 0;
    for (int n = 0; n < 40; ++n) {
      trial.begin(trial_rng);
      env.reset(env_rng);
      ASSERT_EQ(env.world().robots[0].pos, trial.world().robots[0].pos);
      int steps = 0;
      while (env.step(fixed(2, 5))) ++steps;
      while (trial.advance()) {
      }
      EXPECT_EQ(env.result().outcome, trial.result().outcome);
      EXPECT_EQ(env.result().ticks, trial.result().ticks);
      EXPECT_EQ(env.result().decisions, trial.result().decisions);
      EXPECT_EQ(env.result().returns, trial.result().returns);
      EXPECT_EQ(env.world().robots[1].pos, trial.world().robots[1].pos);
      EXPECT_EQ(steps + 1, env.result().decisions);
      trials_that_ran += steps > 3;
    }
    EXPECT_GT(trials_that_ran, 10);
  }
}

// one step is one decision period: observations at each decision, a reward of
// 0 until the end, then each agent's final reward, equal to its return
TEST(Env, StepsAreDecisionPeriodsWithRewardsAtTheEnd) {
  GameConfig cfg;
  Env env(cfg);
  env.reset(std::uint64_t{3});
  EXPECT_EQ(env.agents(), 2);
  EXPECT_EQ(env.role(0), Role::kAttacker);
  EXPECT_EQ(env.role(1), Role::kDefender);
  const std::int64_t period = cfg.sim.decision_ticks();
  int step = 0;
  while (!env.over()) {
    const Observation& o = env.observation(0);
    EXPECT_EQ(o.decision, step);
    EXPECT_EQ(o.time_s, env.world().time_s(cfg.sim));
    EXPECT_EQ(o.features, features(cfg.sim.target(), env.world().robots[0], env.world().robots[1]));
    EXPECT_EQ(o.nav_points.size(), 7u);
    EXPECT_EQ(env.world().tick, step * period);
    env.step(fixed(3, 3));
    ++step;
    if (!env.over()) {
      EXPECT_EQ(env.reward(0), 0.0);
      EXPECT_EQ(env.reward(1), 0.0);
    }
  }
  EXPECT_TRUE(env.terminated());
  EXPECT_FALSE(env.truncated());
  EXPECT_EQ(std::abs(env.reward(0)), 1.0);  // the terminal reward
  EXPECT_EQ(env.reward(0), -env.reward(1));
  EXPECT_EQ(env.reward(0), env.result().returns[0]);
  EXPECT_FALSE(env.step(fixed(3, 3)));  // over: a step does nothing
  EXPECT_EQ(env.result().decisions, step);
}

// observation.velocity_lag_s: the features read a velocity that lags the
// robot's as a tracker's filter does (a first-order lag), while the world and
// the rules are the same as without it
TEST(Env, TheVelocityReadLagsTheRobotsByTheTimeConstant) {
  GameConfig exact, lagged;
  lagged.observation.velocity_lag_s = 0.05;
  validate(lagged);
  Env a(exact), b(lagged);
  a.reset(std::uint64_t{5});
  b.reset(std::uint64_t{5});
  EXPECT_EQ(b.observation(0).features[kAttackerSpeed], 0.0);  // at rest
  a.step(fixed(3, 3));
  b.step(fixed(3, 3));
  ASSERT_EQ(a.world().robots[0].vel, b.world().robots[0].vel);  // the same world
  const double truth = a.observation(0).features[kAttackerSpeed];
  const double read = b.observation(0).features[kAttackerSpeed];
  ASSERT_GT(truth, 100.0);  // accelerating
  // from rest at a constant acceleration for t = 0.1 s (less the latency), a
  // first-order lag of 0.05 s reads t - tau (1 - e^(-t/tau)) of a t: about half
  EXPECT_GT(read, 0.3 * truth);
  EXPECT_LT(read, 0.7 * truth);
  // to the end: the same world, the same outcome
  while (!a.over() && !b.over()) {
    a.step(fixed(3, 3));
    b.step(fixed(3, 3));
    ASSERT_EQ(a.world().robots[1].pos, b.world().robots[1].pos);
  }
  EXPECT_EQ(a.result().outcome, b.result().outcome);
  EXPECT_EQ(a.result().duration_s, b.result().duration_s);
}

// a copy is a value: stepping it leaves the original as it was, and the two
// step alike from the same state, with obstacles (the planner's scratch is
// not shared), on two threads at once
TEST(Env, CopiesAreIndependentAndStepOnTwoThreads) {
  const GameConfig cfg = with_obstacles();
  Env env(cfg);
  env.reset(std::uint64_t{11});
  env.step(fixed(0, 6));
  env.step(fixed(1, 5));
  const World before = env.world();
  Env a = env, b = env;
  auto run = [](Env& e, int k) {
    for (int i = 0; i < 200 && e.step(fixed(k, 6 - k)); ++i) {
    }
  };
  std::thread ta(run, std::ref(a), 6), tb(run, std::ref(b), 6);
  ta.join();
  tb.join();
  EXPECT_EQ(a.world().tick, b.world().tick);
  EXPECT_EQ(a.world().robots[0].pos, b.world().robots[0].pos);
  EXPECT_EQ(a.result().outcome, b.result().outcome);
  // the original did not move
  EXPECT_EQ(env.world().tick, before.tick);
  EXPECT_EQ(env.world().robots[0].pos, before.robots[0].pos);
  EXPECT_EQ(env.world().robots[1].path, before.robots[1].path);
  // and steps on as a third copy does
  Env c = env;
  run(env, 2);
  run(c, 2);
  EXPECT_EQ(env.world().robots[0].pos, c.world().robots[0].pos);
  EXPECT_EQ(env.result().ticks, c.result().ticks);
}

// a point of the agent's own choosing, kStay, and indices outside the line
TEST(Env, FreePointsStayAndBadIndices) {
  GameConfig cfg;
  Env env(cfg);
  env.reset(std::uint64_t{5});
  const Vec2 corner{300, 300};
  env.step({Action::free(corner), Action::discrete(0)});
  EXPECT_EQ(env.actions()[0], -1);
  EXPECT_EQ(env.action_targets()[0], corner);
  EXPECT_EQ(env.actions()[1], 0);
  const Vec2 defender_target = env.action_targets()[1];
  env.step({Action::free(corner), Action::stay()});
  EXPECT_EQ(env.actions()[1], 0);  // kept its action and its point
  EXPECT_EQ(env.action_targets()[1], defender_target);
  EXPECT_THROW(env.step({Action::discrete(7), Action::stay()}), std::invalid_argument);
  EXPECT_THROW(env.step({Action::discrete(-3), Action::stay()}), std::invalid_argument);
  EXPECT_THROW(env.step({Action::stay()}), std::invalid_argument);  // one action per agent
}

// max_decisions cuts a trial short: truncated, not terminated, no final reward
TEST(Env, MaxDecisionsTruncates) {
  GameConfig cfg;
  Env env(cfg);
  env.set_max_decisions(3);
  env.reset(std::uint64_t{9});
  int steps = 0;
  while (env.step({Action::stay(), Action::stay()})) ++steps;  // nobody moves: only T0 could end it
  EXPECT_EQ(steps, 2);
  EXPECT_TRUE(env.truncated());
  EXPECT_FALSE(env.terminated());
  EXPECT_TRUE(env.over());
  EXPECT_EQ(env.result().decisions, 3);
  EXPECT_EQ(env.reward(0), 0.0);
  EXPECT_EQ(env.world().tick, 3 * cfg.sim.decision_ticks());
  env.reset(std::uint64_t{9});  // a new trial is not truncated
  EXPECT_FALSE(env.over());
}

// teams through the same API: an impeded attacker leaves play, is not asked,
// and hears of the end with its team's reward
TEST(Env, TeamsAndAttackersThatLeavePlay) {
  GameConfig cfg;
  cfg.attackers = cfg.defenders = 2;
  Env env(cfg);
  const Vec2 t = cfg.sim.target();
  const double touch = 2 * cfg.sim.robot_radius_mm;
  // attacker 0 touching defender 2; attacker 1 far away
  env.reset(std::vector<Vec2>{t + Vec2{-1000, 0}, t + Vec2{1000, 600}, t + Vec2{-1000 + touch, 0},
                              t + Vec2{0, -700}});
  EXPECT_TRUE(env.in_play(0));
  EXPECT_TRUE(env.step(std::vector<Action>(4, Action::stay())));
  EXPECT_FALSE(env.in_play(0));  // touched: out of play, where it was
  EXPECT_TRUE(env.in_play(1));
  const Observation& o = env.observation(2);  // the defender now looks at the attacker in play
  EXPECT_EQ(o.attacker, env.world().robots[1].pos);
  EXPECT_GT(env.observation(2).mate[kMateDistance], 0.0);  // defender 3, its team-mate
  EXPECT_EQ(env.observation(1).mate, MateFeatures{});      // no team-mate in play
  // attacker 1 heads for the ball; the trial ends with the team's outcome for all four
  while (env.step({Action::discrete(3), Action::discrete(3), Action::discrete(3), Action::stay()})) {
  }
  EXPECT_TRUE(env.terminated());
  for (int i = 0; i < 4; ++i) EXPECT_NE(env.reward(i), 0.0);
  EXPECT_EQ(env.reward(0), env.reward(1));
  EXPECT_EQ(env.reward(2), -env.reward(0));
}

// the measured world of the robot loop: positions in, rules applied, and the
// decision sets the navigation points at once (no latency, no planner)
TEST(Env, MeasuredWorldsSetNavigationPointsAtOnce) {
  GameConfig cfg;
  Env env(cfg);
  const Vec2 t = cfg.sim.target();
  std::vector<Vec2> pos = {t + Vec2{-1000, 0}, t + Vec2{0, 800}}, vel(2);
  env.reset(pos);
  ASSERT_TRUE(env.measure(pos, vel, 0));
  env.act(fixed(1, 4));
  EXPECT_EQ(env.world().robots[0].nav_point, env.action_targets()[0]);
  EXPECT_EQ(env.world().robots[1].nav_point, env.action_targets()[1]);
  EXPECT_THROW(env.measure(pos, vel, -1), std::invalid_argument);
  pos[0] = t + Vec2{-cfg.sim.robot_radius_mm, 0};
  EXPECT_FALSE(env.measure(pos, vel, 30));
  EXPECT_EQ(env.result().outcome, Outcome::kAttackerWins);
  EXPECT_GT(env.reward(0), 0.0);
}

// randomised dynamics (randomize.*): each trial a start generator draws has
// its own accelerations, latency and errors, within the ranges, the same for
// the same seed; a range of [0, 0] leaves the game as it is and its starts
// as they were
TEST(Env, RandomisedDynamicsAreDrawnPerTrialWithinTheirRanges) {
  GameConfig fixed_game;
  fixed_game.sim.latency_s = 0.02;
  GameConfig cfg = fixed_game;
  cfg.randomize.attacker_max_accel_mm_s2 = {1000.0, 2000.0};
  cfg.randomize.latency_s = {0.0, 0.05};
  cfg.randomize.velocity_noise_mm_s = {10.0, 30.0};
  validate(cfg);
  Env env(cfg), again(cfg), plain(fixed_game);
  Rng rng(3), rng_again(3), rng_plain(3), rng_ref(3), rng_start(3);
  std::vector<double> accels;
  std::vector<int> latency_ticks(6, 0);
  GameConfig drawn;
  World start;
  for (int n = 0; n < 300; ++n) {
    env.reset(rng);
    again.reset(rng_again);
    const GameConfig& c = env.trial_config();
    // the game as configured never changes; the trial's is drawn from it
    ASSERT_EQ(env.config().sim.attacker.max_accel_mm_s2, cfg.sim.attacker.max_accel_mm_s2);
    ASSERT_EQ(env.config().sim.latency_s, cfg.sim.latency_s);
    // the one trial start: what a robot session draws (draw_trial_start) is the Env's trial
    (void)draw_trial_start(cfg, rng_start, nullptr, start, drawn);
    ASSERT_EQ(start.robots[1].pos, env.world().robots[1].pos) << "trial " << n;
    ASSERT_EQ(drawn.sim.attacker.max_accel_mm_s2, c.sim.attacker.max_accel_mm_s2) << "trial " << n;
    ASSERT_GE(c.sim.attacker.max_accel_mm_s2, 1000.0);
    ASSERT_LE(c.sim.attacker.max_accel_mm_s2, 2000.0);
    ASSERT_EQ(c.sim.defender.max_accel_mm_s2, fixed_game.sim.defender.max_accel_mm_s2) << "not randomised";
    ASSERT_GE(c.observation.velocity_noise_mm_s, 10.0);
    ASSERT_LE(c.observation.velocity_noise_mm_s, 30.0);
    const double ticks = c.sim.latency_s / c.sim.tick_s;
    ASSERT_NEAR(ticks, std::round(ticks), 1e-9) << "whole ticks";
    ++latency_ticks.at(static_cast<std::size_t>(std::lround(ticks)));
    accels.push_back(c.sim.attacker.max_accel_mm_s2);
    ASSERT_EQ(again.trial_config().sim.attacker.max_accel_mm_s2, c.sim.attacker.max_accel_mm_s2) << "same seed, same draw";
    ASSERT_EQ(again.world().robots[0].pos, env.world().robots[0].pos);
  }
  for (int t = 0; t <= 5; ++t) EXPECT_GT(latency_ticks[static_cast<std::size_t>(t)], 25) << "each of 0..5 ticks drawn";
  double lo = 3000.0, hi = 0.0;
  for (double a : accels) lo = std::min(lo, a), hi = std::max(hi, a);
  EXPECT_LT(lo, 1050.0);
  EXPECT_GT(hi, 1950.0);
  // without ranges: the game's own values and the starts they always had
  for (int n = 0; n < 20; ++n) {
    plain.reset(rng_plain);
    const World w = start_world(fixed_game, rng_ref, nullptr);
    ASSERT_EQ(plain.world().robots[0].pos, w.robots[0].pos);
    ASSERT_EQ(plain.config().sim.latency_s, 0.02);
  }
}

TEST(Env, RandomisedRangesAreValidatedAtBothEnds) {
  auto error = [](GameConfig c) {
    try {
      validate(c);
    } catch (const InvalidConfig& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  GameConfig c;
  c.randomize.latency_s = {0.0, 0.1};  // 0.1 s is a whole decision period
  EXPECT_EQ(error(c), "randomize.latency_s: at 0.1: timing.latency_s: must be shorter than timing.decision_period_s "
                      "(one command in flight per robot)");
  c = {};
  c.randomize.defender_max_accel_mm_s2 = {2000.0, 1000.0};
  EXPECT_EQ(error(c).rfind("randomize.defender_max_accel_mm_s2: must be [lo, hi]", 0), 0u) << error(c);
  c = {};
  c.randomize.turn_gain_per_s = {2.0, 3.0};
  EXPECT_EQ(error(c).rfind("randomize.turn_gain_per_s: only a differential-drive game", 0), 0u) << error(c);
}

}  // namespace
}  // namespace keepout

namespace keepout {
namespace {

// the one observation spec: its widths are what the writer writes, its
// fields are named once each, every value a game writes lies within its
// bounds, and every bound within [-scale, scale]
TEST(ObservationSpec, TheWriterWritesWhatTheSpecSaysWithinItsBounds) {
  GameConfig g;
  g.attackers = 2;
  g.defenders = 1;
  validate(g);
  Env env(g);
  for (ObservationType type : {ObservationType::kFeatures, ObservationType::kRaw}) {
    for (int i = 0; i < env.agents(); ++i) {
      const ObservationSpec s = observation_spec(g, type, i);
      EXPECT_EQ(s.width(), observation_width(g, type, env.role(i)));
      std::set<std::string> names;
      for (const ObservationField& f : s.fields) {
        EXPECT_TRUE(names.insert(f.name).second) << f.name << " twice";
        EXPECT_LE(f.low, f.high) << f.name;
        EXPECT_LE(std::max(std::abs(f.low), std::abs(f.high)), f.scale * (1 + 1e-12)) << f.name;
      }
    }
  }
  EXPECT_EQ(observation_spec(g, ObservationType::kFeatures, 0).fields[kAttackerHeading].name, "attacker_heading");
  EXPECT_EQ(observation_spec(g, ObservationType::kFeatures, 0).width(), kNumFeatures + kMateFeatures);  // a team of two
  EXPECT_EQ(observation_spec(g, ObservationType::kFeatures, 2).width(), kNumFeatures);  // the defender alone
  EXPECT_EQ(observation_spec(g, ObservationType::kRaw, 1).fields[4].name, "robot0_x");  // self, then the others
  EXPECT_THROW(observation_spec(g, ObservationType::kRaw, 3), std::invalid_argument);
  // random play: every value written within its field's bounds (the game's own values; tracks' errors are off)
  Rng rng(5);
  std::vector<double> out(32);
  std::vector<Action> actions(3);
  std::int64_t checked = 0;
  for (int trial = 0; trial < 30; ++trial) {
    env.reset(rng);
    do {
      for (ObservationType type : {ObservationType::kFeatures, ObservationType::kRaw})
        for (int i = 0; i < env.agents(); ++i) {
          const ObservationSpec s = observation_spec(g, type, i);
          write_observation(env, type, i, out);
          for (int j = 0; j < s.width(); ++j) {
            const ObservationField& f = s.fields[static_cast<std::size_t>(j)];
            ASSERT_GE(out[static_cast<std::size_t>(j)], f.low - 1e-9) << f.name;
            ASSERT_LE(out[static_cast<std::size_t>(j)], f.high + 1e-9) << f.name;
            ++checked;
          }
        }
      for (Action& a : actions) a = Action::discrete(static_cast<int>(rng.below(7)));
    } while (env.step(actions));
  }
  EXPECT_GT(checked, 20000);
}

}  // namespace
}  // namespace keepout
