#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <vector>

#include <gtest/gtest.h>

#include "keepout/learn.h"
#include "learners.h"

namespace keepout {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

LearnerConfig hand_config() {
  LearnerConfig c;
  c.alpha = 0.5;
  c.alpha_decay_steps = kInf;
  c.alpha_per_feature = false;
  c.gamma = 0.8;
  c.lambda = 0.5;
  c.delta_win = 0.2;
  c.delta_lose = 0.4;
  c.beta = 0.1;
  return c;
}

// two states, two actions, one-hot: state A uses features {0, 1}, B {2, 3}
const std::array<std::uint32_t, 2> kA = {0, 1};
const std::array<std::uint32_t, 2> kB = {2, 3};

TEST(GraWolf, StartsUniform) {
  GraWolf g(hand_config(), true, 2, 1, 4, 1);
  std::array<double, 2> p;
  g.policy(kA, p);
  EXPECT_DOUBLE_EQ(p[0], 0.5);
  EXPECT_DOUBLE_EQ(p[1], 0.5);
}

// every equation of the box on a hand-computed example
TEST(GraWolf, HandComputedEpisodes) {
  GraWolf g(hand_config(), true, 2, 1, 4, 7);
  const int a = g.start(kA);
  const int b = g.step(0.0, 1.0, kB);  // td = 0: nothing moves but the trace
  EXPECT_EQ(g.trace(kA[a]), 1.0);
  EXPECT_EQ(g.w(kA[a]), 0.0);
  EXPECT_FALSE(g.last_was_winning());  // pi == pi_bar: not winning, delta_l
  g.end(1.0, 1.0);
  // e = 0.5 * 0.8 * e + phi: e(A, a) = 0.4, e(B, b) = 1; td = 1 - 0
  EXPECT_DOUBLE_EQ(g.w(kA[a]), 0.5 * 0.4);
  EXPECT_DOUBLE_EQ(g.w(kB[b]), 0.5);
  EXPECT_EQ(g.active_traces(), 0u);  // reset at the end of the trial
  // the actor used Q before this step's critic update: all zero, so no change
  for (std::uint32_t i = 0; i < 4; ++i) EXPECT_EQ(g.theta(i), 0.0);

  // a one-step trial from B: Q(B) = (0.5 at b, 0), pi uniform, V = 0.25
  const int c = g.start(kB);
  g.end(0.0, 1.0);
  const int other = 1 - b;
  // theta += delta_l * gamma^0 * pi * (Q - V): +-0.4 * 0.5 * 0.25
  EXPECT_DOUBLE_EQ(g.theta(kB[b]), 0.05);
  EXPECT_DOUBLE_EQ(g.theta(kB[other]), -0.05);
  // theta_bar = 0.9 * 0 + 0.1 * theta
  EXPECT_NEAR(g.theta_bar(kB[b]), 0.005, 1e-17);
  EXPECT_NEAR(g.theta_bar(kB[other]), -0.005, 1e-17);
  // the critic: w(B, c) += 0.5 * 1 * (0 - Q(B, c))
  EXPECT_DOUBLE_EQ(g.w(kB[c]), c == b ? 0.25 : 0.0);

  // now pi favours b more than pi_bar does, and Q(B, b) > Q(B, other): winning
  const double before = g.theta(kB[b]);
  std::array<double, 2> pi, q;
  g.policy(kB, pi);
  g.q_values(kB, q);
  const double v = pi[0] * q[0] + pi[1] * q[1];
  const int d = g.start(kB);
  g.end(0.0, 1.0);
  if (q[static_cast<std::size_t>(b)] > q[static_cast<std::size_t>(other)]) {
    EXPECT_TRUE(g.last_was_winning());
    EXPECT_NEAR(g.theta(kB[b]) - before, 0.2 * pi[static_cast<std::size_t>(b)] * (q[static_cast<std::size_t>(b)] - v), 1e-15);
  }
  (void)d;
}

TEST(GraWolf, PgNeverSwitchesRate) {
  GraWolf pg(hand_config(), false, 2, 1, 4, 7);
  pg.start(kB);
  pg.end(1.0, 1.0);
  pg.start(kB);
  pg.end(1.0, 1.0);
  EXPECT_FALSE(pg.last_was_winning());
  EXPECT_EQ(pg.kind_name(), "pg");
}

TEST(GraWolf, TraceDecaysByLambdaGammaTau) {
  GraWolf g(hand_config(), true, 2, 1, 4, 3);
  const int a = g.start(kA);
  const int b = g.step(0.0, 1.0, kB);
  EXPECT_DOUBLE_EQ(g.trace(kA[a]), 1.0);
  g.step(0.0, 2.0, kA);  // tau = 2: decay 0.5 * 0.8^2 = 0.32
  EXPECT_DOUBLE_EQ(g.trace(kA[a]), 0.32);
  EXPECT_DOUBLE_EQ(g.trace(kB[b]), 1.0);
  g.end(0.0, 1.0);
  EXPECT_EQ(g.trace(kA[a]), 0.0);
}

// trace_tau = previous: the traces laid down before a transition decay by the
// duration of the transition that separates them from the new state
TEST(GraWolf, TraceDecayByThePreviousTransitionsTau) {
  LearnerConfig cfg = hand_config();
  cfg.trace_tau = TraceTau::kPrevious;
  GraWolf g(cfg, true, 2, 1, 4, 3);
  const int a = g.start(kA);
  const int b = g.step(0.0, 1.0, kB);
  g.step(0.0, 2.0, kA);  // the previous transition lasted 1: decay 0.5 * 0.8 = 0.4
  EXPECT_DOUBLE_EQ(g.trace(kA[a]), 0.4);  // (the current rule: 0.5 * 0.8^2 = 0.32, TraceDecaysByLambdaGammaTau)
  EXPECT_DOUBLE_EQ(g.trace(kB[b]), 1.0);
  g.step(0.0, 0.5, kB);  // ... and this one by the 2 before it: 0.5 * 0.8^2 = 0.32 (the current rule: 0.5 * 0.8^0.5)
  EXPECT_DOUBLE_EQ(g.trace(kB[b]), 0.32);
  g.end(0.0, 1.0);
  EXPECT_EQ(g.active_traces(), 0u);
}

// actor_gamma_t = false: the actor's step is delta, not delta gamma^t (eq. 4)
TEST(GraWolf, ActorWithoutTheGammaToTheTFactor) {
  for (bool factor : {true, false}) {
    LearnerConfig cfg = hand_config();
    cfg.actor_gamma_t = factor;
    GraWolf g(cfg, false, 2, 1, 4, 5);  // pg: delta_w at every step
    g.set_w(kB[0], 1.0);                // Q(B) = (1, 0), V = 0.5 under the uniform policy
    g.start(kA);
    g.step(0.0, 1.0, kB);
    g.step(0.0, 1.0, kB);  // t = 1 at this step's state B
    const double before = g.theta(kB[0]);
    std::array<double, 2> pi, q;
    g.policy(kB, pi);
    g.q_values(kB, q);
    const double v = pi[0] * q[0] + pi[1] * q[1];
    g.step(0.0, 1.0, kA);  // learns at B with t = 2
    EXPECT_NEAR(g.theta(kB[0]) - before, 0.2 * (factor ? 0.8 * 0.8 : 1.0) * pi[0] * (q[0] - v), 1e-15) << factor;
  }
}

// evaluation.policy: a frozen GraWoLF samples its Gibbs policy or takes its
// most probable action; learning, it always samples
TEST(GraWolf, FrozenActsBySamplingOrGreedily) {
  GraWolf g(hand_config(), true, 2, 1, 4, 9);
  g.set_theta(kA[0], 0.5);  // pi(A) = (0.62, 0.38)
  std::array<double, 2> p;
  g.set_evaluation(EvalPolicy::kGreedy);
  g.policy(kA, p);
  EXPECT_LT(p[0], 1.0);  // not frozen: greedy does not apply
  g.set_frozen(true);
  g.policy(kA, p);
  EXPECT_EQ(p[0], 1.0);
  EXPECT_EQ(p[1], 0.0);
  for (int i = 0; i < 200; ++i) EXPECT_EQ(g.start(kA), 0);
  g.policy(kB, p);  // a tie: uniform over the tied actions
  EXPECT_EQ(p[0], 0.5);
  int ones = 0;
  for (int i = 0; i < 400; ++i) ones += g.start(kB);
  EXPECT_GT(ones, 150);
  EXPECT_LT(ones, 250);
  g.set_evaluation(EvalPolicy::kSample);
  int zeros = 0;
  for (int i = 0; i < 2000; ++i) zeros += g.start(kA) == 0;
  EXPECT_NEAR(zeros / 2000.0, 1.0 / (1.0 + std::exp(-0.5)), 0.035);
}

// WoLF's verdict is counted at every learning step (the "winning fraction")
TEST(GraWolf, CountsTheStepsItJudgedWinning) {
  GraWolf g(hand_config(), true, 2, 1, 4, 7);
  for (int trial = 0; trial < 30; ++trial) {
    g.start(kB);
    g.end(1.0, 1.0);
  }
  EXPECT_EQ(g.judged_steps(), 30);
  EXPECT_GT(g.winning_steps(), 0);
  EXPECT_LT(g.winning_steps(), 30);  // the first step is never winning (pi == pi_bar)
}

// the implemented actor step is delta gamma^t sum_a pi(a) Q(a) grad log pi(a);
// grad log pi checked against finite differences of the policy itself
TEST(GraWolf, ActorStepIsTheFiniteDifferencePolicyGradient) {
  LearnerConfig cfg = hand_config();
  cfg.alpha = 0.0;  // keep w still so Q is known
  const int k = 3, n = 2;
  const std::uint32_t params = 5;
  // overlapping features: index 2 is shared by actions 0 and 1
  const std::array<std::uint32_t, 6> phi = {0, 2, 2, 3, 4, 1};
  GraWolf g(cfg, true, k, n, params, 11);
  const std::array<double, 5> theta = {0.3, -0.7, 0.2, 1.1, -0.4};
  const std::array<double, 5> w = {0.5, -1.0, 0.25, 2.0, -0.5};
  for (std::uint32_t i = 0; i < params; ++i) {
    g.set_theta(i, theta[i]);
    g.set_w(i, w[i]);
  }
  std::array<double, 3> pi, q;
  g.policy(phi, pi);
  g.q_values(phi, q);
  // finite differences of log pi(a) in each theta_i
  std::array<double, 5> expected{};
  const double eps = 1e-6;
  for (std::uint32_t i = 0; i < params; ++i) {
    std::array<double, 3> up, down;
    g.set_theta(i, theta[i] + eps);
    g.policy(phi, up);
    g.set_theta(i, theta[i] - eps);
    g.policy(phi, down);
    g.set_theta(i, theta[i]);
    for (int a = 0; a < k; ++a) {
      const double dlog = (std::log(up[static_cast<std::size_t>(a)]) - std::log(down[static_cast<std::size_t>(a)])) / (2 * eps);
      expected[i] += pi[static_cast<std::size_t>(a)] * q[static_cast<std::size_t>(a)] * dlog;
    }
  }
  g.start(phi);
  g.end(0.0, 1.0);
  const double delta = g.last_was_winning() ? cfg.delta_win : cfg.delta_lose;
  for (std::uint32_t i = 0; i < params; ++i)
    EXPECT_NEAR(g.theta(i) - theta[i], delta * expected[i], 1e-8) << "theta " << i;
}

// theta_bar kept lazily equals the eager average over every entry, every step
TEST(GraWolf, LazyAverageMatchesEagerAverage) {
  LearnerConfig cfg = hand_config();
  cfg.beta = 0.5;  // fast enough to fold the scale back several times
  const std::uint32_t params = 6;
  GraWolf g(cfg, true, 2, 1, params, 5);
  std::array<double, 6> bar{};
  Rng rng(9);
  for (int i = 0; i < 2000; ++i) {
    const std::array<std::uint32_t, 2> phi = {rng.below(3), 3 + rng.below(3)};
    g.start(phi);
    g.end(rng.uniform(-1.0, 1.0), 1.0);
    for (std::uint32_t j = 0; j < params; ++j) bar[j] = (1 - cfg.beta) * bar[j] + cfg.beta * g.theta(j);
  }
  for (std::uint32_t j = 0; j < params; ++j)
    EXPECT_NEAR(g.theta_bar(j), bar[j], 1e-12 * (1 + std::abs(bar[j]))) << j;
}

TEST(GraWolf, CostDoesNotGrowWithTheTable) {
  // a step touches only the active traces: their number is bounded by the
  // episode, not by the table
  GraWolf g(hand_config(), true, 7, 16, 1u << 20, 1);
  std::vector<std::uint32_t> phi(7 * 16);
  Rng rng(2);
  g.start(phi);
  for (int s = 0; s < 200; ++s) {
    for (auto& i : phi) i = rng.below(1u << 20);
    g.step(0.0, 1.0, phi);
  }
  // lambda gamma = 0.4: traces older than ~23 steps are dropped
  EXPECT_LE(g.active_traces(), 16u * 24u);
  g.end(0.0, 1.0);
}

TEST(Learner, DivergenceNamesTheParameter) {
  LearnerConfig cfg = hand_config();
  cfg.alpha = 1e10;  // alpha * td overflows
  GraWolf g(cfg, true, 2, 1, 4, 1);
  const int a = g.start(kA);
  try {
    g.end(1e300, 1.0);
    FAIL() << "no error";
  } catch (const Divergence& e) {
    EXPECT_NE(std::string(e.what()).find("w[" + std::to_string(kA[a]) + "] became inf"), std::string::npos)
        << e.what();
  }
}

// the actor's divergence too (its check runs once a step, after the updates)
TEST(Learner, ActorDivergenceNamesTheParameter) {
  LearnerConfig cfg = hand_config();
  cfg.delta_win = cfg.delta_lose = 1e308;  // the actor's step overflows once Q(s, .) differ
  GraWolf g(cfg, true, 2, 1, 4, 1);
  try {
    g.start(kA);
    for (int i = 0; i < 20; ++i) g.step(i % 2 == 0 ? 100.0 : -100.0, 1.0, i % 2 == 0 ? kB : kA);
    FAIL() << "no error";
  } catch (const Divergence& e) {
    const std::string m = e.what();
    EXPECT_TRUE(m.find("theta[") != std::string::npos || m.find("theta_bar[") != std::string::npos) << m;
    EXPECT_NE(m.find("became"), std::string::npos) << m;
  }
}

TEST(LearningAgent, DivergenceNamesAgentTrialAndParameter) {
  LearnConfig lc;
  auto agent = make_agent("grawolf", Role::kDefender, lc, 7, 1);
  auto& la = dynamic_cast<LearningAgent&>(*agent);
  Observation obs;
  obs.features = {1000, 500, 0.1, 0, 0, 0, 0};
  obs.elapsed = 1.0;
  la.start(obs);
  try {
    la.end(std::numeric_limits<double>::quiet_NaN(), obs);
    FAIL() << "no error";
  } catch (const Divergence& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("agent grawolf (defender), trial 0"), std::string::npos) << m;
    EXPECT_NE(m.find("td_error"), std::string::npos) << m;
  }
}

