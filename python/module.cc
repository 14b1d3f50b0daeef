// _keepout: the C++ side of the Python module (docs/PYTHON.md). Thin: the
// environment is keepout's Env, the learners are make_learner's and
// LearningAgent, the config is the command line's ConfigBuilder. The Python
// package (python/keepout/) builds the PettingZoo-style API on top of it.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <malloc.h>

#include <atomic>
#include <cmath>
#include <cstring>
#include <fstream>
#include <memory>
#include <optional>
#include <random>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

#include <fmt/format.h>

#include "keepout/experiment.h"
#include "keepout/files.h"
#include "keepout/matrix.h"
#include "keepout/observation.h"
#include "keepout/session_log.h"
#include "keepout/render.h"
#include "keepout/tiles.h"

namespace py = pybind11;
using namespace keepout;

namespace {

// the observation of one agent as numbers: its spec and writer are the
// library's (observation.h)
ObservationType obs_kind(const std::string& s) {
  if (const auto t = value_in(kObservationTypeNames, s)) return *t;
  throw std::invalid_argument(fmt::format("obs_type \"{}\": expected \"features\" or \"raw\"", s));
}

// a value as a message quotes it: its repr, cut to 60 characters
std::string shown(py::handle v) {
  std::string r = py::repr(v).cast<std::string>();
  return r.size() > 60 ? r.substr(0, 57) + "..." : r;
}

// An integer argument checked as the command line checks its numbers: an int
// (or a numpy integer; not a bool, not a float) in [lo, hi], else TypeError or
// ValueError naming the argument, the value and the range
std::uint64_t integer(py::handle v, const char* name, std::uint64_t lo, std::uint64_t hi) {
  if (PyBool_Check(v.ptr()) || !PyIndex_Check(v.ptr()))
    throw py::type_error(fmt::format("{}: {} is a {}; expected an integer in [{}, {}]", name, shown(v),
                                     Py_TYPE(v.ptr())->tp_name, lo, hi));
  const auto i = py::reinterpret_steal<py::int_>(PyNumber_Index(v.ptr()));
  if (!i) throw py::error_already_set();
  if (i < py::int_(lo) || i > py::int_(hi))
    throw py::value_error(fmt::format("{}: {} is out of range; expected an integer in [{}, {}]", name, shown(v), lo, hi));
  return PyLong_AsUnsignedLongLong(i.ptr());
}
std::optional<std::uint64_t> seed_of(py::handle v, const char* name = "seed") {
  if (v.is_none()) return std::nullopt;
  return integer(v, name, 0, UINT64_MAX);
}
int max_cycles_of(py::handle v) { return static_cast<int>(integer(v, "max_cycles", 0, INT32_MAX)); }

// One thread at a time: step releases the GIL, so two Python threads could
// otherwise run one environment at once. A second use while one is under way
// is a RuntimeError (not a wait: a wait holding the GIL could deadlock).
class InUse {
 public:
  explicit InUse(std::atomic<bool>& busy, const char* what) : busy_(busy) {
    if (busy_.exchange(true))
      throw std::runtime_error(fmt::format("{} is in use by another thread: an environment is used by one thread at a "
                                           "time (make one a thread, or lock around it)", what));
  }
  ~InUse() { busy_ = false; }
  InUse(const InUse&) = delete;
  InUse& operator=(const InUse&) = delete;

 private:
  std::atomic<bool>& busy_;
};

int obs_size(const GameConfig& g, ObservationType kind, Role role) { return observation_width(g, kind, role); }

void write_obs(const Env& env, ObservationType kind, int agent, double* out) {
  write_observation(env, kind, agent, {out, static_cast<std::size_t>(observation_width(env.config(), kind, env.role(agent)))});
}

Config build_config(const std::optional<std::string>& path, const std::vector<std::string>& sets) {
  ConfigBuilder b;
  if (path) b.file(*path);
  for (const auto& s : sets) b.set(s);
  return b.build();
}

std::uint64_t entropy_seed() {
  std::random_device rd;
  return (static_cast<std::uint64_t>(rd()) << 32) ^ rd();
}

// An Env with its start generator and its observation layout: what a Python
// environment object holds
class PyEnv {
 public:
  PyEnv(const Config& cfg, const std::string& obs_type, int max_cycles)
      : cfg_(cfg), env_(cfg.game), kind_(obs_kind(obs_type)), start_rng_(derive_seed(entropy_seed(), 0)) {
    env_.set_max_decisions(max_cycles);
    for (int i = 0; i < env_.agents(); ++i) width_ = std::max(width_, obs_size(cfg.game, kind_, env_.role(i)));
    actions_.resize(static_cast<std::size_t>(env_.agents()));
  }

  int agents() const { return env_.agents(); }
  Role role(int i) const { return env_.role(i); }
  int obs_size_of(int i) const { return obs_size(cfg_.game, kind_, env_.role(i)); }

  // seed: start positions from stream 0 of it, as `keepout play --seed` draws them;
  // none: the stream goes on (a fresh one at the first reset)
  void reset(std::optional<std::uint64_t> seed) {
    InUse use(busy_, "the env");
    if (seed) start_rng_ = Rng(derive_seed(*seed, 0));
    env_.reset(start_rng_);
    reset_ = true;
  }

  // one decision period; index -1 stays, -2 heads for points[i] (finite, in the arena)
  void step(const std::vector<int>& index, const std::vector<std::array<double, 2>>& points) {
    InUse use(busy_, "the env");
    require_reset("step");
    if (static_cast<int>(index.size()) != env_.agents())
      throw std::invalid_argument(fmt::format("step: {} actions for {} agents", index.size(), env_.agents()));
    if (!points.empty() && points.size() != index.size())
      throw std::invalid_argument(fmt::format("step: {} points for {} agents", points.size(), env_.agents()));
    if (env_.over()) throw std::logic_error("step: the trial is over; call reset() first");
    const int k = cfg_.game.actions.count;
    const double w = cfg_.game.sim.arena_width_mm, h = cfg_.game.sim.arena_height_mm;
    for (std::size_t i = 0; i < index.size(); ++i) {
      if (index[i] < Agent::kFree || index[i] >= k)
        throw std::invalid_argument(fmt::format("step: agent {}: action {}: expected an action in [0, {}), -1 (stay) "
                                                "or -2 (a point)", i, index[i], k));
      if (index[i] == Agent::kFree) {
        if (points.empty())
          throw std::invalid_argument(fmt::format("step: agent {} heads for a point of its own, but no points were given", i));
        const double x = points[i][0], y = points[i][1];
        if (!std::isfinite(x) || !std::isfinite(y) || x < 0 || x > w || y < 0 || y > h)
          throw std::invalid_argument(fmt::format("step: agent {}: point ({}, {}): expected a point of the arena, "
                                                  "[0, {}] x [0, {}] mm", i, x, y, w, h));
      }
    }
    for (std::size_t i = 0; i < index.size(); ++i) {
      actions_[i].index = index[i];
      actions_[i].point = points.empty() ? Vec2{} : Vec2{points[i][0], points[i][1]};
    }
    py::gil_scoped_release unlocked;
    env_.step(actions_);
  }

