// learn: the agents and the learning algorithms behind them. Every agent owns
// its seeded generator, so a run is reproducible whatever runs beside it.
// Knows nothing of drawing or files: checkpoints are bytes here.
#pragma once

#include <cmath>
#include <cstdint>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "keepout/game.h"
#include "keepout/tiles.h"

namespace keepout {

class TeamLog;  // the transitions team-mates share (Cooperation::kShareEpisodes)

// --- the Keepout feature map: the seven features, tile coded -----------------

enum class TileMode : std::uint8_t { kHash, kIht };
inline constexpr Name<TileMode> kTileModeNames[] = {{"hash", TileMode::kHash}, {"iht", TileMode::kIht}};

struct TileConfig {
  int tilings = 16;
  double distance_width_mm = 800.0;
  double speed_width_mm_s = 1600.0;
  double angle_width_deg = 20.0;        // angles are wrapped: 360 / width tiles round
  std::uint32_t memory_size = 1u << 18;  // parameters per learner
  TileMode mode = TileMode::kHash;
};
void validate(const TileConfig& cfg);  // throws std::invalid_argument naming the key

// Every tiles setting, once, in the order a checkpoint stores them: the config
// keys (tiles.NAME), the checkpoint's tile layout and the config hash all walk
// this list, so a new setting reaches all three by construction (a field
// above, a line here; a field of a type the checkpoint cannot store does not
// compile). f(name, doc, field); C is TileConfig or const TileConfig.
template <class C, class F>
void visit_tile_settings(C& t, F&& f) {
  f("tilings", "tilings per feature vector (report: 16)", t.tilings);
  f("mode", "hash (fast, fixed table) or iht (tiles3's index hash table)", t.mode);
  f("memory_size", "parameters per learner", t.memory_size);
  f("distance_width_mm", "tile width for distances (report: 800)", t.distance_width_mm);
  f("speed_width_mm_s", "tile width for speeds (report: 1600)", t.speed_width_mm_s);
  f("angle_width_deg", "tile width for angles, wrapped (report: 20)", t.angle_width_deg);
}

// phi_sa for every action a of one state: the seven features scaled by their
// tile widths, the action as the int input. The per-tiling coordinates of the
// state are computed once and shared by the K actions. In IHT mode the
// indices are tiles3's; in fast mode the state's tuple is hashed to a block of
// K neighbouring indices and action a takes the a-th.
class KeepoutTiles {
 public:
  // mate_features: 0, or kMateFeatures for a learner that shares sensations
  // with a team-mate (its four features are tiled after the seven)
  KeepoutTiles(const TileConfig& cfg, int actions, int mate_features = 0);

  int tilings() const { return cfg_.tilings; }
  int actions() const { return actions_; }
  std::uint32_t memory_size() const { return cfg_.memory_size; }
  const TileConfig& config() const { return cfg_; }
  IndexHashTable* iht() { return iht_ ? &*iht_ : nullptr; }
  const IndexHashTable* iht() const { return iht_ ? &*iht_ : nullptr; }

  int mate_features() const { return inputs_ - kNumFeatures; }

  // out[a * tilings + i] = index of tiling i for action a; out.size() = K * tilings
  void encode(const Features& f, std::span<std::uint32_t> out);
  void encode(const Features& f, std::span<const double> mate, std::span<std::uint32_t> out);

 private:
  static constexpr int kMaxKeepoutInputs = kNumFeatures + kMateFeatures;
  void encode_fast(const std::array<double, kMaxKeepoutInputs>& x, std::span<std::uint32_t> out);
  void encode_reference(const std::array<double, kMaxKeepoutInputs>& x, std::span<std::uint32_t> out);

