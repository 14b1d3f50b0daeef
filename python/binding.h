// What the binding's files share (python/module.cc, vector_env.cc,
// agents.cc): the argument checks, the one-thread guard, and PyEnv, the
// Python Env, which the agents play. Internal to the Python module.
#pragma once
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

namespace keepout::binding {

using namespace keepout;


// the observation of one agent as numbers: its spec and writer are the
// library's (observation.h)
inline ObservationType obs_kind(const std::string& s) {
  if (const auto t = value_in(kObservationTypeNames, s)) return *t;
  throw std::invalid_argument(fmt::format("obs_type \"{}\": expected \"features\" or \"raw\"", s));
}

// a value as a message quotes it: its repr, cut to 60 characters
inline std::string shown(py::handle v) {
  std::string r = py::repr(v).cast<std::string>();
  return r.size() > 60 ? r.substr(0, 57) + "..." : r;
}

// An integer argument checked as the command line checks its numbers: an int
// (or a numpy integer; not a bool, not a float) in [lo, hi], else TypeError or
// ValueError naming the argument, the value and the range
inline std::uint64_t integer(py::handle v, const char* name, std::uint64_t lo, std::uint64_t hi) {
  if (PyBool_Check(v.ptr()) || !PyIndex_Check(v.ptr()))
    throw py::type_error(fmt::format("{}: {} is a {}; expected an integer in [{}, {}]", name, shown(v),
                                     Py_TYPE(v.ptr())->tp_name, lo, hi));
  const auto i = py::reinterpret_steal<py::int_>(PyNumber_Index(v.ptr()));
  if (!i) throw py::error_already_set();
  if (i < py::int_(lo) || i > py::int_(hi))
    throw py::value_error(fmt::format("{}: {} is out of range; expected an integer in [{}, {}]", name, shown(v), lo, hi));
  return PyLong_AsUnsignedLongLong(i.ptr());
}
inline std::optional<std::uint64_t> seed_of(py::handle v, const char* name = "seed") {
  if (v.is_none()) return std::nullopt;
  return integer(v, name, 0, UINT64_MAX);
}
inline int max_cycles_of(py::handle v) { return static_cast<int>(integer(v, "max_cycles", 0, INT32_MAX)); }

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

inline int obs_size(const GameConfig& g, ObservationType kind, Role role) { return observation_width(g, kind, role); }

inline void write_obs(const Env& env, ObservationType kind, int agent, double* out) {
  write_observation(env, kind, agent, {out, static_cast<std::size_t>(observation_width(env.config(), kind, env.role(agent)))});
}

inline Config build_config(const std::optional<std::string>& path, const std::vector<std::string>& sets) {
  ConfigBuilder b;
  if (path) b.file(*path);
  for (const auto& s : sets) b.set(s);
  return b.build();
}

inline std::uint64_t entropy_seed() {
  std::random_device rd;
  return (static_cast<std::uint64_t>(rd()) << 32) ^ rd();
}

inline Role role_of(const std::string& s) {
  if (const auto role = value_in(kRoleNames, s)) return *role;
  throw std::invalid_argument(fmt::format("role \"{}\": expected \"attacker\" or \"defender\"", s));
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

// the one observation spec (observation.h) as Python sees it: {"names", "low", "high", "scale"}
inline py::dict spec_dict(const ObservationSpec& spec) {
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
}

// the module's parts, each binding its own classes and functions
void bind_vector_env(py::module_& m);
void bind_agents(py::module_& m);
void bind_experiment(py::module_& m);

}  // namespace keepout::binding