TEST(Sarsa, HandComputedUpdateAndPolicies) {
  LearnerConfig cfg = hand_config();
  cfg.exploration = Exploration::kEpsilonGreedy;
  cfg.epsilon = 0.2;
  Sarsa s(cfg, 2, 1, 4, 3);
  const int a = s.start(kA);
  s.end(1.0, 1.0);
  EXPECT_DOUBLE_EQ(s.w(kA[a]), 0.5);  // alpha * (1 - 0)
  std::array<double, 2> p;
  s.policy(kA, p);
  EXPECT_DOUBLE_EQ(p[static_cast<std::size_t>(a)], 0.9);  // 1 - eps + eps / K
  EXPECT_DOUBLE_EQ(p[static_cast<std::size_t>(1 - a)], 0.1);
  s.set_frozen(true);
  s.policy(kA, p);
  EXPECT_DOUBLE_EQ(p[static_cast<std::size_t>(a)], 0.9);  // frozen, sampling: the behaviour policy
  s.set_evaluation(EvalPolicy::kGreedy);
  s.policy(kA, p);
  EXPECT_EQ(p[static_cast<std::size_t>(a)], 1.0);  // frozen, greedy
  const double w_before = s.w(kA[a]);
  s.start(kA);
  s.end(-5.0, 1.0);
  EXPECT_EQ(s.w(kA[a]), w_before);  // frozen: no learning
  EXPECT_EQ(s.updates(), 1);

  cfg.exploration = Exploration::kSoftmax;
  cfg.temperature = 0.5;
  Sarsa soft(cfg, 2, 1, 4, 3);
  soft.set_w(0, 1.0);
  soft.policy(kA, p);
  EXPECT_NEAR(p[0], 1.0 / (1.0 + std::exp(-2.0)), 1e-15);
}

}  // namespace
}  // namespace keepout

