// config: the configuration system: one list of keys behind TOML files, --set,
// --dump and sweeps; errors that name file:line:col. Part of the experiment module.
#pragma once

#include <map>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "keepout/game.h"
#include "keepout/names.h"
#include "keepout/learn.h"

namespace keepout {

// --- configuration -----------------------------------------------------------

// how the runs of an experiment's cell are played and counted: "online",
// `trials` trials from scratch, all counted (the report's protocol);
// "train-eval", `train_trials` learning, then `eval_trials` frozen, the latter counted
enum class Protocol : std::uint8_t { kOnline, kTrainEval };
inline constexpr Name<Protocol> kProtocolNames[] = {{"online", Protocol::kOnline}, {"train-eval", Protocol::kTrainEval}};
std::string_view to_string(Protocol p);

// what `keepout experiment` runs: every pairing under every protocol at every
// point of the sweep grid, `seeds` independent runs each
struct ExperimentConfig {
  std::string name = "experiment";
  std::int64_t seed = 1;
  int seeds = 10;
  std::vector<Protocol> protocols = {Protocol::kOnline};
  std::vector<std::string> pairings = {"random:random"};  // "attacker:defender" (split_pairing)
  int trials = 150;
  int train_trials = 20000;
  int eval_trials = 2000;
  int block = 50;  // trials per row of the learning curve
  // the report's attacker win fraction for each pairing (nan: none) and its trial count
  std::vector<double> report_attacker_wins;
  int report_trials = 150;
  // when not empty, the report's figures apply only at grid points holding this
  // "key=value" (as `keepout experiment` prints it), e.g. "reward.kind='shaped'"
  std::string report_grid;
  // --quick: the same experiment at demo scale
  int quick_seeds = 4;
  int quick_trials = 150;
  int quick_train_trials = 2000;
  int quick_eval_trials = 500;
};

// one axis of a sweep: a config key and the values (TOML text) it takes
struct SweepAxis {
  std::string key;
  std::vector<std::string> values;
};

// everything a run is made from
struct Config {
  GameConfig game;
  LearnConfig learn;
  ExperimentConfig experiment;
  std::vector<SweepAxis> sweep;  // the grid is their Cartesian product, in this order
};

// a bad config: the message names the file, line and column (or --set), the
// key, and what is allowed
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Builds a Config from the defaults, then TOML files and --set overrides in the
// order given; every key is checked for existence and type as it is read, and
// the whole config for consistency by build().
class ConfigBuilder {
 public:
  ConfigBuilder& file(const std::string& path);
  ConfigBuilder& text(std::string_view toml, std::string_view source_name);
  // "dotted.key=value", value in TOML syntax; a bare word is taken as a string
  ConfigBuilder& set(std::string_view assignment);
  // agent names of the program that embeds keepout (ExternalAgents, match.h),
  // accepted in experiment.pairings beside keepout's own
  ConfigBuilder& external_agents(std::vector<std::string> names);
  Config build() const;
  // where a key was set ("file:line:col" or "--set k=v"), "" for a default
  std::string source_of(std::string_view key) const;

 private:
  Config cfg_;
  std::map<std::string, std::string, std::less<>> where_;  // key -> "file:line:col"
  std::vector<std::string> external_;
};

// the full effective config as TOML, every key with its value and meaning
std::string dump_config(const Config& cfg);

// the game's keys (arena, robots, attacker, defender, timing, rules, actions,
// start, reward, observation, teams) with their values, as TOML: what a
// checkpoint records of the game it was trained in
std::string game_text(const Config& cfg);
// the game keys whose values differ between a game_text and cfg, each as
// "key = value here, value in training"; empty when the games are the same
std::vector<std::string> game_differences(std::string_view trained, const Config& cfg);

// every dotted key the config files know, in dump order
std::vector<std::string> config_keys();

}  // namespace keepout
