// keepout._keepout.VectorEnv: N games stepped in one call (docs/PYTHON.md)
#include "binding.h"
#include "keepout/env_pool.h"

namespace keepout::binding {

namespace {

// N environments stepped in one call, on numpy arrays: the library's EnvPool
// (env_pool.h) with the arrays' shapes checked, one thread at a time, and the
// GIL released while it steps; a finished game is reset at the next step (its
// start positions from its own stream), as gymnasium's vector environments do
class VectorEnv {
 public:
  VectorEnv(const Config& cfg, int n, const std::string& obs_type, int max_cycles,
            std::vector<std::string> opponents, bool same_step)
      : pool_(cfg, n, obs_kind(obs_type), max_cycles, std::move(opponents), same_step) {}

  int num_envs() const { return pool_.num_envs(); }
  int agents() const { return pool_.agents(); }
  int width() const { return pool_.width(); }

  void reset(std::uint64_t seed, py::array_t<double> obs) {
    InUse use(busy_, "the vector env");
    check(obs, {num_envs(), agents(), width()}, "obs");
    const std::span<double> o(obs.mutable_data(), static_cast<std::size_t>(obs.size()));
    py::gil_scoped_release unlocked;
    pool_.reset(seed, o);
  }

  void step(py::array_t<std::int32_t, py::array::c_style | py::array::forcecast> actions, py::array_t<double> obs,
            py::array_t<double> rewards, py::array_t<bool> terminated, py::array_t<bool> truncated) {
    InUse use(busy_, "the vector env");
    if (!pool_.reset_once()) throw std::logic_error("step: the vector env has not been reset; call reset() first");
    check(actions, {num_envs(), agents()}, "actions");
    check(obs, {num_envs(), agents(), width()}, "obs");
    check(rewards, {num_envs(), agents()}, "rewards");
    check(terminated, {num_envs()}, "terminated");
    check(truncated, {num_envs()}, "truncated");
    const std::span<const std::int32_t> a(actions.data(), static_cast<std::size_t>(actions.size()));
    const std::span<double> o(obs.mutable_data(), static_cast<std::size_t>(obs.size()));
    const std::span<double> r(rewards.mutable_data(), static_cast<std::size_t>(rewards.size()));
    const std::span<bool> te(terminated.mutable_data(), static_cast<std::size_t>(terminated.size()));
    const std::span<bool> tr(truncated.mutable_data(), static_cast<std::size_t>(truncated.size()));
    py::gil_scoped_release unlocked;
    pool_.step(a, o, r, te, tr);
  }

 private:
  static void check(const py::array& a, std::initializer_list<py::ssize_t> shape, const char* name) {
    bool ok = a.ndim() == static_cast<py::ssize_t>(shape.size());
    std::size_t d = 0;
    for (const py::ssize_t s : shape) ok = ok && a.shape(static_cast<py::ssize_t>(d++)) == s;
    if (!ok) throw std::invalid_argument(fmt::format("{}: wrong shape", name));
    if (!(a.flags() & py::array::c_style)) throw std::invalid_argument(fmt::format("{}: expected a C-contiguous array", name));
  }

  EnvPool pool_;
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
