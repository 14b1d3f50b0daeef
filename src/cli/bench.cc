// keepout bench: end-to-end throughput, nothing but the loop in the timed part
#include <algorithm>
#include <chrono>
#include <tuple>
#include <memory>
#include <thread>

#include <cerrno>
#include <cstring>

#include <fmt/format.h>
#include <linux/perf_event.h>
#include <nlohmann/json.hpp>
#include <sys/ioctl.h>
#include <sys/syscall.h>
#include <unistd.h>

#include "cli.h"
#include "keepout/learn.h"

namespace keepout::cli {

namespace {

struct BenchArgs {
  ConfigArgs config;
  double seconds = 1.0;
  int repeats = 3;
  bool json = false;
  bool csv = false;
  int threads = 0;
};

struct Count {
  std::int64_t ticks = 0, decisions = 0, trials = 0;
  double seconds = 0.0;
  std::int64_t instructions = -1;  // user-space instructions of the timed part; -1: not counted
};

// the calling thread's user-space instructions, from the kernel's
// perf_event counter, where the kernel and the machine allow it (a VM
// without a virtual PMU, or perf_event_paranoid 3, does not): why() says
class InstructionCounter {
 public:
  InstructionCounter() {
    perf_event_attr attr;
    std::memset(&attr, 0, sizeof attr);
    attr.type = PERF_TYPE_HARDWARE;
    attr.size = sizeof attr;
    attr.config = PERF_COUNT_HW_INSTRUCTIONS;
    attr.disabled = 1;
    attr.exclude_kernel = 1;
    attr.exclude_hv = 1;
    fd_ = static_cast<int>(::syscall(SYS_perf_event_open, &attr, 0, -1, -1, 0));
    if (fd_ < 0) why_ = fmt::format("perf_event_open: {}", std::strerror(errno));
  }
  ~InstructionCounter() {
    if (fd_ >= 0) ::close(fd_);
  }
  InstructionCounter(const InstructionCounter&) = delete;
  InstructionCounter& operator=(const InstructionCounter&) = delete;

  bool ok() const { return fd_ >= 0; }
  const std::string& why() const { return why_; }
  void start() {
    if (fd_ < 0) return;
    ::ioctl(fd_, PERF_EVENT_IOC_RESET, 0);
    ::ioctl(fd_, PERF_EVENT_IOC_ENABLE, 0);
  }
  // the instructions since start(), or -1
  std::int64_t stop() {
    if (fd_ < 0) return -1;
    ::ioctl(fd_, PERF_EVENT_IOC_DISABLE, 0);
    std::uint64_t n = 0;
    if (::read(fd_, &n, sizeof n) != static_cast<ssize_t>(sizeof n)) return -1;
    return static_cast<std::int64_t>(n);
  }

