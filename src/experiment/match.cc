// experiment.h's agents on disk: checkpoint files, agents by command-line name
// (ckpt:PATH among them) and the Match every playing command builds
#include <algorithm>
#include <stdexcept>

#include <fmt/format.h>

#include "keepout/experiment.h"
#include "keepout/observation.h"

namespace keepout {

bool save_checkpoint(const Agent& agent, const std::string& path) {
  const std::string bytes = agent.checkpoint();
  if (bytes.empty()) return false;
  AtomicFile f(path);
  f.stream() << bytes;
  f.commit();
  return true;
}

Checkpoint read_checkpoint(const std::string& path) {
  const std::string bytes = read_input_file(path, "checkpoint", kMaxCheckpointBytes);
  try {
    return decode_checkpoint(bytes);
  } catch (const std::exception& e) {
    throw std::runtime_error(fmt::format("{}: {}", path, e.what()));
  }
}

std::uint64_t match_agent_seed(std::uint64_t seed, Role role, int member) {
  return derive_seed(seed, static_cast<std::uint64_t>((role == Role::kAttacker ? 1 : 2) + 2 * member));
}

std::uint64_t match_start_seed(std::uint64_t seed) { return derive_seed(seed, 0); }

namespace {

int team_size(const Config& cfg, Role role) { return role == Role::kAttacker ? cfg.game.attackers : cfg.game.defenders; }

// robot i's role and its index in its team
std::pair<Role, int> member_of(const Config& cfg, std::size_t i) {
  const int a = cfg.game.attackers, k = static_cast<int>(i);
  return k < a ? std::pair{Role::kAttacker, k} : std::pair{Role::kDefender, k - a};
}

}  // namespace

void check_agent_alone(const Config& cfg, std::string_view agent, Role role, bool learning) {
  const AgentName a = parse_agent_name(agent, cfg.game.actions.count);
  const Cooperation coop = cfg.learn.cooperation(role);
  if (team_size(cfg, role) > 1 && coop != Cooperation::kIndependent &&
      (a.kind == AgentName::Kind::kLearner || (a.kind == AgentName::Kind::kCheckpoint && learning)))
    throw std::invalid_argument(fmt::format(
        "agent '{}': the {}s cooperate (cooperation.{} = \"{}\"), which joins the team's learners: build the team "
        "with keepout.match_agents", agent, to_string(role), to_string(role), to_string(coop)));
}

void check_external_name(std::string_view name) {
  const bool word = !name.empty() && std::all_of(name.begin(), name.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '-';
  });
  if (!word)
    throw std::invalid_argument(fmt::format("agent name \"{}\": expected a word of letters, digits, '_' and '-' "
                                            "(pairings are split at colons)", name));
  bool keepouts = true;
  try {
    parse_agent_name(name, 64);
  } catch (const std::invalid_argument&) {
    keepouts = false;
  }
  if (keepouts || name == "ckpt" || name == "fixed")
    throw std::invalid_argument(fmt::format("agent name \"{}\" is one of keepout's own agents; give yours "
                                            "another name", name));
}

void check_match_agents(const Config& cfg, std::span<const std::string> agents, bool learning,
                        const ExternalAgents* external) {
  const std::size_t n = static_cast<std::size_t>(cfg.game.attackers + cfg.game.defenders);
  if (agents.size() != n)
    throw MatchError(-1, fmt::format("{} agent names for {} robots (teams.attackers = {}, teams.defenders = {})",
                                     agents.size(), n, cfg.game.attackers, cfg.game.defenders));
  for (std::size_t i = 0; i < n; ++i) {
    const auto [role, member] = member_of(cfg, i);
    const int robot = static_cast<int>(i);
    const Cooperation coop = cfg.learn.cooperation(role);
    const bool cooperates = team_size(cfg, role) >= 2 && coop != Cooperation::kIndependent;
    if (external != nullptr && external->contains(agents[i])) {
      if (cooperates)
        throw MatchError(robot, fmt::format(
            "'{}' is an agent of yours, built member by member; the {}s cooperate (cooperation.{} = \"{}\"), which "
            "only keepout's own learners can join: set cooperation.{} = \"independent\"", agents[i],
            to_string(role), to_string(role), to_string(coop), to_string(role)));
      continue;
    }
    AgentName name;
    try {
      name = parse_agent_name(agents[i], cfg.game.actions.count);
    } catch (const std::invalid_argument& e) {
      if (external == nullptr || external->empty()) throw MatchError(robot, e.what());
      std::string yours;
      for (const auto& [n, _] : *external) yours += (yours.empty() ? "" : ", ") + n;
      throw MatchError(robot, fmt::format("{}; or one of yours: {}", e.what(), yours));
    }
    if (!cooperates) continue;
    // a team that cooperates is built whole, from one name
    const std::size_t first = role == Role::kAttacker ? 0 : static_cast<std::size_t>(cfg.game.attackers);
    if (agents[i] != agents[first])
      throw MatchError(robot, fmt::format(
          "'{}', but the first {} plays '{}': a team that cooperates (cooperation.{} = \"{}\") plays one agent",
          agents[i], to_string(role), agents[first], to_string(role), to_string(coop)));
    // checkpoints are loaded one for each member: alone they cannot go on sharing a
    // policy or their episodes (frozen, they play as the team did)
    if (name.kind == AgentName::Kind::kCheckpoint && learning && member == 0 &&
        (coop == Cooperation::kSharePolicy || coop == Cooperation::kShareEpisodes))
      throw MatchError(robot, fmt::format(
          "'{}': a checkpoint goes on learning alone, not in a team that shares {} (cooperation.{} = \"{}\"); "
          "play it frozen, or train the team afresh", agents[i],
          coop == Cooperation::kSharePolicy ? "one policy" : "its episodes", to_string(role), to_string(coop)));
  }
}

