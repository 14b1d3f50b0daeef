#include <algorithm>
#include <array>
#include <charconv>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <type_traits>
#include <utility>
#include <vector>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "bytes.h"
#include "checkpoint_frame.h"
#include "keepout/learn.h"
#include "learners.h"

namespace keepout {

namespace {

// runs a learner's step, naming the agent in a divergence it reports
template <class F>
auto guarded(const LearningAgent& agent, F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const Divergence& e) {
    throw Divergence(fmt::format("agent {} ({}), trial {}: {}", agent.learner().kind_name(),
                                 to_string(agent.role()), agent.trials(), e.what()));
  }
}

double distance_to_segment(Vec2 p, Vec2 a, Vec2 b) {
  const Vec2 ab = b - a;
  const double len2 = norm2(ab);
  const double s = len2 > 0.0 ? std::clamp(dot(p - a, ab) / len2, 0.0, 1.0) : 0.0;
  return distance(p, a + ab * s);
}

constexpr std::array<std::string_view, 8> kAgentNames = {"random", "still", "fixed:K", "heuristic",
                                                         "grawolf", "pg",   "sarsa",   "ckpt:PATH"};

}  // namespace

int HeuristicAgent::choose(const Observation& obs) {
  int best = 0;
  double best_cost = std::numeric_limits<double>::infinity();
  for (std::size_t k = 0; k < obs.nav_points.size(); ++k) {
    const Vec2 p = obs.nav_points[k];
    const double cost = obs.role == Role::kAttacker
                            ? distance(p, obs.target)
                            : distance_to_segment(p, obs.attacker, obs.target);
    if (cost < best_cost) {
      best_cost = cost;
      best = static_cast<int>(k);
    }
  }
  return best;
}

// --- LearningAgent -----------------------------------------------------------

std::string_view to_string(Cooperation c) { return name_in(kCooperationNames, c); }

void TeamLog::post(int member, std::span<const std::uint32_t> s, int a, int t, double reward, double tau,
                   std::span<const std::uint32_t> next, int next_action, bool terminal) {
  if (used_ == entries_.size()) entries_.emplace_back();
  Entry& e = entries_[used_++];
  e.member = member;
  e.s.assign(s.begin(), s.end());
  e.next.assign(next.begin(), next.end());
  e.a = a;
  e.t = t;
  e.next_action = next_action;
  e.reward = reward;
  e.tau = tau;
  e.terminal = terminal;
}

void TeamLog::read(int member, Learner& learner) {
  std::size_t& c = cursor_[static_cast<std::size_t>(member)];
  for (; c < used_; ++c) {
    const Entry& e = entries_[c];
    if (e.member != member) learner.learn_transition(e.s, e.a, e.t, e.reward, e.tau, e.next, e.next_action, e.terminal);
  }
  // everyone has read everything: start the log again (the entries keep their memory)
  if (std::all_of(cursor_.begin(), cursor_.end(), [&](std::size_t k) { return k == used_; })) {
    used_ = 0;
    std::fill(cursor_.begin(), cursor_.end(), 0);
  }
}

LearningAgent::LearningAgent(Role role, const TileConfig& tiles, const LearnerConfig& cfg,
                             int actions, std::unique_ptr<Learner> learner)
    : LearningAgent(role, cfg, std::make_shared<KeepoutTiles>(tiles, actions), std::move(learner)) {}

LearningAgent::LearningAgent(Role role, const LearnerConfig& cfg, std::shared_ptr<KeepoutTiles> tiles,
                             std::shared_ptr<Learner> learner, int episode, std::shared_ptr<TeamLog> log,
                             int member)
    : role_(role),
      cfg_(cfg),
      tiles_(std::move(tiles)),
      learner_(std::move(learner)),
      episode_(episode),
      log_(std::move(log)),
      member_(member) {
  const TileConfig& t = tiles_->config();
  if (learner_->actions() != tiles_->actions() || learner_->features_per_action() != t.tilings ||
      learner_->params() != t.memory_size)
    throw std::invalid_argument("LearningAgent: learner layout does not match the tile coding");
  if (episode_ < 0 || episode_ >= learner_->episodes())
    throw std::invalid_argument("LearningAgent: no such episode in the learner");
  phi_.resize(static_cast<std::size_t>(tiles_->actions() * t.tilings));
  phi_prev_.resize(phi_.size());
}


