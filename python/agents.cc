// keepout._keepout's agents and learners: keepout's agents playing a PyEnv,
// the learners over binary features, tiles3 and the matrix-game learners
#include "binding.h"

namespace keepout::binding {

namespace {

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
    check_agent_alone(cfg, name, role, learning);
    const AgentName a = parse_agent_name(name, cfg.game.actions.count);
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

void bind_agents(py::module_& m) {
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

}  // namespace keepout::binding