  // what reads the world refuses to read one that was never reset
  void require_reset(const char* what) const {
    if (!reset_) throw std::logic_error(fmt::format("{}: the env has not been reset; call reset() first", what));
  }
  std::atomic<bool>& busy() const { return busy_; }

  // every agent's observation, one row each (shorter rows padded with 0)
  py::array_t<double> observations() const {
    InUse use(busy_, "the env");
    require_reset("observations");
    py::array_t<double> out({env_.agents(), width_});
    double* p = out.mutable_data();
    std::fill(p, p + static_cast<std::ptrdiff_t>(env_.agents()) * width_, 0.0);
    for (int i = 0; i < env_.agents(); ++i) write_obs(env_, kind_, i, p + static_cast<std::ptrdiff_t>(i) * width_);
    return out;
  }

  std::vector<double> rewards() const {
    InUse use(busy_, "the env");
    require_reset("rewards");
    std::vector<double> r(static_cast<std::size_t>(env_.agents()));
    for (int i = 0; i < env_.agents(); ++i) r[static_cast<std::size_t>(i)] = env_.reward(i);
    return r;
  }
  std::vector<bool> in_play() const {
    InUse use(busy_, "the env");
    require_reset("in_play");
    std::vector<bool> r(static_cast<std::size_t>(env_.agents()));
    for (int i = 0; i < env_.agents(); ++i) r[static_cast<std::size_t>(i)] = env_.in_play(i);
    return r;
  }

  // the global state: per robot x, y, vx, vy, in play; then the time
  py::array_t<double> state() const {
    InUse use(busy_, "the env");
    require_reset("state");
    const auto& robots = env_.world().robots;
    py::array_t<double> out(static_cast<py::ssize_t>(5 * robots.size() + 1));
    double* p = out.mutable_data();
    for (const Robot& r : robots) {
      *p++ = r.pos.x;
      *p++ = r.pos.y;
      *p++ = r.vel.x;
      *p++ = r.vel.y;
      *p++ = r.impeded ? 0.0 : 1.0;
    }
    *p = env_.world().time_s(cfg_.game.sim);
    return out;
  }

  py::array_t<std::uint8_t> render(double px_per_mm) const {
    InUse use(busy_, "the env");
    require_reset("render");
    if (!std::isfinite(px_per_mm) || px_per_mm <= 0 || px_per_mm > 4)
      throw std::invalid_argument(fmt::format("render: px_per_mm {}: expected a scale in (0, 4]", px_per_mm));
    RenderOptions o;
    o.px_per_mm = px_per_mm;
    o.trails = false;
    Scene s = env_scene(env_);
    const TrialResult& r = env_.result();
    if (env_.over())
      s.status = env_.truncated() ? "truncated" : std::string(to_string(r.outcome));
    Canvas c(canvas_width(s.sim, o), canvas_height(s.sim, o));
    draw(s, o, c);
    py::array_t<std::uint8_t> out({c.height(), c.width(), 3});
    std::uint8_t* dst = out.mutable_data();
    const auto px = c.pixels();
    for (std::size_t i = 0, n = static_cast<std::size_t>(c.width()) * static_cast<std::size_t>(c.height()); i < n; ++i) {
      dst[3 * i] = px[4 * i];
      dst[3 * i + 1] = px[4 * i + 1];
      dst[3 * i + 2] = px[4 * i + 2];
    }
    return out;
  }

  const Env& env() const { return env_; }
  Env& env() { return env_; }
  const Config& config() const { return cfg_; }

 private:
  Config cfg_;
  Env env_;
  ObservationType kind_;
  int width_ = 0;
  Rng start_rng_;
  std::vector<Action> actions_;
  bool reset_ = false;
  mutable std::atomic<bool> busy_{false};
};

// N environments stepped in one call, on numpy arrays: a finished game is
// reset at the next step (its start positions from its own stream), as
// gymnasium's vector environments do
class VectorEnv {
 public:
  // opponents: empty, or a name per robot: "" for a robot the caller drives,
  // else a keepout agent that plays it, frozen (random, still, fixed:K,
  // heuristic, ckpt:PATH), one for each game. same_step: a game that ends is
  // reset in the step that ends it (its start observed at once; rewards and
  // terminated report the end), not at the next.
  VectorEnv(const Config& cfg, int n, const std::string& obs_type, int max_cycles,
            std::vector<std::string> opponents, bool same_step)
      : cfg_(cfg), kind_(obs_kind(obs_type)), agents_(cfg.game.attackers + cfg.game.defenders),
        opponents_(std::move(opponents)), same_step_(same_step) {
    check_opponents();
    Env proto(cfg.game);
    proto.set_max_decisions(max_cycles);
    for (int i = 0; i < agents_; ++i) width_ = std::max(width_, obs_size(cfg.game, kind_, proto.role(i)));
    // what n of them hold, measured on one copy (its heap and itself), and the arrays of a step
    const std::size_t before = ::mallinfo2().uordblks;
    const auto one = std::make_unique<Env>(proto);
    const double per_env = static_cast<double>(::mallinfo2().uordblks - before) +
                           sizeof(Rng) + 8.0 * agents_ * (width_ + 2) + 2;
    check_memory(per_env * n, fmt::format("num_envs {} ({:.0f} bytes a game)", n, per_env));
    envs_.assign(static_cast<std::size_t>(n), proto);
    rngs_.assign(static_cast<std::size_t>(n), Rng(1));
    needs_reset_.assign(static_cast<std::size_t>(n), true);
    actions_.resize(static_cast<std::size_t>(agents_));
    players_.resize(static_cast<std::size_t>(n));
  }

  int num_envs() const { return static_cast<int>(envs_.size()); }
  int agents() const { return agents_; }
  int width() const { return width_; }