void LearningAgent::encode(const Observation& obs) {
  if (tiles_->mate_features() == 0)
    tiles_->encode(obs.features, phi_);
  else
    tiles_->encode(obs.features, obs.mate, phi_);
}

int LearningAgent::start(const Observation& obs) {
  if (log_) guarded(*this, [&] { log_->read(member_, *learner_); });
  encode(obs);
  return guarded(*this, [&] { return learner_->start(phi_, episode_); });
}

int LearningAgent::step(double reward, const Observation& obs) {
  if (log_) guarded(*this, [&] { log_->read(member_, *learner_); });
  const int a = learner_->action(episode_), t = learner_->decisions(episode_);
  if (log_) std::swap(phi_, phi_prev_);
  encode(obs);
  const int next = guarded(*this, [&] { return learner_->step(reward, obs.elapsed, phi_, episode_); });
  if (log_ && !learner_->frozen()) log_->post(member_, phi_prev_, a, t, reward, obs.elapsed, phi_, next, false);
  return next;
}

void LearningAgent::end(double reward, const Observation& obs) {
  if (log_ && !learner_->frozen())
    log_->post(member_, phi_, learner_->action(episode_), learner_->decisions(episode_), reward, obs.elapsed, {}, -1,
               true);
  guarded(*this, [&] { learner_->end(reward, obs.elapsed, episode_); });
  ++trials_;
}

// --- factories ---------------------------------------------------------------

std::span<const std::string_view> agent_names() { return kAgentNames; }

std::unique_ptr<Learner> make_learner(Learner::Kind kind, const LearnerConfig& cfg, int actions, int n,
                                      std::uint32_t params, std::uint64_t seed) {
  switch (kind) {
    case Learner::Kind::kGraWolf: return std::make_unique<GraWolf>(cfg, true, actions, n, params, seed);
    case Learner::Kind::kPolicyGradient: return std::make_unique<GraWolf>(cfg, false, actions, n, params, seed);
    case Learner::Kind::kSarsa: return std::make_unique<Sarsa>(cfg, actions, n, params, seed);
  }
  throw std::invalid_argument(fmt::format("unknown learner kind {}", static_cast<int>(kind)));
}

Learner::Kind learner_kind(std::string_view name) {
  if (const auto kind = value_in(kLearnerKindNames, name)) return *kind;
  std::string known;
  for (const auto& [n, k] : kLearnerKindNames) known += (known.empty() ? "" : ", ") + std::string(n);
  throw std::invalid_argument(fmt::format("unknown learner '{}'; known: {}", name, known));
}

AgentName parse_agent_name(std::string_view name, int actions) {
  AgentName a;
  using K = AgentName::Kind;
  if (name == "random") return a;
  if (name == "heuristic") return a.kind = K::kHeuristic, a;
  if (name == "still") return a.kind = K::kStill, a;
  if (name.starts_with("fixed:")) {
    const std::string_view k = name.substr(6);
    const auto [end, ec] = std::from_chars(k.data(), k.data() + k.size(), a.action);
    if (ec != std::errc{} || end != k.data() + k.size() || a.action < 0 || a.action >= actions)
      throw std::invalid_argument(fmt::format("agent '{}': fixed:K takes an action index K in [0, {}) (actions.count)",
                                              name, actions));
    return a.kind = K::kFixed, a;
  }
  if (name.starts_with("ckpt:")) {
    a.path = name.substr(5);
    if (a.path.empty()) throw std::invalid_argument("agent 'ckpt:': expected ckpt:PATH, the path of a checkpoint");
    return a.kind = K::kCheckpoint, a;
  }
  if (const auto kind = value_in(kLearnerKindNames, name)) {
    a.learner = *kind;
    return a.kind = K::kLearner, a;
  }
  throw std::invalid_argument(
      fmt::format("unknown agent '{}'; known agents: {}", name, fmt::join(kAgentNames, ", ")));
}

std::unique_ptr<Agent> make_agent(std::string_view name, Role role, const LearnConfig& cfg,
                                  int actions, std::uint64_t seed) {
  const AgentName a = parse_agent_name(name, actions);
  switch (a.kind) {
    case AgentName::Kind::kRandom: return std::make_unique<RandomAgent>(seed);
    case AgentName::Kind::kHeuristic: return std::make_unique<HeuristicAgent>();
    case AgentName::Kind::kStill: return std::make_unique<StillAgent>();
    case AgentName::Kind::kFixed: return std::make_unique<FixedAgent>(a.action);
    case AgentName::Kind::kLearner: {
      const LearnerConfig& lc = cfg.of(role);
      auto learner = make_learner(a.learner, lc, actions, cfg.tiles.tilings, cfg.tiles.memory_size, seed);
      learner->set_evaluation(cfg.evaluation);
      return std::make_unique<LearningAgent>(role, cfg.tiles, lc, actions, std::move(learner));
    }
    case AgentName::Kind::kCheckpoint: break;
  }
  throw std::invalid_argument(fmt::format("agent '{}': a checkpoint is read by load_agent (experiment.h)", name));
}

