// matrix: repeated two-player matrix games, to check the WoLF convergence
// claim the report relies on: with WoLF the policies converge to the Nash
// equilibrium in self-play, without it they cycle.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "keepout/geom.h"

namespace keepout {

struct MatrixGame {
  std::string_view name;
  int rows = 0;
  int cols = 0;
  std::vector<double> row_payoff;  // rows x cols, row-major
  std::vector<double> col_payoff;
  std::vector<double> row_nash;    // the (unique or chosen) equilibrium the distance is measured to
  std::vector<double> col_nash;
};

std::span<const std::string_view> matrix_game_names();
// throws std::invalid_argument listing the known names
const MatrixGame& matrix_game(std::string_view name);

// settings of a matrix-game learner; which fields a kind reads is in docs/ALGORITHMS.md
struct MatrixLearnerConfig {
  double alpha = 0.1;         // Q step (phc, wolf-phc, grawolf, pg)
  double delta_win = 0.001;   // policy step while winning (or the only step)
  double delta_lose = 0.004;  // policy step while losing (WoLF kinds)
  double beta = 0.001;        // grawolf: rate of the average policy
};

// the documented defaults of each kind: the values the convergence tests use
MatrixLearnerConfig default_matrix_config(std::string_view kind);
std::span<const std::string_view> matrix_learner_names();

// one player of a repeated matrix game; owns its strategy and its generator;
// one thread a learner
class MatrixLearner {
 public:
  virtual ~MatrixLearner() = default;
  virtual std::string_view name() const = 0;
  // the mixed strategy it plays now
  virtual std::span<const double> policy() const = 0;
  // draws this round's action (from policy() unless the learner samples itself)
  virtual int choose(Rng& rng);
  // after each round: its own action and reward, and what each of its actions
  // would have earned in expectation against the opponent's current strategy
  // (the gradient-ascent kinds use the latter, the rest the former)
  virtual void learn(int action, double reward, std::span<const double> expected) = 0;
};

// kind: grawolf, pg, wolf-phc, phc, wolf-iga, iga, giga-wolf; for the row
// player of `game` or its column player (WoLF-IGA needs that side's equilibrium)
std::unique_ptr<MatrixLearner> make_matrix_learner(std::string_view kind, const MatrixGame& game,
                                                   bool row_player, const MatrixLearnerConfig& cfg,
                                                   std::uint64_t seed);

struct MatrixSample {
  std::int64_t step = 0;
  double row_distance = 0.0;
  double col_distance = 0.0;
  std::span<const double> row_policy;
  std::span<const double> col_policy;
};

struct MatrixResult {
  std::int64_t steps = 0;
  double row_distance = 0.0;  // final Euclidean distance of the policy from the equilibrium
  double col_distance = 0.0;
  double late_max_distance = 0.0;  // the largest of either over the last fifth of the run
  std::vector<double> row_policy;
  std::vector<double> col_policy;
};

// plays `steps` rounds; calls `sample` every `every` steps (and at the end)
MatrixResult play_matrix(const MatrixGame& game, MatrixLearner& row, MatrixLearner& col,
                         std::int64_t steps, std::uint64_t seed, std::int64_t every = 0,
                         const std::function<void(const MatrixSample&)>& sample = {});

}  // namespace keepout