  TileConfig cfg_;
  int actions_;
  int inputs_;
  std::array<double, kMaxKeepoutInputs> inv_width_;
  std::array<int, kMaxKeepoutInputs> wrap_;
  std::optional<IndexHashTable> iht_;
};

// --- configuration -----------------------------------------------------------

enum class Exploration : std::uint8_t { kSoftmax, kEpsilonGreedy };
inline constexpr Name<Exploration> kExplorationNames[] = {{"softmax", Exploration::kSoftmax},
                                                          {"epsilon-greedy", Exploration::kEpsilonGreedy}};
std::string_view to_string(Exploration e);

// which transition's duration tau decays the traces (eq. 5): the transition
// being learned (the report's eq. 5 as written), or the one before it, the
// interval that separates the traced state from the new one (semi-MDP)
enum class TraceTau : std::uint8_t { kCurrent, kPrevious };
inline constexpr Name<TraceTau> kTraceTauNames[] = {{"current", TraceTau::kCurrent}, {"previous", TraceTau::kPrevious}};
std::string_view to_string(TraceTau t);

// step sizes and rates of one learner; defaults are the report's appendix
struct LearnerConfig {
  double gamma = 0.8;                  // discount per decision period
  // when not NaN: the discount per second of game time, and gamma becomes
  // gamma_per_s ^ decision_period_s (the config builder derives it)
  double gamma_per_s = std::numeric_limits<double>::quiet_NaN();
  double lambda = 0.5;                 // trace decay
  double alpha = 0.1;                  // critic: alpha_k = alpha c / (1 + k / alpha_decay_steps)
  double alpha_scale = 1.0;            // c: the report writes its rates as a * c (section 7)
  double alpha_decay_steps = 200000.0;
  double delta_win = 0.2;              // actor step while winning (WoLF)
  double delta_lose = 0.4;             // ... while losing; pg uses delta_win always
  double beta = 0.01;                  // theta_bar <- (1 - beta) theta_bar + beta theta (ours)
  bool alpha_per_feature = true;       // critic: divide alpha by the active features per action (ours)
  bool actor_gamma_t = true;           // the actor's step carries gamma^t (eq. 4); false: no factor
  TraceTau trace_tau = TraceTau::kCurrent;
  Exploration exploration = Exploration::kSoftmax;  // sarsa only
  double epsilon = 0.1;                // sarsa, epsilon-greedy
  double temperature = 0.1;            // sarsa, softmax over Q / temperature
};
// One learner setting: its name (the config key is learner.<role>.NAME), its
// line of documentation, and for a number the rule it must keep
template <class T>
struct LearnerSetting {
  std::string_view name;
  std::string_view doc;
  bool (*ok)(T) = nullptr;  // nullptr: any value of the type
  std::string_view rule = {};
};

// Every learner setting, once. The config keys, validate(), the checkpoint
// (each setting stored under its name) and the config hash (each setting that
// is not its default) all walk this list: a new setting is a field above, a
// line here, and its use. f(LearnerSetting<T>, field) for each; C is
// LearnerConfig or const LearnerConfig.
template <class C, class F>
void visit_learner_settings(C& l, F&& f) {
  using D = LearnerSetting<double>;
  constexpr auto unit = +[](double v) { return v >= 0.0 && v <= 1.0; };
  constexpr auto at_least_0 = +[](double v) { return std::isfinite(v) && v >= 0.0; };
  f(D{"gamma", "discount per decision period (report: 0.8)", unit, "must be in [0, 1]"}, l.gamma);
  f(D{"gamma_per_s", "discount per second of game time; when set, gamma = gamma_per_s^decision_period_s "
      "(nan: unset)", +[](double v) { return std::isnan(v) || (v >= 0.0 && v <= 1.0); }, "must be in [0, 1] (nan: unset)"},
    l.gamma_per_s);
  f(D{"lambda", "SARSA trace decay (report: 0.5)", unit, "must be in [0, 1]"}, l.lambda);
  f(D{"alpha", "critic step: alpha c / (1 + k / alpha_decay_steps) (report: 0.1)", at_least_0,
      "must be zero or positive"}, l.alpha);
  f(D{"alpha_scale", "c in the report's rate forms a * c / (1 + t / 200000)", at_least_0, "must be zero or positive"},
    l.alpha_scale);
  f(D{"alpha_decay_steps", "(report: 200000); inf for a constant alpha", +[](double v) { return v > 0.0; },
      "must be positive (inf: no decay)"}, l.alpha_decay_steps);
  f(D{"delta_win", "actor step while winning (report: 0.2); pg always uses it", at_least_0, "must be zero or positive"},
    l.delta_win);
  f(D{"delta_lose", "actor step while losing (report: 0.4)", at_least_0, "must be zero or positive"}, l.delta_lose);
  f(D{"beta", "rate of the average policy theta_bar (ours)", +[](double v) { return v > 0.0 && v <= 1.0; },
      "must be in (0, 1]"}, l.beta);
  f(LearnerSetting<bool>{"alpha_per_feature", "critic: alpha / tilings; the actor uses delta as given (ours)"},
    l.alpha_per_feature);
  f(LearnerSetting<bool>{"actor_gamma_t", "actor step times gamma^t, t decisions into the trial (report eq. 4)"},
    l.actor_gamma_t);
  f(LearnerSetting<TraceTau>{"trace_tau", "traces decay by gamma^tau of the current transition (report eq. 5) or "
                             "the previous"}, l.trace_tau);
  f(LearnerSetting<Exploration>{"exploration", "sarsa: softmax or epsilon-greedy"}, l.exploration);
  f(D{"epsilon", "sarsa, epsilon-greedy", unit, "must be in [0, 1]"}, l.epsilon);
  f(D{"temperature", "sarsa, softmax over Q / temperature", +[](double v) { return std::isfinite(v) && v > 0.0; },
      "must be positive"}, l.temperature);
}

// throws InvalidConfig naming prefix.NAME and the rule it breaks
void validate(const LearnerConfig& cfg, std::string_view prefix);

// how the learners of one team cooperate (Tan 1993, the report's section 2)
enum class Cooperation : std::uint8_t {
  kIndependent,     // each learns alone from what it sees
  kShareSensation,  // each also sees its nearest team-mate (four more features)
  kShareEpisodes,   // each also learns from its team-mates' transitions
  kSharePolicy,     // one set of parameters for the whole team
};
inline constexpr Name<Cooperation> kCooperationNames[] = {{"independent", Cooperation::kIndependent},
                                                          {"share-sensation", Cooperation::kShareSensation},
                                                          {"share-episodes", Cooperation::kShareEpisodes},
                                                          {"share-policy", Cooperation::kSharePolicy}};
std::string_view to_string(Cooperation c);

struct LearnConfig {
  TileConfig tiles;
  LearnerConfig attacker;
  LearnerConfig defender;
  Cooperation attacker_cooperation = Cooperation::kIndependent;
  Cooperation defender_cooperation = Cooperation::kIndependent;
  EvalPolicy evaluation = EvalPolicy::kSample;  // how frozen learners act
  const LearnerConfig& of(Role role) const { return role == Role::kAttacker ? attacker : defender; }
  Cooperation cooperation(Role role) const {
    return role == Role::kAttacker ? attacker_cooperation : defender_cooperation;
  }
};

// --- learners over binary features -------------------------------------------

// A value became NaN or infinite: learning stops instead of going on with garbage
class Divergence : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A learner sees, each decision, the active feature indices of every action:
// phi[a * n + i], n indices per action (tile coding: n = tilings; a matrix
// game: n = 1, one-hot). start -> step* -> end, once per episode. The learners
// (GraWoLF, plain PG, SARSA) are made by make_learner; their storage and update
// rules are the learn module's own (docs/ALGORITHMS.md gives the equations).
class Learner {
 public:
  enum class Kind : std::uint8_t { kGraWolf, kPolicyGradient, kSarsa };

