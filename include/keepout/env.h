// env: the game as an environment, and the Trial that drives agents through it.
//
// Env is the one way into a game of Keepout: reset() starts a trial, step()
// takes every agent's action and runs one decision period, and between them
// each agent's observation, reward and status can be read. Trial joins Agent
// objects to an Env (the experiments, the viewer, the robot loop); the Python
// module drives an Env directly. An Env is a value: a copy is independent of
// its original (the planner it shares is immutable), so copies may be stepped
// on different threads.
#pragma once

#include <cstdint>
#include <initializer_list>
#include <memory>
#include <span>
#include <vector>

#include "keepout/game.h"
#include "keepout/geom.h"
#include "keepout/sim.h"

namespace keepout {

// what an agent does at a decision: one of the K points of its action line, or
// stay on the navigation point it has, or head for a point of its own
struct Action {
  int index = Agent::kStay;  // [0, K), Agent::kStay or Agent::kFree
  Vec2 point;                // with kFree: the navigation point

  static constexpr Action discrete(int k) { return {k, {}}; }
  static constexpr Action stay() { return {Agent::kStay, {}}; }
  static constexpr Action free(Vec2 p) { return {Agent::kFree, p}; }
};

// One game being played: owns its world, its observations and its scratch; a
// value (copies are independent). Not thread-safe: one thread an Env.
class Env {
 public:
  // validates cfg (std::invalid_argument naming the key)
  explicit Env(const GameConfig& cfg);

  // the game as configured (it never changes); trial_config(): the trial's,
  // the same but for the dynamics a trial draws (randomize.*)
  const GameConfig& config() const { return base_; }
  const GameConfig& trial_config() const { return cfg_; }
  int agents() const { return static_cast<int>(roles_.size()); }
  // agent i drives robot i: the attackers first, then the defenders
  Role role(int agent) const;

  // --- a trial --------------------------------------------------------------

  // a new trial from start positions drawn from `start_rng` (start_world); or
  // from Rng(seed); every agent then observes the start
  void reset(Rng& start_rng);
  void reset(std::uint64_t seed);
  // a new trial with the robots at rest at `positions` (one per agent)
  void reset(std::span<const Vec2> positions);

  // one decision period: every agent in play takes actions[i] (an agent out of
  // play, an impeded attacker, is not asked: its entry is ignored), then the
  // world runs to the next decision or to the end of the trial. Returns false
  // once the trial is over. Throws std::invalid_argument for an action index
  // outside [0, K) other than kStay and kFree.
  bool step(std::span<const Action> actions);
  bool step(std::initializer_list<Action> actions) { return step(std::span(actions.begin(), actions.size())); }

  // --- what the agents see (after reset and after each step) -----------------

  // agent i's view: the report's seven features, its team-mate's, its action
  // line's navigation points, and the raw positions; at the end of a trial, the
  // terminal state
  const Observation& observation(int agent) const { return obs_.of[static_cast<std::size_t>(agent)]; }
  // the reward agent i earned in the last step: in the report's game, 0 until
  // the final reward of the trial's end
  double reward(int agent) const { return rewards_[static_cast<std::size_t>(agent)]; }
  // false for an attacker that a defender touched: it has left play, and next
  // hears of the trial at its end (its reward then is its team's outcome)
  bool in_play(int agent) const { return !world_.robots[static_cast<std::size_t>(agent)].impeded; }
  // the trial has ended by the game's rules (the ball reached, every attacker
  // impeded, or the time limit T0, which the report counts as a defender win)
  bool terminated() const { return world_.outcome != Outcome::kRunning; }
  // the trial was cut short by max_decisions before the rules ended it
  bool truncated() const { return truncated_; }
  bool over() const { return terminated() || truncated_; }
  // a limit on the decisions of a trial (0: none, the default); reaching it ends
  // the trial as truncated, with no final reward
  void set_max_decisions(int n) { max_decisions_ = n; }

  const World& world() const { return world_; }
  const TrialResult& result() const { return result_; }
  // the action each agent chose at its last decision (-1 before the first, or
  // for a point of its own) and the navigation point it commanded
  std::span<const int> actions() const { return actions_; }
  std::span<const Vec2> action_targets() const { return action_targets_; }
  // the action line of agent i's last decision (K points; at the start of a
  // trial, the line it is about to choose from)
  std::span<const Vec2> action_line(int agent) const;

  // --- finer control: a tick at a time, or a measured world -------------------

  // the agents choose before the next tick (step() does: act, then tick until due)
  bool decision_due() const { return !over() && world_.tick >= next_decision_tick_; }
  // the decision now: each agent in play takes actions[i]
  void act(std::span<const Action> actions);
  // one physics tick with the commands of the last act(); false once the trial is over
  bool tick();
  // a world measured, not simulated (the robot loop): the robots' positions
  // and velocities at `tick`, then the rules (touched attackers leave play,
  // the ball, T0); true while the trial goes on, the agents in play having
  // observed. act() then sets their navigation points at once.
  bool measure(std::span<const Vec2> positions, std::span<const Vec2> velocities, std::int64_t tick);
  // measure() between decisions: the robots where they are now and the rules
  // judged on them, as the simulator judges every tick, but no agent observes
  // (the robot loop calls it at every frame, so that a touch or the ball
  // between two decisions is not missed). False once the trial is over.
  bool judge_measured(std::span<const Vec2> positions, std::span<const Vec2> velocities, std::int64_t tick);

