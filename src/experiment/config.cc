#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include <map>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <limits>
#include <span>
#include <type_traits>
#include <toml++/toml.h>

#include "keepout/experiment.h"
#include "config/keys.h"

namespace keepout {

// the names a key of each enum type takes: the enum's own table (found by the
// key machinery, keys.h, through the enum's namespace)
static std::span<const Name<EvalPolicy>> choices(EvalPolicy) { return kEvalPolicyNames; }
static std::span<const Name<TraceTau>> choices(TraceTau) { return kTraceTauNames; }
static std::span<const Name<Cooperation>> choices(Cooperation) { return kCooperationNames; }
static std::span<const Name<RewardKind>> choices(RewardKind) { return kRewardKindNames; }
static std::span<const Name<Exploration>> choices(Exploration) { return kExplorationNames; }
static std::span<const Name<TileMode>> choices(TileMode) { return kTileModeNames; }
static std::span<const Name<Protocol>> choices(Protocol) { return kProtocolNames; }
static std::span<const Name<DriveModel>> choices(DriveModel) { return kDriveModelNames; }

std::string_view to_string(Protocol p) { return name_in(kProtocolNames, p); }

// the static obstacles of arena.obstacles, in TOML and from it
static std::string format_value(const std::vector<Obstacle>& v);
static void assign(const keys::Assign& a, std::vector<Obstacle>& field);

namespace {

using keys::Key;
using keys::Where;
using keys::format_double;
using keys::location;
using keys::section_of;

// learner.<role>.NAME for every setting of the learners' one list (learn.h)
template <class C, class F>
void visit_learner(C& l, const std::string& p, F&& f) {
  visit_learner_settings(l, [&](const auto& setting, auto& field) { f(Key{p + "." + std::string(setting.name), setting.doc}, field); });
}

// The one list of config keys: reading, --set and the dump all walk it. Units
// are in the names; degrees only where the name says _deg.
template <class C, class F>
void visit_keys(C& c, F&& f) {
  auto& g = c.game;
  auto& s = g.sim;
  f(Key{"arena.width_mm", "arena size along x; walls all round"}, s.arena_width_mm);
  f(Key{"arena.height_mm", "arena size along y"}, s.arena_height_mm);
  f(Key{"arena.ball_radius_mm", "the ball sits at the arena centre T"}, s.ball_radius_mm);
  f(Key{"arena.zone_radius_mm", "target zone: circle around T"}, s.zone_radius_mm);
  f(Key{"arena.obstacles", "static obstacles: {kind = \"circle\", center_mm, radius_mm}, {kind = \"rect\", "
        "min_mm, max_mm}, {kind = \"wall\", from_mm, to_mm, thickness_mm} (ours)"}, s.obstacles);
  f(Key{"arena.plan_cell_mm", "grid of the path planner round obstacles (ours)"}, s.plan_cell_mm);
  f(Key{"robots.radius_mm", "every robot is a disc of this radius"}, s.robot_radius_mm);
  f(Key{"robots.drive", "holonomic (the report's: a disc accelerates any way) or differential (a car drives "
        "along its heading and turns; ours, for NXT cars)"}, s.drive);
  f(Key{"robots.wheel_speed_mm_s", "differential: a wheel's top speed (ours: NXT, 56 mm wheel at 160 rpm)"},
    s.car.wheel_speed_mm_s);
  f(Key{"robots.wheel_base_mm", "differential: between the wheels (ours: NXT)"}, s.car.wheel_base_mm);
  f(Key{"robots.turn_gain_per_s", "differential: rad/s of turn per rad of heading error (ours: the rig's "
        "drive.turn_gain)"}, s.car.turn_gain_per_s);
  f(Key{"attacker.max_speed_mm_s", "report: attacker 15 vs defender 10 units"},
    s.attacker.max_speed_mm_s);
  f(Key{"attacker.max_accel_mm_s2", ""}, s.attacker.max_accel_mm_s2);
  f(Key{"defender.max_speed_mm_s", ""}, s.defender.max_speed_mm_s);
  f(Key{"defender.max_accel_mm_s2", ""}, s.defender.max_accel_mm_s2);
  f(Key{"timing.tick_s", "physics tick"}, s.tick_s);
  f(Key{"timing.latency_s", "command latency (report section 6: 10 ms), whole ticks"},
    s.latency_s);
  f(Key{"timing.decision_period_s", "agents choose an action point this often, whole ticks"},
    s.decision_period_s);
  f(Key{"rules.time_limit_s", "T0: then the trial is aborted and the defender wins"},
    s.time_limit_s);
  f(Key{"rules.defender_may_enter_zone", "false: the defender's disc stays out of the zone"},
    s.defender_may_enter_zone);
  f(Key{"actions.count", "K points on the action line (report: 7)"}, g.actions.count);
  f(Key{"actions.line_length_factor", "the line is this many times |A - T| long (report: 3)"},
    g.actions.line_length_factor);
  f(Key{"start.attacker_distance_mm", "[min, max] of |A - T| at the start"},
    g.start.attacker_distance_mm);
  f(Key{"start.defender_distance_mm", "[min, max] of |D - T|; always below |A - T|"},
    g.start.defender_distance_mm);
  f(Key{"start.angular_separation_deg", "[min, max] of the angle at T between A and D"},
    g.start.angular_separation_deg);
  f(Key{"start.defender_distance_fraction", "[min, max] of |D - T| / |A - T| (with separation 0: on A's path)"},
    g.start.defender_distance_fraction);
  f(Key{"reward.kind", "terminal (+-r0) or shaped (+-r0 + f(r) - g(t), report section 5.2)"},
    g.reward.kind);
  f(Key{"reward.r0", "size of the win/loss reward"}, g.reward.r0);
  f(Key{"observation.position_noise_mm", "sigma of the error of each position the agents' features read (a "
        "rig's tracks; ours, 0: exact)"}, g.observation.position_noise_mm);
  f(Key{"observation.velocity_noise_mm_s", "RMS error of each velocity the features read (a rig's tracks: 150 on "
        "the SSL world; ours, 0: exact)"}, g.observation.velocity_noise_mm_s);
  f(Key{"observation.velocity_lag_s", "the velocity the features read lags the robot's by a first-order lag of this "
        "time constant (a rig's tracker: 0.047 on the SSL world; ours, 0: none)"}, g.observation.velocity_lag_s);
  auto& z = g.randomize;
  f(Key{"randomize.attacker_max_accel_mm_s2", "[lo, hi]: attacker.max_accel_mm_s2 drawn per trial (ours; [0, 0]: "
        "not randomised)"}, z.attacker_max_accel_mm_s2);
  f(Key{"randomize.defender_max_accel_mm_s2", "[lo, hi]: defender.max_accel_mm_s2 drawn per trial"},
    z.defender_max_accel_mm_s2);
  f(Key{"randomize.latency_s", "[lo, hi]: timing.latency_s drawn per trial, in whole ticks"}, z.latency_s);
  f(Key{"randomize.turn_gain_per_s", "[lo, hi]: robots.turn_gain_per_s drawn per trial (differential)"},
    z.turn_gain_per_s);
  f(Key{"randomize.position_noise_mm", "[lo, hi]: observation.position_noise_mm drawn per trial"},
    z.position_noise_mm);
  f(Key{"randomize.velocity_noise_mm_s", "[lo, hi]: observation.velocity_noise_mm_s drawn per trial"},
    z.velocity_noise_mm_s);
  f(Key{"teams.attackers", "number of attackers; any of them touching the ball wins"}, g.attackers);
  f(Key{"teams.defenders", "number of defenders; they win when every attacker is impeded"}, g.defenders);
  f(Key{"cooperation.attacker", "how the attackers' learners cooperate: independent, share-sensation, "
        "share-episodes or share-policy (Tan)"}, c.learn.attacker_cooperation);
  f(Key{"cooperation.defender", "... the defenders'"}, c.learn.defender_cooperation);
  f(Key{"evaluation.policy", "how frozen learners act: sample (their policy) or greedy (its most probable "
        "action)"}, c.learn.evaluation);
  auto& t = c.learn.tiles;
  visit_tile_settings(t, [&](std::string_view name, std::string_view doc, auto& field) {
    f(Key{"tiles." + std::string(name), doc}, field);
  });
  visit_learner(c.learn.attacker, "learner.attacker", f);
  visit_learner(c.learn.defender, "learner.defender", f);
  auto& e = c.experiment;
  f(Key{"experiment.name", "names the results database: results/<name>.db"}, e.name);
  f(Key{"experiment.seed", "run r uses derive_seed(seed, r)"}, e.seed);
  f(Key{"experiment.seeds", "independent runs per pairing, protocol and grid point"}, e.seeds);
  f(Key{"experiment.protocols", "online (trials from scratch) and/or train-eval"}, e.protocols);
  f(Key{"experiment.pairings", "\"attacker:defender\" agent names"}, e.pairings);
  f(Key{"experiment.trials", "online: trials per run"}, e.trials);
  f(Key{"experiment.train_trials", "train-eval: learning trials"}, e.train_trials);
  f(Key{"experiment.eval_trials", "train-eval: frozen trials counted"}, e.eval_trials);
  f(Key{"experiment.block", "trials per point of the learning curve"}, e.block);
  f(Key{"experiment.report_attacker_wins", "the report's figure per pairing (nan: none)"},
    e.report_attacker_wins);
  f(Key{"experiment.report_trials", "trials behind the report's figures"}, e.report_trials);
  f(Key{"experiment.report_grid", "only at grid points with this key=value (empty: all)"}, e.report_grid);
  f(Key{"experiment.quick_seeds", "--quick: seeds"}, e.quick_seeds);
  f(Key{"experiment.quick_trials", "--quick: online trials"}, e.quick_trials);
  f(Key{"experiment.quick_train_trials", "--quick: learning trials"}, e.quick_train_trials);
  f(Key{"experiment.quick_eval_trials", "--quick: frozen trials"}, e.quick_eval_trials);
}

// the game's key list
struct GameKeys {
  template <class C, class F>
  void operator()(C& c, F&& f) const { visit_keys(c, f); }
};
const auto& key_list() { return keys::list_of<Config, GameKeys>(); }
const std::vector<std::string>& key_paths() { return key_list().paths(); }

std::string syntax_error(std::string_view source, const toml::parse_error& e) {
  const auto& b = e.source().begin;
  return fmt::format("{}:{}:{}: TOML syntax error: {}", source, b.line, b.column, e.description());
}

// [sweep]: "dotted.key" = [value, ...]; the axes come in the keys' alphabetical
// order (toml++ keeps a table sorted; configs/README.md says so); each value is
// checked as --set would
void read_sweep(const toml::table& table, std::string_view source, ConfigBuilder& builder,
                std::vector<SweepAxis>& sweep) {
  for (auto&& [k, node] : table) {
    const std::string key(k.str());
    const std::string loc = location(source, k.source());
    const auto& keys = key_paths();
    if (std::find(keys.begin(), keys.end(), key) == keys.end() || key.starts_with("experiment."))
      throw ConfigError(fmt::format("{}: sweep: '{}' is not a key that can be swept (quote the dotted "
                                    "key, e.g. \"learner.attacker.alpha\" = [0.1, 0.2])", loc, key));
    const toml::array* values = node.as_array();
    if (values == nullptr || values->empty())
      throw ConfigError(fmt::format("{}: sweep: {}: expected a non-empty array of values", loc, key));
    SweepAxis axis{key, {}};
    for (const auto& v : *values) {
      axis.values.push_back(keys::toml_text(v));
      try {
        ConfigBuilder(builder).set(key + "=" + axis.values.back()).build();
      } catch (const ConfigError& e) {
        throw ConfigError(fmt::format("{}: sweep: {}", location(source, v.source()), e.what()));
      }
    }
    auto same = std::find_if(sweep.begin(), sweep.end(), [&](const SweepAxis& a) { return a.key == key; });
    if (same != sweep.end())
      *same = std::move(axis);
    else
      sweep.push_back(std::move(axis));
  }
}

void validate_experiment(const ExperimentConfig& e, int actions, std::span<const std::string> external) {
  auto fail = [](std::string_view key, std::string msg) { throw InvalidConfig(std::string(key), std::move(msg)); };
  if (e.name.empty() || e.name.find_first_of("/\\") != std::string::npos)
    fail("experiment.name", "must be a non-empty name without slashes");
  if (e.seed < 0) fail("experiment.seed", "must be zero or positive");
  for (auto [v, key] : {std::pair{e.seeds, "experiment.seeds"}, {e.trials, "experiment.trials"},
                        {e.train_trials, "experiment.train_trials"}, {e.eval_trials, "experiment.eval_trials"},
                        {e.block, "experiment.block"}, {e.report_trials, "experiment.report_trials"},
                        {e.quick_seeds, "experiment.quick_seeds"}, {e.quick_trials, "experiment.quick_trials"},
                        {e.quick_train_trials, "experiment.quick_train_trials"},
                        {e.quick_eval_trials, "experiment.quick_eval_trials"}})
    if (v < 1) fail(key, "must be at least 1");
  if (e.protocols.empty()) fail("experiment.protocols", "must name at least one protocol");
  if (e.pairings.empty()) fail("experiment.pairings", "must name at least one pairing");
  // the names read, not built (a learner is not allocated): checkpoints are read by plan_experiment
  for (const auto& p : e.pairings) {
    try {
      const auto [attacker, defender] = split_pairing(p);
      for (const std::string& name : {attacker, defender})
        if (std::find(external.begin(), external.end(), name) == external.end()) parse_agent_name(name, actions);
    } catch (const std::invalid_argument& err) {
      // a plain word may be a learner of the user's own, which only keepout.experiment can play
      std::string hint;
      try {
        const auto [attacker, defender] = split_pairing(p);
        for (const std::string& name : {attacker, defender}) {
          try {
            check_external_name(name);
          } catch (const std::invalid_argument&) {
            continue;  // keepout's own, or no name of the user's
          }
          if (std::find(external.begin(), external.end(), name) == external.end())
            hint = fmt::format("; a learner of yours named '{}' is given with keepout experiment --agent "
                               "{}=MODULE:FACTORY (docs/PYTHON.md)", name, name);
        }
      } catch (const std::invalid_argument&) {  // not a pairing: the error says so
      }
      fail("experiment.pairings", fmt::format("\"{}\": {}{}", p, err.what(), hint));
    }
  }
  if (!e.report_attacker_wins.empty() && e.report_attacker_wins.size() != e.pairings.size())
    fail("experiment.report_attacker_wins", "must have one value per pairing (nan for none)");
}

}  // namespace

ConfigBuilder& ConfigBuilder::file(const std::string& path) {
  std::string bytes;
  try {
    bytes = read_input_file(path, "config file", kMaxConfigBytes);
  } catch (const std::runtime_error& e) {
    throw ConfigError(e.what());
  }
  return text(bytes, path);
}

ConfigBuilder& ConfigBuilder::text(std::string_view toml_text, std::string_view source_name) {
  toml::table table;
  try {
    table = toml::parse(toml_text, source_name);
  } catch (const toml::parse_error& e) {
    throw ConfigError(syntax_error(source_name, e));
  }
  // [sweep] tables are read once the rest is in
  std::vector<const toml::table*> sweeps;
  key_list().read(table, "", source_name, cfg_, where_, [&](const std::string& path, const toml::node& node) {
    if (path != "sweep") return false;
    if (node.as_table() == nullptr)
      throw ConfigError(fmt::format("{}: sweep: expected a table of \"key\" = [values]", location(source_name, node.source())));
    sweeps.push_back(node.as_table());
    return true;
  });
  for (const toml::table* t : sweeps) read_sweep(*t, source_name, *this, cfg_.sweep);
  return *this;
}

ConfigBuilder& ConfigBuilder::set(std::string_view assignment) {
  key_list().set(assignment, cfg_, where_);
  return *this;
}

ConfigBuilder& ConfigBuilder::external_agents(std::vector<std::string> names) {
  external_ = std::move(names);
  return *this;
}

Config ConfigBuilder::build() const {
  try {
    validate(cfg_.game);
    validate(cfg_.learn.tiles);
    validate(cfg_.learn.attacker, "learner.attacker");
    validate(cfg_.learn.defender, "learner.defender");
    validate_experiment(cfg_.experiment, cfg_.game.actions.count, external_);
  } catch (const InvalidConfig& e) {
    key_list().fail_check(e, cfg_, where_);
  }
  Config out = cfg_;
  // a discount per second of game time sets the discount per decision period
  for (auto [l, prefix] : {std::pair{&out.learn.attacker, "learner.attacker"}, {&out.learn.defender, "learner.defender"}}) {
    if (std::isnan(l->gamma_per_s)) continue;
    const double derived = std::pow(l->gamma_per_s, out.game.sim.decision_period_s);
    const auto it = where_.find(fmt::format("{}.gamma", prefix));
    if (it != where_.end() && l->gamma != derived)
      throw ConfigError(fmt::format(
          "{}: {}.gamma = {} and {}.gamma_per_s = {} disagree (gamma_per_s ^ timing.decision_period_s = {}); "
          "set one of them", it->second, prefix, format_double(l->gamma), prefix, format_double(l->gamma_per_s),
          format_double(derived)));
    l->gamma = derived;
  }
  return out;
}

std::string ConfigBuilder::source_of(std::string_view key) const {
  const auto it = where_.find(key);
  return it == where_.end() ? "" : it->second;
}

std::string dump_config(const Config& cfg) {
  std::string out =
      "# keepout configuration: every key with its effective value.\n"
      "# Millimetres, seconds, degrees where a key says _deg.\n";
  out += key_list().dump(cfg);
  if (!cfg.sweep.empty()) {
    out += "\n[sweep]\n";
    for (const SweepAxis& a : cfg.sweep) {
      std::string values;
      for (const auto& v : a.values) values += (values.empty() ? "" : ", ") + v;
      out += fmt::format("\"{}\" = [{}]\n", a.key, values);
    }
  }
  return out;
}

std::vector<std::string> config_keys() { return key_paths(); }

namespace {

// the sections of the config that are the game (not its learners or experiment)
constexpr std::string_view kGameSections[] = {"arena",  "robots", "attacker", "defender",    "timing", "rules",
                                              "actions", "start", "reward",   "observation", "teams"};

// "section.key" -> value text, of a game text or a dump (comments dropped)
std::map<std::string, std::string, std::less<>> game_keys(std::string_view text) {
  std::map<std::string, std::string, std::less<>> keys;
  std::string section;
  bool in_game = false;
  while (!text.empty()) {
    const auto nl = text.find('\n');
    std::string_view line = text.substr(0, nl);
    text = nl == std::string_view::npos ? std::string_view{} : text.substr(nl + 1);
    if (line.starts_with("[")) {
      section = std::string(line.substr(1, line.find(']') - 1));
      in_game = std::find(std::begin(kGameSections), std::end(kGameSections), section) != std::end(kGameSections);
      continue;
    }
    const auto eq = line.find(" = ");
    if (!in_game || line.starts_with("#") || eq == std::string_view::npos) continue;
    std::string_view value = line.substr(eq + 3);
    // the comment: the dump writes it after two spaces or more, outside any string
    bool quoted = false;
    for (std::size_t i = 0; i < value.size(); ++i) {
      if (value[i] == '"') quoted = !quoted;
      if (!quoted && value[i] == '#') {
        value = value.substr(0, i);
        break;
      }
    }
    while (!value.empty() && value.back() == ' ') value.remove_suffix(1);
    keys[section + "." + std::string(line.substr(0, eq))] = std::string(value);
  }
  return keys;
}

}  // namespace

std::string game_text(const Config& cfg) {
  std::string out;
  std::string section;
  for (const auto& [key, value] : game_keys(key_list().dump(cfg))) {
    const std::string s = key.substr(0, key.find('.'));
    if (s != section) out += fmt::format("{}[{}]\n", out.empty() ? "" : "\n", section = s);
    out += fmt::format("{} = {}\n", key.substr(key.find('.') + 1), value);
  }
  return out;
}

std::vector<std::string> game_differences(std::string_view trained, const Config& cfg) {
  std::vector<std::string> out;
  const auto then = game_keys(trained), now = game_keys(key_list().dump(cfg));
  const auto defaults = game_keys(key_list().dump(Config{}));
  for (const auto& [key, value] : now) {
    const auto it = then.find(key);
    if (it == then.end()) {
      // a key newer than the checkpoint: its keepout played the key's default
      // (a new key's default is the behaviour from before it)
      const auto d = defaults.find(key);
      if (d == defaults.end() || d->second != value)
        out.push_back(fmt::format("{} = {} here; the game it was trained in is older than the key, and played {}",
                                  key, value, d == defaults.end() ? "without it" : d->second));
    } else if (it->second != value)
      out.push_back(fmt::format("{} = {} here, {} in training", key, value, it->second));
  }
  return out;
}


static std::string format_value(const std::vector<Obstacle>& v) {
  using keys::format_double;
  std::string out = "[";
  auto pt = [](Vec2 p) { return fmt::format("[{}, {}]", format_double(p.x), format_double(p.y)); };
  for (const Obstacle& o : v) {
    out += out.size() > 1 ? ", " : "";
    switch (o.kind) {
      case Obstacle::Kind::kCircle:
        out += fmt::format("{{kind = \"circle\", center_mm = {}, radius_mm = {}}}", pt(o.a), format_double(o.size));
        break;
      case Obstacle::Kind::kRect:
        out += fmt::format("{{kind = \"rect\", min_mm = {}, max_mm = {}}}", pt(o.a), pt(o.b));
        break;
      case Obstacle::Kind::kWall:
        out += fmt::format("{{kind = \"wall\", from_mm = {}, to_mm = {}, thickness_mm = {}}}", pt(o.a), pt(o.b),
                           format_double(o.size));
        break;
    }
  }
  return out + "]";
}

static void assign(const keys::Assign& to, std::vector<Obstacle>& field) {
  if (to.node.as_array() == nullptr) to.fail("an array of obstacle tables ({kind = \"circle\", ...})");
  std::string kinds;
  for (const auto& [name, kind] : kObstacleKindNames) kinds += fmt::format("{}\"{}\"", kinds.empty() ? "" : ", ", name);
  auto point = [](keys::Assign v) {
    auto p = v.node.as_array();
    Vec2 out;
    if (p == nullptr || p->size() != 2 || !keys::Assign::number(*p->get(0), out.x) ||
        !keys::Assign::number(*p->get(1), out.y))
      v.fail("[x, y] in mm");
    return out;
  };
  std::vector<Obstacle> out;
  for (std::size_t i = 0; i < to.node.as_array()->size(); ++i) {
    keys::Entry e(to, i, "an obstacle");
    Obstacle o;
    const keys::Assign kind_value = e.value("kind", kinds);
    const auto name = kind_value.node.as_string();
    const auto kind = name ? value_in(kObstacleKindNames, name->get()) : std::nullopt;
    if (!kind) kind_value.fail(kinds);
    o.kind = *kind;
    const std::string_view kind_name = name->get();
    std::vector<std::string_view> keys = {"kind"};
    switch (o.kind) {
      case Obstacle::Kind::kCircle:
        o.a = point(e.value("center_mm", "[x, y] in mm"));
        e.value("radius_mm", "a number")(o.size);
        keys.insert(keys.end(), {"center_mm", "radius_mm"});
        break;
      case Obstacle::Kind::kRect:
        o.a = point(e.value("min_mm", "[x, y] in mm"));
        o.b = point(e.value("max_mm", "[x, y] in mm"));
        keys.insert(keys.end(), {"min_mm", "max_mm"});
        break;
      case Obstacle::Kind::kWall:
        o.a = point(e.value("from_mm", "[x, y] in mm"));
        o.b = point(e.value("to_mm", "[x, y] in mm"));
        e.value("thickness_mm", "a number")(o.size);
        keys.insert(keys.end(), {"from_mm", "to_mm", "thickness_mm"});
        break;
    }
    e.only(keys, fmt::format("a {}", kind_name));
    out.push_back(o);
  }
  field = std::move(out);
}

}  // namespace keepout
