#include "keepout/geom.h"

#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <set>

#include <gtest/gtest.h>

namespace keepout {
namespace {

TEST(WrapAngle, MapsIntoHalfOpenInterval) {
  EXPECT_DOUBLE_EQ(wrap_angle(0.5), 0.5);
  EXPECT_DOUBLE_EQ(wrap_angle(kPi), kPi);
  EXPECT_DOUBLE_EQ(wrap_angle(-kPi), kPi);  // -180 belongs to +180
  EXPECT_NEAR(wrap_angle(3.0 * kPi), kPi, 1e-12);
  EXPECT_NEAR(wrap_angle(2.0 * kPi + 0.1), 0.1, 1e-12);
  EXPECT_NEAR(wrap_angle(-2.0 * kPi - 0.1), -0.1, 1e-12);
  for (double a = -20.0; a < 20.0; a += 0.01) {
    const double w = wrap_angle(a);
    EXPECT_GT(w, -kPi);
    EXPECT_LE(w, kPi);
    EXPECT_NEAR(std::remainder(w - a, 2.0 * kPi), 0.0, 1e-9);
  }
}

TEST(SignedAngle, CounterClockwiseIsPositive) {
  EXPECT_NEAR(signed_angle({1, 0}, {0, 1}), kPi / 2, 1e-15);
  EXPECT_NEAR(signed_angle({1, 0}, {0, -1}), -kPi / 2, 1e-15);
  EXPECT_DOUBLE_EQ(signed_angle({1, 0}, {-1, 0}), kPi);
  EXPECT_NEAR(signed_angle({0, 2}, {-3, 3}), kPi / 4, 1e-15);
  // across the +-180 line the angle stays small
  EXPECT_NEAR(signed_angle({-1000, 1}, {-1000, -1}), 0.002, 1e-8);
}

TEST(SignedAngle, ZeroVectorGivesZero) {
  EXPECT_EQ(signed_angle({0, 0}, {1, 0}), 0.0);
  EXPECT_EQ(signed_angle({1, 0}, {0, 0}), 0.0);
}

TEST(Vec2, PerpAndRotate) {
  EXPECT_EQ(perp_ccw({2, 1}), (Vec2{-1, 2}));
  const Vec2 r = rotate({1, 0}, kPi / 2);
  EXPECT_NEAR(r.x, 0.0, 1e-15);
  EXPECT_NEAR(r.y, 1.0, 1e-15);
  EXPECT_DOUBLE_EQ(norm({3, 4}), 5.0);
  EXPECT_EQ(unit_or({0, 0}, {0, 1}), (Vec2{0, 1}));
}

TEST(Rng, SameSeedSameStream) {
  Rng a(42), b(42), c(43);
  bool differs = false;
  for (int i = 0; i < 1000; ++i) {
    const auto x = a.next_u64();
    EXPECT_EQ(x, b.next_u64());
    differs |= x != c.next_u64();
  }
  EXPECT_TRUE(differs);
}

TEST(Rng, UniformAndBelowStayInRangeAndCoverIt) {
  Rng rng(7);
  std::array<int, 7> counts{};
  for (int i = 0; i < 70000; ++i) {
    const double u = rng.uniform();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    const auto k = rng.below(7);
    ASSERT_LT(k, 7u);
    ++counts[k];
  }
  // each bin expects 10000; 5 sigma is about 460
  for (int c : counts) EXPECT_NEAR(c, 10000, 500);
}

TEST(Rng, DerivedSeedsAreDistinct) {
  std::set<std::uint64_t> seen;
  for (std::uint64_t seed = 0; seed < 10; ++seed)
    for (std::uint64_t stream = 0; stream < 10; ++stream) seen.insert(derive_seed(seed, stream));
  EXPECT_EQ(seen.size(), 100u);
}

}  // namespace
}  // namespace keepout

namespace keepout {
namespace {

// signed_angle skips wrap_angle's remainder where atan2 is already in range:
// the same bits as wrap_angle(atan2(cross, dot)) everywhere, -pi made pi
TEST(SignedAngle, IsTheWrappedAtan2BitForBit) {
  Rng rng(31);
  for (int i = 0; i < 100000; ++i) {
    const Vec2 a{rng.uniform(-1e3, 1e3), rng.uniform(-1e3, 1e3)};
    Vec2 b{rng.uniform(-1e3, 1e3), rng.uniform(-1e3, 1e3)};
    if (i % 100 == 0) b = a * -2.0;  // opposite: +-pi
    const double want = wrap_angle(std::atan2(cross(a, b), dot(a, b)));
    ASSERT_EQ(std::bit_cast<std::uint64_t>(signed_angle(a, b)), std::bit_cast<std::uint64_t>(want)) << i;
  }
  EXPECT_EQ(std::atan2(-0.0, -1.0), -kPi);
  EXPECT_EQ(signed_angle({1.0, -0.0}, {-1.0, -0.0}), kPi);  // cross -0, dot -1: atan2 gives -pi
}

}  // namespace
}  // namespace keepout
