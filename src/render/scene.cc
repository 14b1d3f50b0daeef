#include <algorithm>

#include "keepout/replay.h"
#include "keepout/render.h"

namespace keepout {

Scene replay_scene(const Replay& replay, std::size_t trial, std::size_t frame, int trail_ticks) {
  const Replay::Trial& t = replay.trials.at(trial);
  const Replay::Frame& f = t.frames.at(frame);
  Scene s;
  s.sim = replay.sim;
  s.trial = t.index;
  s.time_s = f.time_s;
  // the score so far: on a trial's last tick its own outcome counts, as in the live viewer
  const bool last = frame + 1 == t.frames.size();
  for (std::size_t i = 0; i < trial + (last ? 1 : 0); ++i) {
    if (replay.trials[i].outcome == "attacker_wins") ++s.attacker_wins;
    else if (!replay.trials[i].outcome.empty()) ++s.defender_wins;
  }
  if (frame + 1 == t.frames.size() && !t.outcome.empty()) s.status = "outcome: " + t.outcome;
  // the action in frame n was chosen at the decision tick d = P floor((n - 1) / P), from frame d
  const std::int64_t period = replay.sim.decision_ticks();
  const std::int64_t first = t.frames.front().tick;
  const std::int64_t d = f.tick > 0 ? (f.tick - 1) / period * period : 0;
  const Replay::Frame& at_decision = t.frames[static_cast<std::size_t>(std::clamp<std::int64_t>(d - first, 0, static_cast<std::int64_t>(frame)))];
  // an attacker's line runs from itself; a defender's from the nearest attacker in play
  auto line_attacker = [&](std::size_t i) {
    const auto& rs = at_decision.robots;
    if (rs[i].role == Role::kAttacker) return rs[i].pos;
    const std::ptrdiff_t a = nearest_robot(rs, rs[i].pos, Role::kAttacker, i, true);
    return a < 0 ? rs[i].pos : rs[static_cast<std::size_t>(a)].pos;
  };
  int numbers[2] = {0, 0};
  for (std::size_t i = 0; i < f.robots.size(); ++i) {
    const Replay::Robot& rb = f.robots[i];
    Scene::Robot r;
    r.role = rb.role;
    r.number = ++numbers[static_cast<int>(rb.role)];
    r.impeded = rb.impeded;
    r.pos = rb.pos;
    r.vel = rb.vel;
    r.action = rb.action;
    r.target = rb.target;
    if (rb.action >= 0 && !rb.impeded) {
      r.line.resize(static_cast<std::size_t>(replay.actions.count));
      action_points(replay.actions, replay.sim.target(), line_attacker(i), r.line);
    }
    const std::size_t from = frame > static_cast<std::size_t>(trail_ticks) ? frame - static_cast<std::size_t>(trail_ticks) : 0;
    for (std::size_t k = from; k <= frame; ++k) r.trail.push_back(t.frames[k].robots[i].pos);
    s.robots.push_back(std::move(r));
  }
  return s;
}

Scene trial_scene(const Trial& trial, std::span<Agent* const> agents) { return env_scene(trial.env(), agents); }

Scene env_scene(const Env& trial, std::span<Agent* const> agents) {
  const World& w = trial.world();
  Scene s;
  s.sim = trial.config().sim;
  s.time_s = w.time_s(s.sim);
  int numbers[2] = {0, 0};
  for (std::size_t i = 0; i < w.robots.size(); ++i) {
    Scene::Robot r;
    r.role = w.robots[i].role;
    r.number = ++numbers[static_cast<int>(r.role)];
    r.impeded = w.robots[i].impeded;
    r.pos = w.robots[i].pos;
    r.vel = w.robots[i].vel;
    r.action = trial.actions()[i];
    r.target = trial.action_targets()[i];
    if (r.action >= 0 && !r.impeded) {
      const auto line = trial.action_line(static_cast<int>(i));
      r.line.assign(line.begin(), line.end());
    }
    if (i < agents.size() && agents[i] != nullptr) {
      r.agent = std::string(agents[i]->name());
      if (r.action >= 0) {
        r.probabilities.resize(static_cast<std::size_t>(trial.config().actions.count));
        if (!agents[i]->last_policy(r.probabilities)) r.probabilities.clear();
      }
    }
    s.robots.push_back(std::move(r));
  }
  return s;
}

}  // namespace keepout
