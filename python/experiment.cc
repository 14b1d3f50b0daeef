// keepout.experiment's C++ side: a Python learner as a keepout Agent (the
// factory's interface is docs/PYTHON.md's "Your own learner in keepout's
// experiments"), and an experiment job run with such agents beside keepout's
// own, through the library's run_job, as `keepout experiment` runs it.
#include <csignal>
#include <cstdio>

#include "binding.h"

namespace keepout::binding {

namespace {

// Ctrl-C while a job runs: Python's own handler only sets a flag its main
// thread reads, and that thread waits in C++ for the workers; this one is read
// by every Python learner's call and after every run (run_job's interrupt)
std::atomic<bool> g_interrupted{false};
extern "C" void on_interrupt(int) { g_interrupted = true; }

// SIGINT handled so while it lives (from Python's main thread only), as it was after
class InterruptHandler {
 public:
  explicit InterruptHandler(bool install) : installed_(install) {
    g_interrupted = false;
    if (!installed_) return;
    struct sigaction sa {};
    sa.sa_handler = on_interrupt;
    sigemptyset(&sa.sa_mask);
    installed_ = sigaction(SIGINT, &sa, &old_) == 0;
  }
  ~InterruptHandler() {
    if (installed_) sigaction(SIGINT, &old_, nullptr);
  }
  InterruptHandler(const InterruptHandler&) = delete;
  InterruptHandler& operator=(const InterruptHandler&) = delete;

 private:
  bool installed_;
  struct sigaction old_ {};
};

// A Python object behind the Agent interface. Learning, keepout calls its
// start(obs) -> action, step(reward, obs) -> action and end(reward, obs);
// frozen (FrozenPlay: an evaluation), keepout never calls those: it asks
// policy(obs) for the action probabilities and draws the action itself, by
// the evaluation policy (sample, or greedy: uniform among the most probable),
// with a generator of its own seeded from the agent's seed. So a frozen
// learner cannot learn, whatever its code does. Every call holds the GIL; a
// Python exception becomes a std::runtime_error naming the agent and the call.
class PythonAgent final : public Agent {
 public:
  PythonAgent(std::string name, py::object obj, const Config& cfg, Role role, std::uint64_t seed)
      : name_(std::move(name)),
        obj_(std::move(obj)),
        actions_(cfg.game.actions.count),
        spec_(observation_spec(cfg.game, ObservationType::kFeatures, role == Role::kAttacker ? 0 : cfg.game.attackers)),
        rng_(derive_seed(seed, 0x70797468)),  // "pyth": a stream keepout's own agents do not draw
        evaluation_(cfg.learn.evaluation) {}
  ~PythonAgent() override {
    py::gil_scoped_acquire gil;
    obj_ = py::object();
  }

  std::string_view name() const override { return name_; }
  int start(const Observation& obs) override { return frozen_ ? frozen_act(obs) : learn("start", nullptr, obs); }
  int step(double reward, const Observation& obs) override {
    return frozen_ ? frozen_act(obs) : learn("step", &reward, obs);
  }
  void end(double reward, const Observation& obs) override {
    if (frozen_) return;
    call("end", [&] { obj_.attr("end")(reward, features(obs)); });
  }
  bool set_frozen(bool frozen) override {
    frozen_ = frozen;
    return true;
  }
  bool frozen() const override { return frozen_; }
  void set_evaluation(EvalPolicy p) override { evaluation_ = p; }
  EvalPolicy evaluation() const override { return evaluation_; }

 private:
  template <class F>
  void call(const char* what, F&& f) const {
    if (g_interrupted) throw JobInterrupted();
    py::gil_scoped_acquire gil;
    try {
      f();
    } catch (py::error_already_set& e) {
      throw std::runtime_error(fmt::format("agent '{}': {}(): {}", name_, what, e.what()));
    } catch (const py::builtin_exception& e) {  // what keepout found wrong with an answer
      throw std::runtime_error(fmt::format("agent '{}': {}(): {}", name_, what, e.what()));
    }
  }

  // the agent's feature observation, as gym_env(normalize=False) gives it: float64, clipped to its bounds
  py::array_t<double> features(const Observation& obs) const {
    py::array_t<double> x(spec_.width());
    double* p = x.mutable_data();
    write_features(obs, {p, static_cast<std::size_t>(spec_.width())});
    for (int i = 0; i < spec_.width(); ++i) {
      const ObservationField& f = spec_.fields[static_cast<std::size_t>(i)];
      p[i] = std::clamp(p[i], f.low, f.high);
    }
    return x;
  }

