// configs/report.toml: the game the report describes. The two things the report
// states of its own game must hold in it (docs/MODEL.md, "The report's game").
#include <string>

#include <gtest/gtest.h>

#include "keepout/experiment.h"

namespace keepout {
namespace {

Config report_game(std::initializer_list<const char*> sets = {}) {
  ConfigBuilder b;
  std::string path = KEEPOUT_SOURCE_DIR;  // appended, not a temporary + "...": GCC 12 warns on that (-Warray-bounds)
  path += "/configs/report.toml";
  b.file(path);
  for (const char* s : sets) b.set(s);
  return b.build();
}

Interval attacker_wins(const Config& cfg, const char* attacker, const char* defender, std::uint64_t seed,
                       int trials = 4000) {
  Match m(cfg, attacker, defender, seed);
  WinTable t;
  for (int i = 0; i < trials; ++i) t.add(m.run());
  return wilson(t.attacker_wins, t.trials);
}

// (a) report section 7.2: at equal speeds "the defender was able to win most of
// the trials just by standing in the path of the attacker and not moving much"
TEST(ReportGame, AtEqualSpeedsAStillDefenderInThePathWinsMost) {
  const Config cfg = report_game({"attacker.max_speed_mm_s=1000"});
  ASSERT_EQ(cfg.game.sim.attacker.max_speed_mm_s, cfg.game.sim.defender.max_speed_mm_s);
  const Interval ci = attacker_wins(cfg, "random", "still", 11);
  EXPECT_LT(ci.hi, 0.5) << "the still defender wins only " << 1 - ci.hi << " or less";
  // and the open game does not have this property: there the still defender loses most
  ConfigBuilder open;
  open.set("attacker.max_speed_mm_s=1000");
  EXPECT_GT(attacker_wins(open.build(), "random", "still", 11).lo, 0.5);
}

// (b) report section 7.2: with the attacker at 15 units and the defender at 10,
// "a fair chance": random v random within 0.40-0.60
TEST(ReportGame, AtFifteenToTenRandomAgainstRandomIsFair) {
  const Config cfg = report_game();
  EXPECT_EQ(cfg.game.sim.attacker.max_speed_mm_s / cfg.game.sim.defender.max_speed_mm_s, 1.5);
  const Interval ci = attacker_wins(cfg, "random", "random", 12);
  EXPECT_GT(ci.lo, 0.40);
  EXPECT_LT(ci.hi, 0.60);
}

// learning has room in both roles: a floor below and a ceiling above random play
TEST(ReportGame, HeuristicsAndRandomLeaveRoomToLearn) {
  const Config cfg = report_game();
  const Interval rr = attacker_wins(cfg, "random", "random", 13, 3000);
  const Interval rh = attacker_wins(cfg, "random", "heuristic", 14, 3000);
  EXPECT_LT(rh.hi, rr.lo) << "the heuristic defender does not beat the random one";
  for (const Interval& ci : {rr, rh}) {
    EXPECT_GT(ci.lo, 0.05);
    EXPECT_LT(ci.hi, 0.95);
  }
}

}  // namespace
}  // namespace keepout

namespace keepout {
namespace {

// the hindsight oracle: its direct defender route is the still agent, it never
// does worse than that route, and with a via point an attacker gets round a
// defender that stands in its path
TEST(Oracle, BeatsItsDirectRouteAndGetsRoundAStillDefender) {
  const Config open;
  const OracleResult d = hindsight_oracle(open, Role::kDefender, "heuristic", 3, 200, 12);
  EXPECT_EQ(d.trials, 200);
  EXPECT_EQ(d.routes, 12 * 12 + 1);
  EXPECT_GE(d.oracle_wins, d.direct_wins);
  EXPECT_GT(d.oracle_wins, d.direct_wins + 20);  // many starts have some better place to wait
  // the direct route, staying put, plays exactly as the still agent with the oracle's seeds
  std::int64_t still_wins = 0;
  for (int i = 0; i < 200; ++i) {
    StillAgent still;
    auto heuristic = make_agent("heuristic", derive_seed(3, 2 * static_cast<std::uint64_t>(i) + 1));
    Agent* agents[] = {heuristic.get(), &still};
    Trial trial(open.game, agents);
    Rng rng(derive_seed(3, 2 * static_cast<std::uint64_t>(i)));
    still_wins += trial.run(rng).outcome != Outcome::kAttackerWins;
  }
  EXPECT_EQ(d.direct_wins, still_wins);

  const Config report = report_game();
  const OracleResult a = hindsight_oracle(report, Role::kAttacker, "still", 4, 200, 12);
  EXPECT_LT(a.direct_wins, 100);  // straight at the ball, it mostly runs into the defender
  EXPECT_GE(a.oracle_wins, 196);  // via some point, it gets round
}

TEST(Oracle, RejectsLearningOpponentsAndTeams) {
  const Config open;
  EXPECT_THROW(hindsight_oracle(open, Role::kAttacker, "grawolf", 1, 10, 4), std::invalid_argument);
  EXPECT_THROW(hindsight_oracle(open, Role::kAttacker, "ckpt:x.ckpt", 1, 10, 4), std::invalid_argument);
  EXPECT_THROW(hindsight_oracle(open, Role::kAttacker, "fixed:9", 1, 10, 4), std::invalid_argument);
  ConfigBuilder teams;
  teams.set("teams.attackers=2");
  EXPECT_THROW(hindsight_oracle(teams.build(), Role::kAttacker, "random", 1, 10, 4), std::invalid_argument);
  EXPECT_THROW(hindsight_oracle(open, Role::kAttacker, "random", 1, 10, 0), std::invalid_argument);
}

}  // namespace
}  // namespace keepout