  virtual ~Learner() = default;

  virtual Kind kind() const = 0;
  std::string_view kind_name() const;
  virtual int actions() const = 0;
  virtual int features_per_action() const = 0;
  virtual std::uint32_t params() const = 0;

  // episode: which of the trajectories through these parameters (a team that
  // shares one policy runs one episode per member at once; see add_episode)
  virtual int start(std::span<const std::uint32_t> phi, int episode = 0) = 0;
  virtual int step(double reward, double tau, std::span<const std::uint32_t> phi, int episode = 0) = 0;
  virtual void end(double reward, double tau, int episode = 0) = 0;
  // another trajectory through the same parameters, with its own traces; its id
  virtual int add_episode() = 0;
  virtual int episodes() const = 0;
  // the action chosen at the last decision of an episode, and its decision count t
  virtual int action(int episode = 0) const = 0;
  virtual int decisions(int episode = 0) const = 0;

  // learn from somebody else's transition (s, a at decision t, r, tau, s', a'),
  // as a one-step update with no traces of its own (Tan's shared episodes);
  // does not count toward updates()
  virtual void learn_transition(std::span<const std::uint32_t> s, int a, int t, double reward, double tau,
                                std::span<const std::uint32_t> next, int next_action, bool terminal) = 0;

  // the probability of each action in the state phi, as the learner acts now
  virtual void policy(std::span<const std::uint32_t> phi, std::span<double> out) const = 0;
  // Q_w(s, a) for every action
  virtual void q_values(std::span<const std::uint32_t> phi, std::span<double> out) const = 0;

