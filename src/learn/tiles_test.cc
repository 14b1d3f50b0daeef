#include "keepout/tiles.h"

#include <cmath>
#include <fstream>
#include <random>
#include <set>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "keepout/learn.h"
#include "tiles_reference.h"

namespace keepout {
namespace {

using nlohmann::json;

json vectors() {
  std::ifstream in(std::string(KEEPOUT_SOURCE_DIR) + "/tests/data/tiles3_vectors.json");
  if (!in) return json();
  return json::parse(in);
}

// every set of tests/data/tiles3_vectors.json: the same indices and, for
// each index, the same coordinate tuple, in insertion order
TEST(Tiles3, ReproducesEveryTestVector) {
  const json v = vectors();
  ASSERT_TRUE(v.contains("sets")) << "tests/data/tiles3_vectors.json not found in the checkout";
  int checked = 0;
  for (const auto& [name, set] : v["sets"].items()) {
    IndexHashTable iht(set["iht_size"].get<std::uint32_t>());
    const int n = set["numtilings"].get<int>();
    const bool wrap = set.contains("wrapwidths");
    const std::vector<int> widths = wrap ? set["wrapwidths"].get<std::vector<int>>() : std::vector<int>{};
    std::vector<std::uint32_t> out(static_cast<std::size_t>(n));
    for (const auto& vec : set["vectors"]) {
      const auto floats = vec["floats"].get<std::vector<double>>();
      const auto ints = vec["ints"].get<std::vector<std::int64_t>>();
      if (wrap)
        tiles_wrap(iht, n, floats, widths, ints, out);
      else
        tiles(iht, n, floats, ints, out);
      ASSERT_EQ(out, vec["tiles"].get<std::vector<std::uint32_t>>()) << name << " vector " << checked;
      const auto coords = vec["coords"].get<std::vector<std::vector<std::int64_t>>>();
      for (int t = 0; t < n; ++t) {
        const auto key = iht.key(out[static_cast<std::size_t>(t)]);
        ASSERT_EQ(std::vector<std::int64_t>(key.begin(), key.end()), coords[static_cast<std::size_t>(t)])
            << name << " vector " << checked << " tiling " << t;
      }
      ++checked;
    }
  }
  EXPECT_EQ(checked, 50 + 30 + 100 + 100);
}

TEST(IndexHashTable, FullTableFallsBackToHashing) {
  IndexHashTable iht(8);
  std::vector<std::uint32_t> out(4);
  const std::vector<std::int64_t> none;
  tiles(iht, 4, std::vector<double>{0.1}, none, out);
  tiles(iht, 4, std::vector<double>{5.1}, none, out);
  EXPECT_TRUE(iht.full());
  EXPECT_EQ(iht.count(), 8u);
  EXPECT_EQ(iht.overfull_count(), 0u);
  tiles(iht, 4, std::vector<double>{9.7}, none, out);  // new tuples: collisions allowed
  EXPECT_EQ(iht.count(), 8u);
  EXPECT_EQ(iht.overfull_count(), 4u);
  for (auto i : out) EXPECT_LT(i, 8u);
  // the same tuple hashes to the same index every time
  std::vector<std::uint32_t> again(4);
  tiles(iht, 4, std::vector<double>{9.7}, none, again);
  EXPECT_EQ(out, again);
  // readonly look-ups do not insert
  IndexHashTable fresh(8);
  const std::vector<std::int64_t> key = {0, 1, 2};
  EXPECT_FALSE(fresh.find(key).has_value());
  EXPECT_EQ(fresh.count(), 0u);
  EXPECT_EQ(fresh.index(key), 0u);
  EXPECT_EQ(fresh.find(key), 0u);
}

TEST(TilesHashed, InRangeDeterministicAndSpread) {
  std::vector<std::uint32_t> a(16), b(16);
  const std::vector<double> f = {1.5, -2.25, 3.0};
  const std::vector<int> wrap = {0, 18, 0};
  const std::vector<std::int64_t> ints = {4};
  tiles_hashed(1000, 16, f, wrap, ints, a);
  tiles_hashed(1000, 16, f, wrap, ints, b);
  EXPECT_EQ(a, b);
  for (auto i : a) EXPECT_LT(i, 1000u);
  EXPECT_GT(std::set<std::uint32_t>(a.begin(), a.end()).size(), 12u);
}

// fast mode: tiling t's tiles3 coordinate tuple of the state, hashed, picks a
// block of K neighbouring indices; action a takes the a-th
TEST(KeepoutTiles, HashModeIsABlockPerTilingOfTheScaledFeatures) {
  TileConfig cfg;
  KeepoutTiles kt(cfg, 7);
  const Features f = {1234.5, 800.0, -2.5, 640.0, 3.0, 0.0, -0.1};
  std::vector<std::uint32_t> all(7 * 16);
  kt.encode(f, all);
  const double deg = deg_to_rad(20.0);
  const std::vector<double> scaled = {f[0] / 800.0, f[1] / 800.0, f[2] / deg, f[3] / 1600.0,
                                      f[4] / deg,   f[5] / 1600.0, f[6] / deg};
  const std::vector<int> wrap = {0, 0, 18, 0, 18, 0, 18};
  IndexHashTable iht(64);  // only to read back the coordinate tuples
  std::vector<std::uint32_t> t16(16);
  tiles_wrap(iht, 16, scaled, wrap, {}, t16);
  for (int t = 0; t < 16; ++t) {
    const std::uint32_t base = reduce(hash_coords(iht.key(t16[static_cast<std::size_t>(t)])), cfg.memory_size / 7) * 7;
    for (int a = 0; a < 7; ++a) EXPECT_EQ(all[static_cast<std::size_t>(a * 16 + t)], base + static_cast<std::uint32_t>(a)) << t << " " << a;
  }
}

TEST(KeepoutTiles, IhtModeIsTiles3TileswrapPerAction) {
  TileConfig cfg;
  cfg.mode = TileMode::kIht;
  cfg.memory_size = 4096;
  KeepoutTiles kt(cfg, 7);
  IndexHashTable ref(4096);
  const double deg = deg_to_rad(20.0);
  const std::vector<int> wrap = {0, 0, 18, 0, 18, 0, 18};
  std::vector<std::uint32_t> all(7 * 16), one(16);
  for (int s = 0; s < 20; ++s) {
    const Features f = {400.0 + 50 * s, 900.0 - 20 * s, -3.1 + 0.3 * s, 10.0 * s, 0.2 * s, 30.0, -0.4 * s};
    kt.encode(f, all);
    const std::vector<double> scaled = {f[0] / 800.0, f[1] / 800.0, f[2] / deg, f[3] / 1600.0,
                                        f[4] / deg,   f[5] / 1600.0, f[6] / deg};
    for (std::int64_t a = 0; a < 7; ++a) {
      tiles_wrap(ref, 16, scaled, wrap, std::vector<std::int64_t>{a}, one);
      ASSERT_TRUE(std::equal(one.begin(), one.end(), all.begin() + a * 16)) << s << " " << a;
    }
  }
  EXPECT_EQ(kt.iht()->count(), ref.count());
}

TEST(KeepoutTiles, AnglesWrapAcrossPlusMinus180) {
  KeepoutTiles kt(TileConfig{}, 7);
  std::vector<std::uint32_t> a(7 * 16), b(7 * 16);
  Features f = {1000.0, 600.0, kPi - 0.001, 500.0, 0.5, 300.0, -0.5};
  kt.encode(f, a);
  f[kSeparation] = -kPi + 0.001;  // 0.11 degrees away, across the wrap
  kt.encode(f, b);
  int same = 0;
  for (int t = 0; t < 16; ++t) same += a[static_cast<std::size_t>(t)] == b[static_cast<std::size_t>(t)];
  EXPECT_GE(same, 14);
  f[kSeparation] = 0.0;  // the far side of the circle shares nothing
  kt.encode(f, b);
  same = 0;
  for (int t = 0; t < 16; ++t) same += a[static_cast<std::size_t>(t)] == b[static_cast<std::size_t>(t)];
  EXPECT_EQ(same, 0);
}

// tiles3's tuple of tiling t written out as its Python is (the reference the
// all-tilings-at-once fast path must agree with)
std::vector<std::int64_t> reference_tuple(int t, int n, const std::vector<double>& x, const std::vector<int>& wrap,
                                          const std::vector<std::int64_t>& ints, bool tileswrap) {
  auto fdiv = [](std::int64_t a, std::int64_t b) { return static_cast<std::int64_t>(std::floor(static_cast<double>(a) / static_cast<double>(b))); };
  auto fmod = [](std::int64_t a, std::int64_t b) { return ((a % b) + b) % b; };
  std::vector<std::int64_t> c = {t};
  std::int64_t b = t;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const auto q = static_cast<std::int64_t>(std::floor(x[i] * n));
    if (!tileswrap) {
      c.push_back(fdiv(q + b, n));
    } else {
      const std::int64_t v = fdiv(q + fmod(b, n), n);
      const int w = i < wrap.size() ? wrap[i] : 0;
      c.push_back(w != 0 ? fmod(v, w) : v);
    }
    b += 2 * t;
  }
  c.insert(c.end(), ints.begin(), ints.end());
  return c;
}

// one random call: a power-of-two tiling count (1 to 64), floats (negative
// ones too), wrap widths from 1 up (some 0), small ints; tiles() or tileswrap()
struct RandomCall {
  int n;
  std::vector<double> x;
  std::vector<int> wrap;
  std::vector<std::int64_t> ints;
  bool tileswrap;

