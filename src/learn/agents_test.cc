#include "keepout/env.h"
#include "keepout/learn.h"

#include <array>
#include <type_traits>
#include <stdexcept>

#include <gtest/gtest.h>

#include "keepout/experiment.h"

namespace keepout {
namespace {

Observation observation(Role role, Vec2 attacker, std::span<Vec2> nav, const ActionConfig& ac) {
  Observation o;
  o.role = role;
  o.target = {1400.0, 1150.0};
  o.attacker = attacker;
  navigation_points(ac, role, o.target, attacker, nav);
  o.nav_points = nav;
  return o;
}

TEST(HeuristicAgent, AttackerGoesStraightAtTheBall) {
  std::array<Vec2, 7> nav;
  const ActionConfig ac;
  EXPECT_EQ(HeuristicAgent::choose(observation(Role::kAttacker, {300, 300}, nav, ac)), 3);
  // with an even K no point is T: one of the middle two, which are equally near
  std::array<Vec2, 6> six;
  const int k = HeuristicAgent::choose(observation(Role::kAttacker, {300, 300}, six, {6, 3.0}));
  EXPECT_TRUE(k == 2 || k == 3) << k;
}

TEST(HeuristicAgent, DefenderInterposesOnTheSegment) {
  std::array<Vec2, 7> nav;
  const ActionConfig ac;
  const Observation o = observation(Role::kDefender, {2400, 300}, nav, ac);
  const int k = HeuristicAgent::choose(o);
  EXPECT_EQ(k, 3);
  // the point it heads for is the middle of the attacker-ball segment
  EXPECT_NEAR(distance(nav[3], (o.attacker + o.target) * 0.5), 0.0, 1e-9);
}

TEST(RandomAgent, UniformOverThePoints) {
  RandomAgent agent(17);
  std::array<Vec2, 7> nav;
  const Observation o = observation(Role::kAttacker, {300, 300}, nav, {});
  std::array<int, 7> counts{};
  for (int i = 0; i < 7000; ++i) ++counts[static_cast<std::size_t>(agent.step(0.0, o))];
  for (int c : counts) EXPECT_NEAR(c, 1000, 160);  // 5 sigma
}

TEST(MakeAgent, KnowsItsNamesAndRejectsOthers) {
  EXPECT_EQ(make_agent("random", 1)->name(), "random");
  EXPECT_EQ(make_agent("heuristic", 1)->name(), "heuristic");
  try {
    make_agent("grawolf-typo", 1);
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("random, still, fixed:K, heuristic"), std::string::npos);
  }
}

TEST(MakeAgent, StillAndFixedAgents) {
  EXPECT_EQ(make_agent("still", 1)->name(), "still");
  EXPECT_EQ(make_agent("fixed:6", 1)->name(), "fixed:6");
  for (const char* bad : {"fixed:7", "fixed:-1", "fixed:", "fixed:2x", "fixed:1.5"}) {
    try {
      make_agent(bad, 1);
      FAIL() << bad << ": no error";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("fixed:K takes an action index K in [0, 7)"), std::string::npos) << e.what();
    }
  }
}

// a still robot never leaves its start position; a fixed one always commands its point
TEST(StillAgent, StaysWhereItStartsAndFixedAlwaysChoosesItsPoint) {
  const GameConfig cfg;
  auto a = make_agent("fixed:1", 1);
  auto d = make_agent("still", 2);
  Agent* agents[] = {a.get(), d.get()};
  Trial trial(cfg, agents);
  Rng rng(4);
  for (int n = 0; n < 50; ++n) {
    trial.begin(rng);
    const Vec2 start = trial.world().robots[1].pos;
    while (trial.advance()) {
      EXPECT_EQ(trial.world().robots[1].pos, start);
      EXPECT_EQ(trial.actions()[1], -1);  // never chose an action point
      EXPECT_EQ(trial.actions()[0], 1);
      EXPECT_EQ(trial.action_targets()[0], trial.action_line(0)[1]);
    }
  }
}