  // a frozen learner acts but never changes
  virtual bool frozen() const = 0;
  virtual void set_frozen(bool f) = 0;
  // how it acts while frozen (learning, it always samples its policy)
  virtual EvalPolicy evaluation() const = 0;
  virtual void set_evaluation(EvalPolicy e) = 0;
  virtual std::int64_t updates() const = 0;  // k: learning steps so far
  // learning steps WoLF judged winning (eq. 8), of all learning steps since
  // construction or load; none judged for a learner without WoLF's test (SARSA)
  virtual Agent::WolfSteps wolf_steps() const { return {}; }
  // the critic's weight w_i, and the eligibility trace e_i of an episode
  virtual double w(std::uint32_t i) const = 0;
  virtual void set_w(std::uint32_t i, double v) = 0;  // for tests and tools
  virtual double trace(std::uint32_t i, int episode = 0) const = 0;
  virtual std::size_t active_traces(int episode = 0) const = 0;

  // the whole learnable state (parameters, schedules, generator) as bytes and back
  virtual void save(std::string& out) const = 0;
  virtual void load(std::string_view& in) = 0;  // throws std::runtime_error on malformed input
};

// the learners' names (agent names, checkpoints, --json): spelled here only
inline constexpr Name<Learner::Kind> kLearnerKindNames[] = {{"grawolf", Learner::Kind::kGraWolf},
                                                            {"pg", Learner::Kind::kPolicyGradient},
                                                            {"sarsa", Learner::Kind::kSarsa}};

// the kind named `name`; throws std::invalid_argument listing the known names
Learner::Kind learner_kind(std::string_view name);

// --- agents ------------------------------------------------------------------

// uniform over the K action points
class RandomAgent final : public Agent {
 public:
  explicit RandomAgent(std::uint64_t seed) : rng_(seed) {}
  std::string_view name() const override { return "random"; }
  int start(const Observation& obs) override { return pick(obs); }
  int step(double, const Observation& obs) override { return pick(obs); }
  void end(double, const Observation&) override {}

