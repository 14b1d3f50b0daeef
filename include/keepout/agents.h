// learn's agents: random, still, fixed:K, route and heuristic players, the
// LearningAgent (a feature map and a Learner behind the Agent interface), teams
// with cooperation (make_team), and agent names read against the tables
// (parse_agent_name) or made (make_agent). Every agent owns its seeded
// generator, so a run is reproducible whatever runs beside it.
#pragma once

#include <cmath>
#include <cstdint>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "keepout/learner.h"

namespace keepout {

class TeamLog;  // the transitions team-mates share (Cooperation::kShareEpisodes)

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
// coder and learner (one policy, an episode each) or a TeamLog. Owns its
// share of them (shared_ptr); one thread an agent and its team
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
  bool frozen() const override { return learner_->frozen(); }
  EvalPolicy evaluation() const override { return learner_->evaluation(); }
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
// that read files (see match.h: load_agent).
std::unique_ptr<Agent> make_agent(std::string_view name, Role role, const LearnConfig& cfg,
                                  int actions, std::uint64_t seed);
// with default learning settings and K = 7
std::unique_ptr<Agent> make_agent(std::string_view name, std::uint64_t seed, Role role = Role::kAttacker);

}  // namespace keepout
