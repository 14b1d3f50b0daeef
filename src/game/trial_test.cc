#include <array>
#include <cmath>
#include <sstream>

#include <gtest/gtest.h>

#include "keepout/experiment.h"
#include "keepout/env.h"
#include "keepout/learn.h"

namespace keepout {
namespace {

// checks the physical invariants at every tick of every trial it sees
class InvariantChecker final : public TrialObserver {
 public:
  int ticks = 0;
  int violations = 0;
  std::string first;

  void on_start(const Trial& trial) override {
    prev_.clear();
    for (const Robot& r : trial.world().robots) prev_.push_back(r.vel);
    prev_impeded_.assign(prev_.size(), false);
    check(trial, false);
  }
  void on_tick(const Trial& trial) override {
    ++ticks;
    check(trial, true);
  }
  void on_end(const Trial& trial) override {
    const auto& r = trial.result();
    const SimConfig& s = trial.config().sim;
    expect(r.outcome != Outcome::kRunning, "ended while running");
    expect(r.duration_s <= s.time_limit_s + 1e-12, "ran past T0");
    expect(r.ticks <= s.time_limit_ticks(), "more ticks than T0 allows");
  }

 private:
  void expect(bool ok, const std::string& what) {
    if (ok) return;
    if (violations++ == 0) first = what;
  }
  void check(const Trial& trial, bool moved) {
    const SimConfig& s = trial.config().sim;
    const auto& robots = trial.world().robots;
    for (std::size_t i = 0; i < robots.size(); ++i) {
      const Robot& r = robots[i];
      const RobotLimits& lim = s.limits(r.role);
      const std::string at = " (tick " + std::to_string(trial.world().tick) + ", robot " +
                             std::to_string(i) + ")";
      expect(std::isfinite(r.pos.x) && std::isfinite(r.pos.y) && std::isfinite(r.vel.x) &&
                 std::isfinite(r.vel.y),
             "not finite" + at);
      expect(r.pos.x >= s.robot_radius_mm && r.pos.x <= s.arena_width_mm - s.robot_radius_mm &&
                 r.pos.y >= s.robot_radius_mm && r.pos.y <= s.arena_height_mm - s.robot_radius_mm,
             "outside the arena" + at);
      expect(norm(r.vel) <= lim.max_speed_mm_s * (1 + 1e-12), "too fast" + at);
      // a wall, an obstacle, a team-mate or the zone boundary may stop a robot
      // harder than its motors can, and an impeded attacker stops dead
      if (moved && !r.constrained && !r.impeded)
        expect(norm(r.vel - prev_[i]) <= lim.max_accel_mm_s2 * s.tick_s * (1 + 1e-9) + 1e-9,
               "accelerated too hard" + at);
      if (r.role == Role::kDefender && !s.defender_may_enter_zone)
        expect(!inside_zone(s, r.pos), "defender inside the zone" + at);
      for (const Obstacle& o : s.obstacles)
        expect(signed_distance(o, r.pos) >= s.robot_radius_mm - 1e-6, "inside an obstacle" + at);
      for (std::size_t j = i + 1; j < robots.size(); ++j)
        if (robots[j].role == r.role && !r.impeded && !robots[j].impeded)
          // contacts settle in up to 16 rounds against walls, obstacles and the
          // zone: to within a micron, but a pair wedged between obstacles and the
          // zone can keep a few hundredths of a millimetre (0.040 mm at worst over
          // 40 seeds x 1,000 2 v 2 trials in the obstacle arena; docs/MODEL.md)
          expect(distance(robots[j].pos, r.pos) >= 2 * s.robot_radius_mm - 0.1, "through a team-mate" + at);
      if (r.impeded && moved) expect(norm(r.vel) == 0.0 || !prev_impeded_[i], "an impeded attacker moved" + at);
      prev_impeded_[i] = r.impeded;
      prev_[i] = r.vel;
    }
  }
  std::vector<Vec2> prev_;
  std::vector<bool> prev_impeded_;
};

struct Pairing {
  const char* attacker;
  const char* defender;
};

void run_checked(const GameConfig& cfg, Pairing p, int trials, std::uint64_t seed,
                 InvariantChecker& checker, WinTable& table) {
  auto a = make_agent(p.attacker, derive_seed(seed, 1));
  auto d = make_agent(p.defender, derive_seed(seed, 2));
  Agent* agents[] = {a.get(), d.get()};
  Trial trial(cfg, agents);
  Rng rng(derive_seed(seed, 0));
  for (int i = 0; i < trials; ++i) table.add(trial.run(rng, &checker));
}

TEST(TrialProperties, ThousandsOfRandomTrialsKeepEveryInvariant) {
  const GameConfig cfg;
  InvariantChecker checker;
  WinTable table;
  const Pairing pairings[] = {{"random", "random"},
                              {"heuristic", "random"},
                              {"random", "heuristic"},
                              {"heuristic", "heuristic"}};
  std::uint64_t seed = 100;
  for (const Pairing& p : pairings) run_checked(cfg, p, 1000, seed++, checker, table);
  EXPECT_EQ(checker.violations, 0) << checker.first;
  EXPECT_EQ(table.trials, 4000);
  EXPECT_GT(checker.ticks, 4000 * 10);
}

// the obstacle arena of configs/obstacles.toml
std::vector<Obstacle> obstacle_arena() {
  return {{Obstacle::Kind::kCircle, {700, 600}, {}, 150},
          {Obstacle::Kind::kRect, {1900, 1500}, {2200, 1800}, 0},
          {Obstacle::Kind::kWall, {1400, 1700}, {1400, 2300}, 40},
          {Obstacle::Kind::kWall, {400, 1750}, {900, 1950}, 40},
          {Obstacle::Kind::kWall, {2000, 300}, {2450, 700}, 40}};
}

// no robot ever inside an obstacle or through a team-mate, 1 v 1 and 2 v 2,
// whatever the agents do; nobody starts on an obstacle
TEST(TrialProperties, ObstaclesAndTeamMatesAreNeverEntered) {
  InvariantChecker checker;
  WinTable table;
  GameConfig cfg;
  cfg.sim.obstacles = obstacle_arena();
  std::uint64_t seed = 300;
  for (const Pairing& p : {Pairing{"random", "random"}, Pairing{"heuristic", "heuristic"}})
    run_checked(cfg, p, 1000, seed++, checker, table);
  cfg.attackers = cfg.defenders = 2;
  std::vector<std::unique_ptr<Agent>> owned;
  std::vector<Agent*> agents;
  for (int i = 0; i < 4; ++i) {
    owned.push_back(make_agent(i % 2 ? "heuristic" : "random", derive_seed(seed, i)));
    agents.push_back(owned.back().get());
  }
  Trial trial(cfg, agents);
  Rng rng(seed);
  for (int i = 0; i < 1000; ++i) table.add(trial.run(rng, &checker));
  EXPECT_EQ(checker.violations, 0) << checker.first;
  EXPECT_EQ(table.trials, 3000);
  EXPECT_GT(checker.ticks, 3000 * 10);
}

TEST(TrialProperties, ShortTimeLimitEndsEveryTrialByT0) {
  GameConfig cfg;
  cfg.sim.time_limit_s = 0.5;
  InvariantChecker checker;
  WinTable table;
  run_checked(cfg, {"random", "random"}, 1000, 9, checker, table);
  EXPECT_EQ(checker.violations, 0) << checker.first;
  EXPECT_GT(table.timeouts, 100);  // the rule is exercised
}

TEST(TrialProperties, DefenderAllowedInZoneStillKeepsOtherInvariants) {
  GameConfig cfg;
  cfg.sim.defender_may_enter_zone = true;
  InvariantChecker checker;
  WinTable table;
  run_checked(cfg, {"random", "random"}, 500, 10, checker, table);
  EXPECT_EQ(checker.violations, 0) << checker.first;
}

// records the calls a learner would see
class ProtocolAgent final : public Agent {
 public:
  std::string_view name() const override { return "protocol"; }
  int start(const Observation& obs) override {
    ++starts;
    expect(!in_trial, "start inside a trial");
    expect(obs.decision == 0, "first decision is not t = 0");
    in_trial = true;
    next_decision = 1;
    return 3;
  }
  int step(double reward, const Observation& obs) override {
    ++steps;
    expect(in_trial, "step outside a trial");
    expect(reward == 0.0, "reward before the end");
    expect(obs.decision == next_decision++, "decision count skipped");
    expect(obs.elapsed == 1.0, "elapsed is not one period");
    expect(obs.nav_points.size() == 7, "not K points");
    return 0;
  }
  void end(double reward, const Observation& obs) override {
    ++ends;
    expect(in_trial, "end outside a trial");
    expect(obs.elapsed > 0.0 && obs.elapsed <= 1.0, "terminal elapsed outside (0, 1]");
    last_reward = reward;
    in_trial = false;
  }
  void expect(bool ok, const char* what) {
    if (!ok && error.empty()) error = what;
  }
  int starts = 0, steps = 0, ends = 0, next_decision = 0;
  bool in_trial = false;
  double last_reward = 0.0;
  std::string error;
};

TEST(Trial, AgentsSeeStartStepsEndOncePerTrial) {
  GameConfig cfg;
  cfg.reward.kind = RewardKind::kShaped;
  ProtocolAgent a, d;
  Agent* agents[] = {&a, &d};
  Trial trial(cfg, agents);
  Rng rng(3);
  int decisions = 0;
  for (int i = 0; i < 200; ++i) {
    const TrialResult& r = trial.run(rng);
    decisions += r.decisions;
    EXPECT_EQ(r.returns[0], a.last_reward);
    EXPECT_EQ(r.returns[1], d.last_reward);
    EXPECT_DOUBLE_EQ(r.returns[0], -r.returns[1]);  // zero-sum
    EXPECT_EQ(r.decisions, (r.ticks + 9) / 10);     // one decision each 10 ticks, from tick 0
  }
  for (ProtocolAgent* p : {&a, &d}) {
    EXPECT_EQ(p->error, "");
    EXPECT_EQ(p->starts, 200);
    EXPECT_EQ(p->ends, 200);
    EXPECT_EQ(p->starts + p->steps, decisions);
  }
}

TEST(Trial, ChosenActionsBecomeCommands) {
  const GameConfig cfg;
  auto a = make_agent("heuristic", 1);
  auto d = make_agent("heuristic", 2);
  Agent* agents[] = {a.get(), d.get()};
  Trial trial(cfg, agents);
  Rng rng(4);
  trial.begin(rng);
  const Vec2 a0 = trial.world().robots[0].pos;
  ASSERT_TRUE(trial.advance());
  EXPECT_EQ(trial.actions()[0], 3);
  EXPECT_EQ(trial.actions()[1], 3);
  EXPECT_EQ(trial.action_targets()[0], cfg.sim.target());
  const Vec2 mid = defender_point(cfg.sim.target(), a0);
  EXPECT_NEAR(trial.action_targets()[1].x, mid.x, 1e-9);
  EXPECT_NEAR(trial.action_targets()[1].y, mid.y, 1e-9);
  EXPECT_EQ(trial.world().robots[0].pending_point, cfg.sim.target());
  EXPECT_EQ(trial.action_line(0)[3], cfg.sim.target());
}

TEST(Trial, RejectsAnAgentCountThatDoesNotMatch) {
  const GameConfig cfg;
  auto a = make_agent("random", 1);
  Agent* agents[] = {a.get()};
  EXPECT_THROW(Trial(cfg, agents), std::invalid_argument);
}

TEST(Trial, TwoVersusTwoRunsToAnOutcome) {
  GameConfig cfg;
  cfg.attackers = 2;
  cfg.defenders = 2;
  std::vector<std::unique_ptr<Agent>> owned;
  std::vector<Agent*> agents;
  for (int i = 0; i < 4; ++i) {
    owned.push_back(make_agent("random", derive_seed(5, i)));
    agents.push_back(owned.back().get());
  }
  Trial trial(cfg, agents);
  Rng rng(5);
  InvariantChecker checker;
  for (int i = 0; i < 200; ++i) EXPECT_NE(trial.run(rng, &checker).outcome, Outcome::kRunning);
  EXPECT_EQ(checker.violations, 0) << checker.first;
}

// a team's return is the sum over its agents, whatever the team sizes
TEST(Trial, TeamReturnsSumEachRole) {
  TrialResult r;
  r.returns = {1.0, 2.0, -4.0};
  EXPECT_EQ(team_return(r, Role::kAttacker, 2), 3.0);
  EXPECT_EQ(team_return(r, Role::kDefender, 2), -4.0);
  EXPECT_EQ(team_return(r, Role::kAttacker, 1), 1.0);
  EXPECT_EQ(team_return(r, Role::kDefender, 1), -2.0);
  // and in a run of 2 v 1 with the shaped reward, each attacker's share counts
  Config cfg;
  cfg.game.attackers = 2;
  cfg.game.reward.kind = RewardKind::kShaped;
  Match match(cfg, "random", "random", 3);
  double both = 0.0, first = 0.0;
  for (int i = 0; i < 50; ++i) {
    const TrialResult& t = match.run();
    both += team_return(t, Role::kAttacker, 2);
    first += t.returns[0];
    EXPECT_DOUBLE_EQ(team_return(t, Role::kAttacker, 2), t.returns[0] + t.returns[1]);
  }
  EXPECT_NE(both, first);
}

std::string replay(std::uint64_t seed, int trials) {
  Match match(Config{}, "random", "random", seed);
  std::ostringstream out;
  ReplayWriter writer(out);
  for (int i = 0; i < trials; ++i) match.run(&writer);
  return out.str();
}

TEST(Determinism, SameSeedSameBytes) {
  const std::string first = replay(21, 20);
  EXPECT_EQ(first, replay(21, 20));
  EXPECT_NE(first, replay(22, 20));
}

// a measured trial (the robot loop): positions come in, the rules and the
// agents work on them as on the simulator's
TEST(Trial, MeasuredWorldIsJudgedAndDecidedOn) {
  GameConfig cfg;
  auto a = make_agent("heuristic", 1, Role::kAttacker);
  auto d = make_agent("random", 2, Role::kDefender);
  Agent* agents[] = {a.get(), d.get()};
  Trial trial(cfg, agents);
  const Vec2 t = cfg.sim.target();
  std::vector<Vec2> pos = {t + Vec2{-1000, 0}, t + Vec2{0, 800}}, vel = {Vec2{}, Vec2{}};
  trial.begin_measured(pos);
  EXPECT_TRUE(trial.measure(pos, vel, 0));
  EXPECT_EQ(trial.result().decisions, 1);
  EXPECT_EQ(trial.world().robots[0].nav_point, trial.action_targets()[0]);
  // the heuristic attacker heads for the ball side of the line
  EXPECT_LT(distance(trial.action_targets()[0], t), 1000.0);
  pos[0] = t + Vec2{-500, 0};
  vel[0] = {400, 0};
  EXPECT_TRUE(trial.measure(pos, vel, 10));
  EXPECT_EQ(trial.world().robots[0].vel, vel[0]);
  EXPECT_THROW(trial.measure(pos, vel, 5), std::invalid_argument);  // time goes forward
  pos[0] = t + Vec2{-cfg.sim.robot_radius_mm - cfg.sim.ball_radius_mm, 0};  // at the ball
  EXPECT_FALSE(trial.measure(pos, vel, 20));
  EXPECT_EQ(trial.result().outcome, Outcome::kAttackerWins);
  EXPECT_NEAR(trial.result().duration_s, 0.2, 1e-12);
  // a defender touching the attacker: impeded
  pos = {t + Vec2{-1000, 0}, t + Vec2{-1000 + 2 * cfg.sim.robot_radius_mm, 0}};
  trial.begin_measured(pos);
  EXPECT_FALSE(trial.measure(pos, vel, 0));
  EXPECT_EQ(trial.result().outcome, Outcome::kImpeded);
  EXPECT_THROW(trial.begin_measured(std::vector<Vec2>(3)), std::invalid_argument);
}

}  // namespace
}  // namespace keepout