std::vector<std::unique_ptr<Agent>> make_team(std::string_view name, Role role, int n, const LearnConfig& cfg,
                                              int actions, std::span<const std::uint64_t> seeds) {
  if (n < 1 || seeds.size() != static_cast<std::size_t>(n))
    throw std::invalid_argument("make_team: one seed per member, at least one member");
  std::vector<std::unique_ptr<Agent>> team;
  const auto learner = value_in(kLearnerKindNames, name);
  const Cooperation coop = cfg.cooperation(role);
  if (!learner || n == 1 || coop == Cooperation::kIndependent) {
    for (int i = 0; i < n; ++i) team.push_back(make_agent(name, role, cfg, actions, seeds[static_cast<std::size_t>(i)]));
    return team;
  }
  const LearnerConfig& lc = cfg.of(role);
  auto new_learner = [&](int i) {
    auto l = std::shared_ptr<Learner>(make_learner(*learner, lc, actions, cfg.tiles.tilings, cfg.tiles.memory_size,
                                                   seeds[static_cast<std::size_t>(i)]));
    l->set_evaluation(cfg.evaluation);
    return l;
  };
  switch (coop) {
    case Cooperation::kShareSensation:
      for (int i = 0; i < n; ++i)
        team.push_back(std::make_unique<LearningAgent>(
            role, lc, std::make_shared<KeepoutTiles>(cfg.tiles, actions, kMateFeatures), new_learner(i)));
      break;
    case Cooperation::kShareEpisodes: {
      auto log = std::make_shared<TeamLog>(n);
      for (int i = 0; i < n; ++i)
        team.push_back(std::make_unique<LearningAgent>(role, lc, std::make_shared<KeepoutTiles>(cfg.tiles, actions),
                                                       new_learner(i), 0, log, i));
      break;
    }
    case Cooperation::kSharePolicy: {
      // one learner and one tile coder (one IHT) for the team, an episode per member
      auto shared = new_learner(0);
      auto tiles = std::make_shared<KeepoutTiles>(cfg.tiles, actions);
      for (int i = 0; i < n; ++i)
        team.push_back(std::make_unique<LearningAgent>(role, lc, tiles, shared, i == 0 ? 0 : shared->add_episode()));
      break;
    }
    case Cooperation::kIndependent: break;
  }
  return team;
}

std::unique_ptr<Agent> make_agent(std::string_view name, std::uint64_t seed, Role role) {
  return make_agent(name, role, LearnConfig{}, ActionConfig{}.count, seed);
}

// --- checkpoints -------------------------------------------------------------