namespace keepout {
namespace {

// the learners' e^x (softmax's) against std::exp: within 2 ulp over the range
// softmax uses, and the cut-off below -708 (a value, not a subnormal or 0)
TEST(Softmax, ExpWithinTwoUlpOfStdExp) {
  Rng rng(4);
  double worst = 0.0;
  for (int i = 0; i < 200000; ++i) {
    const double x = i < 1000 ? -i * 1e-3 : i < 2000 ? -(i - 1000) * 0.7081 : rng.uniform(-40.0, 0.0);
    const double ref = std::exp(x), got = exp_nonpositive(x);
    const double ulp = std::nextafter(ref, INFINITY) - ref;
    worst = std::max(worst, std::abs(got - ref) / ulp);
    ASSERT_LE(std::abs(got - ref), 2 * ulp) << "x = " << x;
  }
  EXPECT_LE(worst, 2.0);
  EXPECT_EQ(exp_nonpositive(0.0), 1.0);
  EXPECT_GT(exp_nonpositive(-1000.0), 0.0);
  EXPECT_LT(exp_nonpositive(-1000.0), 4e-308);
  EXPECT_GT(exp_nonpositive(-std::numeric_limits<double>::infinity()), 0.0);
}

TEST(Softmax, MatchesTheDefinitionForOddAndEvenSizes) {
  Rng rng(8);
  for (std::size_t n : {1u, 2u, 3u, 7u, 8u}) {
    std::vector<double> l(n), p(n);
    for (int rep = 0; rep < 100; ++rep) {
      for (double& v : l) v = rng.uniform(-30.0, 30.0);
      softmax(l, p);
      const double m = *std::max_element(l.begin(), l.end());
      double z = 0.0;
      for (double v : l) z += std::exp(v - m);
      double total = 0.0;
      for (std::size_t i = 0; i < n; ++i) {
        EXPECT_NEAR(p[i], std::exp(l[i] - m) / z, 1e-15) << n;
        total += p[i];
      }
      EXPECT_NEAR(total, 1.0, 1e-15);
    }
  }
}

}  // namespace
}  // namespace keepout