  RandomCall(std::mt19937_64& gen, int rep, std::size_t floats, std::size_t int_count)
      : n(1 << (rep % 7)), x(floats), wrap(floats), ints(int_count), tileswrap(rep % 2 == 1) {
    std::uniform_real_distribution<double> u(-40.0, 40.0);
    for (double& v : x) v = u(gen);
    for (int& w : wrap) w = static_cast<int>(gen() % 5 == 0 ? 0 : 1 + gen() % 20);
    for (auto& v : ints) v = static_cast<std::int64_t>(gen() % 9) - 4;
  }
  // tiles3's call, into out (n indices)
  void code(IndexHashTable& iht, std::vector<std::uint32_t>& out) const {
    if (tileswrap)
      tiles_wrap(iht, n, x, wrap, ints, out);
    else
      tiles(iht, n, x, ints, out);
  }
  std::vector<std::int64_t> tuple(int t) const { return reference_tuple(t, n, x, wrap, ints, tileswrap); }
};

// random floats (negative ones too), every power-of-two tiling count, 0 to 12
// floats, wrap widths from 1 up: the fast path is tiles3's tuple, hashed
TEST(TilesHashed, EqualsTheHashOfTiles3sTupleForAnyPowerOfTwoTilings) {
  std::mt19937_64 gen(7);
  int checked = 0;
  for (int rep = 0; rep < 400; ++rep) {
    const RandomCall call(gen, rep, static_cast<std::size_t>(rep % 13), 1);
    const int n = call.n;
    std::vector<std::uint32_t> out(static_cast<std::size_t>(n));
    tiles_hashed(1u << 20, n, call.x, call.tileswrap ? call.wrap : std::vector<int>{}, call.ints, out);
    for (int t = 0; t < n; ++t) {
      ASSERT_EQ(out[static_cast<std::size_t>(t)], reduce(hash_coords(call.tuple(t)), 1u << 20))
          << "rep " << rep << " tiling " << t;
      ++checked;
    }
    // and tiles3's own calls store exactly those tuples
    IndexHashTable iht(1u << 12);
    call.code(iht, out);
    for (int t = 0; t < n; ++t) {
      const auto key = iht.key(out[static_cast<std::size_t>(t)]);
      ASSERT_EQ(std::vector<std::int64_t>(key.begin(), key.end()), call.tuple(t)) << rep;
    }
  }
  EXPECT_GT(checked, 5000);
}

// the look-ups that hit: a second call finds every tuple the first inserted,
// and a stored tuple with the same hash but other coordinates is told apart.
// Two tuples with the same hash differ in at least two positions a and b
// (c_a + K_b, c_b - K_a keeps the sum), so every pair of positions is tried:
// the probe's comparison (two positions at a time, the tiling, the last float
// on its own, the ints) must see at least one of them
TEST(Tiles3, FindsWhatItStoredAndTellsApartTuplesOfTheSameHash) {
  std::mt19937_64 gen(11);
  int collisions = 0;
  for (int rep = 0; rep < 84; ++rep) {
    const RandomCall call(gen, rep, static_cast<std::size_t>(rep % 12), static_cast<std::size_t>(rep / 7 % 3));
    const int n = call.n;
    std::vector<std::uint32_t> first(static_cast<std::size_t>(n)), again(first.size());
    IndexHashTable iht(4096);
    call.code(iht, first);
    call.code(iht, again);
    ASSERT_EQ(again, first) << "rep " << rep;
    ASSERT_EQ(iht.count(), static_cast<std::uint32_t>(n)) << "rep " << rep;

    const int t = static_cast<int>(gen() % static_cast<unsigned>(n));
    const auto tuple = call.tuple(t);
    for (std::size_t a = 0; a < tuple.size(); ++a)
      for (std::size_t b = a + 1; b < tuple.size(); ++b) {
        auto other = tuple;
        other[a] = static_cast<std::int64_t>(static_cast<std::uint64_t>(other[a]) + coord_key(b));
        other[b] = static_cast<std::int64_t>(static_cast<std::uint64_t>(other[b]) - coord_key(a));
        ASSERT_EQ(hash_coords(other), hash_coords(tuple));
        IndexHashTable table(4096);
        ASSERT_EQ(table.index(other), 0u);  // stored first, under the hash tiling t's tuple has
        std::vector<std::uint32_t> out(static_cast<std::size_t>(n));
        call.code(table, out);
        const auto key = table.key(out[static_cast<std::size_t>(t)]);
        ASSERT_NE(out[static_cast<std::size_t>(t)], 0u) << "rep " << rep << ": positions " << a << ", " << b;
        ASSERT_EQ(std::vector<std::int64_t>(key.begin(), key.end()), tuple) << "rep " << rep;
        ASSERT_EQ(table.count(), static_cast<std::uint32_t>(n) + 1);
        ++collisions;
      }
  }
  EXPECT_GT(collisions, 2000);
}

// the fast path (every power-of-two tiling count) and the reference path of
// tiles.cc give the same indices on random calls, and insert the same tuples in
// the same order into their tables, a small one that fills (its fall-back
// indices too) and a large one; for any tiling count the reference's tuples are
// tiles3's as its Python writes them
TEST(Tiles, FastPathAgreesWithTheReferenceOnRandomInputs) {
  std::mt19937_64 gen(23);
  for (const std::uint32_t size : {48u, 1u << 14}) {
    IndexHashTable fast(size), ref(size);
    int calls = 0;
    for (int rep = 0; rep < 700; ++rep) {
      const RandomCall call(gen, rep, static_cast<std::size_t>(rep % 13), static_cast<std::size_t>(rep / 13 % 3));
      const auto n = static_cast<std::size_t>(call.n);
      std::vector<std::uint32_t> a(n), b(n);
      const std::vector<int> widths = call.tileswrap ? call.wrap : std::vector<int>{};
      if (call.tileswrap) {
        tiles_wrap(fast, call.n, call.x, call.wrap, call.ints, a);
        tiles_reference::tiles_wrap(ref, call.n, call.x, call.wrap, call.ints, b);
      } else {
        tiles(fast, call.n, call.x, call.ints, a);
        tiles_reference::tiles(ref, call.n, call.x, call.ints, b);
      }
      ASSERT_EQ(a, b) << "size " << size << " rep " << rep << " tilings " << n;
      ASSERT_EQ(fast.count(), ref.count());
      ASSERT_EQ(fast.overfull_count(), ref.overfull_count());
      const auto hashed = static_cast<std::uint32_t>(1 + gen() % (1u << 20));
      tiles_hashed(hashed, call.n, call.x, widths, call.ints, a);
      tiles_reference::tiles_hashed(hashed, call.n, call.x, widths, call.ints, b);
      ASSERT_EQ(a, b) << "hashed, rep " << rep;
      ++calls;
    }
    EXPECT_EQ(calls, 700);
    if (size == 48u) {
      EXPECT_GT(fast.overfull_count(), 1000u);
    }
  }
  // any count: 3, 5, 12 and 48 tilings store tiles3's tuples
  for (const int n : {3, 5, 12, 48}) {
    IndexHashTable iht(1u << 12);
    for (int rep = 0; rep < 40; ++rep) {
      RandomCall call(gen, rep, static_cast<std::size_t>(rep % 9), 1);
      call.n = n;
      std::vector<std::uint32_t> out(static_cast<std::size_t>(n));
      call.code(iht, out);
      for (int t = 0; t < n; ++t) {
        const auto key = iht.key(out[static_cast<std::size_t>(t)]);
        ASSERT_EQ(std::vector<std::int64_t>(key.begin(), key.end()), call.tuple(t)) << n << " tilings, rep " << rep;
      }
    }
  }
}

// KeepoutTiles is tiles3's calls on the scaled features, on both paths: in IHT
// mode K tileswrap calls, in fast mode a block per tiling of the state's tuple
// hashed; every tiling count from 1 to 64 that a config allows, a learner with
// and without a team-mate's features
TEST(KeepoutTiles, EveryTilingCountIsTheReferenceCallsOnTheScaledFeatures) {
  std::mt19937_64 gen(29);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int checked = 0;
  for (const int n : {1, 2, 3, 4, 7, 8, 16, 24, 32, 64}) {
    for (const TileMode mode : {TileMode::kHash, TileMode::kIht}) {
      for (const int mates : {0, kMateFeatures}) {
        TileConfig cfg;
        cfg.tilings = n;
        cfg.mode = mode;
        cfg.memory_size = 1u << 16;
        const int k = 5;
        KeepoutTiles kt(cfg, k, mates);
        IndexHashTable ref(cfg.memory_size);
        const double angle = deg_to_rad(cfg.angle_width_deg);
        std::vector<double> inv(kNumFeatures + static_cast<std::size_t>(mates));
        std::vector<int> wrap(inv.size(), 0);
        for (std::size_t i = 0; i < inv.size(); ++i) {
          const bool is_angle = i < kNumFeatures ? (i == kSeparation || i == kAttackerHeading || i == kDefenderHeading)
                                                 : (i - kNumFeatures == kMateAngle || i - kNumFeatures == kMateHeading);
          const bool is_speed = i < kNumFeatures ? (i == kAttackerSpeed || i == kDefenderSpeed)
                                                 : i - kNumFeatures == kMateSpeed;
          inv[i] = 1.0 / (is_angle ? angle : is_speed ? cfg.speed_width_mm_s : cfg.distance_width_mm);
          wrap[i] = is_angle ? 18 : 0;
        }
        const auto un = static_cast<std::size_t>(n);
        std::vector<std::uint32_t> got(static_cast<std::size_t>(k) * un), want(got.size()), block(un);
        for (int rep = 0; rep < 30; ++rep) {
          Features f;
          std::vector<double> mate(static_cast<std::size_t>(mates));
          std::vector<double> scaled(inv.size());
          for (std::size_t i = 0; i < inv.size(); ++i) {
            const double v = wrap[i] != 0 ? kPi * u(gen) : 4000.0 * u(gen);
            (i < kNumFeatures ? f[i] : mate[i - kNumFeatures]) = v;
            scaled[i] = v * inv[i];
          }
          kt.encode(f, mate, got);
          if (mode == TileMode::kIht) {
            for (std::int64_t a = 0; a < k; ++a)
              tiles_reference::tiles_wrap(ref, n, scaled, wrap, std::vector<std::int64_t>{a},
                                          std::span(want).subspan(static_cast<std::size_t>(a) * un, un));
          } else {
            tiles_reference::tiles_hashed(cfg.memory_size / k, n, scaled, wrap, {}, block);
            for (std::size_t a = 0; a < static_cast<std::size_t>(k); ++a)
              for (std::size_t t = 0; t < un; ++t)
                want[a * un + t] = block[t] * static_cast<std::uint32_t>(k) + static_cast<std::uint32_t>(a);
          }
          ASSERT_EQ(got, want) << n << " tilings, mode " << static_cast<int>(mode) << ", mates " << mates << ", rep " << rep;
          ++checked;
        }
        if (mode == TileMode::kIht) {
          EXPECT_EQ(kt.iht()->count(), ref.count());
        }
      }
    }
  }
  EXPECT_EQ(checked, 10 * 2 * 2 * 30);
}

TEST(Tiles, RefusesNonFiniteFloatsAndNegativeWidthsNamingThem) {
  IndexHashTable iht(64);
  std::vector<std::uint32_t> out(16);
  const std::vector<std::int64_t> none;
  auto message = [&](auto&& f) {
    try {
      f();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message([&] { tiles(iht, 16, std::vector<double>{1.0, std::nan("")}, none, out); }).find("float input 1"),
            std::string::npos);
  EXPECT_NE(message([&] { tiles_hashed(64, 16, std::vector<double>{1e300}, {}, none, out); }).find("float input 0"),
            std::string::npos);
  EXPECT_NE(message([&] { tiles_wrap(iht, 16, std::vector<double>{1.0, 2.0}, std::vector<int>{0, -3}, none, out); })
                .find("wrap width 1 is -3"),
            std::string::npos);
  KeepoutTiles kt(TileConfig{}, 7);
  std::vector<std::uint32_t> phi(7 * 16);
  EXPECT_THROW(kt.encode(Features{1.0, 1.0, 1.0, INFINITY, 1.0, 1.0, 1.0}, phi), std::invalid_argument);
}

TEST(TileConfig, ValidateNamesTheKey) {
  TileConfig c;
  c.angle_width_deg = 25.0;
  try {
    validate(c);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("tiles.angle_width_deg"), std::string::npos);
  }
}

}  // namespace
}  // namespace keepout
