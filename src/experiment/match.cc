// experiment.h's agents on disk: checkpoint files, agents by command-line name
// (ckpt:PATH among them) and the Match every playing command builds
#include <stdexcept>

#include <fmt/format.h>

#include "keepout/experiment.h"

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

std::vector<std::unique_ptr<Agent>> make_match_agents(const Config& cfg, std::string_view attacker_spec,
                                                      std::string_view defender_spec, std::uint64_t seed,
                                                      bool learning) {
  std::vector<std::unique_ptr<Agent>> all;
  for (Role role : {Role::kAttacker, Role::kDefender}) {
    const int n = role == Role::kAttacker ? cfg.game.attackers : cfg.game.defenders;
    const std::string_view spec = role == Role::kAttacker ? attacker_spec : defender_spec;
    std::vector<std::uint64_t> seeds;
    for (int i = 0; i < n; ++i)
      seeds.push_back(derive_seed(seed, static_cast<std::uint64_t>((role == Role::kAttacker ? 1 : 2) + 2 * i)));
    if (spec.starts_with("ckpt:")) {
      for (int i = 0; i < n; ++i) all.push_back(load_agent(spec, role, cfg, seeds[static_cast<std::size_t>(i)], learning));
      continue;
    }
    for (auto& a : make_team(spec, role, n, cfg.learn, cfg.game.actions.count, seeds)) all.push_back(std::move(a));
  }
  // learners remember the game they learn in (a frozen checkpoint keeps the one it was trained in)
  const std::string game = game_text(cfg);
  const std::string_view specs[] = {attacker_spec, defender_spec};
  for (std::size_t i = 0; i < all.size(); ++i)
    if (learning || !specs[i < static_cast<std::size_t>(cfg.game.attackers) ? 0 : 1].starts_with("ckpt:"))
      all[i]->set_game(game);
  return all;
}

namespace {

std::vector<Agent*> pointers(const std::vector<std::unique_ptr<Agent>>& v) {
  std::vector<Agent*> out;
  for (const auto& a : v) out.push_back(a.get());
  return out;
}

}  // namespace

Match::Match(const Config& cfg, std::string_view attacker_spec, std::string_view defender_spec,
             std::uint64_t seed, bool learning)
    : attackers(cfg.game.attackers),
      members(make_match_agents(cfg, attacker_spec, defender_spec, seed, learning)),
      agents(pointers(members)),
      trial(cfg.game, agents),
      rng(derive_seed(seed, 0)) {}

std::unique_ptr<Agent> load_agent(std::string_view spec, Role role, const Config& cfg,
                                  std::uint64_t seed, bool learning) {
  if (!spec.starts_with("ckpt:")) return make_agent(spec, role, cfg.learn, cfg.game.actions.count, seed);
  const std::string path(spec.substr(5));
  Checkpoint c = read_checkpoint(path);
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