namespace keepout {
namespace {

TEST(Softmax, PairIsTwoSoftmaxes) {
  Rng rng(12);
  for (std::size_t k : {1u, 2u, 3u, 7u}) {
    std::vector<double> both(2 * k), a(k), b(k);
    for (int rep = 0; rep < 100; ++rep) {
      for (double& v : both) v = rng.uniform(-30.0, 30.0);
      softmax(std::span<const double>(both.data(), k), a);
      softmax(std::span<const double>(both.data() + k, k), b);
      softmax_pair(both);
      for (std::size_t i = 0; i < k; ++i) {
        EXPECT_NEAR(both[i], a[i], 1e-15) << k;
        EXPECT_NEAR(both[k + i], b[i], 1e-15) << k;
      }
    }
  }
}

}  // namespace
}  // namespace keepout

namespace keepout {
namespace {

// the critic's scaled traces (episode 0) against e <- d e + phi, w <- w + alpha
// td e done trace by trace: random states, durations (tau = 30 gives a decay
// below the rebase floor on its own), episodes of random length
TEST(Learner, ScaledTracesMatchTheEagerUpdate) {
  LearnerConfig cfg = hand_config();
  cfg.alpha = 0.1;
  const int k = 3, n = 4;
  const std::uint32_t params = 64;
  Sarsa learner(cfg, k, n, params, 17);
  std::vector<double> w(params, 0.0), e(params, 0.0);
  Rng rng(23);
  auto random_phi = [&] {
    std::vector<std::uint32_t> phi(k * n);
    for (auto& i : phi) i = rng.below(params);
    return phi;
  };
  auto q = [&](const std::vector<std::uint32_t>& phi, int a) {
    double s = 0.0;
    for (int j = 0; j < n; ++j) s += w[phi[static_cast<std::size_t>(a * n + j)]];
    return s;
  };
  const double taus[] = {1.0, 1.0, 1.0, 2.0, 0.5, 30.0};
  double worst = 0.0;
  for (int episode = 0; episode < 300; ++episode) {
    auto s = random_phi();
    int a = learner.start(s);
    const int length = static_cast<int>(rng.below(40));
    for (int t = 0; t <= length; ++t) {
      const bool last = t == length;
      const double r = rng.uniform(-1.0, 1.0), tau = taus[rng.below(6)];
      const double alpha = cfg.alpha;  // alpha_decay_steps = inf, alpha_per_feature = false
      const double decay = cfg.lambda * std::pow(cfg.gamma, tau);
      std::vector<std::uint32_t> next;
      int b = -1;
      if (last) {
        learner.end(r, tau);
      } else {
        next = random_phi();
        b = learner.step(r, tau, next);
      }
      const double td = r + (last ? 0.0 : std::pow(cfg.gamma, tau) * q(next, b)) - q(s, a);
      for (double& v : e) v *= decay;
      for (int j = 0; j < n; ++j) e[s[static_cast<std::size_t>(a * n + j)]] += 1.0;
      for (std::uint32_t i = 0; i < params; ++i) w[i] += alpha * td * e[i];
      for (std::uint32_t i = 0; i < params; ++i) {
        worst = std::max(worst, std::abs(learner.w(i) - w[i]));
        ASSERT_NEAR(learner.w(i), w[i], 1e-9) << "episode " << episode << " step " << t << " entry " << i;
        // (a trace below the floor, 1e-9, is dropped here but not in the reference)
        if (!last) {
          ASSERT_NEAR(learner.trace(i), e[i], 1e-12 * e[i] + 1e-9) << i;
        }
      }
      if (last) std::fill(e.begin(), e.end(), 0.0);
      s = next;
      a = b;
    }
    ASSERT_EQ(learner.active_traces(), 0u);
  }
  EXPECT_LT(worst, 1e-9);
}

}  // namespace
}  // namespace keepout
