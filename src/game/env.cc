#include "keepout/env.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

#include "keepout/plan.h"

namespace keepout {

namespace {

// the robot of `role` that agent `self` looks at: itself, or the nearest one
// still in play (an impeded attacker has left it)
std::size_t seen(const World& w, std::size_t self, Role role) {
  if (w.robots[self].role == role) return self;
  std::ptrdiff_t r = nearest_robot(w.robots, w.robots[self].pos, role, self, true);
  // nobody of that role in play (the trial is ending): the nearest of them at all
  if (r < 0) r = nearest_robot(w.robots, w.robots[self].pos, role, self, false);
  return r < 0 ? self : static_cast<std::size_t>(r);
}

}  // namespace

Env::Env(const GameConfig& cfg) : base_(cfg), cfg_(cfg), decision_ticks_(0), noise_rng_(0) {
  validate(cfg_);
  decision_ticks_ = cfg_.sim.decision_ticks();
  if (!cfg_.sim.obstacles.empty()) planner_ = std::make_shared<const Planner>(cfg_.sim);
  const auto n = static_cast<std::size_t>(cfg_.attackers + cfg_.defenders);
  const auto k = static_cast<std::size_t>(cfg_.actions.count);
  roles_.assign(static_cast<std::size_t>(cfg_.attackers), Role::kAttacker);
  roles_.resize(n, Role::kDefender);
  obs_.of.resize(n);
  obs_.nav_points.resize(n * k);
  obs_.rebind();
  rewards_.resize(n);
  lines_.resize(n * k);
  decision_lines_.resize(n * k);
  actions_.assign(n, -1);
  action_targets_.resize(n);
  start_distance_mm_.resize(n);
  last_decision_tick_.assign(n, 0);
  commands_.reserve(n);
  result_.returns.resize(n);
  // a world to read before the first reset: everyone at the target, at rest
  world_ = make_world(roles_, std::vector<Vec2>(n, cfg_.sim.target()));
  view_ = world_;
}

Env::Observations& Env::Observations::operator=(const Observations& o) {
  of = o.of;
  nav_points = o.nav_points;
  rebind();
  return *this;
}

void Env::Observations::rebind() {
  const std::size_t k = of.empty() ? 0 : nav_points.size() / of.size();
  for (std::size_t i = 0; i < of.size(); ++i) of[i].nav_points = std::span<const Vec2>(nav_points).subspan(i * k, k);
}

Role Env::role(int agent) const { return roles_.at(static_cast<std::size_t>(agent)); }

std::span<const Vec2> Env::action_line(int agent) const {
  const auto k = static_cast<std::size_t>(cfg_.actions.count);
  return std::span<const Vec2>(decision_lines_).subspan(static_cast<std::size_t>(agent) * k, k);
}

void Env::reset(Rng& start_rng) {
  // the trial's start (draw_trial_start): its places, its dynamics when the
  // game has ranges (into cfg_, the trial's game; base_ never changes), and
  // the seed of its tracks' errors when there are errors
  const std::uint64_t noise_seed = draw_trial_start(base_, start_rng, planner_, world_, cfg_);
  if (!cfg_.observation.exact()) noise_rng_ = Rng(noise_seed);
  measured_ = false;
  start_trial();
}

void Env::reset(std::uint64_t seed) {
  Rng rng(seed);
  reset(rng);
}

void Env::reset(std::span<const Vec2> positions) {
  if (positions.size() != roles_.size())
    throw std::invalid_argument(
        fmt::format("Env::reset: {} positions for {} robots", positions.size(), roles_.size()));
  world_ = make_world(roles_, positions);
  world_.planner = planner_;
  measured_ = false;
  start_trial();
}

void Env::start_trial() {
  const Vec2 t = cfg_.sim.target();
  for (std::size_t i = 0; i < world_.robots.size(); ++i) {
    Robot& r = world_.robots[i];
    start_distance_mm_[i] = distance(r.pos, t);
    r.heading = std::atan2(t.y - r.pos.y, t.x - r.pos.x);  // every robot starts facing the ball
    action_targets_[i] = world_.robots[i].pos;
  }
  const double lag = cfg_.observation.velocity_lag_s;
  lag_step_ = lag > 0.0 ? 1.0 - std::exp(-cfg_.sim.tick_s / lag) : 0.0;
  lagged_vel_.resize(world_.robots.size());
  for (std::size_t i = 0; i < world_.robots.size(); ++i) lagged_vel_[i] = world_.robots[i].vel;
  std::fill(actions_.begin(), actions_.end(), -1);
  std::fill(rewards_.begin(), rewards_.end(), 0.0);
  std::fill(result_.returns.begin(), result_.returns.end(), 0.0);
  result_.outcome = Outcome::kRunning;
  result_.ticks = 0;
  result_.duration_s = 0.0;
  result_.decisions = 0;
  std::fill(last_decision_tick_.begin(), last_decision_tick_.end(), 0);
  next_decision_tick_ = 0;
  truncated_ = false;
  commands_.clear();
  observe_in_play();
  decision_lines_ = lines_;
}

void Env::read_tracks() {
  seen_attacker_ = seen_defender_ = -1;  // a new round of observations
  if (exact_view()) return;
  const double sp = cfg_.observation.position_noise_mm;
  const double sv = cfg_.observation.velocity_noise_mm_s / std::sqrt(2.0);
  for (std::size_t i = 0; i < world_.robots.size(); ++i) {
    const Robot& r = world_.robots[i];
    Robot& v = view_.robots[i];
    v.role = r.role;
    v.impeded = r.impeded;
    v.pos = r.pos;
    v.vel = cfg_.observation.velocity_lag_s > 0.0 ? lagged_vel_[i] : r.vel;
    if (sp > 0.0) v.pos += Vec2{noise_rng_.normal(), noise_rng_.normal()} * sp;
    if (sv > 0.0) v.vel += Vec2{noise_rng_.normal(), noise_rng_.normal()} * sv;
  }
}

void Env::observe(int agent) {
  const auto i = static_cast<std::size_t>(agent);
  const auto k = static_cast<std::size_t>(cfg_.actions.count);
  // what the features read: the world, or its tracks with their errors
  const World& w = exact_view() ? world_ : view_;
  const Robot& self = w.robots[i];
  const std::size_t ai = seen(w, i, Role::kAttacker), di = seen(w, i, Role::kDefender);
  const Robot& a = w.robots[ai];
  const Robot& d = w.robots[di];
  const Vec2 t = cfg_.sim.target();
  const std::span<Vec2> line(lines_.data() + i * k, k);
  const std::span<Vec2> nav(obs_.nav_points.data() + i * k, k);
  // the line and the features depend on the two robots seen only: computed
  // once a round for each pair (the same values)
  const bool same_attacker = seen_attacker_ == static_cast<std::ptrdiff_t>(ai);
  if (same_attacker)
    std::copy_n(lines_.data() + seen_by_ * k, k, line.data());
  else
    action_points(cfg_.actions, t, a.pos, line);
  for (std::size_t j = 0; j < k; ++j)
    nav[j] = self.role == Role::kDefender ? defender_point(line[j], a.pos) : line[j];

  Observation& o = obs_.of[i];
  o.agent = agent;
  o.role = self.role;
  if (!same_attacker || seen_defender_ != static_cast<std::ptrdiff_t>(di)) {
    seen_features_ = features(t, a, d);
    seen_attacker_ = static_cast<std::ptrdiff_t>(ai);
    seen_defender_ = static_cast<std::ptrdiff_t>(di);
    seen_by_ = i;
  }
  o.features = seen_features_;
  if ((self.role == Role::kAttacker ? cfg_.attackers : cfg_.defenders) > 1) {
    const std::ptrdiff_t m = nearest_robot(w.robots, self.pos, self.role, i, true);
    o.mate = mate_features(t, self, m < 0 ? nullptr : &w.robots[static_cast<std::size_t>(m)]);
  }
  o.nav_points = nav;
  o.self = self.pos;
  o.target = t;
  o.attacker = a.pos;
  o.decision = result_.decisions;
  o.elapsed = static_cast<double>(world_.tick - last_decision_tick_[i]) / static_cast<double>(decision_ticks_);
  o.time_s = world_.time_s(cfg_.sim);
}

void Env::observe_in_play() {
  read_tracks();
  for (std::size_t i = 0; i < roles_.size(); ++i)
    if (!world_.robots[i].impeded) observe(static_cast<int>(i));
}

void Env::act(std::span<const Action> actions) {
  if (actions.size() != roles_.size())
    throw std::invalid_argument(fmt::format("Env::act: {} actions for {} agents", actions.size(), roles_.size()));
  commands_.clear();
  std::fill(rewards_.begin(), rewards_.end(), 0.0);
  for (std::size_t i = 0; i < roles_.size(); ++i) {
    // an impeded attacker has left play: it next hears of the trial at its end
    if (world_.robots[i].impeded) continue;
    last_decision_tick_[i] = world_.tick;
    const auto k = static_cast<std::size_t>(cfg_.actions.count);
    for (std::size_t j = i * k; j < (i + 1) * k; ++j) decision_lines_[j] = lines_[j];
    const Action& a = actions[i];
    if (a.index == Agent::kStay) continue;  // keeps its navigation point and its last action
    if (a.index == Agent::kFree) {          // a point of its own: no action index
      actions_[i] = -1;
      action_targets_[i] = a.point;
    } else if (a.index < 0 || a.index >= cfg_.actions.count) {
      throw std::invalid_argument(
          fmt::format("agent {} chose action {}, outside [0, {})", i, a.index, cfg_.actions.count));
    } else {
      actions_[i] = a.index;
      action_targets_[i] = obs_.of[i].nav_points[static_cast<std::size_t>(a.index)];
    }
    if (measured_)
      world_.robots[i].nav_point = action_targets_[i];
    else
      commands_.push_back({static_cast<int>(i), action_targets_[i]});
  }
  next_decision_tick_ = world_.tick + decision_ticks_;
  ++result_.decisions;
}

void Env::finish() {
  result_.outcome = world_.outcome;
  result_.ticks = world_.tick;
  result_.duration_s = world_.time_s(cfg_.sim);
  const Vec2 t = cfg_.sim.target();
  read_tracks();
  for (std::size_t i = 0; i < roles_.size(); ++i) {
    observe(static_cast<int>(i));
    if (truncated_) {
      rewards_[i] = 0.0;
      continue;
    }
    const std::size_t a = seen(world_, i, Role::kAttacker);
    rewards_[i] = final_reward(cfg_, roles_[i], world_.outcome, start_distance_mm_[a],
                               distance(world_.robots[a].pos, t), result_.duration_s);
    result_.returns[i] += rewards_[i];
  }
}

bool Env::tick() {
  if (over()) return false;
  keepout::step(cfg_.sim, world_, commands_);
  commands_.clear();
  if (lag_step_ > 0.0)  // the tracks' velocity follows the robot's a tick at a time (exact for a constant one)
    for (std::size_t i = 0; i < lagged_vel_.size(); ++i)
      lagged_vel_[i] += (world_.robots[i].vel - lagged_vel_[i]) * lag_step_;
  if (terminated()) {
    finish();
  } else if (world_.tick >= next_decision_tick_) {
    if (max_decisions_ > 0 && result_.decisions >= max_decisions_) {
      truncated_ = true;
      finish();
    } else {
      observe_in_play();
    }
  }
  return !over();
}

bool Env::step(std::span<const Action> actions) {
  if (over()) return false;
  act(actions);
  while (tick() && !decision_due()) {
  }
  return !over();
}

bool Env::judge_measured(std::span<const Vec2> positions, std::span<const Vec2> velocities, std::int64_t tick) {
  if (over()) return false;
  if (positions.size() != world_.robots.size() || velocities.size() != world_.robots.size())
    throw std::invalid_argument("Env::measure: one position and one velocity per robot");
  if (tick < world_.tick) throw std::invalid_argument("Env::measure: time went backwards");
  measured_ = true;
  for (std::size_t i = 0; i < world_.robots.size(); ++i) {
    Robot& r = world_.robots[i];
    if (r.impeded) continue;  // left play where it was touched
    r.pos = positions[i];
    r.vel = velocities[i];
  }
  world_.tick = tick;
  world_.outcome = judge_and_mark(cfg_.sim, world_);
  if (terminated()) {
    finish();
    return false;
  }
  return true;
}

bool Env::measure(std::span<const Vec2> positions, std::span<const Vec2> velocities, std::int64_t tick) {
  if (!judge_measured(positions, velocities, tick)) return false;
  next_decision_tick_ = tick;
  observe_in_play();
  return true;
}

}  // namespace keepout
