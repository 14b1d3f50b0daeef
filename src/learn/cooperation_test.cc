// the cooperation modes of a team's learners (Tan's three ways)
#include <gtest/gtest.h>

#include "keepout/experiment.h"
#include "keepout/env.h"
#include "keepout/learn.h"
#include "learners.h"

namespace keepout {
namespace {

Config team_config(Cooperation attackers) {
  Config c;
  c.game.attackers = 2;
  c.game.defenders = 2;
  c.learn.attacker_cooperation = attackers;
  return c;
}

LearningAgent& learning(Agent& a) { return dynamic_cast<LearningAgent&>(a); }

std::size_t nonzero_w(const Learner& l) {
  std::size_t n = 0;
  for (std::uint32_t i = 0; i < l.params(); ++i) n += l.w(i) != 0.0;
  return n;
}

TEST(Cooperation, SharePolicyIsOneParameterVectorWithAnEpisodePerMember) {
  Match m(team_config(Cooperation::kSharePolicy), "grawolf", "grawolf", 3);
  LearningAgent& a0 = learning(m.attacker(0));
  LearningAgent& a1 = learning(m.attacker(1));
  EXPECT_EQ(&a0.learner(), &a1.learner());
  EXPECT_EQ(&a0.tiles(), &a1.tiles());
  EXPECT_NE(a0.episode(), a1.episode());
  EXPECT_EQ(a0.learner().episodes(), 2);
  // the defenders (independent) keep a learner each
  EXPECT_NE(&learning(m.defender(0)).learner(), &learning(m.defender(1)).learner());
  for (int i = 0; i < 50; ++i) EXPECT_NE(m.run().outcome, Outcome::kRunning);
  EXPECT_GT(a0.learner().updates(), 0);
  EXPECT_EQ(a0.learner().active_traces(0) + a0.learner().active_traces(1), 0u);  // both episodes closed
}

TEST(Cooperation, IndependentMembersLearnApart) {
  Match m(team_config(Cooperation::kIndependent), "grawolf", "grawolf", 3);
  EXPECT_NE(&learning(m.attacker(0)).learner(), &learning(m.attacker(1)).learner());
  for (int i = 0; i < 20; ++i) m.run();
  EXPECT_GT(nonzero_w(learning(m.attacker(0)).learner()), 0u);
}

TEST(Cooperation, ShareEpisodesLearnsFromTheOthersTransitionsOnly) {
  auto learner = make_learner(Learner::Kind::kSarsa, LearnerConfig{}, 2, 1, 8, 1);
  TeamLog log(2);
  const std::vector<std::uint32_t> s = {3, 4}, next = {5, 6};
  log.post(1, s, 0, 0, 1.0, 1.0, next, 1, false);  // member 1 saw s, took action 0 (index 3), got 1
  log.post(0, next, 1, 1, 1.0, 1.0, {}, -1, true);  // member 0's own: not learned again
  log.read(0, *learner);
  EXPECT_GT(learner->w(3), 0.0);
  EXPECT_EQ(learner->w(6), 0.0);
  EXPECT_EQ(learner->updates(), 0);          // shared transitions do not advance the step count
  EXPECT_EQ(learner->active_traces(), 0u);   // nor leave traces behind
  EXPECT_EQ(log.pending(), 2u);              // member 1 has not read yet
  log.read(1, *make_learner(Learner::Kind::kSarsa, LearnerConfig{}, 2, 1, 8, 2));
  EXPECT_EQ(log.pending(), 0u);              // read by all: the log starts again

  // in a match, a member ends up with values where only its mate went
  Match shared(team_config(Cooperation::kShareEpisodes), "grawolf", "random", 4);
  Match alone(team_config(Cooperation::kIndependent), "grawolf", "random", 4);
  for (int i = 0; i < 20; ++i) {
    shared.run();
    alone.run();
  }
  EXPECT_GT(nonzero_w(learning(shared.attacker(0)).learner()), nonzero_w(learning(alone.attacker(0)).learner()));
}

TEST(Cooperation, ShareSensationTilesTheTeamMate) {
  Match m(team_config(Cooperation::kShareSensation), "sarsa", "random", 5);
  LearningAgent& a = learning(m.attacker(0));
  EXPECT_EQ(a.tiles().mate_features(), kMateFeatures);
  EXPECT_EQ(learning(m.attacker(1)).tiles().mate_features(), kMateFeatures);
  // the same own features with the mate elsewhere: other tiles
  const Features f = {1200.0, 700.0, 0.5, 300.0, 0.1, 200.0, -0.3};
  std::vector<std::uint32_t> p1(7 * 16), p2(7 * 16);
  a.tiles().encode(f, MateFeatures{900.0, 1.0, 0.0, 0.0}, p1);
  a.tiles().encode(f, MateFeatures{1900.0, -2.0, 800.0, 1.0}, p2);
  EXPECT_NE(p1, p2);
  for (int i = 0; i < 10; ++i) EXPECT_NE(m.run().outcome, Outcome::kRunning);
}

// an attacker that checks, at each of its decisions, that the trial handed it
// its team-mate's features as the world has them at that moment
class MateChecker final : public Agent {
 public:
  const Trial* trial = nullptr;
  int checked = 0, wrong = 0, nonzero = 0;
  std::string_view name() const override { return "mate-checker"; }
  int start(const Observation& o) override { return check(o); }
  int step(double, const Observation& o) override { return check(o); }
  void end(double, const Observation&) override {}

 private:
  int check(const Observation& o) {
    const auto& robots = trial->world().robots;
    const Robot* mate = nullptr;
    for (std::size_t j = 0; j < robots.size(); ++j)
      if (static_cast<int>(j) != o.agent && robots[j].role == Role::kAttacker && !robots[j].impeded) mate = &robots[j];
    const MateFeatures want = mate_features(o.target, robots[static_cast<std::size_t>(o.agent)], mate);
    ++checked;
    wrong += want != o.mate;
    nonzero += o.mate != MateFeatures{};
    return static_cast<int>(checked % 7);
  }
};

TEST(Cooperation, TheTrialHandsEachAttackerItsTeamMate) {
  GameConfig cfg;
  cfg.attackers = 2;
  MateChecker a0, a1;
  auto defender = make_agent("random", 9, Role::kDefender);
  std::vector<Agent*> agents = {&a0, &a1, defender.get()};
  Trial trial(cfg, agents);
  a0.trial = a1.trial = &trial;
  Rng rng(2);
  for (int i = 0; i < 20; ++i) trial.run(rng);
  EXPECT_GT(a0.checked + a1.checked, 100);
  EXPECT_EQ(a0.wrong + a1.wrong, 0);
  EXPECT_GT(a0.nonzero + a1.nonzero, (a0.checked + a1.checked) / 2);
}

TEST(Cooperation, ConfigKeysNameTheModes) {
  Config c = ConfigBuilder().set("cooperation.attacker=\"share-policy\"").set("teams.attackers=2").build();
  EXPECT_EQ(c.learn.attacker_cooperation, Cooperation::kSharePolicy);
  EXPECT_THROW(ConfigBuilder().set("cooperation.defender=\"telepathy\"").build(), std::exception);
}

}  // namespace
}  // namespace keepout
