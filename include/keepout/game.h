// game: what the report adds on top of the physics: the action line, the
// seven state features, the rewards, start positions and the agent interface.
// env.h makes these an environment, and the Trial that joins agents to it.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <memory>
#include <span>
#include <string>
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
inline constexpr Name<RewardKind> kRewardKindNames[] = {{"terminal", RewardKind::kTerminal},
                                                        {"shaped", RewardKind::kShaped}};
std::string_view to_string(RewardKind kind);

struct RewardConfig {
  RewardKind kind = RewardKind::kTerminal;
  double r0 = 1.0;
};

// what the agents' features are read from: the world exactly (the default),
// or as a rig's tracker reports it, with errors (observation.*; a model of a
// rig's tracks, docs/ROBOTS.md "From the simulator to the robots"). The rules
// always judge the true world; the errors are drawn anew at each decision,
// once a robot (every agent reads the same tracks), from the trial's own
// generator, seeded from the start positions' (only when they are not 0).
struct ObservationConfig {
  double position_noise_mm = 0.0;    // sigma of each coordinate of a position
  double velocity_noise_mm_s = 0.0;  // RMS length of a velocity's error (sigma / sqrt 2 a coordinate)
  // the velocity read lags the robot's: a first-order lag of this time
  // constant (s), as a tracker's filter lags an accelerating robot (its
  // error is then about -velocity_lag_s times the acceleration); 0: none
  double velocity_lag_s = 0.0;
  bool exact() const { return position_noise_mm == 0.0 && velocity_noise_mm_s == 0.0 && velocity_lag_s == 0.0; }
};

// training with randomised dynamics (ours; docs/ROBOTS.md, "From the simulator
// to the robots"): each range [lo, hi] replaces its key's value, drawn anew
// for every trial a start generator draws (Env::reset(Rng&)), uniformly
// (timing.latency_s in whole ticks). [0, 0] leaves the key as the game sets
// it. What a policy is to survive on a rig whose fitted values are uncertain
// is trained across their intervals. A rig plays its own dynamics: the robot
// loop refuses a game with ranges.
struct RandomizeConfig {
  using Range = std::array<double, 2>;
  Range attacker_max_accel_mm_s2{0.0, 0.0};
  Range defender_max_accel_mm_s2{0.0, 0.0};
  Range latency_s{0.0, 0.0};
  Range turn_gain_per_s{0.0, 0.0};
  Range position_noise_mm{0.0, 0.0};
  Range velocity_noise_mm_s{0.0, 0.0};
  static bool on(const Range& r) { return !(r[0] == 0.0 && r[1] == 0.0); }
  bool any() const {
    return on(attacker_max_accel_mm_s2) || on(defender_max_accel_mm_s2) || on(latency_s) || on(turn_gain_per_s) ||
           on(position_noise_mm) || on(velocity_noise_mm_s);
  }
};

struct GameConfig {
  SimConfig sim;
  ActionConfig actions;
  StartConfig start;
  RewardConfig reward;
  ObservationConfig observation;
  RandomizeConfig randomize;
  int attackers = 1;  // team sizes: robots 0..attackers-1 attack, the rest defend
  int defenders = 1;
};

// throws std::invalid_argument naming the offending key and what is allowed
void validate(const GameConfig& cfg);

// one trial's dynamics: every range of cfg.randomize drawn from rng into the
// keys it replaces (the ranges in order: attacker, defender accelerations,
// latency, turn gain, position, velocity noise; a range that is off draws nothing)
void draw_dynamics(GameConfig& cfg, Rng& rng);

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