std::vector<std::unique_ptr<Agent>> make_match_agents(const Config& cfg, std::span<const std::string> agents,
                                                      std::uint64_t seed, bool learning,
                                                      const ExternalAgents* external, std::int64_t learning_trials) {
  check_match_agents(cfg, agents, learning, external);
  std::vector<std::unique_ptr<Agent>> all;
  for (Role role : {Role::kAttacker, Role::kDefender}) {
    const int n = team_size(cfg, role);
    const std::size_t first = role == Role::kAttacker ? 0 : static_cast<std::size_t>(cfg.game.attackers);
    const auto names = agents.subspan(first, static_cast<std::size_t>(n));
    const bool one_name = std::all_of(names.begin(), names.end(), [&](const std::string& a) { return a == names[0]; });
    for (int i = 0; i < n;) {
      // a team of one name is one make_team (so cooperation.* applies); a team of several
      // names (independent only: check_match_agents) member by member; a checkpoint for each member
      const std::string& name = names[static_cast<std::size_t>(i)];
      if (external != nullptr) {
        if (const auto it = external->find(name); it != external->end()) {
          auto made = it->second.make(cfg, role, i, match_agent_seed(seed, role, i), learning_trials);
          if (!made) throw std::runtime_error(fmt::format("agent '{}': its factory made nothing", name));
          all.push_back(std::move(made));
          ++i;
          continue;
        }
      }
      const int count = one_name && !name.starts_with("ckpt:") ? n : 1;
      std::vector<std::uint64_t> seeds;
      for (int k = i; k < i + count; ++k) seeds.push_back(match_agent_seed(seed, role, k));
      if (name.starts_with("ckpt:"))
        all.push_back(load_agent(name, role, cfg, seeds[0], learning));
      else
        for (auto& a : make_team(name, role, count, cfg.learn, cfg.game.actions.count, seeds)) all.push_back(std::move(a));
      i += count;
    }
  }
  // learners remember the game they learn in (a frozen checkpoint keeps the one it was trained in)
  const std::string game = game_text(cfg);
  for (std::size_t i = 0; i < all.size(); ++i)
    if (learning || !agents[i].starts_with("ckpt:")) all[i]->set_game(game);
  return all;
}

std::vector<std::unique_ptr<Agent>> make_match_agents(const Config& cfg, std::string_view attacker_spec,
                                                      std::string_view defender_spec, std::uint64_t seed,
                                                      bool learning, const ExternalAgents* external,
                                                      std::int64_t learning_trials) {
  std::vector<std::string> agents;
  for (int i = 0; i < cfg.game.attackers; ++i) agents.emplace_back(attacker_spec);
  for (int i = 0; i < cfg.game.defenders; ++i) agents.emplace_back(defender_spec);
  return make_match_agents(cfg, agents, seed, learning, external, learning_trials);
}

namespace {

std::vector<Agent*> pointers(const std::vector<std::unique_ptr<Agent>>& v) {
  std::vector<Agent*> out;
  for (const auto& a : v) out.push_back(a.get());
  return out;
}

}  // namespace

Match::Match(const Config& cfg, std::string_view attacker_spec, std::string_view defender_spec,
             std::uint64_t seed, bool learning, const ExternalAgents* external, std::int64_t learning_trials)
    : attackers(cfg.game.attackers),
      members(make_match_agents(cfg, attacker_spec, defender_spec, seed, learning, external, learning_trials)),
      agents(pointers(members)),
      trial(cfg.game, agents),
      rng(match_start_seed(seed)) {}

Match::Match(const Config& cfg, std::span<const std::string> names, std::uint64_t seed, bool learning)
    : attackers(cfg.game.attackers),
      members(make_match_agents(cfg, names, seed, learning)),
      agents(pointers(members)),
      trial(cfg.game, agents),
      rng(match_start_seed(seed)) {}

WinTable evaluate_frozen(Match& match, EvalPolicy policy, std::int64_t trials) {
  const FrozenPlay frozen(match.agents, policy);
  WinTable t;
  for (std::int64_t i = 0; i < trials; ++i) t.add(match.run());
  return t;
}

