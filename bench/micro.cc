// Google Benchmark micro-benchmarks of keepout's hot paths (docs/PERFORMANCE.md)
#include <benchmark/benchmark.h>

#include <array>
#include <vector>

#include "keepout/env.h"
#include "keepout/learn.h"
#include "keepout/matrix.h"
#include "keepout/tiles.h"

namespace keepout {
namespace {

// inputs that a 4096-entry table holds: the look-ups hit, as in a long run
std::vector<std::array<double, 7>> inputs(int n) {
  Rng rng(1);
  std::vector<std::array<double, 7>> v(static_cast<std::size_t>(n));
  for (auto& x : v)
    for (double& f : x) f = rng.uniform(0.0, 3.0);
  return v;
}

void BM_Tiles3(benchmark::State& st) {
  IndexHashTable iht(1 << 16);
  const auto in = inputs(64);
  const std::array<std::int64_t, 1> ints = {3};
  std::array<std::uint32_t, 16> out;
  for (const auto& x : in) tiles(iht, 16, x, ints, out);
  std::size_t i = 0;
  for (auto _ : st) {
    tiles(iht, 16, in[i++ & 63], ints, out);
    benchmark::DoNotOptimize(out);
  }
}
BENCHMARK(BM_Tiles3);

void BM_TilesHashed(benchmark::State& st) {
  const auto in = inputs(64);
  const std::array<std::int64_t, 1> ints = {3};
  std::array<std::uint32_t, 16> out;
  std::size_t i = 0;
  for (auto _ : st) {
    tiles_hashed(1 << 18, 16, in[i++ & 63], {}, ints, out);
    benchmark::DoNotOptimize(out);
  }
}
BENCHMARK(BM_TilesHashed);

std::vector<Features> states(int n) {
  Rng rng(2);
  std::vector<Features> v(static_cast<std::size_t>(n));
  for (auto& f : v) f = {rng.uniform(400, 1800), rng.uniform(400, 1500), rng.uniform(-3, 3), rng.uniform(0, 1500),
                         rng.uniform(-3, 3), rng.uniform(0, 1000), rng.uniform(-3, 3)};
  return v;
}

void BM_KeepoutFeaturesAllActions(benchmark::State& st) {
  KeepoutTiles kt(TileConfig{}, 7);
  const auto s = states(256);
  std::vector<std::uint32_t> phi(7 * 16);
  std::size_t i = 0;
  for (auto _ : st) {
    kt.encode(s[i++ & 255], phi);
    benchmark::DoNotOptimize(phi.data());
  }
}
BENCHMARK(BM_KeepoutFeaturesAllActions);

// one decision with its learning step, on features of states visited in turn
template <class L>
void learner_step(benchmark::State& st, L& learner) {
  KeepoutTiles kt(TileConfig{}, 7);
  const auto s = states(4096);
  std::vector<std::vector<std::uint32_t>> phis;
  for (const auto& f : s) {
    phis.emplace_back(7 * 16);
    kt.encode(f, phis.back());
  }
  learner.start(phis[0]);
  std::size_t i = 1;
  for (auto _ : st) {
    benchmark::DoNotOptimize(learner.step(0.0, 1.0, phis[i & 4095]));
    if ((++i % 16) == 0) {  // trials of 16 decisions
      learner.end(1.0, 1.0);
      learner.start(phis[i++ & 4095]);
    }
  }
}

void BM_GraWolfDecision(benchmark::State& st) {
  learner_step(st, *make_learner(Learner::Kind::kGraWolf, LearnerConfig{}, 7, 16, 1u << 18, 1));
}
BENCHMARK(BM_GraWolfDecision);

void BM_SarsaDecision(benchmark::State& st) {
  learner_step(st, *make_learner(Learner::Kind::kSarsa, LearnerConfig{}, 7, 16, 1u << 18, 1));
}
BENCHMARK(BM_SarsaDecision);

void BM_WolfPhcUpdateRps(benchmark::State& st) {
  const MatrixGame& g = matrix_game("rps");
  auto l = make_matrix_learner("wolf-phc", g, true, default_matrix_config("wolf-phc"), 1);
  const std::array<double, 3> expected = {0.1, -0.2, 0.1};
  int a = 0;
  for (auto _ : st) {
    l->learn(a, a == 1 ? 1.0 : -1.0, expected);
    a = (a + 1) % 3;
    benchmark::DoNotOptimize(l->policy().data());
  }
}
BENCHMARK(BM_WolfPhcUpdateRps);

void BM_PhysicsTick(benchmark::State& st) {
  const SimConfig cfg;
  const std::array<Role, 2> roles = {Role::kAttacker, Role::kDefender};
  const std::array<Vec2, 2> pos = {Vec2{300, 300}, Vec2{2500, 2000}};
  World w = make_world(roles, pos);
  Rng rng(3);
  std::int64_t n = 0;
  for (auto _ : st) {
    if (w.outcome != Outcome::kRunning || w.tick > 900) w = make_world(roles, pos);
    if ((n++ % 10) == 0) {
      const std::array<Command, 2> c = {Command{0, {rng.uniform(0, 2800), rng.uniform(0, 2300)}},
                                        Command{1, {rng.uniform(0, 2800), rng.uniform(0, 2300)}}};
      benchmark::DoNotOptimize(step(cfg, w, c));
    } else {
      benchmark::DoNotOptimize(step(cfg, w));
    }
  }
}
BENCHMARK(BM_PhysicsTick);

void trial_bench(benchmark::State& st, const char* a, const char* d) {
  const GameConfig cfg;
  auto attacker = make_agent(a, Role::kAttacker, LearnConfig{}, 7, 1);
  auto defender = make_agent(d, Role::kDefender, LearnConfig{}, 7, 2);
  Agent* agents[] = {attacker.get(), defender.get()};
  Trial trial(cfg, agents);
  Rng rng(4);
  std::int64_t decisions = 0;
  for (auto _ : st) decisions += trial.run(rng).decisions * 2;
  st.counters["decisions_per_second"] = benchmark::Counter(static_cast<double>(decisions), benchmark::Counter::kIsRate);
}

void BM_TrialRandomVRandom(benchmark::State& st) { trial_bench(st, "random", "random"); }
BENCHMARK(BM_TrialRandomVRandom);
void BM_TrialGraWolfVGraWolf(benchmark::State& st) { trial_bench(st, "grawolf", "grawolf"); }
BENCHMARK(BM_TrialGraWolfVGraWolf);

}  // namespace
}  // namespace keepout

BENCHMARK_MAIN();