  int action_of(py::handle a, const char* what) const {
    if (PyBool_Check(a.ptr()) || !PyIndex_Check(a.ptr()))
      throw py::type_error(fmt::format("{}() returned {}; expected an action index, an integer in [0, {}) (or -1 "
                                       "to stay)", what, shown(a), actions_));
    const auto i = py::reinterpret_steal<py::int_>(PyNumber_Index(a.ptr()));
    if (!i) throw py::error_already_set();
    if (i < py::int_(-1) || i >= py::int_(actions_))
      throw py::value_error(fmt::format("{}() returned {}; expected an action index in [0, {}) or -1 (stay)", what,
                                        shown(a), actions_));
    return i.cast<int>();
  }

  int learn(const char* what, const double* reward, const Observation& obs) {
    int out = kStay;
    call(what, [&] {
      const py::object a = reward ? obj_.attr(what)(*reward, features(obs)) : obj_.attr(what)(features(obs));
      out = action_of(a, what);
    });
    return out;
  }

  int frozen_act(const Observation& obs) {
    std::vector<double>& p = scratch_;
    p.assign(static_cast<std::size_t>(actions_), 0.0);
    call("policy", [&] {
      if (!py::hasattr(obj_, "policy"))
        throw py::type_error("it has no policy(obs); frozen (an evaluation: train-eval's protocol), keepout plays a "
                             "learner by the action probabilities policy(obs) returns (docs/PYTHON.md)");
      const auto got = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(obj_.attr("policy")(
          features(obs)));
      if (!got || got.ndim() != 1 || got.shape(0) != actions_)
        throw py::value_error(fmt::format("policy() returned no {} probabilities, one an action", actions_));
      double sum = 0.0;
      for (int a = 0; a < actions_; ++a) {
        const double v = got.at(a);
        if (!std::isfinite(v) || v < 0.0)
          throw py::value_error(fmt::format("policy() returned {} for action {}; expected a probability", v, a));
        p[static_cast<std::size_t>(a)] = v;
        sum += v;
      }
      if (!(sum > 0.0)) throw py::value_error("policy() returned probabilities that sum to 0");
      for (int a = 0; a < actions_; ++a) p[static_cast<std::size_t>(a)] /= sum;
    });
    if (evaluation_ == EvalPolicy::kGreedy) greedy_ties(p);  // as keepout's learners: uniform among the most probable
    return draw_action(p, rng_);
  }