  // game e starts as a single Env reset with seed derive_seed(seed, e) does
  void reset(std::uint64_t seed, py::array_t<double> obs) {
    InUse use(busy_, "the vector env");
    check(obs, {num_envs(), agents_, width_}, "obs");
    auto o = obs.mutable_unchecked<3>();
    py::gil_scoped_release unlocked;
    for (std::size_t e = 0; e < envs_.size(); ++e) {
      // game e's opponents seeded from its seed, as keepout play seeds a match's agents
      if (!opponents_.empty()) {
        players_[e].clear();
        for (int i = 0; i < agents_; ++i) {
          const std::string& name = opponents_[static_cast<std::size_t>(i)];
          const Role role = envs_[e].role(i);
          const int member = role == Role::kAttacker ? i : i - cfg_.game.attackers;
          players_[e].push_back(name.empty() ? nullptr
                                             : load_agent(name, role, cfg_,
                                                          match_agent_seed(derive_seed(seed, e), role, member), false));
        }
      }
      rngs_[e] = Rng(derive_seed(derive_seed(seed, e), 0));
      envs_[e].reset(rngs_[e]);
      needs_reset_[e] = false;
      write(e, &o(static_cast<py::ssize_t>(e), 0, 0));
    }
    reset_ = true;
  }

  // actions (N, agents) int32; writes obs (N, agents, width), rewards (N,
  // agents), terminated and truncated (N); an env that ended at the previous
  // step is reset first (its rewards are then 0 and it reports its start)
  void step(py::array_t<std::int32_t, py::array::c_style | py::array::forcecast> actions, py::array_t<double> obs,
            py::array_t<double> rewards, py::array_t<bool> terminated, py::array_t<bool> truncated) {
    InUse use(busy_, "the vector env");
    if (!reset_) throw std::logic_error("step: the vector env has not been reset; call reset() first");
    check(actions, {num_envs(), agents_}, "actions");
    check(obs, {num_envs(), agents_, width_}, "obs");
    check(rewards, {num_envs(), agents_}, "rewards");
    check(terminated, {num_envs()}, "terminated");
    check(truncated, {num_envs()}, "truncated");
    auto a = actions.unchecked<2>();
    auto o = obs.mutable_unchecked<3>();
    auto r = rewards.mutable_unchecked<2>();
    auto te = terminated.mutable_unchecked<1>();
    auto tr = truncated.mutable_unchecked<1>();
    const int k = envs_[0].config().actions.count;
    for (py::ssize_t e = 0; e < num_envs(); ++e)
      for (int i = 0; i < agents_; ++i)
        if (!opponent(i) && (a(e, i) < Agent::kStay || a(e, i) >= k))
          throw std::invalid_argument(fmt::format("actions[{}, {}] = {}: expected an action in [0, {}) or -1 (stay)", e, i, a(e, i), k));
    py::gil_scoped_release unlocked;
    for (std::size_t e = 0; e < envs_.size(); ++e) {
      Env& env = envs_[e];
      const auto ei = static_cast<py::ssize_t>(e);
      if (needs_reset_[e]) {
        env.reset(rngs_[e]);
        needs_reset_[e] = false;
        for (int i = 0; i < agents_; ++i) r(ei, i) = 0.0;
        te(ei) = tr(ei) = false;
      } else {
        const bool first = env.result().decisions == 0;
        for (int i = 0; i < agents_; ++i) {
          Agent* player = opponent(i) ? players_[e][static_cast<std::size_t>(i)].get() : nullptr;
          actions_[static_cast<std::size_t>(i)] =
              player == nullptr ? Action::discrete(a(ei, i))
              : env.in_play(i)  ? Trial::decide(*player, env, i, first)
                                : Action::discrete(Agent::kStay);
        }
        env.step(actions_);
        for (int i = 0; i < agents_; ++i) r(ei, i) = env.reward(i);
        te(ei) = env.terminated();
        tr(ei) = env.truncated() && !env.terminated();
        needs_reset_[e] = env.over();
        if (env.over())
          for (int i = 0; i < agents_; ++i)
            if (opponent(i)) players_[e][static_cast<std::size_t>(i)]->end(env.reward(i), env.observation(i));
        if (env.over() && same_step_) {
          env.reset(rngs_[e]);
          needs_reset_[e] = false;
        }
      }
      write(e, &o(ei, 0, 0));
    }
  }

 private:
  static void check(const py::array& a, std::initializer_list<py::ssize_t> shape, const char* name) {
    bool ok = a.ndim() == static_cast<py::ssize_t>(shape.size());
    std::size_t d = 0;
    for (const py::ssize_t s : shape) ok = ok && a.shape(static_cast<py::ssize_t>(d++)) == s;
    if (!ok) throw std::invalid_argument(fmt::format("{}: wrong shape", name));
    if (!(a.flags() & py::array::c_style)) throw std::invalid_argument(fmt::format("{}: expected a C-contiguous array", name));
  }
  bool opponent(int i) const { return !opponents_.empty() && !opponents_[static_cast<std::size_t>(i)].empty(); }
  // opponents play frozen: a fresh learner in each game would be num_envs learners
  void check_opponents() const {
    if (opponents_.empty()) return;
    if (static_cast<int>(opponents_.size()) != agents_)
      throw std::invalid_argument(fmt::format("opponents: {} names for {} robots", opponents_.size(), agents_));
    for (int i = 0; i < agents_; ++i) {
      const std::string& name = opponents_[static_cast<std::size_t>(i)];
      if (name.empty()) continue;
      const AgentName a = parse_agent_name(name, cfg_.game.actions.count);
      if (a.learner_kind())
        throw std::invalid_argument(fmt::format(
            "opponent '{}' (robot {}): an opponent plays frozen, one in each game; expected random, still, fixed:K, "
            "heuristic or ckpt:PATH (a fresh {} would be num_envs learners)", name, i, name));
      if (a.kind == AgentName::Kind::kCheckpoint) (void)load_agent(name, i < cfg_.game.attackers ? Role::kAttacker : Role::kDefender, cfg_, 0, false);
    }
  }
  void write(std::size_t e, double* out) const {
    std::fill(out, out + static_cast<std::ptrdiff_t>(agents_) * width_, 0.0);
    for (int i = 0; i < agents_; ++i) write_obs(envs_[e], kind_, i, out + static_cast<std::ptrdiff_t>(i) * width_);
  }

