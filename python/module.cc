// _keepout: the C++ side of the Python module (docs/PYTHON.md). Thin: the
// environment is keepout's Env, the learners are make_learner's and
// LearningAgent, the config is the command line's ConfigBuilder. The Python
// package (python/keepout/) builds the PettingZoo-style API on top of it.
#include "binding.h"

using namespace keepout;
using namespace keepout::binding;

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
  m.def("wilson", [](py::object k, py::object n) {
          const auto trials = static_cast<std::int64_t>(integer(n, "n", 1, INT64_MAX));
          const Interval i = wilson(static_cast<std::int64_t>(integer(k, "successes", 0, static_cast<std::uint64_t>(trials))),
                                    trials);
          return py::make_tuple(i.lo, i.hi);
        }, py::arg("successes"), py::arg("n"), "the 95% Wilson interval of successes in n (keepout's stats.h)");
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
      .def_property_readonly("evaluation", [](const Config& c) { return std::string(to_string(c.learn.evaluation)); },
                             "how frozen learners act (evaluation.policy): \"sample\" or \"greedy\"")
      .def("dump", &dump_config, "the full effective config as TOML")
      // pickled as its dump, rebuilt through the config builder (the same checks)
      .def(py::pickle([](const Config& c) { return py::make_tuple(dump_config(c)); },
                      [](const py::tuple& t) {
                        if (t.size() != 1) throw std::runtime_error("a pickled Config is one TOML text");
                        ConfigBuilder b;
                        b.text(t[0].cast<std::string>(), "<pickled config>");
                        return b.build();
                      }))
      .def("__deepcopy__", [](const Config& c, const py::dict&) { return Config(c); }, py::arg("memo"))
      .def("__copy__", [](const Config& c) { return Config(c); });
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

  bind_vector_env(m);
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
  // the one observation spec (observation.h): names, bounds, scales (spec_dict, binding.h)
  m.def("observation_spec", [](const Config& c, const std::string& obs_type, py::object agent) {
          const int n = c.game.attackers + c.game.defenders;
          return spec_dict(observation_spec(c.game, obs_kind(obs_type), static_cast<int>(integer(agent, "agent", 0, n - 1))));
        }, py::arg("config"), py::arg("obs_type"), py::arg("agent"),
        "agent i's observation in the game: {names, low, high, scale}, in the order written (observation.h)");
  m.def("feature_spec", [](const Config& c, const std::string& role, bool mate) {
          return spec_dict(feature_spec(c.game, role_of(role), mate));
        }, py::arg("config"), py::arg("role"), py::arg("mate"),
        "the features of a robot of `role`, with a team-mate's four or without: {names, low, high, scale}");
  // the session record (session_log.h): a robot session's log read back as keepout fit reads it
  m.def("read_session_log", [](const std::string& path) {
          py::list out;
          auto point = [](Vec2 v) { return py::make_tuple(v.x, v.y); };
          for (const SessionLine& l : read_session_log(path)) {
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
            } else {
              d["trial"] = l.trial.trial;
              if (!l.trial.aborted.empty()) {
                d["aborted"] = l.trial.aborted;
              } else {
                d["outcome"] = std::string(to_string(l.trial.outcome));
                d["duration_s"] = l.trial.duration_s;
                d["decisions"] = l.trial.decisions;
              }
            }
            out.append(d);
          }
          return out;
        }, py::arg("path"),
        "a robot session's log (keepout robot --log): its decision and trial records, as dicts, in order");
  m.def("checkpoint_kind", [](const std::string& path) { return std::string(read_checkpoint(path).kind()); },
        py::arg("path"), "what a checkpoint holds: grawolf, pg, sarsa, ppo or dqn");

  bind_agents(m);
  bind_experiment(m);
}
