// A match's agents, the one way every command builds them (play, train,
// experiments, challenge, the robot loop, Python), checkpoints on disk, Match
// (a game between two sides, trial after trial) and the hindsight oracle.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "keepout/config.h"
#include "keepout/env.h"
#include "keepout/learn.h"
#include "keepout/stats.h"

namespace keepout {

// --- agents and checkpoints on disk -----------------------------------------

// writes the agent's checkpoint atomically (temporary, fsync, rename); false,
// writing nothing, for an agent with nothing learned to save
bool save_checkpoint(const Agent& agent, const std::string& path);
// reads one; errors name the file and what is wrong with it
Checkpoint read_checkpoint(const std::string& path);

// An agent from a command-line name: random, heuristic, grawolf, pg, sarsa, or
// ckpt:PATH, a saved learner (frozen unless `learning`; then its settings
// must be those of cfg, or the load fails naming what differs). The role and
// the number of actions must match the checkpoint's.
std::unique_ptr<Agent> load_agent(std::string_view spec, Role role, const Config& cfg,
                                  std::uint64_t seed, bool learning = false);
// What load_agent needs to make the same agent again and again (one in each
// game of a vector env, at every seeded reset): the name and, for
// ckpt:PATH, the checkpoint's bytes, read once here (errors name the file).
// make() is load_agent from those bytes: checked, seeded, nothing read again.
class AgentRecipe {
 public:
  AgentRecipe(std::string spec, Role role, const Config& cfg, bool learning = false);
  std::unique_ptr<Agent> make(std::uint64_t seed) const;

 private:
  std::string spec_;
  Role role_;
  Config cfg_;
  bool learning_;
  std::string bytes_;  // a checkpoint's, as read
};

// --- agents of the program that embeds keepout ---------------------------------
//
// A researcher's own learner, made by the program that embeds the library
// (Python's keepout.experiment: a factory written in Python), named in a
// pairing beside keepout's own agents. make is given the cell's config, the
// robot's role, its index in its team, its seed (match_agent_seed, as
// keepout's own agents are seeded) and the trials it will learn in (the run's
// online trials or its training trials; 0 when unknown), and is called on the
// thread that plays the match. An external agent is built member by member: a team that cooperates
// (cooperation.* not independent, two members or more) cannot play one.
struct ExternalAgent {
  std::function<std::unique_ptr<Agent>(const Config& cfg, Role role, int member, std::uint64_t seed,
                                       std::int64_t learning_trials)>
      make;
};
using ExternalAgents = std::map<std::string, ExternalAgent, std::less<>>;
// throws std::invalid_argument when `name` cannot name an external agent: not
// a word of letters, digits, '_' and '-' (no colon: pairings split at colons),
// or one of keepout's own names (random, grawolf, fixed:K, ...)
void check_external_name(std::string_view name);

// --- a match's agents: the one way every command builds them -------------------
//
// Seeds: the start positions use stream 0 of the match's seed; attacker i
// stream 1 + 2i, defender i stream 2 + 2i (so 1 v 1 uses 1 and 2). play,
// train, experiments, challenge, the robot loop and Python all build their
// agents with make_match_agents, so a seed means the same match everywhere.
std::uint64_t match_start_seed(std::uint64_t seed);
std::uint64_t match_agent_seed(std::uint64_t seed, Role role, int member);

// what check_match_agents refuses: `robot` is the robot whose name is at
// fault (attackers first; -1 for the list as a whole), so that a caller can
// name the key it came from (experiment.pairings, robot[i].agent, --attacker)
class MatchError : public std::invalid_argument {
 public:
  MatchError(int robot, const std::string& message) : std::invalid_argument(message), robot_(robot) {}
  int robot() const { return robot_; }