  Config cfg_;
  ObservationType kind_;
  int agents_;
  std::vector<std::string> opponents_;
  bool same_step_ = false;
  int width_ = 0;
  std::vector<Env> envs_;
  std::vector<std::vector<std::unique_ptr<Agent>>> players_;  // per game, per robot: its opponent or null
  std::vector<Rng> rngs_;
  std::vector<bool> needs_reset_;
  std::vector<Action> actions_;
  bool reset_ = false;
  mutable std::atomic<bool> busy_{false};
};

// one of keepout's own agents (random, heuristic, a learner, ckpt:PATH)
// playing agent `index` of a PyEnv: act() is its decision in the env's
// current observation (start at a trial's first decision, step after), and
// at a trial's end it hears of it once
class PyAgent {
 public:
  // the agents of a match, built whole (make_match_agents), shared by the PyAgents that play them
  using Members = std::vector<std::unique_ptr<Agent>>;

  // an agent alone, seeded `seed`: not a learner of a team that cooperates,
  // which only the whole team's builder can honour (match_agents)
  PyAgent(const Config& cfg, const std::string& name, Role role, std::uint64_t seed, bool learning) : role_(role) {
    const AgentName a = parse_agent_name(name, cfg.game.actions.count);
    const int team = role == Role::kAttacker ? cfg.game.attackers : cfg.game.defenders;
    const Cooperation coop = cfg.learn.cooperation(role);
    if (team > 1 && coop != Cooperation::kIndependent &&
        (a.kind == AgentName::Kind::kLearner || (a.kind == AgentName::Kind::kCheckpoint && learning)))
      throw std::invalid_argument(fmt::format(
          "agent '{}': the {}s cooperate (cooperation.{} = \"{}\"), which joins the team's learners: build the team "
          "with keepout.match_agents", name, to_string(role), to_string(role), to_string(coop)));
    std::vector<std::unique_ptr<Agent>> one;
    one.push_back(load_agent(name, role, cfg, seed, learning));
    if (learning || a.kind != AgentName::Kind::kCheckpoint) one.back()->set_game(game_text(cfg));
    members_ = std::make_shared<Members>(std::move(one));
  }
  // robot `index` of a match built whole
  PyAgent(std::shared_ptr<Members> members, int index, Role role)
      : members_(std::move(members)), index_(index), role_(role) {}

  int act(const PyEnv& penv, int index) {
    InUse use(penv.busy(), "the env");
    penv.require_reset("act");
    const Env& env = penv.env();
    check(env, index);
    if (env.over()) throw std::logic_error("act: the trial is over; call end() (or reset the env)");
    if (!env.in_play(index)) return Agent::kStay;
    // Trial's decision: start at the trial's first decision, step after it
    // (and start, too, where this agent joins a trial under way)
    const Action a = Trial::decide(agent(), env, index, env.result().decisions == 0 || !started_);
    started_ = true;
    return a.index;
  }
  // where an agent that returned -2 (a point of its own) heads
  std::array<double, 2> free_point() const {
    const Vec2 p = agent().free_point();
    return {p.x, p.y};
  }
  // the trial's end, with its final reward
  void end(const PyEnv& penv, int index) {
    InUse use(penv.busy(), "the env");
    penv.require_reset("end");
    const Env& env = penv.env();
    check(env, index);
    if (!started_) return;
    agent().end(env.reward(index), env.observation(index));
    started_ = false;
  }
  std::string name() const { return std::string(agent().name()); }
  bool save(const std::string& path) const { return save_checkpoint(agent(), path); }
  void set_frozen(bool f) {
    if (!agent().set_frozen(f)) throw std::invalid_argument(fmt::format("agent {} does not learn", agent().name()));
  }
  std::optional<std::vector<double>> last_policy(int actions) const {
    std::vector<double> p(static_cast<std::size_t>(actions));
    if (!agent().last_policy(p)) return std::nullopt;
    return p;
  }

 private:
  void check(const Env& env, int index) const {
    if (index < 0 || index >= env.agents())
      throw std::invalid_argument(fmt::format("agent index {}: the env has {} agents", index, env.agents()));
    if (env.role(index) != role_)
      throw std::invalid_argument(fmt::format("agent index {} is a {}; this agent plays {}", index,
                                              to_string(env.role(index)), to_string(role_)));
  }
  Agent& agent() const { return *(*members_)[static_cast<std::size_t>(index_)]; }
  std::shared_ptr<Members> members_;
  int index_ = 0;  // in members_
  Role role_;
  bool started_ = false;
};

Role role_of(const std::string& s) {
  if (const auto role = value_in(kRoleNames, s)) return *role;
  throw std::invalid_argument(fmt::format("role \"{}\": expected \"attacker\" or \"defender\"", s));
}

std::span<const std::uint32_t> phi_span(const py::array_t<std::uint32_t, py::array::c_style | py::array::forcecast>& a,
                                        const Learner& l) {
  const auto want = static_cast<py::ssize_t>(l.actions() * l.features_per_action());
  if (a.ndim() != 1 || a.shape(0) != want)
    throw std::invalid_argument(fmt::format("phi: expected {} indices ({} actions x {} per action), got shape ({})",
                                            want, l.actions(), l.features_per_action(),
                                            a.ndim() == 1 ? std::to_string(a.shape(0)) : "not one axis"));
  const std::uint32_t* p = a.data();
  for (py::ssize_t i = 0; i < want; ++i)
    if (p[i] >= l.params())
      throw std::invalid_argument(fmt::format("phi[{}] = {}: expected an index below params = {}", i, p[i], l.params()));
  return {p, static_cast<std::size_t>(want)};
}

// A learner with its episode's order checked: start, step..., end. Out of
// order the learner would read the state of an episode that never began.
struct PyLearner {
  std::unique_ptr<Learner> l;
  bool in_episode = false;
  void require_episode(const char* what) const {
    if (!in_episode)
      throw std::logic_error(fmt::format("{}: no episode under way; an episode is start(phi), then step(reward, phi) "
                                         "each decision, then end(reward)", what));
  }
};

struct PyMatrixLearner {
  std::unique_ptr<MatrixLearner> learner;
  Rng rng;
};

using Phi = py::array_t<std::uint32_t, py::array::c_style | py::array::forcecast>;

}  // namespace

