// game: what the report adds on top of the physics: the action line, the
// seven state features, the rewards, start positions, the agent interface and
// the Trial that joins agents to the simulated world.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <memory>
#include <span>
#include <string_view>
#include <vector>

#include "keepout/geom.h"
#include "keepout/sim.h"

namespace keepout {

// the action line of report section 6.1 (Fig. 5)
struct ActionConfig {
  int count = 7;                    // K equidistant points
  double line_length_factor = 3.0;  // the line is this many times |A - T| long
};

// how a trial starts; ranges are [min, max], inclusive
struct StartConfig {
  static constexpr double kInf = std::numeric_limits<double>::infinity();
  std::array<double, 2> attacker_distance_mm{0.0, kInf};  // |A - T|
  std::array<double, 2> defender_distance_mm{0.0, kInf};  // |D - T|, always < |A - T|
  std::array<double, 2> angular_separation_deg{0.0, 180.0};  // unsigned angle at T
  // |D - T| / |A - T|: [0, 1] leaves the defender anywhere closer to the ball;
  // with a separation of 0 a range inside (0, 1) puts it on the attacker's path
  std::array<double, 2> defender_distance_fraction{0.0, 1.0};
};

enum class RewardKind : std::uint8_t {
  kTerminal,  // +1 winner, -1 loser (Bowling & Veloso)
  kShaped,    // R_A = +-R0 + f(r) - g(t), R_D = -R_A (report section 5.2)
};
std::string_view to_string(RewardKind kind);

struct RewardConfig {
  RewardKind kind = RewardKind::kTerminal;
  double r0 = 1.0;
};

struct GameConfig {
  SimConfig sim;
  ActionConfig actions;
  StartConfig start;
  RewardConfig reward;
  int attackers = 1;  // team sizes: robots 0..attackers-1 attack, the rest defend
  int defenders = 1;
};

// throws std::invalid_argument naming the offending key and what is allowed
void validate(const GameConfig& cfg);

// --- action line -------------------------------------------------------------

// P_k = T + u (k / (K - 1) - 1/2) L d, with u the unit vector perpendicular to
// (A - T), counter-clockwise, and d = |A - T|: for K = 7, L = 3 this is
// T + u (k - 3) d / 2. out.size() must be K.
void action_points(const ActionConfig& cfg, Vec2 target, Vec2 attacker, std::span<Vec2> out);

// a defender that chose point p heads for the midpoint of p and the attacker
constexpr Vec2 defender_point(Vec2 action_point, Vec2 attacker) {
  return (action_point + attacker) * 0.5;
}

// where each of the K actions sends a robot of `role`
void navigation_points(const ActionConfig& cfg, Role role, Vec2 target, Vec2 attacker,
                       std::span<Vec2> out);

// --- state features ----------------------------------------------------------

constexpr int kNumFeatures = 7;
using Features = std::array<double, kNumFeatures>;
enum Feature : int {
  kAttackerDistance,  // |A - T|, mm
  kDefenderDistance,  // |D - T|, mm
  kSeparation,        // signed angle at T from (A - T) to (D - T), rad
  kAttackerSpeed,     // |v_A|, mm/s
  kAttackerHeading,   // signed angle from (T - A) to v_A, rad; 0 at rest
  kDefenderSpeed,     // |v_D|, mm/s
  kDefenderHeading,   // signed angle from (T - D) to v_D, rad; 0 at rest
};
std::string_view feature_name(int feature);

Features features(Vec2 target, const Robot& attacker, const Robot& defender);

// what a learner that shares sensations also sees: its nearest team-mate in play
constexpr int kMateFeatures = 4;
using MateFeatures = std::array<double, kMateFeatures>;
enum MateFeature : int {
  kMateDistance,  // |M - T|, mm
  kMateAngle,     // signed angle at T from (self - T) to (M - T), rad
  kMateSpeed,     // |v_M|, mm/s
  kMateHeading,   // signed angle from (T - M) to v_M, rad; 0 at rest
};
// all zero when there is no team-mate in play
MateFeatures mate_features(Vec2 target, const Robot& self, const Robot* mate);

// --- rewards -----------------------------------------------------------------

// the reward a robot of `role` receives when a trial ends with `outcome`;
// attacker_start_mm and attacker_end_mm are |A - T| at the start and the end
double final_reward(const GameConfig& cfg, Role role, Outcome outcome, double attacker_start_mm,
                    double attacker_end_mm, double elapsed_s);

// --- start positions ---------------------------------------------------------

// robots 0..attackers-1 are attackers, the rest defenders. The attacker is
// uniform over the part of the arena outside the zone that meets the distance
// range; the defender is uniform over the disc closer to the ball, within the
// ranges, outside the zone and not touching the attacker. Throws
// std::runtime_error if the ranges cannot be met. Nobody starts on an
// obstacle; with obstacles the world gets `planner` (built from cfg if null).
World start_world(const GameConfig& cfg, Rng& rng, std::shared_ptr<const Planner> planner = nullptr);

// --- agents ------------------------------------------------------------------

// what an agent is told at a decision
struct Observation {
  int agent = 0;  // index of the agent's robot in the world
  Role role = Role::kAttacker;
  Features features{};
  MateFeatures mate{};  // the nearest team-mate in play (zeros without one)
  std::span<const Vec2> nav_points;  // where each action k sends this agent
  Vec2 self;
  Vec2 target;
  Vec2 attacker;         // the attacker this agent's features and action line use
  int decision = 0;      // t: decisions since the trial started, 0 at the first
  double elapsed = 0.0;  // tau: decision periods since this agent's previous decision
  double time_s = 0.0;
};

// An agent chooses one of the K action points each decision. A learner sees
// (observation, reward, next observation, end of trial) through these calls:
// start -> step* -> end, once per trial.
class Agent {
 public:
  // what an agent returns to choose no action point: its robot keeps the
  // navigation point it has (at the start of a trial: where it stands)
  static constexpr int kStay = -1;
  // what an agent returns to head for a point of its own choosing, free_point(),
  // instead of one of the K points (an oracle's or a planner's route)
  static constexpr int kFree = -2;