 private:
  void start_trial();   // the per-trial state of a new world_
  void observe(int agent);
  void observe_in_play();
  void finish();        // the final rewards and terminal observations
  // the world as the features read it: exact, or (observation.*) its robots'
  // positions and velocities with errors, drawn once for every agent's reading
  bool exact_view() const { return measured_ || cfg_.observation.exact(); }
  void read_tracks();

  GameConfig base_;  // as configured: written only by the constructor
  GameConfig cfg_;   // the trial's: base_ with the dynamics it drew (randomize.*)
  std::shared_ptr<const Planner> planner_;  // with obstacles, built once
  std::int64_t decision_ticks_;
  World world_;
  World view_;      // read_tracks(): the robots with their tracks' errors (no paths: no allocation)
  Rng noise_rng_;   // those errors, reseeded at every reset from a start generator
  TrialResult result_;
  bool measured_ = false;
  bool truncated_ = false;
  // within one round of observations (from read_tracks on): the robots the
  // last agent saw, its features and action line, for the next agent that
  // sees the same two (in 1 v 1 both do): -1 for none yet
  std::ptrdiff_t seen_attacker_ = -1, seen_defender_ = -1;
  std::size_t seen_by_ = 0;
  Features seen_features_{};
  int max_decisions_ = 0;
  // the tick of the next decision: 0, then one decision period after each act()
  // (no division per tick); a measured world decides at every measure()
  std::int64_t next_decision_tick_ = 0;
  // per agent, sized once
  std::vector<Role> roles_;
  std::vector<double> start_distance_mm_;  // |p - T| at the start
  std::vector<std::int64_t> last_decision_tick_;
  // the observations and the navigation points (agents * K) their spans view:
  // a copy views its own
  struct Observations {
    std::vector<Observation> of;
    std::vector<Vec2> nav_points;
    Observations() = default;
    Observations(const Observations& o) : of(o.of), nav_points(o.nav_points) { rebind(); }
    Observations& operator=(const Observations& o);
    Observations(Observations&&) noexcept = default;
    Observations& operator=(Observations&&) noexcept = default;
    void rebind();
  } obs_;
  std::vector<double> rewards_;
  std::vector<Vec2> lines_;       // agents * K, as observed
  std::vector<Vec2> decision_lines_;  // agents * K, at the last decision
  std::vector<int> actions_;
  std::vector<Vec2> action_targets_;
  std::vector<Vec2> lagged_vel_;      // observation.velocity_lag_s: each robot's velocity as its tracks lag it
  double lag_step_ = 0.0;             // ... the share of the way it follows a tick: 1 - e^(-tick_s / lag)
  std::vector<Command> commands_;
};

// --- trials: agents driving an Env --------------------------------------------

// sees every tick of a trial, for recording and drawing
class TrialObserver {
 public:
  virtual ~TrialObserver() = default;
  virtual void on_start(const class Trial& trial) = 0;
  virtual void on_tick(const class Trial& trial) = 0;
  virtual void on_end(const class Trial& trial) = 0;
};

// Runs agents against an Env: agent i drives robot i (attackers first). Can be
// stepped a tick at a time (a viewer) or run to the end. Borrows its agents:
// they must outlive it (Match owns both). Not thread-safe; one thread a Trial.
class Trial {
 public:
  Trial(const GameConfig& cfg, std::span<Agent* const> agents);

  // The one decision path: `agent` decides for robot `index` of env, which is
  // in play, from its observation: start at the trial's first decision
  // (`first`), else step with the reward since its last. Throws
  // std::logic_error for an action outside [0, K), kStay and kFree. Trial
  // calls it for each agent in play; the Python module for each keepout agent.
  static Action decide(Agent& agent, const Env& env, int index, bool first);

  // draws new start positions; agents make their first decision at the first tick
  void begin(Rng& start_rng);
  // one physics tick, with decisions when one is due; false once the trial is over
  bool advance();
  // begin and advance to the end
  const TrialResult& run(Rng& start_rng, TrialObserver* observer = nullptr);

  // A trial whose world is measured, not simulated (the robot loop):
  // begin_measured starts it with the robots where they stand; measure() is
  // Env::measure, and then the agents in play choose, their navigation points
  // becoming action_targets(). Call it once per decision period. False once
  // the trial is over (the agents have heard of its end).
  void begin_measured(std::span<const Vec2> positions);
  bool measure(std::span<const Vec2> positions, std::span<const Vec2> velocities, std::int64_t tick);
  // Env::judge_measured between decisions; the agents hear of an end
  bool judge_measured(std::span<const Vec2> positions, std::span<const Vec2> velocities, std::int64_t tick);

  const Env& env() const { return env_; }
  const GameConfig& config() const { return env_.config(); }
  const World& world() const { return env_.world(); }
  const TrialResult& result() const { return env_.result(); }
  bool over() const { return env_.over(); }
  std::span<const int> actions() const { return env_.actions(); }
  std::span<const Vec2> action_targets() const { return env_.action_targets(); }
  std::span<const Vec2> action_line(int agent) const { return env_.action_line(agent); }

 private:
  void decide();  // every agent in play chooses, from its observation
  void finish();  // every agent hears of the end

  Env env_;
  std::vector<Agent*> agents_;
  std::vector<Action> chosen_;
  TrialObserver* observer_ = nullptr;
};

}  // namespace keepout
