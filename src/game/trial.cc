// Trial: Agent objects driving an Env, a decision at a time
#include <numeric>
#include <stdexcept>

#include <fmt/format.h>

#include "keepout/env.h"

namespace keepout {

Trial::Trial(const GameConfig& cfg, std::span<Agent* const> agents)
    : env_(cfg), agents_(agents.begin(), agents.end()) {
  const auto n = static_cast<std::size_t>(env_.agents());
  if (agents_.size() != n)
    throw std::invalid_argument(fmt::format("Trial: {} agents given for {} attackers and {} defenders",
                                            agents_.size(), cfg.attackers, cfg.defenders));
  for (std::size_t i = 0; i < n; ++i)
    if (agents_[i] == nullptr) throw std::invalid_argument(fmt::format("Trial: agent {} is null", i));
  chosen_.resize(n);
}

void Trial::begin(Rng& start_rng) { env_.reset(start_rng); }

void Trial::begin_measured(std::span<const Vec2> positions) { env_.reset(positions); }

Action Trial::decide(Agent& agent, const Env& env, int index, bool first) {
  const Observation& o = env.observation(index);
  const int a = first ? agent.start(o) : agent.step(env.reward(index), o);
  if (a == Agent::kFree) return Action::free(agent.free_point());
  if (a == Agent::kStay || (a >= 0 && a < env.config().actions.count)) return Action::discrete(a);
  throw std::logic_error(fmt::format("agent {} ({}) chose action {}, outside [0, {})", index, agent.name(), a,
                                     env.config().actions.count));
}

void Trial::decide() {
  const bool first = env_.result().decisions == 0;
  for (std::size_t i = 0; i < agents_.size(); ++i) {
    const int agent = static_cast<int>(i);
    if (env_.in_play(agent)) chosen_[i] = decide(*agents_[i], env_, agent, first);
  }
  env_.act(chosen_);
}

void Trial::finish() {
  for (std::size_t i = 0; i < agents_.size(); ++i) {
    const int agent = static_cast<int>(i);
    agents_[i]->end(env_.reward(agent), env_.observation(agent));
  }
}

bool Trial::advance() {
  if (env_.over()) return false;
  if (env_.decision_due()) decide();
  if (!env_.tick()) finish();
  if (observer_ != nullptr) {
    observer_->on_tick(*this);
    if (env_.over()) observer_->on_end(*this);
  }
  return !env_.over();
}

bool Trial::measure(std::span<const Vec2> positions, std::span<const Vec2> velocities, std::int64_t tick) {
  if (env_.over()) return false;
  if (!env_.measure(positions, velocities, tick)) {
    finish();
    return false;
  }
  decide();
  return true;
}

bool Trial::judge_measured(std::span<const Vec2> positions, std::span<const Vec2> velocities, std::int64_t tick) {
  if (env_.over()) return false;
  if (!env_.judge_measured(positions, velocities, tick)) {
    finish();
    return false;
  }
  return true;
}

const TrialResult& Trial::run(Rng& start_rng, TrialObserver* observer) {
  begin(start_rng);
  observer_ = observer;
  if (observer_ != nullptr) observer_->on_start(*this);
  while (advance()) {
  }
  observer_ = nullptr;
  return env_.result();
}

double team_return(const TrialResult& r, Role role, int attackers) {
  const auto split = r.returns.begin() + std::min<std::ptrdiff_t>(attackers, std::ssize(r.returns));
  return role == Role::kAttacker ? std::accumulate(r.returns.begin(), split, 0.0)
                                 : std::accumulate(split, r.returns.end(), 0.0);
}

// --- frozen play ---------------------------------------------------------------

FrozenPlay::FrozenPlay(std::span<Agent* const> agents) {
  // every state read before any is changed: team-mates that share a learner
  // (cooperation.* share-policy) would otherwise see it frozen by the first
  was_.reserve(agents.size());
  for (Agent* a : agents) was_.push_back({a, a->frozen(), a->evaluation()});
  for (Agent* a : agents) learners_ |= a->set_frozen(true);
}

FrozenPlay::FrozenPlay(std::span<Agent* const> agents, EvalPolicy policy) : FrozenPlay(agents) { set_policy(policy); }

void FrozenPlay::set_policy(EvalPolicy policy) {
  for (const Was& w : was_) w.agent->set_evaluation(policy);
}

FrozenPlay::~FrozenPlay() {
  for (auto w = was_.rbegin(); w != was_.rend(); ++w) {
    w->agent->set_frozen(w->frozen);
    w->agent->set_evaluation(w->evaluation);
  }
}

}  // namespace keepout