 private:
  int robot_;
};

// Checks a match's agent names, one per robot (attackers first), against the
// name tables without building anything: every name known (fixed:K within
// actions.count), and what the builder cannot honour refused: a team that
// cooperates (cooperation.<role> not independent, two members or more) plays
// one name, and a checkpoint does not go on learning in a team that shares a
// policy or its episodes. Checkpoints themselves are read when built.
// Names in `external` (when given) are its agents.
void check_match_agents(const Config& cfg, std::span<const std::string> agents, bool learning,
                        const ExternalAgents* external = nullptr);
// The same rules for one agent built alone (Python's keepout.Agent), not with
// its team: what check_match_agents would accept of the name, and not a
// learner (nor a checkpoint that goes on learning) of a team that cooperates,
// which only the whole team's builder can join (std::invalid_argument
// saying to build the team with make_match_agents: keepout.match_agents)
void check_agent_alone(const Config& cfg, std::string_view agent, Role role, bool learning);

// The agents of a match, one per robot, attackers first (a Trial borrows
// them: keep them alive while it runs). A team whose members all play one
// name is built whole by make_team, so cooperation.* applies; other teams
// (independent only) member by member; ckpt:PATH loads one checkpoint for
// each member. check_match_agents first. Learners, and checkpoints when
// `learning`, remember the game (game_text) they learn in.
// A name of `external` is made by its factory, one call a member.
std::vector<std::unique_ptr<Agent>> make_match_agents(const Config& cfg, std::span<const std::string> agents,
                                                      std::uint64_t seed, bool learning = false,
                                                      const ExternalAgents* external = nullptr,
                                                      std::int64_t learning_trials = 0);
// every attacker playing attacker_spec, every defender defender_spec
std::vector<std::unique_ptr<Agent>> make_match_agents(const Config& cfg, std::string_view attacker_spec,
                                                      std::string_view defender_spec, std::uint64_t seed,
                                                      bool learning = false, const ExternalAgents* external = nullptr,
                                                      std::int64_t learning_trials = 0);

// The teams by name (make_match_agents), their Trial and the generator of
// start positions, all from one seed. Owns its agents; the Trial borrows them.
struct Match {
  Match(const Config& cfg, std::string_view attacker_spec, std::string_view defender_spec, std::uint64_t seed,
        bool learning = false, const ExternalAgents* external = nullptr, std::int64_t learning_trials = 0);
  // one agent name per robot, attackers first
  Match(const Config& cfg, std::span<const std::string> agents, std::uint64_t seed, bool learning = false);
  Match(const Match&) = delete;
  Match& operator=(const Match&) = delete;

  const TrialResult& run(TrialObserver* observer = nullptr) { return trial.run(rng, observer); }
  // member i of each team (attackers are robots 0..n-1, defenders the rest)
  Agent& attacker(int i = 0) const { return *members[static_cast<std::size_t>(i)]; }
  Agent& defender(int i = 0) const { return *members[static_cast<std::size_t>(attackers + i)]; }

  int attackers;
  std::vector<std::unique_ptr<Agent>> members;
  std::vector<Agent*> agents;
  Trial trial;
  Rng rng;
};

// `trials` trials of the match with every agent frozen (FrozenPlay, game.h),
// acting by `policy`; afterwards each is as it was (learning if it was). The
// frozen evaluation of train's curve and of Python's play_frozen; an
// experiment's evaluation phase is the same FrozenPlay, played in blocks.
WinTable evaluate_frozen(Match& match, EvalPolicy policy, std::int64_t trials);

// The hindsight oracle: a ceiling of a kind for one role against a fixed
// opponent. For each of `trials` starts, every route of a grid x grid lattice
// of via points over the arena is played against the same opponent with the
// same future (remade from the same seed for every route), and the trial counts
// as won when any route wins. An attacker's route is its via point, then the
// ball; a defender's is its via point, where it waits; the direct route (the
// attacker straight at the ball, the defender where it starts) is played first.
// Knowing the opponent's future, it is an upper bound on what routes of this
// kind could win, not a policy. The opponent must not learn (random, still,
// heuristic, fixed:K); 1 v 1 only. Trial i starts from derive_seed(seed, 2i),
// its opponent is seeded derive_seed(seed, 2i + 1).
struct OracleResult {
  int trials = 0;
  int routes = 0;                     // a trial's candidates, the direct one included
  std::int64_t oracle_wins = 0;       // trials that some route won for the role
  std::int64_t direct_wins = 0;       // trials the direct route won
  std::int64_t routes_played = 0;     // until the first win of each trial
};
OracleResult hindsight_oracle(const Config& cfg, Role role, std::string_view opponent, std::uint64_t seed,
                              int trials, int grid);

}  // namespace keepout
