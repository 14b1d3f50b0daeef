// Counts heap allocations: a GraWoLF v GraWoLF trial allocates nothing per
// decision once warmed up. Its own binary, since it replaces operator new.
#include <atomic>
#include <cstdlib>
#include <new>

#include <gtest/gtest.h>

#include "keepout/env.h"
#include "keepout/learn.h"

namespace {
std::atomic<bool> counting{false};
std::atomic<long> allocations{0};
}  // namespace

void* operator new(std::size_t n) {
  if (counting.load(std::memory_order_relaxed)) allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace keepout {
namespace {

TEST(Allocations, NoneInTheDecisionsOfAWarmGraWolfTrial) {
  const GameConfig cfg;
  auto a = make_agent("grawolf", Role::kAttacker, LearnConfig{}, 7, 1);
  auto d = make_agent("grawolf", Role::kDefender, LearnConfig{}, 7, 2);
  Agent* agents[] = {a.get(), d.get()};
  Trial trial(cfg, agents);
  Rng rng(5);
  for (int i = 0; i < 500; ++i) trial.run(rng);  // warm-up: trace arrays reach their size
  long decisions = 0;
  for (int i = 0; i < 500; ++i) {
    trial.begin(rng);  // a new world per trial: outside the count
    counting = true;
    while (trial.advance()) {
    }
    counting = false;
    decisions += trial.result().decisions * 2;
  }
  EXPECT_GT(decisions, 5000);
  EXPECT_EQ(allocations.load(), 0) << "allocations in " << decisions << " decisions";
}

// a deep policy's forward pass and draw, sampled and greedy
TEST(Allocations, NoneInTheDecisionsOfADeepPolicy) {
  allocations = 0;
  auto p = std::make_shared<MlpPolicy>();
  p->actions = 7;
  p->algorithm = "ppo";
  p->offset.assign(7, 0.0);
  p->scale.assign(7, 1000.0);
  int width = 7;
  for (int out : {64, 64, 7}) {
    MlpLayer l{width, out, out == 7 ? MlpActivation::kNone : MlpActivation::kTanh, {}, {}};
    for (int i = 0; i < width * out; ++i) l.weight.push_back(0.01 * ((i * 37) % 17 - 8));
    l.bias.assign(static_cast<std::size_t>(out), 0.1);
    p->layers.push_back(std::move(l));
    width = out;
  }
  p->validate();
  const GameConfig cfg;
  MlpAgent a(p, 1);
  RandomAgent d(2);
  Agent* agents[] = {&a, &d};
  Trial trial(cfg, agents);
  Rng rng(5);
  long decisions = 0;
  for (EvalPolicy e : {EvalPolicy::kSample, EvalPolicy::kGreedy}) {
    a.set_evaluation(e);
    for (int i = 0; i < 200; ++i) {
      trial.begin(rng);
      counting = true;
      while (trial.advance()) {
      }
      counting = false;
      decisions += trial.result().decisions;
    }
  }
  EXPECT_GT(decisions, 2000);
  EXPECT_EQ(allocations.load(), 0) << "allocations in " << decisions << " decisions";
}

}  // namespace
}  // namespace keepout
