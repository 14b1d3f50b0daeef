// keepout train: learn for many trials, print the learning curve, save checkpoints
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <filesystem>
#include <memory>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "cli.h"
#include "keepout/learn.h"

namespace keepout::cli {

namespace {

struct TrainArgs {
  ConfigArgs config;
  std::string attacker = "grawolf";
  std::string defender = "random";
  std::int64_t trials = 20000;
  std::int64_t block = 1000;
  std::uint64_t seed = 1;
  std::string save;
  std::int64_t eval = 0;  // frozen trials under each evaluation policy at every point of the curve
  bool json = false;
};

// the share of learning steps WoLF judged winning between two counts, NaN when
// no step was judged (an agent without WoLF's judgement judges none)
using WinningSteps = Agent::WolfSteps;
WinningSteps winning_steps(const Agent* l) { return l ? l->wolf_steps() : WinningSteps{}; }
double share(const WinningSteps& now, const WinningSteps& then) {
  const std::int64_t n = now.judged - then.judged;
  return n > 0 ? static_cast<double>(now.winning - then.winning) / static_cast<double>(n)
               : std::numeric_limits<double>::quiet_NaN();
}

// DIR/curve.csv of train --save: a row a point of the curve, the columns keepout.deep's curve.csv shares
// (keepout plot draws either); rewritten whole, atomically, at every point, so
// that an interrupted training keeps the points it played
constexpr const char* kCurveHeader =
    "block,trials,block_trials,attacker_wins,attacker_win_fraction,ci95_lo,ci95_hi,seconds";

void write_curve(const std::string& path, const std::string& rows, bool eval) {
  AtomicFile f(path);
  f.stream() << kCurveHeader << (eval ? ",frozen_sample,frozen_greedy" : "") << "\n" << rows;
  f.commit();
}

int train(const TrainArgs& a) {
  const Config cfg = a.config.build();
  Match match(cfg, a.attacker, a.defender, a.seed, true);
  // the agents that learn (set_frozen(false) says whether an agent learns at all)
  std::array<Agent*, 2> learners = {&match.attacker(), &match.defender()};
  for (Agent*& l : learners)
    if (!l->set_frozen(false)) l = nullptr;
  if (learners[0] == nullptr && learners[1] == nullptr)
    throw std::invalid_argument("keepout train: neither agent learns (use grawolf, pg, sarsa or ckpt:PATH)");
  // a --save that cannot be written fails now, not after the training
  if (!a.save.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(a.save, ec);
    if (ec) throw std::runtime_error(fmt::format("--save {}: cannot create the folder: {}", a.save, ec.message()));
    for (int r = 0; r < 2; ++r)
      if (learners[static_cast<std::size_t>(r)])
        AtomicFile((std::filesystem::path(a.save) / (std::string(to_string(static_cast<Role>(r))) + ".ckpt")).string());
  }

  if (!a.json)
    fmt::print("keepout train: attacker {} v defender {}, {} trials in blocks of {}, seed {}\n\n"
               "{:>8} {:>9}  {:<16} {:>10}\n",
               a.attacker, a.defender, a.trials, a.block, a.seed, "trials", "attacker", "95% interval",
               "mean trial");
  nlohmann::ordered_json curve = nlohmann::ordered_json::array();
  const std::string curve_csv = a.save.empty() ? "" : (std::filesystem::path(a.save) / "curve.csv").string();
  std::string curve_rows;
  std::int64_t points = 0;
  // the curve's seconds are training's: its frozen evaluations left out (as keepout.deep's)
  double eval_seconds = 0.0;
  const auto started = std::chrono::steady_clock::now();
  WinTable block;
  std::array<WinningSteps, 2> judged = {winning_steps(learners[0]), winning_steps(learners[1])};
  for (std::int64_t i = 1; i <= a.trials; ++i) {
    block.add(match.run());
    if (block.trials < a.block && i < a.trials) continue;
    const Interval ci = wilson(block.attacker_wins, block.trials);
    const double f = block.fraction(block.attacker_wins);
    const std::array<WinningSteps, 2> now = {winning_steps(learners[0]), winning_steps(learners[1])};
    const double wa = share(now[0], judged[0]), wd = share(now[1], judged[1]);
    judged = now;
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count() - eval_seconds;
    std::array<WinTable, 2> frozen;  // sample, greedy
    if (a.eval > 0) {
      const auto t0 = std::chrono::steady_clock::now();
      for (EvalPolicy p : {EvalPolicy::kSample, EvalPolicy::kGreedy})
        frozen[static_cast<std::size_t>(p)] = evaluate_frozen(match, p, a.eval);
      eval_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }
    if (!curve_csv.empty()) {
      curve_rows += fmt::format("{},{},{},{},{:.6g},{:.6g},{:.6g},{:.6g}", ++points, i, block.trials,
                                block.attacker_wins, f, ci.lo, ci.hi, seconds);
      if (a.eval > 0)
        curve_rows += fmt::format(",{:.6g},{:.6g}", frozen[0].fraction(frozen[0].attacker_wins),
                                  frozen[1].fraction(frozen[1].attacker_wins));
      curve_rows += '\n';
      write_curve(curve_csv, curve_rows, a.eval > 0);
    }
    if (a.json) {
      // a share of no judged steps is NaN, which JSON writes as null
      nlohmann::ordered_json point = {{"trials", i},
                                      {"block_trials", block.trials},
                                      {"attacker_wins", block.attacker_wins},
                                      {"attacker_wins_fraction", f},
                                      {"attacker_wins_ci95", {ci.lo, ci.hi}},
                                      {"mean_trial_seconds", block.mean_trial_seconds()},
                                      {"winning_steps", {wa, wd}}};
      if (a.eval > 0) {
        point["frozen_sample"] = frozen[0].fraction(frozen[0].attacker_wins);
        point["frozen_greedy"] = frozen[1].fraction(frozen[1].attacker_wins);
      }
      curve.push_back(std::move(point));
    } else {
      std::string extra;
      if (a.eval > 0)
        extra += fmt::format("   frozen: sample {:.3f}, greedy {:.3f}", frozen[0].fraction(frozen[0].attacker_wins),
                             frozen[1].fraction(frozen[1].attacker_wins));
      for (int r = 0; r < 2; ++r)
        if (!std::isnan(r == 0 ? wa : wd))
          extra += fmt::format("   {} winning {:.2f}", r == 0 ? "attacker" : "defender", r == 0 ? wa : wd);
      fmt::print("{:>8} {:>9.3f}  [{:.3f}, {:.3f}]   {:>8.3f} s{}\n", i, f, ci.lo, ci.hi,
                 block.mean_trial_seconds(), extra);
    }
    block = WinTable{};
  }

  nlohmann::ordered_json saved = nlohmann::ordered_json::array();
  if (!a.save.empty()) {
    std::filesystem::create_directories(a.save);
    for (int r = 0; r < 2; ++r) {
      const Agent* l = learners[static_cast<std::size_t>(r)];
      if (l == nullptr) continue;
      const std::string path = (std::filesystem::path(a.save) / (std::string(to_string(static_cast<Role>(r))) + ".ckpt")).string();
      save_checkpoint(*l, path);
      saved.push_back(path);
      if (!a.json) fmt::print("saved {}\n", path);
    }
    if (!a.json) fmt::print("saved {} (keepout plot {} -o curve.png draws it)\n", curve_csv, curve_csv);
  }
  if (a.json)
    fmt::print("{}\n", nlohmann::ordered_json{{"attacker", a.attacker},
                                              {"defender", a.defender},
                                              {"seed", a.seed},
                                              {"trials", a.trials},
                                              {"block", a.block},
                                              {"curve", std::move(curve)},
                                              {"saved", std::move(saved)},
                                              {"curve_csv", curve_csv.empty() ? nlohmann::ordered_json()
                                                                              : nlohmann::ordered_json(curve_csv)}}
                            .dump(-1, ' ', false, nlohmann::ordered_json::error_handler_t::replace));
  return 0;
}

}  // namespace

Action add_train(CLI::App& app) {
  auto* sub = app.add_subcommand("train", "train learners, print the learning curve, save checkpoints");
  auto args = std::make_shared<TrainArgs>();
  args->config.add_to(*sub);
  complete_with(sub->add_option("--attacker", args->attacker, "attacker agent: " + agent_list()), agent_words())->capture_default_str();
  complete_with(sub->add_option("--defender", args->defender, "defender agent: " + agent_list()), agent_words())->capture_default_str();
  sub->add_option("--trials", args->trials, "training trials")->check(at_least(1))->capture_default_str();
  sub->add_option("--block", args->block, "trials per point of the learning curve")
      ->check(at_least(1))->capture_default_str();
  sub->add_option("--seed", args->seed, "seed of every generator in the run")->capture_default_str();
  sub->add_option("--save", args->save,
                  "write DIR/attacker.ckpt and DIR/defender.ckpt for the learners, and the learning curve "
                  "DIR/curve.csv (keepout plot DIR/curve.csv draws it)");
  sub->add_option("--eval", args->eval,
                  "at every point of the curve, also play this many trials frozen under each evaluation policy "
                  "(sample, then greedy; they count toward nothing and do not learn)")
      ->check(at_least(0))->capture_default_str();
  sub->add_flag("--json", args->json, "print the curve as one JSON object");
  return [sub, args]() { return sub->parsed() ? train(*args) : -1; };
}

}  // namespace keepout::cli
