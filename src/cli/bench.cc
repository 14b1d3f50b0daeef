// keepout bench: end-to-end throughput, nothing but the loop in the timed part
#include <algorithm>
#include <chrono>
#include <tuple>
#include <memory>
#include <thread>

#include <fmt/format.h>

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
};

// one worker: its own agents and trial, warmed up, then timed for about `seconds`
Count run_case(const Config& cfg, const std::string& a, const std::string& d, std::uint64_t seed, double seconds) {
  Match match(cfg, a, d, seed);
  for (int i = 0; i < 200; ++i) match.run();  // warm-up: tables touched, vectors sized
  Count c;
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
  };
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
      rows.push_back({name, counts[k], rate([](const Count& c) { return double(c.ticks); }),
                      rate([](const Count& c) { return double(c.decisions); }),
                      rate([](const Count& c) { return double(c.trials); }), median(ratio)});
    }
    if (!a.json && !a.csv) fmt::print(stderr, "  {} done\n", name);
  }
  if (a.json) {
    std::string out;
    for (const Row& r : rows)
      out += fmt::format(R"({}{{"case":"{}","threads":{},"env_steps_per_second":{:.0f},"agent_decisions_per_second":{:.0f},"trials_per_second":{:.0f},"speedup":{:.3f}}})",
                         out.empty() ? "" : ",", r.name, r.threads, r.ticks, r.decisions, r.trials, r.speedup);
    fmt::print(R"({{"repeats":{},"seconds":{},"results":[{}]}})" "\n", a.repeats, a.seconds, out);
  } else if (a.csv) {
    fmt::print("case,threads,env_steps_per_second,agent_decisions_per_second,trials_per_second,speedup\n");
    for (const Row& r : rows)
      fmt::print("{},{},{:.0f},{:.0f},{:.0f},{:.3f}\n", r.name, r.threads, r.ticks, r.decisions, r.trials, r.speedup);
  } else {
    fmt::print("{:<20} {:>7} {:>16} {:>20} {:>12} {:>8}\n", "case", "threads", "env steps/s", "agent decisions/s", "trials/s", "speedup");
    for (const Row& r : rows)
      fmt::print("{:<20} {:>7} {:>16.0f} {:>20.0f} {:>12.0f} {:>8.2f}\n", r.name, r.threads, r.ticks, r.decisions, r.trials, r.speedup);
    fmt::print("\nmedians of {} repeats of {} s each; learners learn at every decision; speedup: decisions/s\n"
               "against the 1-thread run beside it (the runs alternate), median over the repeats\n",
               a.repeats, a.seconds);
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
