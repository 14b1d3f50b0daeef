// the convergence claims: WoLF in self-play reaches the equilibrium, its twins do not
#include "keepout/matrix.h"

#include <gtest/gtest.h>

namespace keepout {
namespace {

MatrixResult self_play(std::string_view game, std::string_view kind, std::uint64_t seed,
                       std::int64_t steps = 500000) {
  const MatrixGame& g = matrix_game(game);
  auto row = make_matrix_learner(kind, g, true, default_matrix_config(kind), derive_seed(seed, 11));
  auto col = make_matrix_learner(kind, g, false, default_matrix_config(kind), derive_seed(seed, 12));
  return play_matrix(g, *row, *col, steps, seed);
}

struct Case {
  const char* game;
  const char* wolf;
  const char* twin;
};

class Convergence : public ::testing::TestWithParam<Case> {};

TEST_P(Convergence, WolfEndsAtEquilibriumTwinDoesNotStay) {
  const Case c = GetParam();
  for (std::uint64_t seed : {1, 2}) {
    const MatrixResult w = self_play(c.game, c.wolf, seed);
    EXPECT_LT(w.row_distance, 0.05) << c.wolf << " seed " << seed;
    EXPECT_LT(w.col_distance, 0.05) << c.wolf << " seed " << seed;
    const MatrixResult t = self_play(c.game, c.twin, seed);
    EXPECT_GT(t.late_max_distance, 0.1) << c.twin << " seed " << seed;
  }
}

INSTANTIATE_TEST_SUITE_P(SelfPlay, Convergence,
                         ::testing::Values(Case{"matching-pennies", "wolf-phc", "phc"},
                                           Case{"rps", "wolf-phc", "phc"},
                                           Case{"matching-pennies", "grawolf", "pg"},
                                           Case{"rps", "grawolf", "pg"},
                                           Case{"matching-pennies", "wolf-iga", "iga"}),
                         [](const ::testing::TestParamInfo<Case>& info) {
                           std::string name = std::string(info.param.game) + "_" + info.param.wolf;
                           for (char& ch : name)
                             if (ch == '-') ch = '_';
                           return name;
                         });

TEST(MatrixGames, KnownGamesAndErrors) {
  EXPECT_EQ(matrix_game("shapley").rows, 3);
  EXPECT_EQ(matrix_game("prisoners-dilemma").row_nash[1], 1.0);
  EXPECT_THROW(matrix_game("chess"), std::invalid_argument);
  EXPECT_THROW(make_matrix_learner("q", matrix_game("rps"), true, {}, 1), std::invalid_argument);
}

TEST(MatrixGames, DefectionIsLearnedInPrisonersDilemma) {
  for (const char* kind : {"grawolf", "wolf-phc", "giga-wolf"}) {
    const MatrixResult r = self_play("prisoners-dilemma", kind, 3, 200000);
    EXPECT_LT(r.row_distance, 0.05) << kind;
  }
}

TEST(MatrixGames, SameSeedSameRun) {
  const MatrixResult a = self_play("rps", "grawolf", 5, 20000);
  const MatrixResult b = self_play("rps", "grawolf", 5, 20000);
  EXPECT_EQ(a.row_policy, b.row_policy);
  EXPECT_EQ(a.late_max_distance, b.late_max_distance);
}

}  // namespace
}  // namespace keepout
