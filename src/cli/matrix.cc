// keepout matrix: repeated matrix games, distance of the policies from equilibrium
#include <memory>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "cli.h"
#include "keepout/matrix.h"

namespace keepout::cli {

namespace {

struct MatrixArgs {
  std::string game = "rps";
  std::string row = "grawolf";
  std::string col = "grawolf";
  std::int64_t steps = 500000;
  std::uint64_t seed = 1;
  std::int64_t every = 0;
  std::string csv;
  bool json = false;
  std::vector<double> alpha, delta_win, delta_lose, beta;  // optional overrides
};

MatrixLearnerConfig settings(const MatrixArgs& a, const std::string& kind) {
  MatrixLearnerConfig c = default_matrix_config(kind);
  if (!a.alpha.empty()) c.alpha = a.alpha.front();
  if (!a.delta_win.empty()) c.delta_win = a.delta_win.front();
  if (!a.delta_lose.empty()) c.delta_lose = a.delta_lose.front();
  if (!a.beta.empty()) c.beta = a.beta.front();
  return c;
}

int run_matrix(const MatrixArgs& a) {
  const MatrixGame& game = matrix_game(a.game);
  auto row = make_matrix_learner(a.row, game, true, settings(a, a.row), derive_seed(a.seed, 11));
  auto col = make_matrix_learner(a.col, game, false, settings(a, a.col), derive_seed(a.seed, 12));
  const std::int64_t every = a.every > 0 ? a.every : std::max<std::int64_t>(1, a.steps / 10);
  std::unique_ptr<AtomicFile> csv;
  if (!a.csv.empty()) {
    csv = std::make_unique<AtomicFile>(a.csv);
    csv->stream() << "step,row_distance,col_distance,row_policy,col_policy\n";
  }
  if (!a.json)
    fmt::print("keepout matrix: {}, row {} v col {}, {} steps, seed {}\n\n{:>10} {:>10} {:>10}  {:<24} {}\n",
               a.game, a.row, a.col, a.steps, a.seed, "step", "row dist", "col dist", "row policy",
               "col policy");
  const auto res = play_matrix(game, *row, *col, a.steps, a.seed, every, [&](const MatrixSample& s) {
    if (csv)
      csv->stream() << fmt::format("{},{},{},\"{}\",\"{}\"\n", s.step, s.row_distance, s.col_distance,
                                   fmt::join(s.row_policy, " "), fmt::join(s.col_policy, " "));
    if (!a.json)
      fmt::print("{:>10} {:>10.4f} {:>10.4f}  {:<24} {:.3f}\n", s.step, s.row_distance, s.col_distance,
                 fmt::format("{:.3f}", fmt::join(s.row_policy, " ")), fmt::join(s.col_policy, " "));
  });
  if (csv) csv->commit();
  if (a.json) {
    fmt::print(R"({{"game":"{}","row":"{}","col":"{}","steps":{},"seed":{},"row_distance":{},"col_distance":{},)"
               R"("late_max_distance":{},"row_policy":[{}],"col_policy":[{}]}})" "\n",
               a.game, a.row, a.col, res.steps, a.seed, res.row_distance, res.col_distance,
               res.late_max_distance, fmt::join(res.row_policy, ","), fmt::join(res.col_policy, ","));
  } else {
    fmt::print("\nfinal distance from the equilibrium: row {:.4f}, col {:.4f}; largest over the last fifth {:.4f}\n",
               res.row_distance, res.col_distance, res.late_max_distance);
  }
  return 0;
}

std::string names(std::span<const std::string_view> n) { return fmt::format("{}", fmt::join(n, ", ")); }
std::vector<std::string> words(std::span<const std::string_view> n) { return {n.begin(), n.end()}; }

}  // namespace

Action add_matrix(CLI::App& app) {
  auto* sub = app.add_subcommand("matrix", "repeated matrix games: do the learners reach the equilibrium?");
  auto args = std::make_shared<MatrixArgs>();
  complete_with(sub->add_option("--game", args->game, "game: " + names(matrix_game_names())), words(matrix_game_names()))->capture_default_str();
  complete_with(sub->add_option("--row", args->row, "row learner: " + names(matrix_learner_names())), words(matrix_learner_names()))->capture_default_str();
  complete_with(sub->add_option("--col", args->col, "column learner"), words(matrix_learner_names()))->capture_default_str();
  sub->add_option("--steps", args->steps, "rounds to play")->check(at_least(1))->capture_default_str();
  sub->add_option("--seed", args->seed, "seed")->capture_default_str();
  sub->add_option("--every", args->every, "print (and write to the CSV) every this many steps");
  sub->add_option("--csv", args->csv, "write step, distances and policies to this CSV file");
  sub->add_flag("--json", args->json, "print the final result as one JSON object");
  sub->add_option("--alpha", args->alpha, "override the Q step of both learners")->expected(1);
  sub->add_option("--delta-win", args->delta_win, "override the winning (or only) policy step")->expected(1);
  sub->add_option("--delta-lose", args->delta_lose, "override the losing policy step")->expected(1);
  sub->add_option("--beta", args->beta, "override grawolf's average-policy rate")->expected(1);
  return [sub, args]() { return sub->parsed() ? run_matrix(*args) : -1; };
}

}  // namespace keepout::cli