PYBIND11_MODULE(_keepout, m) {
  m.doc() = "keepout's C++ core: the Keepout game as an environment, GraWoLF, PG and SARSA(lambda), tiles3";

  static py::exception<ConfigError> config_error(m, "ConfigError", PyExc_ValueError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const ConfigError& e) {
      PyErr_SetString(config_error.ptr(), e.what());
    } catch (const Divergence& e) {
      PyErr_SetString(PyExc_FloatingPointError, e.what());
    }
  });

  m.def("derive_seed", [](py::object seed, py::object stream) {
          return derive_seed(integer(seed, "seed", 0, UINT64_MAX), integer(stream, "stream", 0, UINT64_MAX));
        }, py::arg("seed"), py::arg("stream"),
        "the seed of stream `stream` of a run seeded `seed` (what every keepout command uses)");
  m.def("config_keys", &config_keys, "every dotted key the config files know, in dump order");
  m.def("learner_names", [] {
    std::vector<std::string> out;
    for (const auto& [n, k] : kLearnerKindNames) out.emplace_back(n);
    return out;
  }, "the agent names that are learners (grawolf, pg, sarsa)");

  py::class_<Config>(m, "Config", "a whole keepout config (game, learners, experiment), validated")
      .def_property_readonly("attackers", [](const Config& c) { return c.game.attackers; })
      .def_property_readonly("defenders", [](const Config& c) { return c.game.defenders; })
      .def_property_readonly("actions", [](const Config& c) { return c.game.actions.count; })
      .def_property_readonly("arena_mm", [](const Config& c) {
        return std::array<double, 2>{c.game.sim.arena_width_mm, c.game.sim.arena_height_mm};
      })
      .def_property_readonly("target_mm", [](const Config& c) {
        const Vec2 t = c.game.sim.target();
        return std::array<double, 2>{t.x, t.y};
      })
      .def_property_readonly("max_speed_mm_s", [](const Config& c) {
        return std::array<double, 2>{c.game.sim.attacker.max_speed_mm_s, c.game.sim.defender.max_speed_mm_s};
      }, "the attacker's and the defender's top speeds (attacker.max_speed_mm_s, defender.max_speed_mm_s)")
      .def_property_readonly("tick_s", [](const Config& c) { return c.game.sim.tick_s; })
      .def_property_readonly("decision_period_s", [](const Config& c) { return c.game.sim.decision_period_s; })
      .def_property_readonly("time_limit_s", [](const Config& c) { return c.game.sim.time_limit_s; })
      .def("dump", &dump_config, "the full effective config as TOML");
  m.def("load_config", &build_config, py::arg("path") = std::nullopt, py::arg("sets") = std::vector<std::string>{},
        "a config from the defaults, an optional TOML file, then \"key=value\" overrides (TOML values)");

  py::class_<PyEnv>(m, "Env", "one game of Keepout, a decision at a time")
      .def(py::init([](const Config& c, const std::string& obs, py::object max_cycles) {
             return std::make_unique<PyEnv>(c, obs, max_cycles_of(max_cycles));
           }), py::arg("config"), py::arg("obs_type") = "features", py::arg("max_cycles") = 0)
      .def_property_readonly("num_agents", &PyEnv::agents)
      .def("role", [](const PyEnv& e, int i) {
        if (i < 0 || i >= e.agents()) throw py::index_error(fmt::format("agent {}: the env has {}", i, e.agents()));
        return std::string(to_string(e.role(i)));
      })
      .def("obs_size", &PyEnv::obs_size_of)
      .def("reset", [](PyEnv& e, py::object seed) { e.reset(seed_of(seed)); }, py::arg("seed") = py::none())
      .def("step", &PyEnv::step, py::arg("index"), py::arg("points") = std::vector<std::array<double, 2>>{},
           "one decision period (the GIL released while it runs)")
      .def("observations", &PyEnv::observations)
      .def("rewards", &PyEnv::rewards)
      .def("in_play", &PyEnv::in_play)
      .def("state", &PyEnv::state)
      .def_property_readonly("terminated", [](const PyEnv& e) { return e.env().terminated(); })
      .def_property_readonly("truncated", [](const PyEnv& e) { return e.env().truncated() && !e.env().terminated(); })
      .def_property_readonly("over", [](const PyEnv& e) { return e.env().over(); })
      .def_property_readonly("decisions", [](const PyEnv& e) { return e.env().result().decisions; })
      .def_property_readonly("ticks", [](const PyEnv& e) { return e.env().world().tick; })
      .def_property_readonly("time_s", [](const PyEnv& e) { return e.env().world().time_s(e.config().game.sim); })
      .def_property_readonly("outcome", [](const PyEnv& e) {
        return e.env().terminated() ? std::optional<std::string>(std::string(to_string(e.env().world().outcome)))
                                    : std::nullopt;
      })
      .def("positions", [](const PyEnv& e) {
        std::vector<std::array<double, 2>> p;
        for (const Robot& r : e.env().world().robots) p.push_back({r.pos.x, r.pos.y});
        return p;
      })
      .def("action_line", [](const PyEnv& e, int i) {
        if (i < 0 || i >= e.agents()) throw py::index_error(fmt::format("agent {}: the env has {}", i, e.agents()));
        std::vector<std::array<double, 2>> p;
        for (const Vec2 v : e.env().observation(i).nav_points) p.push_back({v.x, v.y});
        return p;
      }, "where each of the K actions sends agent i now")
      .def("render", &PyEnv::render, py::arg("px_per_mm") = 0.25, "the scene as an RGB array (height, width, 3)")
      .def_property_readonly("config", &PyEnv::config);

  py::class_<VectorEnv>(m, "VectorEnv", "N games stepped in one call")
      .def(py::init([](const Config& c, py::object n, const std::string& obs, py::object max_cycles,
                       std::vector<std::string> opponents, bool same_step) {
             return std::make_unique<VectorEnv>(c, static_cast<int>(integer(n, "num_envs", 1, INT32_MAX)), obs,
                                                max_cycles_of(max_cycles), std::move(opponents), same_step);
           }), py::arg("config"), py::arg("num_envs"), py::arg("obs_type") = "features", py::arg("max_cycles") = 0,
           py::arg("opponents") = std::vector<std::string>{}, py::arg("same_step") = false)
      .def_property_readonly("num_envs", &VectorEnv::num_envs)
      .def_property_readonly("num_agents", &VectorEnv::agents)
      .def_property_readonly("obs_width", &VectorEnv::width)
      .def("reset", [](VectorEnv& v, py::object seed, py::array_t<double> obs) {
        v.reset(integer(seed, "seed", 0, UINT64_MAX), std::move(obs));
      }, py::arg("seed"), py::arg("obs"))
      .def("step", &VectorEnv::step, py::arg("actions"), py::arg("obs"), py::arg("rewards"), py::arg("terminated"),
           py::arg("truncated"));

  // keepout.deep's networks as keepout checkpoints (deep.h): written here, so the format has one encoder
  m.def("save_mlp_checkpoint", [](const std::string& path, const Config& cfg, const std::string& role,
                                  const std::string& algorithm, const std::string& output, double epsilon,
                                  const std::vector<double>& offset, const std::vector<double>& scale,
                                  const std::vector<std::tuple<py::array_t<double, py::array::c_style | py::array::forcecast>,
                                                               py::array_t<double, py::array::c_style | py::array::forcecast>,
                                                               std::string>>& layers,
                                  py::object trials) {
          MlpPolicy p;
          p.role = role_of(role);
          p.actions = cfg.game.actions.count;
          p.algorithm = algorithm;
          const auto out = value_in(kMlpOutputNames, output);
          if (!out) throw std::invalid_argument(fmt::format("output \"{}\": expected \"logits\" or \"q-values\"", output));
          p.output = *out;
          p.epsilon = epsilon;
          p.offset = offset;
          p.scale = scale;
          for (const auto& [w, b, act] : layers) {
            MlpLayer l;
            if (w.ndim() != 2 || b.ndim() != 1) throw std::invalid_argument("layers: expected (weight (out, in), bias (out,), activation)");
            l.outputs = static_cast<int>(w.shape(0));
            l.inputs = static_cast<int>(w.shape(1));
            l.weight.assign(w.data(), w.data() + w.size());
            l.bias.assign(b.data(), b.data() + b.size());
            const auto a = value_in(kMlpActivationNames, act);
            if (!a) throw std::invalid_argument(fmt::format("activation \"{}\": expected none, tanh or relu", act));
            l.activation = *a;
            p.layers.push_back(std::move(l));
          }
          try {
            p.validate();
          } catch (const std::runtime_error& e) {
            throw std::invalid_argument(e.what());
          }
          AtomicFile f(path);
          f.stream() << encode_mlp_checkpoint(p, static_cast<std::int64_t>(integer(trials, "trials", 0, INT64_MAX)),
                                              game_text(cfg));
          f.commit();
        }, py::arg("path"), py::arg("config"), py::arg("role"), py::arg("algorithm"), py::arg("output"),
        py::arg("epsilon"), py::arg("offset"), py::arg("scale"), py::arg("layers"), py::arg("trials"),
        "write a deep policy as a keepout checkpoint (kind mlp) that `keepout play --attacker ckpt:PATH` plays");
  m.def("mlp_outputs", [](const std::string& path, py::array_t<double, py::array::c_style | py::array::forcecast> obs) {
          Checkpoint c = read_checkpoint(path);
          if (!c.deep) throw std::invalid_argument(fmt::format("{}: a {} checkpoint, not a deep policy", path, c.kind()));
          const MlpPolicy& p = c.deep->policy();
          if (obs.ndim() != 2 || obs.shape(1) != p.inputs())
            throw std::invalid_argument(fmt::format("obs: expected shape (n, {}), the network's inputs", p.inputs()));
          py::array_t<double> out({obs.shape(0), static_cast<py::ssize_t>(p.actions)});
          std::vector<double> scratch(2 * static_cast<std::size_t>(p.widest()));
          for (py::ssize_t i = 0; i < obs.shape(0); ++i)
            p.forward({obs.data(i, 0), static_cast<std::size_t>(p.inputs())},
                      {out.mutable_data(i, 0), static_cast<std::size_t>(p.actions)}, scratch);
          return out;
        }, py::arg("path"), py::arg("obs"),
        "a deep checkpoint's network outputs (logits or Q-values), by keepout's own forward pass, one row per observation");
  m.def("play_frozen", [](const Config& config, const std::string& attacker, const std::string& defender,
                          py::object trials, py::object seed, const std::string& policy) {
          // a match played frozen (nothing learns), as an experiment's evaluation plays it
          const auto n = static_cast<std::int64_t>(integer(trials, "trials", 1, INT64_MAX));
          const std::uint64_t s = integer(seed, "seed", 0, UINT64_MAX);
          const auto p = value_in(kEvalPolicyNames, policy);
          if (!p) throw std::invalid_argument(fmt::format("policy \"{}\": expected \"sample\" or \"greedy\"", policy));
          Match match(config, attacker, defender, s, false);
          py::gil_scoped_release unlocked;
          return evaluate_frozen(match, *p, n).attacker_wins;
        }, py::arg("config"), py::arg("attacker"), py::arg("defender"), py::arg("trials"), py::arg("seed"),
        py::arg("policy"), "the attacker's wins in `trials` trials of a match played frozen, learners acting by policy");
  // the one observation spec (observation.h): names, bounds, scales
  auto spec_dict = [](const ObservationSpec& spec) {
    py::list names;
    py::array_t<double> low(spec.width()), high(spec.width()), scale(spec.width());
    for (int i = 0; i < spec.width(); ++i) {
      const ObservationField& f = spec.fields[static_cast<std::size_t>(i)];
      names.append(f.name);
      low.mutable_at(i) = f.low;
      high.mutable_at(i) = f.high;
      scale.mutable_at(i) = f.scale;
    }
    py::dict d;
    d["names"] = names;
    d["low"] = low;
    d["high"] = high;
    d["scale"] = scale;
    return d;
  };
  m.def("observation_spec", [spec_dict](const Config& c, const std::string& obs_type, py::object agent) {
          const int n = c.game.attackers + c.game.defenders;
          return spec_dict(observation_spec(c.game, obs_kind(obs_type), static_cast<int>(integer(agent, "agent", 0, n - 1))));
        }, py::arg("config"), py::arg("obs_type"), py::arg("agent"),
        "agent i's observation in the game: {names, low, high, scale}, in the order written (observation.h)");
  m.def("feature_spec", [spec_dict](const Config& c, const std::string& role, bool mate) {
          return spec_dict(feature_spec(c.game, role_of(role), mate));
        }, py::arg("config"), py::arg("role"), py::arg("mate"),
        "the features of a robot of `role`, with a team-mate's four or without: {names, low, high, scale}");
  // the session record (session_log.h): a robot session's log read back as keepout fit reads it
  m.def("read_session_log", [](const std::string& path) {
          std::ifstream in(path, std::ios::binary);
          if (!in) throw std::runtime_error(fmt::format("{}: cannot open the log", path));
          py::list out;
          std::string line;
          auto point = [](Vec2 v) { return py::make_tuple(v.x, v.y); };
          for (int n = 1; read_bounded_line(in, line, kMaxLineBytes, fmt::format("{}:{}", path, n)); ++n) {
            if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
            SessionLine l;
            try {
              l = decode_session_line(line);
            } catch (const std::invalid_argument& e) {
              throw std::invalid_argument(fmt::format("{}:{}: {}", path, n, e.what()));
            }
            py::dict d;
            d["event"] = l.event;
            if (l.kind == SessionLine::Kind::kDecision) {
              d["trial"] = l.decision.trial;
              d["t"] = l.decision.t;
              py::list robots;
              for (const LoggedRobot& r : l.decision.robots) {
                py::dict rd;
                if (r.marker) rd["marker"] = *r.marker;
                if (r.team) rd["team"] = *r.team;
                if (r.id) rd["id"] = *r.id;
                rd["role"] = std::string(to_string(r.role));
                rd["pos"] = point(r.pos);
                rd["vel"] = point(r.vel);
                rd["heading"] = r.heading ? py::cast(*r.heading) : py::none();
                rd["action"] = r.action;
                rd["nav"] = point(r.nav);
                rd["ref"] = r.ref ? py::object(point(*r.ref)) : py::none();
                rd["impeded"] = r.impeded;
                robots.append(rd);
              }
              d["robots"] = robots;
            } else if (l.kind == SessionLine::Kind::kTrial) {
              d["trial"] = l.trial.trial;
              if (!l.trial.aborted.empty()) {
                d["aborted"] = l.trial.aborted;
              } else {
                d["outcome"] = std::string(to_string(l.trial.outcome));
                d["duration_s"] = l.trial.duration_s;
                d["decisions"] = l.trial.decisions;
              }
            } else {
              continue;  // other events: calibration, refused input
            }
            out.append(d);
          }
          return out;
        }, py::arg("path"),
        "a robot session's log (keepout robot --log): its decision and trial records, as dicts, in order");
  m.def("checkpoint_kind", [](const std::string& path) { return std::string(read_checkpoint(path).kind()); },
        py::arg("path"), "what a checkpoint holds: grawolf, pg, sarsa, ppo or dqn");

  py::class_<PyAgent>(m, "Agent", "one of keepout's agents (random, still, fixed:K, heuristic, grawolf, pg, sarsa, ckpt:PATH)")
      .def(py::init([](const Config& c, const std::string& name, const std::string& role, py::object seed,
                       bool learning) {
             return PyAgent(c, name, role_of(role), integer(seed, "seed", 0, UINT64_MAX), learning);
           }),
           py::arg("config"), py::arg("name"), py::arg("role"), py::arg("seed"), py::arg("learning") = true)
      .def("act", &PyAgent::act, py::arg("env"), py::arg("index"))
      .def("end", &PyAgent::end, py::arg("env"), py::arg("index"))
      .def("free_point", &PyAgent::free_point)
      .def_property_readonly("name", &PyAgent::name)
      .def("save", &PyAgent::save, py::arg("path"), "write a checkpoint that `keepout play --attacker ckpt:PATH` reads")
      .def("set_frozen", &PyAgent::set_frozen)
      .def("last_policy", &PyAgent::last_policy, py::arg("actions"));

  m.def("match_agents", [](const Config& c, const std::vector<std::string>& names, py::object seed, bool learning) {
          // every member of the match as keepout play builds it: teams whole, cooperation.* applied
          auto members = std::make_shared<PyAgent::Members>(
              make_match_agents(c, names, integer(seed, "seed", 0, UINT64_MAX), learning));
          std::vector<PyAgent> out;
          for (std::size_t i = 0; i < members->size(); ++i)
            out.emplace_back(members, static_cast<int>(i),
                             static_cast<int>(i) < c.game.attackers ? Role::kAttacker : Role::kDefender);
          return out;
        }, py::arg("config"), py::arg("names"), py::arg("seed"), py::arg("learning") = true,
        "the agents of a match, one name per agent (attackers first), as keepout play builds them");

  py::class_<PyLearner>(m, "Learner", "GraWoLF, PG or SARSA(lambda) over binary features: phi holds each action's indices")
      .def(py::init([](const std::string& kind, py::object actions, py::object n, py::object params, py::object seed,
                       const std::vector<std::string>& settings) {
             ConfigBuilder b;
             for (const auto& s : settings) b.set("learner.attacker." + s);
             const Config c = b.build();
             const auto k = static_cast<int>(integer(actions, "actions", 1, 64));
             const auto per = static_cast<int>(integer(n, "features_per_action", 1, 1024));
             // as tiles.memory_size: a learner keeps several vectors of this many doubles
             const auto size = static_cast<std::uint32_t>(integer(params, "params", 1, 1u << 26));
             return PyLearner{make_learner(learner_kind(kind), c.learn.attacker, k, per, size, integer(seed, "seed", 0, UINT64_MAX))};
           }),
           py::arg("kind"), py::arg("actions"), py::arg("features_per_action"), py::arg("params"), py::arg("seed"),
           py::arg("settings") = std::vector<std::string>{})
      .def_property_readonly("kind", [](const PyLearner& l) { return std::string(l.l->kind_name()); })
      .def_property_readonly("actions", [](const PyLearner& l) { return l.l->actions(); })
      .def_property_readonly("features_per_action", [](const PyLearner& l) { return l.l->features_per_action(); })
      .def_property_readonly("params", [](const PyLearner& l) { return l.l->params(); })
      .def_property_readonly("updates", [](const PyLearner& l) { return l.l->updates(); })
      .def_property_readonly("in_episode", [](const PyLearner& l) { return l.in_episode; },
                             "True between start() and end()")
      .def_property("frozen", [](const PyLearner& l) { return l.l->frozen(); },
                    [](PyLearner& l, bool f) { l.l->set_frozen(f); })
      .def("start", [](PyLearner& l, const Phi& phi) {
        const int a = l.l->start(phi_span(phi, *l.l));
        l.in_episode = true;
        return a;
      }, py::arg("phi"), "an episode's first decision (a start while one is under way abandons it)")
      .def("step", [](PyLearner& l, double reward, const Phi& phi, double tau) {
             l.require_episode("step");
             if (!std::isfinite(reward)) throw std::invalid_argument(fmt::format("step: reward {}: not finite", reward));
             if (!std::isfinite(tau) || tau <= 0)
               throw std::invalid_argument(fmt::format("step: tau {}: expected a positive duration", tau));
             return l.l->step(reward, tau, phi_span(phi, *l.l));
           }, py::arg("reward"), py::arg("phi"), py::arg("tau") = 1.0)
      .def("end", [](PyLearner& l, double reward, double tau) {
        l.require_episode("end");
        if (!std::isfinite(reward)) throw std::invalid_argument(fmt::format("end: reward {}: not finite", reward));
        if (!std::isfinite(tau) || tau <= 0)
          throw std::invalid_argument(fmt::format("end: tau {}: expected a positive duration", tau));
        l.l->end(reward, tau);
        l.in_episode = false;
      }, py::arg("reward"), py::arg("tau") = 1.0)
      .def("policy", [](const PyLearner& l, const Phi& phi) {
        std::vector<double> p(static_cast<std::size_t>(l.l->actions()));
        l.l->policy(phi_span(phi, *l.l), p);
        return p;
      }, py::arg("phi"))
      .def("q_values", [](const PyLearner& l, const Phi& phi) {
        std::vector<double> q(static_cast<std::size_t>(l.l->actions()));
        l.l->q_values(phi_span(phi, *l.l), q);
        return q;
      }, py::arg("phi"))
      .def("wolf_steps", [](const PyLearner& l) {
        const auto w = l.l->wolf_steps();
        return std::pair<std::int64_t, std::int64_t>(w.winning, w.judged);
      }, "(winning, judged): the learning steps WoLF judged winning, of all it judged")
      .def("save", [](const PyLearner& l) {
        std::string s;
        l.l->save(s);
        return py::bytes(s);
      }, "the learnable state as bytes")
      .def("load", [](PyLearner& l, const py::bytes& b) {
        const std::string s = b;
        std::string_view v = s;
        l.l->load(v);
        if (!v.empty()) throw std::runtime_error(fmt::format("load: {} bytes left over after the learner's state", v.size()));
        l.in_episode = false;
      }, py::arg("data"), "the state save() gave; an episode under way is abandoned");

  py::class_<IndexHashTable>(m, "IndexHashTable", "tiles3's IHT: coordinate tuples to indices in [0, size)")
      .def(py::init([](py::object size) {
             const auto n = static_cast<std::uint32_t>(integer(size, "size", 1, UINT32_MAX));
             check_memory(IndexHashTable::bytes_for(n), fmt::format("IndexHashTable({})", n));
             return std::make_unique<IndexHashTable>(n);
           }), py::arg("size"))
      .def_property_readonly("size", &IndexHashTable::size)
      .def("count", &IndexHashTable::count)
      .def("full", &IndexHashTable::full)
      .def_property_readonly("overfull_count", &IndexHashTable::overfull_count);
  m.def("tiles", [](IndexHashTable& iht, int n, const std::vector<double>& floats, const std::vector<std::int64_t>& ints) {
          std::vector<std::uint32_t> out(static_cast<std::size_t>(std::max(n, 0)));
          tiles(iht, n, floats, ints, out);
          return out;
        }, py::arg("iht"), py::arg("num_tilings"), py::arg("floats"), py::arg("ints") = std::vector<std::int64_t>{},
        "tiles3's tiles(iht, numtilings, floats, ints)");
  m.def("tiles_wrap", [](IndexHashTable& iht, int n, const std::vector<double>& floats, const std::vector<int>& wrap,
                         const std::vector<std::int64_t>& ints) {
          std::vector<std::uint32_t> out(static_cast<std::size_t>(std::max(n, 0)));
          tiles_wrap(iht, n, floats, wrap, ints, out);
          return out;
        }, py::arg("iht"), py::arg("num_tilings"), py::arg("floats"), py::arg("wrap_widths"),
        py::arg("ints") = std::vector<std::int64_t>{}, "tiles3's tileswrap(iht, numtilings, floats, wrapwidths, ints)");
  m.def("tiles_hashed", [](std::uint32_t size, int n, const std::vector<double>& floats, const std::vector<int>& wrap,
                           const std::vector<std::int64_t>& ints) {
          std::vector<std::uint32_t> out(static_cast<std::size_t>(std::max(n, 0)));
          tiles_hashed(size, n, floats, wrap, ints, out);
          return out;
        }, py::arg("size"), py::arg("num_tilings"), py::arg("floats"), py::arg("wrap_widths") = std::vector<int>{},
        py::arg("ints") = std::vector<std::int64_t>{}, "keepout's fast mode: the coordinates hashed into [0, size)");

  py::class_<PyMatrixLearner>(m, "MatrixLearner", "a learner of a repeated two-player matrix game, with its own generator")
      .def(py::init([](const std::string& kind, const std::string& game, bool row, py::object seed_arg) {
             const MatrixGame& g = matrix_game(game);
             const std::uint64_t seed = integer(seed_arg, "seed", 0, UINT64_MAX);
             return PyMatrixLearner{make_matrix_learner(kind, g, row, default_matrix_config(kind), seed),
                                    Rng(derive_seed(seed, 1))};
           }),
           py::arg("kind"), py::arg("game"), py::arg("row_player"), py::arg("seed"))
      .def_property_readonly("name", [](const PyMatrixLearner& l) { return std::string(l.learner->name()); })
      .def("policy", [](const PyMatrixLearner& l) {
        const auto p = l.learner->policy();
        return std::vector<double>(p.begin(), p.end());
      })
      .def("choose", [](PyMatrixLearner& l) { return l.learner->choose(l.rng); }, "this round's action")
      .def("learn", [](PyMatrixLearner& l, int a, double reward, const std::vector<double>& expected) {
        const std::size_t k = l.learner->policy().size();
        if (a < 0 || a >= static_cast<int>(k)) throw std::invalid_argument(fmt::format("action {}: expected [0, {})", a, k));
        if (expected.size() != k)
          throw std::invalid_argument(fmt::format("expected: {} values for {} actions", expected.size(), k));
        l.learner->learn(a, reward, expected);
      }, py::arg("action"), py::arg("reward"), py::arg("expected"),
         "after a round: its action, its reward, and what each action would have earned in expectation");
  m.def("matrix_game_names", [] {
    std::vector<std::string> v;
    for (auto n : matrix_game_names()) v.emplace_back(n);
    return v;
  });
  m.def("matrix_payoffs", [](const std::string& name) {
    const MatrixGame& g = matrix_game(name);
    return py::make_tuple(g.rows, g.cols, g.row_payoff, g.col_payoff, g.row_nash, g.col_nash);
  }, py::arg("game"), "(rows, cols, row payoffs, column payoffs, row equilibrium, column equilibrium), row-major");
  m.def("matrix_learner_names", [] {
    std::vector<std::string> v;
    for (auto n : matrix_learner_names()) v.emplace_back(n);
    return v;
  });
}
