// learn's learners over binary features: the settings (LearnerConfig, one
// list of them, LearnConfig with cooperation), the Learner interface that
// GraWoLF, plain PG and SARSA implement, and make_learner. A learner is used
// from one thread: its const methods write a mutable scratch (so const does
// not mean safe to share).
#pragma once

#include <cmath>
#include <cstdint>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "keepout/features.h"

namespace keepout {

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
// Owns its parameters; shared by the agents of a team that shares a policy
// (shared_ptr). Not thread-safe, its const methods included: policy() and
// greedy() fill a mutable scratch, so one thread a learner (a run, a Python
// env) as everywhere in keepout.
class Learner {
 public:
  // the values are checkpoints' kind bytes, entered in kCheckpointKinds
  // (checkpoint.h), where 3 is the deep policy's: the next learner is 4
  enum class Kind : std::uint8_t { kGraWolf = 0, kPolicyGradient = 1, kSarsa = 2 };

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

// How every frozen learner acts greedily: p made uniform over its largest
// entries (ties shared); and an action drawn from probabilities p with one
// uniform of rng (the last action takes what rounding leaves)
void greedy_ties(std::span<double> p);
int draw_action(std::span<const double> p, Rng& rng);

// the kind named `name`; throws std::invalid_argument listing the known names
Learner::Kind learner_kind(std::string_view name);

// a learner of `kind` over phi of `actions` x n indices
std::unique_ptr<Learner> make_learner(Learner::Kind kind, const LearnerConfig& cfg, int actions, int n,
                                      std::uint32_t params, std::uint64_t seed);

}  // namespace keepout