 private:
  int fd_ = -1;
  std::string why_;
};

// one worker: its own agents and trial, warmed up, then timed for about `seconds`
Count run_case(const Config& cfg, const std::string& a, const std::string& d, std::uint64_t seed, double seconds) {
  Match match(cfg, a, d, seed);
  for (int i = 0; i < 200; ++i) match.run();  // warm-up: tables touched, vectors sized
  Count c;
  InstructionCounter counter;
  counter.start();
  const auto t0 = std::chrono::steady_clock::now();
  auto now = t0;
  while (std::chrono::duration<double>(now - t0).count() < seconds) {
    for (int i = 0; i < 100; ++i) {
      const TrialResult& r = match.run();
      c.ticks += r.ticks;
      c.decisions += static_cast<std::int64_t>(r.decisions) * 2;
      ++c.trials;
    }
    now = std::chrono::steady_clock::now();
  }
  c.seconds = std::chrono::duration<double>(now - t0).count();
  c.instructions = counter.stop();
  return c;
}

Count run_threads(const Config& cfg, const std::string& a, const std::string& d, int threads, double seconds) {
  std::vector<Count> counts(static_cast<std::size_t>(threads));
  {
    std::vector<std::jthread> pool;
    for (int t = 0; t < threads; ++t)
      pool.emplace_back([&, t] { counts[static_cast<std::size_t>(t)] = run_case(cfg, a, d, 100 + t, seconds); });
  }
  Count total;
  for (const Count& c : counts) {
    total.ticks += c.ticks;
    total.decisions += c.decisions;
    total.trials += c.trials;
    total.seconds = std::max(total.seconds, c.seconds);
  }
  total.instructions = threads == 1 ? counts[0].instructions : -1;
  return total;
}

int bench(const BenchArgs& a) {
  const Config cfg = a.config.build();
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  // more threads than cores measure the scheduler: each thread's clock starts
  // when it first runs, so the sum over staggered threads overstates the speed
  if (a.threads > cores)
    throw std::invalid_argument(fmt::format("bench: --threads {}: this machine has {} core{}; a speed-up is "
                                            "measured on at most that many threads", a.threads, cores,
                                            cores == 1 ? "" : "s"));
  const int all = a.threads > 0 ? a.threads : cores;
  struct Row {
    std::string name;
    int threads;
    double ticks, decisions, trials;  // per second, median of the repeats
    double speedup;                   // median over repeats of decisions/s against the 1-thread run beside it
    double instructions;              // per decision, median of the repeats (1 thread); < 0: not counted
  };
  const InstructionCounter probe;
  const std::string counted = probe.ok() ? "perf_event: the timed thread's user-space instructions"
                                         : fmt::format("unavailable ({}): no hardware counter here; count with "
                                                       "valgrind --tool=callgrind (docs/PERFORMANCE.md)", probe.why());
  std::vector<Row> rows;
  for (const auto& [name, att, def] : {std::tuple{"random_v_random", "random", "random"},
                                       std::tuple{"grawolf_v_grawolf", "grawolf", "grawolf"}}) {
    // the 1-thread and the all-core runs alternate, so that a busy spell of a
    // shared host hits both halves of a speed-up alike
    std::vector<int> counts = {1};
    if (all > 1) counts.push_back(all);
    std::vector<std::vector<Count>> reps(counts.size());
    for (int r = 0; r < a.repeats; ++r)
      for (std::size_t k = 0; k < counts.size(); ++k) reps[k].push_back(run_threads(cfg, att, def, counts[k], a.seconds));
    auto median = [](std::vector<double> v) {
      std::sort(v.begin(), v.end());
      return v[v.size() / 2];
    };
    for (std::size_t k = 0; k < counts.size(); ++k) {
      auto rate = [&](auto f) {
        std::vector<double> v;
        for (const Count& c : reps[k]) v.push_back(f(c) / c.seconds);
        return median(v);
      };
      std::vector<double> ratio;
      for (int r = 0; r < a.repeats; ++r) {
        const Count& one = reps[0][static_cast<std::size_t>(r)];
        const Count& many = reps[k][static_cast<std::size_t>(r)];
        ratio.push_back((double(many.decisions) / many.seconds) / (double(one.decisions) / one.seconds));
      }
      std::vector<double> per_decision;
      for (const Count& c : reps[k])
        if (c.instructions >= 0 && c.decisions > 0) per_decision.push_back(double(c.instructions) / double(c.decisions));
      rows.push_back({name, counts[k], rate([](const Count& c) { return double(c.ticks); }),
                      rate([](const Count& c) { return double(c.decisions); }),
                      rate([](const Count& c) { return double(c.trials); }), median(ratio),
                      per_decision.empty() ? -1.0 : median(per_decision)});
    }
    if (!a.json && !a.csv) fmt::print(stderr, "  {} done\n", name);
  }
  const auto instr = [](const Row& r, const char* none) {
    return r.instructions < 0 ? std::string(none) : fmt::format("{:.0f}", r.instructions);
  };
  if (a.json) {
    std::string out;
    for (const Row& r : rows)
      out += fmt::format(R"({}{{"case":"{}","threads":{},"env_steps_per_second":{:.0f},"agent_decisions_per_second":{:.0f},"trials_per_second":{:.0f},"speedup":{:.3f},"instructions_per_decision":{}}})",
                         out.empty() ? "" : ",", r.name, r.threads, r.ticks, r.decisions, r.trials, r.speedup,
                         instr(r, "null"));
    fmt::print(R"({{"repeats":{},"seconds":{},"instructions":{},"results":[{}]}})" "\n", a.repeats, a.seconds,
               nlohmann::json(counted).dump(), out);
  } else if (a.csv) {
    fmt::print("case,threads,env_steps_per_second,agent_decisions_per_second,trials_per_second,speedup,"
               "instructions_per_decision\n");
    for (const Row& r : rows)
      fmt::print("{},{},{:.0f},{:.0f},{:.0f},{:.3f},{}\n", r.name, r.threads, r.ticks, r.decisions, r.trials,
                 r.speedup, instr(r, ""));
  } else {
    fmt::print("{:<20} {:>7} {:>16} {:>20} {:>12} {:>8} {:>15}\n", "case", "threads", "env steps/s",
               "agent decisions/s", "trials/s", "speedup", "instr/decision");
    for (const Row& r : rows)
      fmt::print("{:<20} {:>7} {:>16.0f} {:>20.0f} {:>12.0f} {:>8.2f} {:>15}\n", r.name, r.threads, r.ticks,
                 r.decisions, r.trials, r.speedup, instr(r, "-"));
    fmt::print("\nmedians of {} repeats of {} s each; learners learn at every decision; speedup: decisions/s\n"
               "against the 1-thread run beside it (the runs alternate), median over the repeats;\n"
               "instructions a decision (1 thread): {}\n",
               a.repeats, a.seconds, counted);
  }
  return 0;
}

}  // namespace

Action add_bench(CLI::App& app) {
  auto* sub = app.add_subcommand("bench", "end-to-end throughput: physics ticks, decisions and trials per second");
  auto args = std::make_shared<BenchArgs>();
  args->config.add_to(*sub);
  sub->add_option("--seconds", args->seconds, "timed seconds per repeat")->check(CLI::Range(0.05, 600.0))->capture_default_str();
  sub->add_option("--repeats", args->repeats, "repeats; the median is reported")->check(CLI::Range(1, 100))->capture_default_str();
  sub->add_option("--threads", args->threads, "threads for the many-thread case (0: every core; at most the cores)")->check(at_least(0))->capture_default_str();
  sub->add_flag("--json", args->json, "one JSON object");
  sub->add_flag("--csv", args->csv, "CSV rows");
  return [sub, args]() { return sub->parsed() ? bench(*args) : -1; };
}

}  // namespace keepout::cli