namespace {

// --- learner settings, format 4 on: by name, from the one list ------------------
//
// count (u8), then per setting: name length (u8), name, type ('d' f64, 'b' u8 0/1,
// 'e' u8 enum value), value. A setting the checkpoint does not name keeps its
// default (what checkpoints written before it existed had); a name this keepout
// does not know is an error.

std::size_t enum_values(TraceTau) { return std::size(kTraceTauNames); }
std::size_t enum_values(Exploration) { return std::size(kExplorationNames); }

template <class T>
void put_setting(std::string& out, const T& v) {
  if constexpr (std::is_same_v<T, double>) {
    bytes::put_u8(out, 'd');
    bytes::put_f64(out, v);
  } else if constexpr (std::is_same_v<T, bool>) {
    bytes::put_u8(out, 'b');
    bytes::put_u8(out, v ? 1 : 0);
  } else {
    static_assert(std::is_enum_v<T>, "a learner setting is a double, a bool or an enum");
    bytes::put_u8(out, 'e');
    bytes::put_u8(out, static_cast<std::uint8_t>(v));
  }
}

// every setting (or, for the hash, every one that is not its default: so a new
// setting leaves the hashes of the learners that do not use it as they were)
void put_learner_settings(std::string& out, const LearnerConfig& c, bool hashing = false) {
  using Fields = std::vector<std::pair<std::string_view, std::string>>;
  const auto encoded = [](const LearnerConfig& from) {
    Fields fields;
    visit_learner_settings(from, [&](const auto& setting, const auto& value) {
      std::string v;
      put_setting(v, value);
      fields.emplace_back(setting.name, std::move(v));
    });
    return fields;
  };
  Fields fields = encoded(c);
  if (hashing) {
    const Fields defaults = encoded(LearnerConfig{});
    Fields changed;
    for (std::size_t i = 0; i < fields.size(); ++i)
      if (fields[i].second != defaults[i].second) changed.push_back(std::move(fields[i]));
    fields = std::move(changed);
  }
  bytes::put_u8(out, static_cast<std::uint8_t>(fields.size()));
  for (const auto& [name, value] : fields) {
    bytes::put_u8(out, static_cast<std::uint8_t>(name.size()));
    out.append(name);
    out.append(value);
  }
}

LearnerConfig get_learner_settings(std::string_view& in) {
  LearnerConfig c;
  std::vector<std::string> seen;
  const auto n = bytes::get_u8(in, "learner settings");
  for (unsigned i = 0; i < n; ++i) {
    const auto len = bytes::get_u8(in, "learner settings");
    if (in.size() < len) throw std::runtime_error("truncated: learner settings");
    const std::string name(in.substr(0, len));
    in.remove_prefix(len);
    if (std::find(seen.begin(), seen.end(), name) != seen.end())
      throw std::runtime_error(fmt::format("corrupted: learner setting '{}' twice", name));
    seen.push_back(name);
    const auto type = bytes::get_u8(in, "learner settings");
    bool known = false;
    visit_learner_settings(c, [&](const auto& setting, auto& field) {
      if (setting.name != name) return;
      known = true;
      using T = std::decay_t<decltype(field)>;
      const char want = std::is_same_v<T, double> ? 'd' : std::is_same_v<T, bool> ? 'b' : 'e';
      if (type != static_cast<std::uint8_t>(want))
        throw std::runtime_error(fmt::format("corrupted: learner setting '{}' of type '{}', expected '{}'", name,
                                             static_cast<char>(type), want));
      if constexpr (std::is_same_v<T, double>) {
        field = bytes::get_f64(in, "learner settings");
      } else if constexpr (std::is_same_v<T, bool>) {
        const auto v = bytes::get_u8(in, "learner settings");
        if (v > 1) throw std::runtime_error(fmt::format("corrupted: learner setting '{}' is {}, not 0 or 1", name, v));
        field = v != 0;
      } else {
        const auto v = bytes::get_u8(in, "learner settings");
        if (v >= enum_values(field))
          throw std::runtime_error(fmt::format("corrupted: learner setting '{}' is {}, past its names", name, v));
        field = static_cast<T>(v);
      }
    });
    if (!known)
      throw std::runtime_error(fmt::format("unknown learner setting '{}' (written by a newer keepout?)", name));
  }
  validate(c, "checkpoint learner");
  return c;
}

// --- learner settings of formats 1 to 3: a fixed layout, read only -------------

void put_legacy_learner_config(std::string& out, const LearnerConfig& c, bool hashing) {
  for (double v : {c.gamma, c.lambda, c.alpha, c.alpha_scale, c.alpha_decay_steps, c.delta_win,
                   c.delta_lose, c.beta, c.epsilon, c.temperature})
    bytes::put_f64(out, v);
  bytes::put_u8(out, c.alpha_per_feature ? 1 : 0);
  bytes::put_u8(out, static_cast<std::uint8_t>(c.exploration));
  // version 2; hashed only when not the defaults, so that version 1 hashes still match
  if (hashing && c.actor_gamma_t && c.trace_tau == TraceTau::kCurrent) return;
  bytes::put_u8(out, c.actor_gamma_t ? 1 : 0);
  bytes::put_u8(out, static_cast<std::uint8_t>(c.trace_tau));
}

// version 1 checkpoints predate actor_gamma_t and trace_tau: they had the defaults
LearnerConfig get_legacy_learner_config(std::string_view& in, std::uint32_t version) {
  LearnerConfig c;
  for (double* v : {&c.gamma, &c.lambda, &c.alpha, &c.alpha_scale, &c.alpha_decay_steps,
                    &c.delta_win, &c.delta_lose, &c.beta, &c.epsilon, &c.temperature})
    *v = bytes::get_f64(in, "learner settings");
  c.alpha_per_feature = bytes::get_u8(in, "learner settings") != 0;
  const auto e = bytes::get_u8(in, "learner settings");
  if (e > 1) throw std::runtime_error(fmt::format("unknown exploration {}", e));
  c.exploration = static_cast<Exploration>(e);
  if (version >= 2) {
    c.actor_gamma_t = bytes::get_u8(in, "learner settings") != 0;
    const auto t = bytes::get_u8(in, "learner settings");
    if (t > 1) throw std::runtime_error(fmt::format("unknown trace_tau {}", t));
    c.trace_tau = static_cast<TraceTau>(t);
  }
  validate(c, "checkpoint learner");
  return c;
}

// the tile layout: every setting of visit_tile_settings, in its order
void put_tiles(std::string& out, const TileConfig& t) {
  visit_tile_settings(t, [&](std::string_view, std::string_view, const auto& field) {
    using T = std::decay_t<decltype(field)>;
    if constexpr (std::is_same_v<T, TileMode>)
      bytes::put_u8(out, static_cast<std::uint8_t>(field));
    else if constexpr (std::is_same_v<T, double>)
      bytes::put_f64(out, field);
    else
      bytes::put_u32(out, static_cast<std::uint32_t>(field));
  });
}

TileConfig get_tiles(std::string_view& in) {
  TileConfig t;
  visit_tile_settings(t, [&](std::string_view, std::string_view, auto& field) {
    using T = std::decay_t<decltype(field)>;
    if constexpr (std::is_same_v<T, TileMode>) {
      const auto mode = bytes::get_u8(in, "tile layout");
      if (mode >= std::size(kTileModeNames)) throw std::runtime_error(fmt::format("unknown tile mode {}", mode));
      field = static_cast<TileMode>(mode);
    } else if constexpr (std::is_same_v<T, double>) {
      field = bytes::get_f64(in, "tile layout");
    } else {
      static_assert(std::is_same_v<T, int> || std::is_same_v<T, std::uint32_t>, "a tiles setting of a new type");
      field = static_cast<T>(bytes::get_u32(in, "tile layout"));
    }
  });
  validate(t);
  return t;
}


// FNV-1a, 64 bit, of the kind, K, the layout, the settings as `put_settings`
// writes them for hashing, and the team-mate inputs when not 0
std::uint64_t config_hash(const TileConfig& tiles, const LearnerConfig& cfg, int actions, Learner::Kind kind,
                          int mate_features, void (*put_settings)(std::string&, const LearnerConfig&, bool)) {
  std::string s;
  bytes::put_u8(s, static_cast<std::uint8_t>(kind));
  bytes::put_u32(s, static_cast<std::uint32_t>(actions));
  put_tiles(s, tiles);
  put_settings(s, cfg, true);
  if (mate_features != 0) bytes::put_u8(s, static_cast<std::uint8_t>(mate_features));
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (char c : s) h = (h ^ static_cast<unsigned char>(c)) * 0x100000001b3ULL;
  return h;
}

// the hash of formats 1 to 3, to check what they stored
std::uint64_t legacy_config_hash(const TileConfig& tiles, const LearnerConfig& cfg, int actions, Learner::Kind kind,
                                 int mate_features) {
  return config_hash(tiles, cfg, actions, kind, mate_features, put_legacy_learner_config);
}

}  // namespace

