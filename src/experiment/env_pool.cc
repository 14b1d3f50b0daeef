// EnvPool (env_pool.h): N games stepped in one call
#include "keepout/env_pool.h"

#include <malloc.h>

#include <algorithm>
#include <stdexcept>

#include <fmt/format.h>

#include "keepout/files.h"

namespace keepout {

namespace {

// opponents play frozen: a fresh learner in each game would be num_envs learners
void check_opponents(const Config& cfg, const std::vector<std::string>& opponents, int agents) {
  if (opponents.empty()) return;
  if (static_cast<int>(opponents.size()) != agents)
    throw std::invalid_argument(fmt::format("opponents: {} names for {} robots", opponents.size(), agents));
  for (int i = 0; i < agents; ++i) {
    const std::string& name = opponents[static_cast<std::size_t>(i)];
    if (name.empty()) continue;
    const AgentName a = parse_agent_name(name, cfg.game.actions.count);
    if (a.learner_kind())
      throw std::invalid_argument(fmt::format(
          "opponent '{}' (robot {}): an opponent plays frozen, one in each game; expected random, still, fixed:K, "
          "heuristic or ckpt:PATH (a fresh {} would be num_envs learners)", name, i, name));
  }
}

}  // namespace

EnvPool::EnvPool(const Config& cfg, int n, ObservationType type, int max_cycles, std::vector<std::string> opponents,
                 bool same_step)
    : cfg_(cfg), type_(type), agents_(cfg.game.attackers + cfg.game.defenders), opponents_(std::move(opponents)),
      same_step_(same_step) {
  check_opponents(cfg_, opponents_, agents_);
  // each opponent's recipe, its checkpoint read once and checked by making it once
  for (int i = 0; !opponents_.empty() && i < agents_; ++i) {
    const std::string& name = opponents_[static_cast<std::size_t>(i)];
    if (name.empty()) {
      recipes_.emplace_back();
      continue;
    }
    recipes_.emplace_back(std::in_place, name, i < cfg_.game.attackers ? Role::kAttacker : Role::kDefender, cfg_);
    (void)recipes_.back()->make(0);
  }
  Env proto(cfg.game);
  proto.set_max_decisions(max_cycles);
  for (int i = 0; i < agents_; ++i) width_ = std::max(width_, observation_width(cfg.game, type_, proto.role(i)));
  // what n of them hold, measured on one copy (its heap and itself), and the arrays of a step
  const std::size_t before = ::mallinfo2().uordblks;
  const auto one = std::make_unique<Env>(proto);
  const double per_env = static_cast<double>(::mallinfo2().uordblks - before) + sizeof(Rng) +
                         8.0 * agents_ * (width_ + 2) + 2;
  check_memory(per_env * n, fmt::format("num_envs {} ({:.0f} bytes a game)", n, per_env));
  envs_.assign(static_cast<std::size_t>(n), proto);
  rngs_.assign(static_cast<std::size_t>(n), Rng(1));
  needs_reset_.assign(static_cast<std::size_t>(n), true);
  actions_.resize(static_cast<std::size_t>(agents_));
  players_.resize(static_cast<std::size_t>(n));
}

void EnvPool::reset(std::uint64_t seed, std::span<double> obs) {
  const std::size_t stride = static_cast<std::size_t>(agents_) * static_cast<std::size_t>(width_);
  for (std::size_t e = 0; e < envs_.size(); ++e) {
    // game e's opponents seeded from its seed, as keepout play seeds a match's agents
    if (!opponents_.empty()) {
      players_[e].clear();
      for (int i = 0; i < agents_; ++i) {
        const auto& recipe = recipes_[static_cast<std::size_t>(i)];
        const Role role = envs_[e].role(i);
        const int member = role == Role::kAttacker ? i : i - cfg_.game.attackers;
        // made from the recipe: a checkpoint was read and checked once, at construction
        players_[e].push_back(!recipe ? nullptr : recipe->make(match_agent_seed(derive_seed(seed, e), role, member)));
      }
    }
    rngs_[e] = Rng(derive_seed(derive_seed(seed, e), 0));
    envs_[e].reset(rngs_[e]);
    needs_reset_[e] = false;
    write(e, obs.data() + e * stride);
  }
  reset_ = true;
}

void EnvPool::step(std::span<const std::int32_t> actions, std::span<double> obs, std::span<double> rewards,
                   std::span<bool> terminated, std::span<bool> truncated) {
  if (!reset_) throw std::logic_error("step: the vector env has not been reset; call reset() first");
  const auto a = [&](std::size_t e, int i) {
    return actions[e * static_cast<std::size_t>(agents_) + static_cast<std::size_t>(i)];
  };
  const int k = cfg_.game.actions.count;
  for (std::size_t e = 0; e < envs_.size(); ++e)
    for (int i = 0; i < agents_; ++i)
      if (!opponent(i) && (a(e, i) < Agent::kStay || a(e, i) >= k))
        throw std::invalid_argument(
            fmt::format("actions[{}, {}] = {}: expected an action in [0, {}) or -1 (stay)", e, i, a(e, i), k));
  const std::size_t stride = static_cast<std::size_t>(agents_) * static_cast<std::size_t>(width_);
  for (std::size_t e = 0; e < envs_.size(); ++e) {
    Env& env = envs_[e];
    double* r = rewards.data() + e * static_cast<std::size_t>(agents_);
    if (needs_reset_[e]) {
      env.reset(rngs_[e]);
      needs_reset_[e] = false;
      std::fill(r, r + agents_, 0.0);
      terminated[e] = truncated[e] = false;
    } else {
      const bool first = env.result().decisions == 0;
      for (int i = 0; i < agents_; ++i) {
        Agent* player = opponent(i) ? players_[e][static_cast<std::size_t>(i)].get() : nullptr;
        actions_[static_cast<std::size_t>(i)] = player == nullptr ? Action::discrete(a(e, i))
                                                : env.in_play(i)  ? Trial::decide(*player, env, i, first)
                                                                  : Action::discrete(Agent::kStay);
      }
      env.step(actions_);
      for (int i = 0; i < agents_; ++i) r[i] = env.reward(i);
      terminated[e] = env.terminated();
      truncated[e] = env.truncated() && !env.terminated();
      needs_reset_[e] = env.over();
      if (env.over())
        for (int i = 0; i < agents_; ++i)
          if (opponent(i)) players_[e][static_cast<std::size_t>(i)]->end(env.reward(i), env.observation(i));
      if (env.over() && same_step_) {
        env.reset(rngs_[e]);
        needs_reset_[e] = false;
      }
    }
    write(e, obs.data() + e * stride);
  }
}

void EnvPool::write(std::size_t e, double* out) const {
  std::fill(out, out + static_cast<std::ptrdiff_t>(agents_) * width_, 0.0);
  for (int i = 0; i < agents_; ++i)
    write_observation(envs_[e], type_, i,
                      {out + static_cast<std::ptrdiff_t>(i) * width_,
                       static_cast<std::size_t>(observation_width(cfg_.game, type_, envs_[e].role(i)))});
}

}  // namespace keepout