 private:
  int pick(const Observation& obs) {
    return static_cast<int>(rng_.below(static_cast<std::uint32_t>(obs.nav_points.size())));
  }
  Rng rng_;
};

// stands still: keeps the navigation point it starts with, its own start
// position (a floor: the report's defender "standing in the path")
class StillAgent final : public Agent {
 public:
  std::string_view name() const override { return "still"; }
  int start(const Observation&) override { return kStay; }
  int step(double, const Observation&) override { return kStay; }
  void end(double, const Observation&) override {}
};

// always the same action point k ("fixed:k"; the best of them is a floor)
class FixedAgent final : public Agent {
 public:
  explicit FixedAgent(int action) : action_(action), name_("fixed:" + std::to_string(action)) {}
  std::string_view name() const override { return name_; }
  int start(const Observation&) override { return action_; }
  int step(double, const Observation&) override { return action_; }
  void end(double, const Observation&) override {}

 private:
  int action_;
  std::string name_;
};

// follows a fixed route of free navigation points (Agent::kFree): heads for
// each in turn, taking the next once within reach_mm of it, and holds the last
// (the hindsight oracle's routes: an attacker via a point to the ball, a
// defender to a point where it waits)
class RouteAgent final : public Agent {
 public:
  explicit RouteAgent(std::vector<Vec2> route, double reach_mm = 30.0)
      : route_(std::move(route)), reach_mm_(reach_mm) {}
  std::string_view name() const override { return "route"; }
  int start(const Observation& obs) override {
    next_ = 0;
    return go(obs);
  }
  int step(double, const Observation& obs) override { return go(obs); }
  void end(double, const Observation&) override {}
  Vec2 free_point() const override { return route_[next_]; }

 private:
  int go(const Observation& obs) {
    while (next_ + 1 < route_.size() && distance(obs.self, route_[next_]) <= reach_mm_) ++next_;
    return kFree;
  }
  std::vector<Vec2> route_;
  double reach_mm_;
  std::size_t next_ = 0;
};

// a fixed strategy: the attacker heads straight at the ball (the action point
// nearest T); the defender interposes (the action whose point lies nearest the
// attacker-ball segment). Exact ties go to the lowest index.
class HeuristicAgent final : public Agent {
 public:
  std::string_view name() const override { return "heuristic"; }
  int start(const Observation& obs) override { return choose(obs); }
  int step(double, const Observation& obs) override { return choose(obs); }
  void end(double, const Observation&) override {}

  static int choose(const Observation& obs);
};
// a learner behind the Keepout tile coding; team-mates may share its tile
// coder and learner (one policy, an episode each) or a TeamLog
class LearningAgent final : public Agent {
 public:
  LearningAgent(Role role, const TileConfig& tiles, const LearnerConfig& cfg, int actions,
                std::unique_ptr<Learner> learner);
  LearningAgent(Role role, const LearnerConfig& cfg, std::shared_ptr<KeepoutTiles> tiles,
                std::shared_ptr<Learner> learner, int episode = 0, std::shared_ptr<TeamLog> log = nullptr,
                int member = 0);
  std::string_view name() const override { return learner_->kind_name(); }
  int start(const Observation& obs) override;
  int step(double reward, const Observation& obs) override;
  void end(double reward, const Observation& obs) override;

  Role role() const { return role_; }
  const LearnerConfig& learner_config() const { return cfg_; }
  Learner& learner() { return *learner_; }
  const Learner& learner() const { return *learner_; }
  KeepoutTiles& tiles() { return *tiles_; }
  const KeepoutTiles& tiles() const { return *tiles_; }
  int episode() const { return episode_; }
  std::int64_t trials() const { return trials_; }
  void set_trials(std::int64_t n) { trials_ = n; }
  void set_game(std::string toml) override { game_ = std::move(toml); }
  // the game it was trained in, as TOML (empty: a checkpoint older than format 5)
  const std::string& game() const { return game_; }
  bool set_frozen(bool frozen) override {
    learner_->set_frozen(frozen);
    return true;
  }
  void set_evaluation(EvalPolicy policy) override { learner_->set_evaluation(policy); }
  // the action probabilities in the last observed state
  bool last_policy(std::span<double> out) const override {
    learner_->policy(phi_, out);
    return true;
  }
  std::string checkpoint() const override;  // encode_checkpoint(*this)
  WolfSteps wolf_steps() const override;