// One trial's start: every trial of keepout starts by it (Env::reset, and the
// robot loop's sessions, so that trial k of a session starts where trial k of
// a Match from the same seed does). It draws from `start_rng`, in order: the
// robots' places (start_world, into `world`); when the game has randomize.*
// ranges, the seed of a generator of the trial's own from which its dynamics
// are drawn (into `trial`, the base game with them; else `trial` is not
// touched); and when the trial's game has tracks' errors (observation.*), the
// seed of their generator, which it returns (else 0). A game without ranges
// or errors draws only its places, as before either existed.
std::uint64_t draw_trial_start(const GameConfig& base, Rng& start_rng, const std::shared_ptr<const Planner>& planner,
                               World& world, GameConfig& trial);

// --- agents ------------------------------------------------------------------

// how a frozen learner acts (evaluation.policy): by drawing from the policy it
// learned with (GraWoLF, PG: Gibbs; SARSA: its softmax or epsilon-greedy), or
// greedily (the most probable action; SARSA: the largest Q), ties at random
enum class EvalPolicy : std::uint8_t { kSample, kGreedy };
inline constexpr Name<EvalPolicy> kEvalPolicyNames[] = {{"sample", EvalPolicy::kSample}, {"greedy", EvalPolicy::kGreedy}};
std::string_view to_string(EvalPolicy e);

// what an agent is told at a decision. A view: nav_points points into the
// Env (or Trial) that made it and is valid until its next step or reset; an
// agent that keeps the points copies them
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

  // What an agent that learns can also do; the defaults are those of one that
  // does not. set_frozen stops (true) or resumes learning and returns whether
  // the agent learns at all; set_evaluation chooses how it acts while frozen.
  virtual bool set_frozen(bool /*frozen*/) { return false; }
  virtual void set_evaluation(EvalPolicy /*policy*/) {}
  // whether it is frozen now (one that does not learn always is), and how it
  // acts while frozen
  virtual bool frozen() const { return true; }
  virtual EvalPolicy evaluation() const { return EvalPolicy::kSample; }
  // the action probabilities of its last decision, for a viewer (out holds K);
  // false when the agent has none to show
  virtual bool last_policy(std::span<double> /*out*/) const { return false; }
  // its learned state as checkpoint bytes (docs/ALGORITHMS.md), to be saved;
  // empty for an agent with nothing learned to save
  virtual std::string checkpoint() const { return {}; }
  // the learning steps WoLF judged winning, of all it judged (eq. 8), since
  // construction or load: {0, 0} for an agent without WoLF's judgement
  struct WolfSteps {
    std::int64_t winning = 0, judged = 0;
  };
  virtual WolfSteps wolf_steps() const { return {}; }
  // the game it learns in (game_text of the config: the game's keys as TOML),
  // kept in its checkpoint so that a player can say where it was trained;
  // ignored by an agent that saves nothing
  virtual void set_game(std::string /*toml*/) {}
};

// --- frozen play: the one way every command evaluates -----------------------

// While a FrozenPlay lives, every agent it was given plays frozen: a learner
// does not learn (a fresh one plays its initial policy), and with a policy
// given each acts by it (else by its own, the config's learn.evaluation). When
// it ends, every agent is put back as it was: learning if it was, acting by
// its own policy. An experiment's evaluation, train's frozen points,
// challenge, the robot loop and the rig's simulator runs when they do not
// learn, and Python's play_frozen all play frozen through it (and
// evaluate_frozen, match.h).
class FrozenPlay {
 public:
  explicit FrozenPlay(std::span<Agent* const> agents);
  FrozenPlay(std::span<Agent* const> agents, EvalPolicy policy);
  FrozenPlay(const FrozenPlay&) = delete;
  FrozenPlay& operator=(const FrozenPlay&) = delete;
  ~FrozenPlay();

  // whether any of the agents learns at all (so has an evaluation policy to choose)
  bool learners() const { return learners_; }
  // every agent acts by `policy` from now on (until the FrozenPlay ends)
  void set_policy(EvalPolicy policy);

 private:
  struct Was {
    Agent* agent;
    bool frozen;
    EvalPolicy evaluation;
  };
  std::vector<Was> was_;
  bool learners_ = false;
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

}  // namespace keepout
