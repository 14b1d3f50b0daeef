// keepout._keepout.VectorEnv: N games stepped in one call (docs/PYTHON.md)
#include "binding.h"

namespace keepout::binding {

namespace {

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
    read_opponents();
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
          const auto& recipe = recipes_[static_cast<std::size_t>(i)];
          const Role role = envs_[e].role(i);
          const int member = role == Role::kAttacker ? i : i - cfg_.game.attackers;
          // made from the recipe: a checkpoint was read and checked once, at construction
          players_[e].push_back(!recipe ? nullptr : recipe->make(match_agent_seed(derive_seed(seed, e), role, member)));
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
    }
  }
  // each opponent's recipe, its checkpoint read once and checked by making it once
  void read_opponents() {
    if (opponents_.empty()) return;
    for (int i = 0; i < agents_; ++i) {
      const std::string& name = opponents_[static_cast<std::size_t>(i)];
      if (name.empty()) {
        recipes_.emplace_back();
        continue;
      }
      recipes_.emplace_back(std::in_place, name, i < cfg_.game.attackers ? Role::kAttacker : Role::kDefender, cfg_);
      (void)recipes_.back()->make(0);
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
  std::vector<std::optional<AgentRecipe>> recipes_;  // per robot: its opponent's, or none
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

}  // namespace

void bind_vector_env(py::module_& m) {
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
}

}  // namespace keepout::binding
