#include <gtest/gtest.h>

#include "keepout/experiment.h"

namespace keepout {
namespace {

TEST(Wilson, KnownValues) {
  // 5 of 10: 0.2366 .. 0.7634; 0 of 10: 0 .. 0.2775; 10 of 10: 0.7225 .. 1
  const Interval half = wilson(5, 10);
  EXPECT_NEAR(half.lo, 0.23659, 1e-5);
  EXPECT_NEAR(half.hi, 0.76341, 1e-5);
  const Interval none = wilson(0, 10);
  EXPECT_DOUBLE_EQ(none.lo, 0.0);
  EXPECT_NEAR(none.hi, 0.27753, 1e-5);
  const Interval all = wilson(10, 10);
  EXPECT_NEAR(all.lo, 0.72247, 1e-5);
  EXPECT_DOUBLE_EQ(all.hi, 1.0);
  const Interval big = wilson(420, 1000);
  EXPECT_NEAR(big.lo, 0.38982, 1e-4);
  EXPECT_NEAR(big.hi, 0.45079, 1e-4);
  const Interval empty = wilson(0, 0);
  EXPECT_EQ(empty.lo, 0.0);
  EXPECT_EQ(empty.hi, 1.0);
}

TEST(Wilson, NoneAndAllGiveExactBounds) {
  // the bounds at 0 and n are exactly 0 and 1 (rounding gave 2e-19, printed as such)
  for (std::int64_t n = 1; n <= 5000; ++n) {
    ASSERT_EQ(wilson(0, n).lo, 0.0) << n;
    ASSERT_EQ(wilson(n, n).hi, 1.0) << n;
    ASSERT_GT(wilson(0, n).hi, 0.0) << n;
    ASSERT_LT(wilson(n, n).lo, 1.0) << n;
  }
}

TEST(Newcombe, DifferenceIntervalOfHisPaper) {
  // Newcombe (1998), Statistics in Medicine 17:873, table II, method 10:
  // 56/70 - 48/80 = 0.1750, 95% interval 0.0524 .. 0.3339 (the Wald
  // interval would be 0.0575 .. 0.3425)
  const Interval d = difference_interval(56, 70, 48, 80);
  EXPECT_NEAR(d.lo, 0.0524, 1e-4);
  EXPECT_NEAR(d.hi, 0.3339, 1e-4);
  // the interval of b - a is that of a - b mirrored
  const Interval m = difference_interval(48, 80, 56, 70);
  EXPECT_NEAR(m.lo, -d.hi, 1e-12);
  EXPECT_NEAR(m.hi, -d.lo, 1e-12);
  // equal proportions: an interval about 0 that narrows with the counts
  const Interval small = difference_interval(50, 100, 500, 1000), large = difference_interval(500, 1000, 5000, 10000);
  EXPECT_LT(small.lo, 0.0);
  EXPECT_GT(small.hi, 0.0);
  EXPECT_LT(large.hi - large.lo, small.hi - small.lo);
  EXPECT_EQ(difference_interval(1, 0, 1, 1).lo, -1.0);
}

// the paired gap of two worlds on the same starts (keepout transfer)
TEST(PairedOutcomes, CountsAgreementAndThePairedGapWithItsInterval) {
  PairedOutcomes p;
  for (int i = 0; i < 120; ++i) p.add(true, true);
  for (int i = 0; i < 62; ++i) p.add(false, false);
  for (int i = 0; i < 8; ++i) p.add(true, false);
  for (int i = 0; i < 10; ++i) p.add(false, true);
  EXPECT_EQ(p.n, 200);
  EXPECT_EQ(p.agree, 182);
  EXPECT_EQ(p.a_only, 8);
  EXPECT_EQ(p.b_only, 10);
  EXPECT_DOUBLE_EQ(p.gap(), -0.01);
  // by hand: 1.96 sqrt((18/200 - 0.01^2) / 200) = 0.041555
  const Interval ci = p.gap_interval();
  EXPECT_NEAR(ci.lo, -0.051555, 1e-5);
  EXPECT_NEAR(ci.hi, 0.031555, 1e-5);
  const PairedOutcomes none;
  EXPECT_EQ(none.gap(), 0.0);
  EXPECT_EQ(none.gap_interval().lo, 0.0);
}

TEST(WinTable, CountsOutcomes) {
  WinTable t;
  TrialResult r;
  r.outcome = Outcome::kAttackerWins;
  r.duration_s = 1.0;
  t.add(r);
  r.outcome = Outcome::kImpeded;
  r.duration_s = 2.0;
  t.add(r);
  r.outcome = Outcome::kTimeout;
  r.duration_s = 10.0;
  t.add(r);
  t.add(r);
  EXPECT_EQ(t.trials, 4);
  EXPECT_EQ(t.attacker_wins, 1);
  EXPECT_EQ(t.defender_wins(), 3);
  EXPECT_EQ(t.timeouts, 2);
  EXPECT_DOUBLE_EQ(t.fraction(t.attacker_wins), 0.25);
  EXPECT_DOUBLE_EQ(t.mean_trial_seconds(), 23.0 / 4.0);
}

}  // namespace
}  // namespace keepout

namespace keepout {
namespace {

// a t interval of win fractions is cut to [0, 1]: seeds that all lose, bar one
TEST(MeanInterval, BoundsOfAFractionStayInZeroToOne) {
  const std::vector<double> fractions = {0.0, 0.0, 0.0, 0.3};
  const MeanInterval m = mean_interval(fractions);
  ASSERT_LT(m.mean - m.half_width, 0.0);  // the raw interval leaves [0, 1]
  const Interval b = bounds(m);
  EXPECT_EQ(b.lo, 0.0);
  EXPECT_DOUBLE_EQ(b.hi, m.mean + m.half_width);
  const std::vector<double> high = {1.0, 1.0, 0.7};
  EXPECT_EQ(bounds(mean_interval(high)).hi, 1.0);
}

}  // namespace
}  // namespace keepout