std::uint64_t learner_config_hash(const TileConfig& tiles, const LearnerConfig& cfg, int actions,
                                  Learner::Kind kind, int mate_features) {
  return config_hash(tiles, cfg, actions, kind, mate_features, put_learner_settings);
}

std::string LearningAgent::checkpoint() const { return encode_checkpoint(*this); }

Agent::WolfSteps LearningAgent::wolf_steps() const {
  return learner_->wolf_steps();
}

std::string encode_checkpoint(const LearningAgent& agent) {
  const Learner& l = agent.learner();
  const TileConfig& tiles = agent.tiles().config();
  // tile-coded learners are written as format 5: 6 added only the deep policy
  std::string out = frame::begin(5);
  bytes::put_u8(out, static_cast<std::uint8_t>(checkpoint_kind(l.kind())));
  bytes::put_u8(out, static_cast<std::uint8_t>(agent.role()));
  bytes::put_u32(out, static_cast<std::uint32_t>(l.actions()));
  put_tiles(out, tiles);
  const int mates = agent.tiles().mate_features();
  bytes::put_u64(out, learner_config_hash(tiles, agent.learner_config(), l.actions(), l.kind(), mates));
  put_learner_settings(out, agent.learner_config());
  bytes::put_u64(out, static_cast<std::uint64_t>(agent.trials()));
  bytes::put_u8(out, static_cast<std::uint8_t>(mates));
  l.save(out);
  if (const IndexHashTable* iht = agent.tiles().iht()) {
    bytes::put_u32(out, iht->count());
    for (std::uint32_t i = 0; i < iht->count(); ++i) {
      const auto key = iht->key(i);
      bytes::put_u8(out, static_cast<std::uint8_t>(key.size()));
      for (std::int64_t v : key) bytes::put_u64(out, static_cast<std::uint64_t>(v));
    }
  }
  bytes::put_u32(out, static_cast<std::uint32_t>(agent.game().size()));
  out += agent.game();
  frame::finish(out);
  return out;
}