// The game must leave something to learn and something to beat: each
// heuristic beats the random player of its role, and no pairing is lopsided.
class GameSanity : public ::testing::Test {
 protected:
  static WinTable play(const char* attacker, const char* defender, std::uint64_t seed) {
    const GameConfig cfg;
    auto a = make_agent(attacker, derive_seed(seed, 1));
    auto d = make_agent(defender, derive_seed(seed, 2));
    Agent* agents[] = {a.get(), d.get()};
    Trial trial(cfg, agents);
    Rng rng(derive_seed(seed, 0));
    WinTable t;
    for (int i = 0; i < 3000; ++i) t.add(trial.run(rng));
    return t;
  }
  static Interval attacker_ci(const WinTable& t) { return wilson(t.attacker_wins, t.trials); }
};

TEST_F(GameSanity, HeuristicsBeatRandomAndNoPairingIsDegenerate) {
  const WinTable rr = play("random", "random", 1);
  const WinTable hr = play("heuristic", "random", 2);
  const WinTable rh = play("random", "heuristic", 3);
  const WinTable hh = play("heuristic", "heuristic", 4);
  EXPECT_GT(attacker_ci(hr).lo, attacker_ci(rr).hi) << "heuristic attacker does not beat random";
  EXPECT_LT(attacker_ci(rh).hi, attacker_ci(rr).lo) << "heuristic defender does not beat random";
  for (const WinTable* t : {&rr, &hr, &rh, &hh}) {
    const double f = t->fraction(t->attacker_wins);
    EXPECT_GT(f, 0.05);
    EXPECT_LT(f, 0.95);
  }
}

}  // namespace
}  // namespace keepout

namespace keepout {
namespace {

// field set to another valid value than base (a field of the same name, so of
// the same type): the mode swapped, a width doubled (40 deg still divides
// 360), a count halved (tilings 8, memory 2^17)
template <class T, class B>
void set_to_another_valid_value(T& field, const B& base) {
  if constexpr (std::is_same_v<T, B>) {
    if constexpr (std::is_same_v<T, TileMode>)
      field = base == TileMode::kHash ? TileMode::kIht : TileMode::kHash;
    else if constexpr (std::is_same_v<T, double>)
      field = base * 2;
    else
      field = static_cast<T>(base / 2);
  }
}

// every tiles setting reaches the checkpoint and its config hash by
// construction (visit_tile_settings): each changed alone changes the hash and
// comes back from a checkpoint as set; a new setting is covered the day it is listed
TEST(Checkpoint, EveryTilesSettingReachesTheCheckpointAndItsHash) {
  const TileConfig base;
  const LearnerConfig lc;
  const std::uint64_t base_hash = learner_config_hash(base, lc, 7, Learner::Kind::kGraWolf);
  int settings = 0;
  visit_tile_settings(base, [&](std::string_view name, std::string_view, const auto& base_field) {
    ++settings;
    TileConfig t;
    // the same setting in the copy, changed to another valid value
    visit_tile_settings(t, [&](std::string_view n, std::string_view, auto& field) {
      if (n == name) set_to_another_valid_value(field, base_field);
    });
    ASSERT_NO_THROW(validate(t)) << name;
    EXPECT_NE(learner_config_hash(t, lc, 7, Learner::Kind::kGraWolf), base_hash) << name;
    LearnConfig learn;
    learn.tiles = t;
    const auto agent = make_agent("grawolf", Role::kAttacker, learn, 7, 1);
    const Checkpoint back = decode_checkpoint(agent->checkpoint());
    bool same = false;
    visit_tile_settings(back.agent->tiles().config(), [&](std::string_view n, std::string_view, const auto& got) {
      visit_tile_settings(t, [&](std::string_view m, std::string_view, const auto& want) {
        if constexpr (std::is_same_v<std::decay_t<decltype(got)>, std::decay_t<decltype(want)>>)
          if (n == name && m == name) same = got == want;
      });
    });
    EXPECT_TRUE(same) << name << " did not come back from the checkpoint";
  });
  EXPECT_EQ(settings, 6);
}

}  // namespace
}  // namespace keepout
