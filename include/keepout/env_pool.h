// EnvPool: N games of Keepout stepped in one call over flat arrays, the
// batched work behind Python's vector env (keepout.vector_env) kept in the
// library, as EnvPool keeps it: resets by seed, autoreset, opponents that
// keepout's own agents play, and the observations written by the one writer
// (observation.h). The binding only checks shapes and releases the GIL.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "keepout/config.h"
#include "keepout/env.h"
#include "keepout/match.h"
#include "keepout/observation.h"

namespace keepout {

class EnvPool {
 public:
  // opponents: empty, or a name per robot: "" for a robot the caller drives,
  // else a keepout agent that plays it, frozen (random, still, fixed:K,
  // heuristic, ckpt:PATH), one in each game (a checkpoint read once).
  // same_step: a game that ends is reset in the step that ends it (its start
  // observed at once; rewards and terminated report the end), not at the
  // next. Refuses, before allocating, a pool that would not fit in memory.
  EnvPool(const Config& cfg, int n, ObservationType type, int max_cycles, std::vector<std::string> opponents,
          bool same_step);

  int num_envs() const { return static_cast<int>(envs_.size()); }
  int agents() const { return agents_; }
  int width() const { return width_; }  // the widest agent's observation; narrower ones are padded with zeros
  int actions() const { return cfg_.game.actions.count; }
  bool reset_once() const { return reset_; }
  // whether robot i is played by an opponent (its action in step is ignored)
  bool opponent(int i) const { return !opponents_.empty() && !opponents_[static_cast<std::size_t>(i)].empty(); }

  // game e starts as a single Env reset with seed derive_seed(seed, e) does,
  // its opponents seeded as keepout play seeds a match's; obs holds
  // num_envs x agents x width
  void reset(std::uint64_t seed, std::span<double> obs);
  // actions: num_envs x agents (an action in [0, K) or -1, stay; checked
  // before anything moves); writes obs, rewards (num_envs x agents),
  // terminated and truncated (num_envs). A game that ended at the previous
  // step is reset first (its rewards are then 0 and it reports its start).
  void step(std::span<const std::int32_t> actions, std::span<double> obs, std::span<double> rewards,
            std::span<bool> terminated, std::span<bool> truncated);

 private:
  void write(std::size_t e, double* out) const;

  Config cfg_;
  ObservationType type_;
  int agents_;
  std::vector<std::string> opponents_;
  std::vector<std::optional<AgentRecipe>> recipes_;  // per robot: its opponent's, or none
  bool same_step_ = false;
  int width_ = 0;
  std::vector<Env> envs_;
  std::vector<std::vector<std::unique_ptr<Agent>>> players_;  // per game, per robot: its opponent or null
  std::vector<Rng> rngs_;
  std::vector<bool> needs_reset_;
  std::vector<Action> actions_;
  bool reset_ = false;
};

}  // namespace keepout