  virtual ~Agent() = default;
  virtual std::string_view name() const = 0;
  // first decision of a trial; an action index in [0, K), kStay or kFree
  virtual int start(const Observation& obs) = 0;
  // a later decision: `reward` was earned since the previous decision
  virtual int step(double reward, const Observation& obs) = 0;
  // the trial ended with `reward`; obs is the terminal state
  virtual void end(double reward, const Observation& obs) = 0;
  // the navigation point of a decision that returned kFree
  virtual Vec2 free_point() const { return {}; }
};

// --- trials ------------------------------------------------------------------

struct TrialResult {
  Outcome outcome = Outcome::kRunning;
  std::int64_t ticks = 0;
  double duration_s = 0.0;
  int decisions = 0;
  std::vector<double> returns;  // per agent, undiscounted sum of rewards
};
// a team's return: the sum over its agents (agents are the attackers first);
// in 1 v 1 simply returns[0] and returns[1]
double team_return(const TrialResult& r, Role role, int attackers);

// sees every tick of a trial, for recording and drawing
class TrialObserver {
 public:
  virtual ~TrialObserver() = default;
  virtual void on_start(const class Trial& trial) = 0;
  virtual void on_tick(const class Trial& trial) = 0;
  virtual void on_end(const class Trial& trial) = 0;
};

// Runs agents against a world: agent i drives robot i (attackers first). Can
// be stepped a tick at a time (a viewer) or run to the end.
class Trial {
 public:
  Trial(const GameConfig& cfg, std::span<Agent* const> agents);

  // draws new start positions; agents make their first decision at the first tick
  void begin(Rng& start_rng);
  // one physics tick, with decisions when one is due; false once the trial is over
  bool advance();
  // begin and advance to the end
  const TrialResult& run(Rng& start_rng, TrialObserver* observer = nullptr);

  // A trial whose world is measured, not simulated (the robot loop, keepout
  // robot): begin_measured starts it with the robots where they stand;
  // measure() takes the robots' measured positions and velocities at `tick`,
  // applies the rules (touched attackers leave play, the ball, T0), and, while
  // the trial goes on, lets every agent in play choose: the navigation points
  // are then action_targets(). Call it once per decision period. False once
  // the trial is over (the agents have heard of its end).
  void begin_measured(std::span<const Vec2> positions);
  bool measure(std::span<const Vec2> positions, std::span<const Vec2> velocities, std::int64_t tick);

  const GameConfig& config() const { return cfg_; }
  const World& world() const { return world_; }
  const TrialResult& result() const { return result_; }
  bool over() const { return world_.outcome != Outcome::kRunning; }
  // the action each agent chose at its last decision (-1 before the first) and
  // the navigation point that action commanded
  std::span<const int> actions() const { return actions_; }
  std::span<const Vec2> action_targets() const { return action_targets_; }
  // the current action line of agent i's attacker (K points)
  std::span<const Vec2> action_line(int agent) const;

 private:
  // the per-trial state of a new world_: start distances, actions, result
  void reset();
  void observe(int agent);
  void decide();
  void finish();

  GameConfig cfg_;
  std::shared_ptr<const Planner> planner_;  // with obstacles, built once
  std::int64_t decision_ticks_;
  std::vector<Agent*> agents_;
  World world_;
  TrialResult result_;
  std::vector<double> start_distance_mm_;  // per robot, |p - T| at the start
  std::vector<std::int64_t> last_decision_tick_;  // per agent
  TrialObserver* observer_ = nullptr;
  // per agent, sized once
  std::vector<Observation> obs_;
  std::vector<Vec2> nav_points_;   // agents * K
  std::vector<Vec2> lines_;        // agents * K
  std::vector<int> actions_;
  std::vector<Vec2> action_targets_;
  std::vector<Command> commands_;
};

}  // namespace keepout
