#include <algorithm>
#include <numeric>
#include <stdexcept>

#include <fmt/format.h>

#include "keepout/game.h"
#include "keepout/plan.h"

namespace keepout {

namespace {

// the robot of `role` that agent `self` looks at: itself, or the nearest one
// still in play (an impeded attacker has left it)
std::size_t seen(const World& w, std::size_t self, Role role) {
  if (w.robots[self].role == role) return self;
  std::size_t best = self;
  double best_d2 = 0.0;
  for (std::size_t i = 0; i < w.robots.size(); ++i) {
    if (w.robots[i].role != role || w.robots[i].impeded) continue;
    const double d2 = norm2(w.robots[i].pos - w.robots[self].pos);
    if (best == self || d2 < best_d2) { best = i; best_d2 = d2; }
  }
  if (best != self) return best;
  // nobody of that role in play (the trial is ending): the nearest of them at all
  for (std::size_t i = 0; i < w.robots.size(); ++i) {
    if (w.robots[i].role != role) continue;
    const double d2 = norm2(w.robots[i].pos - w.robots[self].pos);
    if (best == self || d2 < best_d2) { best = i; best_d2 = d2; }
  }
  return best;
}

}  // namespace

Trial::Trial(const GameConfig& cfg, std::span<Agent* const> agents)
    : cfg_(cfg), decision_ticks_(0), agents_(agents.begin(), agents.end()) {
  validate(cfg_);
  decision_ticks_ = cfg_.sim.decision_ticks();
  const auto n = static_cast<std::size_t>(cfg_.attackers + cfg_.defenders);
  if (agents_.size() != n)
    throw std::invalid_argument(fmt::format(
        "Trial: {} agents given for {} attackers and {} defenders", agents_.size(),
        cfg_.attackers, cfg_.defenders));
  for (std::size_t i = 0; i < n; ++i)
    if (agents_[i] == nullptr) throw std::invalid_argument(fmt::format("Trial: agent {} is null", i));
  const auto k = static_cast<std::size_t>(cfg_.actions.count);
  obs_.resize(n);
  nav_points_.resize(n * k);
  lines_.resize(n * k);
  actions_.assign(n, -1);
  action_targets_.resize(n);
  start_distance_mm_.resize(n);
  last_decision_tick_.assign(n, 0);
  commands_.reserve(n);
  result_.returns.resize(n);
}

std::span<const Vec2> Trial::action_line(int agent) const {
  const auto k = static_cast<std::size_t>(cfg_.actions.count);
  return std::span<const Vec2>(lines_).subspan(static_cast<std::size_t>(agent) * k, k);
}

void Trial::begin(Rng& start_rng) {
  if (!cfg_.sim.obstacles.empty() && planner_ == nullptr) planner_ = std::make_shared<const Planner>(cfg_.sim);
  auto scratch = std::move(world_.plan_scratch);  // the planner's working memory, kept from trial to trial
  world_ = start_world(cfg_, start_rng, planner_);
  if (scratch && world_.plan_scratch) world_.plan_scratch = std::move(scratch);
  reset();
}

void Trial::reset() {
  const Vec2 t = cfg_.sim.target();
  for (std::size_t i = 0; i < world_.robots.size(); ++i)
    start_distance_mm_[i] = distance(world_.robots[i].pos, t);
  std::fill(actions_.begin(), actions_.end(), -1);
  for (std::size_t i = 0; i < world_.robots.size(); ++i) action_targets_[i] = world_.robots[i].pos;
  std::fill(result_.returns.begin(), result_.returns.end(), 0.0);
  result_.outcome = Outcome::kRunning;
  result_.ticks = 0;
  result_.duration_s = 0.0;
  result_.decisions = 0;
  std::fill(last_decision_tick_.begin(), last_decision_tick_.end(), 0);
}

void Trial::observe(int agent) {
  const auto i = static_cast<std::size_t>(agent);
  const auto k = static_cast<std::size_t>(cfg_.actions.count);
  const Robot& self = world_.robots[i];
  const Robot& a = world_.robots[seen(world_, i, Role::kAttacker)];
  const Robot& d = world_.robots[seen(world_, i, Role::kDefender)];
  const Vec2 t = cfg_.sim.target();
  const std::span<Vec2> line(lines_.data() + i * k, k);
  const std::span<Vec2> nav(nav_points_.data() + i * k, k);
  action_points(cfg_.actions, t, a.pos, line);
  for (std::size_t j = 0; j < k; ++j)
    nav[j] = self.role == Role::kDefender ? defender_point(line[j], a.pos) : line[j];

  Observation& o = obs_[i];
  o.agent = agent;
  o.role = self.role;
  o.features = features(t, a, d);
  if ((self.role == Role::kAttacker ? cfg_.attackers : cfg_.defenders) > 1) {
    const Robot* mate = nullptr;
    double best = 0.0;
    for (std::size_t j = 0; j < world_.robots.size(); ++j) {
      const Robot& m = world_.robots[j];
      if (j == i || m.role != self.role || m.impeded) continue;
      const double d2 = norm2(m.pos - self.pos);
      if (mate == nullptr || d2 < best) { mate = &m; best = d2; }
    }
    o.mate = mate_features(t, self, mate);
  }
  o.nav_points = nav;
  o.self = self.pos;
  o.target = t;
  o.attacker = a.pos;
  o.decision = result_.decisions;
  o.elapsed = static_cast<double>(world_.tick - last_decision_tick_[i]) / static_cast<double>(decision_ticks_);
  o.time_s = world_.time_s(cfg_.sim);
}

void Trial::decide() {
  commands_.clear();
  for (std::size_t i = 0; i < agents_.size(); ++i) {
    // an impeded attacker has left play: its agent next hears of the trial at its end
    if (world_.robots[i].impeded) continue;
    observe(static_cast<int>(i));
    const int a = result_.decisions == 0 ? agents_[i]->start(obs_[i])
                                         : agents_[i]->step(0.0, obs_[i]);
    last_decision_tick_[i] = world_.tick;
    if (a == Agent::kStay) continue;  // keeps its navigation point and its last action
    if (a == Agent::kFree) {          // a point of its own: no action index
      actions_[i] = -1;
      action_targets_[i] = agents_[i]->free_point();
      commands_.push_back({static_cast<int>(i), action_targets_[i]});
      continue;
    }
    if (a < 0 || a >= cfg_.actions.count)
      throw std::logic_error(fmt::format("agent {} ({}) chose action {}, outside [0, {})", i,
                                         agents_[i]->name(), a, cfg_.actions.count));
    actions_[i] = a;
    action_targets_[i] = obs_[i].nav_points[static_cast<std::size_t>(a)];
    commands_.push_back({static_cast<int>(i), action_targets_[i]});
  }
  ++result_.decisions;
}

void Trial::finish() {
  result_.outcome = world_.outcome;
  result_.ticks = world_.tick;
  result_.duration_s = world_.time_s(cfg_.sim);
  const Vec2 t = cfg_.sim.target();
  for (std::size_t i = 0; i < agents_.size(); ++i) {
    observe(static_cast<int>(i));
    const std::size_t a = seen(world_, i, Role::kAttacker);
    const double r = final_reward(cfg_, world_.robots[i].role, world_.outcome,
                                  start_distance_mm_[a], distance(world_.robots[a].pos, t),
                                  result_.duration_s);
    result_.returns[i] += r;
    agents_[i]->end(r, obs_[i]);
  }
}

bool Trial::advance() {
  if (over()) return false;
  commands_.clear();
  if (world_.tick % decision_ticks_ == 0) decide();
  step(cfg_.sim, world_, commands_);
  if (over()) finish();
  if (observer_ != nullptr) {
    observer_->on_tick(*this);
    if (over()) observer_->on_end(*this);
  }
  return !over();
}

void Trial::begin_measured(std::span<const Vec2> positions) {
  std::vector<Role> roles;
  for (int i = 0; i < cfg_.attackers; ++i) roles.push_back(Role::kAttacker);
  for (int i = 0; i < cfg_.defenders; ++i) roles.push_back(Role::kDefender);
  if (positions.size() != roles.size())
    throw std::invalid_argument(fmt::format("Trial::begin_measured: {} positions for {} robots", positions.size(), roles.size()));
  if (!cfg_.sim.obstacles.empty() && planner_ == nullptr) planner_ = std::make_shared<const Planner>(cfg_.sim);
  world_ = make_world(cfg_.sim, roles, positions);
  reset();
}

bool Trial::measure(std::span<const Vec2> positions, std::span<const Vec2> velocities, std::int64_t tick) {
  if (over()) return false;
  if (positions.size() != world_.robots.size() || velocities.size() != world_.robots.size())
    throw std::invalid_argument("Trial::measure: one position and one velocity per robot");
  if (tick < world_.tick) throw std::invalid_argument("Trial::measure: time went backwards");
  for (std::size_t i = 0; i < world_.robots.size(); ++i) {
    Robot& r = world_.robots[i];
    if (r.impeded) continue;  // left play where it was touched
    r.pos = positions[i];
    r.vel = velocities[i];
  }
  world_.tick = tick;
  world_.outcome = judge_and_mark(cfg_.sim, world_);
  if (over()) {
    finish();
    return false;
  }
  decide();
  for (const Command& c : commands_) world_.robots[static_cast<std::size_t>(c.robot)].nav_point = c.nav_point;
  return true;
}

const TrialResult& Trial::run(Rng& start_rng, TrialObserver* observer) {
  begin(start_rng);
  observer_ = observer;
  if (observer_ != nullptr) observer_->on_start(*this);
  while (advance()) {
  }
  observer_ = nullptr;
  return result_;
}

double team_return(const TrialResult& r, Role role, int attackers) {
  const auto split = r.returns.begin() + std::min<std::ptrdiff_t>(attackers, std::ssize(r.returns));
  return role == Role::kAttacker ? std::accumulate(r.returns.begin(), split, 0.0)
                                 : std::accumulate(split, r.returns.end(), 0.0);
}

}  // namespace keepout