Checkpoint decode_checkpoint(std::string_view all) {
  const frame::Opened f = frame::open(all);
  const std::uint32_t version = f.version;
  std::string_view in = f.body;
  if (!in.empty() && static_cast<std::uint8_t>(in[0]) == frame::kMlpKind) {
    if (version < frame::kMlpVersion)
      throw std::runtime_error(fmt::format("corrupted: a deep policy in format {} (they are {} on)", version,
                                           frame::kMlpVersion));
    return frame::decode_mlp(in.substr(1));
  }
  const auto kind = learner_of_checkpoint(bytes::get_u8(in, "learner kind"));
  const auto role = bytes::get_u8(in, "role");
  const auto actions = static_cast<int>(bytes::get_u32(in, "actions"));
  if (!kind || role > 1 || actions < 1 || actions > 64)
    throw std::runtime_error("corrupted: learner kind, role or action count out of range");
  const TileConfig tiles = get_tiles(in);
  Checkpoint c;
  c.config_hash = bytes::get_u64(in, "config hash");
  c.learner = version >= 4 ? get_learner_settings(in) : get_legacy_learner_config(in, version);
  const auto trials = bytes::get_u64(in, "trial count");
  const int mates = version >= 3 ? bytes::get_u8(in, "team-mate inputs") : 0;
  if (mates != 0 && mates != kMateFeatures)
    throw std::runtime_error(fmt::format("corrupted: {} team-mate inputs (0 or {})", mates, kMateFeatures));
  const Learner::Kind k = *kind;
  const std::uint64_t hash = learner_config_hash(tiles, c.learner, actions, k, mates);
  if ((version >= 4 ? hash : legacy_config_hash(tiles, c.learner, actions, k, mates)) != c.config_hash)
    throw std::runtime_error("corrupted: the config hash does not match the stored settings");
  c.config_hash = hash;  // what a config is compared with, whatever the format
  auto learner = make_learner(k, c.learner, actions, tiles.tilings, tiles.memory_size, 0);
  learner->load(in);
  c.agent = std::make_unique<LearningAgent>(static_cast<Role>(role), c.learner,
                                            std::make_shared<KeepoutTiles>(tiles, actions, mates), std::move(learner));
  if (IndexHashTable* iht = c.agent->tiles().iht()) {
    const auto count = bytes::get_u32(in, "tile table");
    if (count > iht->size()) throw std::runtime_error("corrupted: more tile-table entries than its size");
    std::array<std::int64_t, kMaxTileCoords> key;
    for (std::uint32_t i = 0; i < count; ++i) {
      const auto len = bytes::get_u8(in, "tile table");
      if (len > kMaxTileCoords) throw std::runtime_error("corrupted: tile-table key too long");
      for (std::size_t j = 0; j < len; ++j) key[j] = static_cast<std::int64_t>(bytes::get_u64(in, "tile table"));
      if (iht->index(std::span(key.data(), len)) != i)
        throw std::runtime_error("corrupted: duplicate tile-table key");
    }
  }
  if (version >= 5) {
    const auto n = bytes::get_u32(in, "game");
    if (n > in.size()) throw std::runtime_error(fmt::format("truncated: a game of {} bytes, {} left", n, in.size()));
    c.agent->set_game(std::string(in.substr(0, n)));
    in.remove_prefix(n);
  }
  if (!in.empty()) throw std::runtime_error(fmt::format("corrupted: {} unread bytes", in.size()));
  c.agent->set_trials(static_cast<std::int64_t>(trials));
  c.agent->learner().set_frozen(true);
  return c;
}

}  // namespace keepout