  std::string name_;
  py::object obj_;
  int actions_;
  ObservationSpec spec_;
  Rng rng_;
  std::vector<double> scratch_;
  bool frozen_ = false;
  EvalPolicy evaluation_;  // frozen: as keepout's learners, the config's learn.evaluation until told
};

// what a factory is given: a dict (docs/PYTHON.md)
py::dict factory_info(const std::string& name, const Config& cfg, Role role, int member, std::uint64_t seed,
                      std::int64_t trials) {
  const ObservationSpec spec =
      observation_spec(cfg.game, ObservationType::kFeatures, role == Role::kAttacker ? member : cfg.game.attackers + member);
  const py::dict fields = spec_dict(spec);
  py::dict d;
  d["name"] = name;
  d["role"] = std::string(to_string(role));
  d["member"] = member;
  d["team"] = role == Role::kAttacker ? cfg.game.attackers : cfg.game.defenders;
  d["seed"] = seed;
  d["actions"] = cfg.game.actions.count;
  d["trials"] = trials;
  d["observation_names"] = fields["names"];
  d["observation_low"] = fields["low"];
  d["observation_high"] = fields["high"];
  d["observation_scale"] = fields["scale"];
  d["config"] = cfg;
  return d;
}

py::dict cell_dict(const Plan& plan, const CellSummary& s) {
  py::dict c;
  const auto [lo, hi] = bounds(s.attacker);
  c["attacker"] = s.cell->attacker;
  c["defender"] = s.cell->defender;
  c["protocol"] = std::string(to_string(s.cell->protocol));
  c["grid"] = s.cell->grid;
  c["runs"] = s.attacker.n;
  c["planned_runs"] = plan.seeds;
  c["trials"] = s.total.trials;
  c["attacker_win_mean"] = s.attacker.mean;
  c["attacker_win_ci95"] = py::make_tuple(lo, hi);
  c["pooled_ci95"] = py::make_tuple(s.pooled.lo, s.pooled.hi);
  if (s.other_evaluation.n > 0) {
    c["evaluation"] = std::string(to_string(s.cell->config.learn.evaluation));
    c["other_evaluation"] = std::string(to_string(other_evaluation(s.cell->config.learn.evaluation)));
    c["other_attacker_win_mean"] = s.other_evaluation.mean;
    c["other_attacker_win_ci95"] = py::make_tuple(bounds(s.other_evaluation).lo, bounds(s.other_evaluation).hi);
  }
  return c;
}

}  // namespace

void bind_experiment(py::module_& m) {
  m.def("run_experiment_job",
        [](const std::string& file, const std::vector<std::string>& configs, const std::vector<std::string>& sets,
           bool quick, bool json, bool resume, const std::string& db, const std::string& shard, int threads,
           const py::dict& factories) {
          auto external = std::make_shared<ExternalAgents>();
          for (const auto& [key, value] : factories) {
            const std::string name = py::str(key);
            if (!py::isinstance<py::function>(value) && !PyCallable_Check(value.ptr()))
              throw py::type_error(fmt::format("agents['{}']: {} is not callable; expected a factory f(info) -> "
                                               "learner", name, shown(value)));
            py::object factory = py::reinterpret_borrow<py::object>(value);
            // the factory is held by the table, which outlives every run; released with the GIL held
            auto held = std::shared_ptr<py::object>(new py::object(std::move(factory)), [](py::object* o) {
              py::gil_scoped_acquire gil;
              delete o;
            });
            (*external)[name].make = [name, held](const Config& cfg, Role role, int member, std::uint64_t seed,
                                                  std::int64_t trials) -> std::unique_ptr<Agent> {
              py::gil_scoped_acquire gil;
              py::object learner;
              try {
                learner = (*held)(factory_info(name, cfg, role, member, seed, trials));
              } catch (py::error_already_set& e) {
                throw std::runtime_error(fmt::format("agent '{}': its factory: {}", name, e.what()));
              }
              for (const char* method : {"start", "step", "end"})
                if (!py::hasattr(learner, method))
                  throw std::runtime_error(fmt::format("agent '{}': its factory returned {}, which has no {}(); a "
                                                       "learner has start(obs), step(reward, obs), end(reward, obs) "
                                                       "and policy(obs) (docs/PYTHON.md)", name, shown(learner), method));
              return std::make_unique<PythonAgent>(name, std::move(learner), cfg, role, seed);
            };
          }
          ExperimentJob job;
          job.file = file;
          job.configs = configs;
          job.sets = sets;
          job.quick = quick;
          job.json = json;
          job.resume = resume;
          job.db = db;
          job.shard = shard;
          job.threads = threads;
          job.external = std::move(external);
          job.interrupt = &g_interrupted;
          JobResult r;
          {
            const bool main_thread =
                py::module_::import("threading").attr("current_thread")().is(
                    py::module_::import("threading").attr("main_thread")());
            const InterruptHandler handler(main_thread);
            try {
              py::gil_scoped_release unlocked;
              r = run_job(job);
            } catch (const JobInterrupted& e) {
              PyErr_SetString(PyExc_KeyboardInterrupt, e.what());
              throw py::error_already_set();
            }
          }
          py::list cells;
          for (const CellSummary& s : r.summary) cells.append(cell_dict(r.plan, s));
          py::dict out;
          out["experiment"] = r.plan.name;
          out["db"] = r.db;
          out["seeds"] = r.plan.seeds;
          out["trials"] = r.plan.trials;
          out["train_trials"] = r.plan.train_trials;
          out["eval_trials"] = r.plan.eval_trials;
          out["cells"] = cells;
          return out;
        },
        py::arg("file"), py::arg("configs"), py::arg("sets"), py::arg("quick"), py::arg("json"), py::arg("resume"),
        py::arg("db"), py::arg("shard"), py::arg("threads"), py::arg("factories"),
        "an experiment run as `keepout experiment` runs it, with the factories' agents beside keepout's own");
  m.def("check_external_name", [](const std::string& n) { check_external_name(n); },
        "raises ValueError when the name cannot name an agent of yours");
}

}  // namespace keepout::binding