 private:
  void encode(const Observation& obs);

  Role role_;
  LearnerConfig cfg_;
  std::shared_ptr<KeepoutTiles> tiles_;
  std::shared_ptr<Learner> learner_;
  int episode_ = 0;
  std::shared_ptr<TeamLog> log_;
  int member_ = 0;
  std::vector<std::uint32_t> phi_, phi_prev_;
  std::int64_t trials_ = 0;
  std::string game_;
};

// a team of n agents named `name` for `role`, member i seeded seeds[i]; learners
// cooperate as cfg.cooperation(role) says
std::vector<std::unique_ptr<Agent>> make_team(std::string_view name, Role role, int n, const LearnConfig& cfg,
                                              int actions, std::span<const std::uint64_t> seeds);

// the agent names make_agent knows (and ckpt:PATH), for help texts and errors
std::span<const std::string_view> agent_names();

// An agent's name read, not built: what make_agent would make of it. Checking
// a config's names this way costs nothing (a learner is not allocated).
struct AgentName {
  enum class Kind : std::uint8_t { kRandom, kStill, kHeuristic, kFixed, kLearner, kCheckpoint };
  Kind kind = Kind::kRandom;
  Learner::Kind learner = Learner::Kind::kGraWolf;  // kLearner: which
  int action = 0;                                    // kFixed: K
  std::string path;                                  // kCheckpoint: the file after "ckpt:"
  bool learner_kind() const { return kind == Kind::kLearner; }
};
// throws std::invalid_argument saying what is wrong ("fixed:9" with K = 7
// actions, an unknown name: the known names listed); the message does not
// repeat the name's key, which the caller knows
AgentName parse_agent_name(std::string_view name, int actions);

// an agent by name for `role`; learners take their settings from cfg. Throws
// std::invalid_argument listing the known names. ckpt: is handled by callers
// that read files (see experiment.h: load_agent).
std::unique_ptr<Agent> make_agent(std::string_view name, Role role, const LearnConfig& cfg,
                                  int actions, std::uint64_t seed);
// a learner of `kind` over phi of `actions` x n indices
std::unique_ptr<Learner> make_learner(Learner::Kind kind, const LearnerConfig& cfg, int actions, int n,
                                      std::uint32_t params, std::uint64_t seed);
// with default learning settings and K = 7
std::unique_ptr<Agent> make_agent(std::string_view name, std::uint64_t seed, Role role = Role::kAttacker);

// --- checkpoints -------------------------------------------------------------

// A checkpoint (format in docs/ALGORITHMS.md): magic, format version, total
// length, learner kind, role, feature layout, config hash, the learner's
// settings and state, the tile table, then a CRC-32 of everything before it.
// Decoding checks each in turn and says which failed.
// 2 added actor_gamma_t, trace_tau; 3 the team-mate inputs (share-sensation)
// after the trial count; 4 stores the settings by name, from the one list
// (visit_learner_settings); 5 the game it was trained in, as TOML, at the end.
// 1 to 4 are read too
constexpr std::uint32_t kCheckpointVersion = 5;
std::string encode_checkpoint(const LearningAgent& agent);

struct Checkpoint {
  std::unique_ptr<LearningAgent> agent;  // frozen; unfreeze to go on learning
  std::uint64_t config_hash = 0;
  LearnerConfig learner;
};
// throws std::runtime_error saying what is wrong (truncated, corrupted, version, layout)
Checkpoint decode_checkpoint(std::string_view bytes);

// the hash of the settings a checkpoint must match to resume training;
// mate_features (a share-sensation learner's team-mate inputs) adds to it
// only when not 0, so that the hashes of other learners stay what they were
std::uint64_t learner_config_hash(const TileConfig& tiles, const LearnerConfig& cfg, int actions,
                                  Learner::Kind kind, int mate_features = 0);

}  // namespace keepout