namespace {

// a deep policy (keepout.deep) checked against the game it is to play: its
// role, the actions, and the observation it reads. It plays frozen, learning or not.
std::unique_ptr<Agent> load_deep_agent(Checkpoint c, const std::string& path, Role role, const Config& cfg,
                                       std::uint64_t seed) {
  const MlpPolicy& p = c.deep->policy();
  if (p.role != role)
    throw std::runtime_error(fmt::format("{}: the checkpoint is of the {}; it cannot play the {}", path,
                                         to_string(p.role), to_string(role)));
  if (p.actions != cfg.game.actions.count)
    throw std::runtime_error(fmt::format("{}: a {} policy of {} actions, the config has actions.count = {}", path,
                                         p.algorithm, p.actions, cfg.game.actions.count));
  const int team = role == Role::kAttacker ? cfg.game.attackers : cfg.game.defenders;
  const int inputs = observation_width(cfg.game, ObservationType::kFeatures, role);
  if (p.inputs() != inputs)
    throw std::runtime_error(fmt::format(
        "{}: a {} network of {} inputs; this game gives a {} {} (the {} features{}): it was trained in another "
        "shape of game", path, p.algorithm, p.inputs(), to_string(role), inputs, kNumFeatures,
        team > 1 ? fmt::format(" and a team-mate's {}, teams.{}s = {}", kMateFeatures, to_string(role), team) : ""));
  c.deep->seed(seed);
  c.deep->set_evaluation(cfg.learn.evaluation);
  return std::move(c.deep);
}

}  // namespace

std::unique_ptr<Agent> load_agent(std::string_view spec, Role role, const Config& cfg,
                                  std::uint64_t seed, bool learning) {
  return AgentRecipe(std::string(spec), role, cfg, learning).make(seed);
}

AgentRecipe::AgentRecipe(std::string spec, Role role, const Config& cfg, bool learning)
    : spec_(std::move(spec)), role_(role), cfg_(cfg), learning_(learning) {
  if (spec_.starts_with("ckpt:"))
    bytes_ = read_input_file(spec_.substr(5), "checkpoint", kMaxCheckpointBytes);
}

std::unique_ptr<Agent> AgentRecipe::make(std::uint64_t seed) const {
  const Config& cfg = cfg_;
  const Role role = role_;
  const bool learning = learning_;
  if (!spec_.starts_with("ckpt:")) return make_agent(spec_, role, cfg.learn, cfg.game.actions.count, seed);
  const std::string path = spec_.substr(5);
  Checkpoint c;
  try {
    c = decode_checkpoint(bytes_);
  } catch (const std::exception& e) {
    throw std::runtime_error(fmt::format("{}: {}", path, e.what()));
  }
  if (c.deep) return load_deep_agent(std::move(c), path, role, cfg, seed);
  c.agent->learner().set_evaluation(cfg.learn.evaluation);
  if (c.agent->role() != role)
    throw std::runtime_error(fmt::format("{}: the checkpoint is of the {}; it cannot play the {}", path,
                                         to_string(c.agent->role()), to_string(role)));
  if (c.agent->learner().actions() != cfg.game.actions.count)
    throw std::runtime_error(fmt::format("{}: learned with {} actions, the config has actions.count = {}",
                                         path, c.agent->learner().actions(), cfg.game.actions.count));
  // a share-sensation learner reads its nearest team-mate's features: it plays
  // only where it has a team-mate and the team shares sensations, and no other learner does
  const int team = role == Role::kAttacker ? cfg.game.attackers : cfg.game.defenders;
  const int wanted = team > 1 && cfg.learn.cooperation(role) == Cooperation::kShareSensation ? kMateFeatures : 0;
  const int has = c.agent->tiles().mate_features();
  if (has != wanted)
    throw std::runtime_error(
        has != 0 ? fmt::format("{}: learned with share-sensation (its nearest team-mate's {} features as inputs); "
                               "it plays only in a team of {}s that shares sensations (teams.{}s > 1, "
                               "cooperation.{} = \"share-sensation\")", path, has, to_string(role), to_string(role),
                               to_string(role))
                 : fmt::format("{}: learned without team-mate inputs; this config's {}s share sensations "
                               "(cooperation.{} = \"share-sensation\")", path, to_string(role), to_string(role)));
  if (learning) {
    const Learner& l = c.agent->learner();
    if (c.config_hash != learner_config_hash(cfg.learn.tiles, cfg.learn.of(role), l.actions(), l.kind(), wanted))
      throw std::runtime_error(fmt::format(
          "{}: saved with other [tiles] or [learner.{}] settings than this config; training can "
          "resume only with the same settings (keepout config --dump shows them)",
          path, to_string(role)));
    c.agent->learner().set_frozen(false);
  }
  return std::move(c.agent);
}

}  // namespace keepout
