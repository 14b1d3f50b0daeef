#include "keepout/matrix.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "keepout/learn.h"  // the matrix GraWoLF is the game's learner on one state

namespace keepout {

namespace {

std::vector<MatrixGame> make_games() {
  std::vector<MatrixGame> g;
  // matching pennies: the row player wants to match
  g.push_back({"matching-pennies", 2, 2, {1, -1, -1, 1}, {-1, 1, 1, -1}, {0.5, 0.5}, {0.5, 0.5}});
  const double third = 1.0 / 3.0;
  g.push_back({"rps", 3, 3, {0, -1, 1, 1, 0, -1, -1, 1, 0}, {0, 1, -1, -1, 0, 1, 1, -1, 0},
               {third, third, third}, {third, third, third}});
  // Shapley's game: general-sum, the unique equilibrium is uniform
  g.push_back({"shapley", 3, 3, {0, 1, 0, 0, 0, 1, 1, 0, 0}, {0, 0, 1, 1, 0, 0, 0, 1, 0},
               {third, third, third}, {third, third, third}});
  // prisoner's dilemma: action 0 cooperates, 1 defects; defecting is dominant
  g.push_back({"prisoners-dilemma", 2, 2, {3, 0, 5, 1}, {3, 5, 0, 1}, {0, 1}, {0, 1}});
  return g;
}

const std::vector<MatrixGame>& games() {
  static const std::vector<MatrixGame> g = make_games();
  return g;
}

constexpr std::string_view kGameNames[] = {"matching-pennies", "rps", "shapley", "prisoners-dilemma"};
constexpr std::string_view kLearnerNames[] = {"grawolf", "pg", "wolf-phc", "phc", "wolf-iga", "iga", "giga-wolf"};
constexpr int kMaxActions = 16;

double distance(std::span<const double> a, std::span<const double> b) {
  double s = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) s += (a[i] - b[i]) * (a[i] - b[i]);
  return std::sqrt(s);
}

double dot(std::span<const double> a, std::span<const double> b) {
  return std::inner_product(a.begin(), a.end(), b.begin(), 0.0);
}

// Euclidean projection onto the probability simplex (sort and threshold)
void project_to_simplex(std::span<double> x) {
  std::array<double, kMaxActions> u;
  std::copy(x.begin(), x.end(), u.begin());
  std::sort(u.begin(), u.begin() + static_cast<std::ptrdiff_t>(x.size()), std::greater<>());
  double cum = 0.0, theta = 0.0;
  for (std::size_t j = 0; j < x.size(); ++j) {
    cum += u[j];
    const double t = (cum - 1.0) / static_cast<double>(j + 1);
    if (u[j] - t > 0.0) theta = t;
  }
  for (double& v : x) v = std::max(v - theta, 0.0);
}

// a uniformly random point of the simplex: gradient learners started at the
// equilibrium would never leave it, so they start elsewhere
std::vector<double> random_strategy(int actions, std::uint64_t seed) {
  Rng rng(seed);
  std::vector<double> x(static_cast<std::size_t>(actions));
  double sum = 0.0;
  for (double& v : x) sum += (v = -std::log(1.0 - rng.uniform()));
  for (double& v : x) v /= sum;
  return x;
}

// GraWoLF and PG with one-hot features: the Keepout learner itself
class GraWolfMatrix final : public MatrixLearner {
 public:
  GraWolfMatrix(bool wolf, int actions, const MatrixLearnerConfig& c, std::uint64_t seed)
      : learner_(make_learner(wolf ? Learner::Kind::kGraWolf : Learner::Kind::kPolicyGradient, to_learner(c), actions, 1,
                              static_cast<std::uint32_t>(actions), seed)),
        phi_(static_cast<std::size_t>(actions)),
        pi_(static_cast<std::size_t>(actions)) {
    std::iota(phi_.begin(), phi_.end(), 0u);
    learner_->policy(phi_, pi_);
  }
  std::string_view name() const override { return learner_->kind_name(); }
  std::span<const double> policy() const override { return pi_; }
  int choose(Rng&) override { return learner_->start(phi_); }
  void learn(int, double reward, std::span<const double>) override {
    learner_->end(reward, 1.0);  // every round is a one-step episode
    learner_->policy(phi_, pi_);
  }

 private:
  static LearnerConfig to_learner(const MatrixLearnerConfig& c) {
    LearnerConfig l;
    l.alpha = c.alpha;
    l.alpha_decay_steps = std::numeric_limits<double>::infinity();
    l.lambda = 0.0;
    l.delta_win = c.delta_win;
    l.delta_lose = c.delta_lose;
    l.beta = c.beta;
    l.alpha_per_feature = false;
    return l;
  }
  std::unique_ptr<Learner> learner_;
  std::vector<std::uint32_t> phi_;
  std::vector<double> pi_;
};

// policy hill-climbing over Q-learning (Bowling & Veloso 2002), WoLF or not
class Phc final : public MatrixLearner {
 public:
  Phc(bool wolf, int actions, const MatrixLearnerConfig& c)
      : wolf_(wolf), c_(c), q_(static_cast<std::size_t>(actions)),
        pi_(static_cast<std::size_t>(actions), 1.0 / actions), avg_(pi_) {}
  std::string_view name() const override { return wolf_ ? "wolf-phc" : "phc"; }
  std::span<const double> policy() const override { return pi_; }
  void learn(int a, double reward, std::span<const double>) override {
    const auto k = pi_.size();
    q_[static_cast<std::size_t>(a)] += c_.alpha * (reward - q_[static_cast<std::size_t>(a)]);
    double delta = c_.delta_win;
    if (wolf_) {
      ++count_;
      for (std::size_t i = 0; i < k; ++i) avg_[i] += (pi_[i] - avg_[i]) / static_cast<double>(count_);
      delta = dot(pi_, q_) > dot(avg_, q_) ? c_.delta_win : c_.delta_lose;
    }
    const auto best = static_cast<std::size_t>(std::max_element(q_.begin(), q_.end()) - q_.begin());
    double moved = 0.0;
    for (std::size_t i = 0; i < k; ++i) {
      if (i == best) continue;
      const double d = std::min(pi_[i], delta / static_cast<double>(k - 1));
      pi_[i] -= d;
      moved += d;
    }
    pi_[best] += moved;
  }

 private:
  bool wolf_;
  MatrixLearnerConfig c_;
  std::vector<double> q_, pi_, avg_;
  std::int64_t count_ = 0;
};

// infinitesimal gradient ascent, discretised, on the simplex; WoLF-IGA compares
// its payoff with the equilibrium strategy's against the same opponent
class Iga final : public MatrixLearner {
 public:
  Iga(bool wolf, int actions, const MatrixLearnerConfig& c, std::vector<double> nash, std::uint64_t seed)
      : wolf_(wolf), c_(c), x_(random_strategy(actions, seed)), nash_(std::move(nash)) {}
  std::string_view name() const override { return wolf_ ? "wolf-iga" : "iga"; }
  std::span<const double> policy() const override { return x_; }
  void learn(int, double, std::span<const double> g) override {
    const double eta = !wolf_ || dot(x_, g) > dot(nash_, g) ? c_.delta_win : c_.delta_lose;
    for (std::size_t i = 0; i < x_.size(); ++i) x_[i] += eta * g[i];
    project_to_simplex(x_);
  }

 private:
  bool wolf_;
  MatrixLearnerConfig c_;
  std::vector<double> x_, nash_;
};

// GIGA-WoLF (Bowling 2004): a fast and a slow gradient step, the policy pulled
// toward the slow one as far as the slow one moved
class GigaWolf final : public MatrixLearner {
 public:
  GigaWolf(int actions, const MatrixLearnerConfig& c, std::uint64_t seed)
      : c_(c), x_(random_strategy(actions, seed)), z_(x_) {}
  std::string_view name() const override { return "giga-wolf"; }
  std::span<const double> policy() const override { return x_; }
  void learn(int, double, std::span<const double> g) override {
    const auto k = x_.size();
    std::array<double, kMaxActions> xh, zn;
    for (std::size_t i = 0; i < k; ++i) {
      xh[i] = x_[i] + c_.delta_win * g[i];
      zn[i] = z_[i] + c_.delta_win * g[i] / 3.0;
    }
    project_to_simplex(std::span(xh.data(), k));
    project_to_simplex(std::span(zn.data(), k));
    const double moved = distance(std::span(zn.data(), k), z_);
    const double gap = distance(std::span(zn.data(), k), std::span(xh.data(), k));
    const double d = gap > 0.0 ? std::min(1.0, moved / gap) : 1.0;
    for (std::size_t i = 0; i < k; ++i) {
      x_[i] = xh[i] + d * (zn[i] - xh[i]);
      z_[i] = zn[i];
    }
  }

 private:
  MatrixLearnerConfig c_;
  std::vector<double> x_, z_;
};

}  // namespace

std::span<const std::string_view> matrix_game_names() { return kGameNames; }
std::span<const std::string_view> matrix_learner_names() { return kLearnerNames; }

const MatrixGame& matrix_game(std::string_view name) {
  for (const MatrixGame& g : games())
    if (g.name == name) return g;
  throw std::invalid_argument(
      fmt::format("unknown game '{}'; known games: {}", name, fmt::join(kGameNames, ", ")));
}

MatrixLearnerConfig default_matrix_config(std::string_view kind) {
  MatrixLearnerConfig c;
  if (kind == "grawolf" || kind == "pg") {
    c.alpha = 0.1;
    c.delta_win = 0.001;
    c.delta_lose = 0.004;
    c.beta = 0.0001;
  } else if (kind == "wolf-phc" || kind == "phc") {
    c.alpha = 0.1;
    c.delta_win = 0.00005;
    c.delta_lose = 0.0002;
  } else if (kind == "wolf-iga" || kind == "iga" || kind == "giga-wolf") {
    c.delta_win = 0.001;
    c.delta_lose = 0.004;
  }
  return c;
}

int MatrixLearner::choose(Rng& rng) {
  const auto p = policy();
  return draw_action(p, rng);
}

std::unique_ptr<MatrixLearner> make_matrix_learner(std::string_view kind, const MatrixGame& game,
                                                   bool row_player, const MatrixLearnerConfig& c,
                                                   std::uint64_t seed) {
  const int actions = row_player ? game.rows : game.cols;
  if (actions < 1 || actions > kMaxActions)
    throw std::invalid_argument(fmt::format("matrix learners take 1 to {} actions", kMaxActions));
  if (kind == "grawolf" || kind == "pg")
    return std::make_unique<GraWolfMatrix>(kind == "grawolf", actions, c, seed);
  if (kind == "wolf-phc" || kind == "phc") return std::make_unique<Phc>(kind == "wolf-phc", actions, c);
  if (kind == "giga-wolf") return std::make_unique<GigaWolf>(actions, c, seed);
  if (kind == "wolf-iga" || kind == "iga")
    return std::make_unique<Iga>(kind == "wolf-iga", actions, c,
                                 row_player ? game.row_nash : game.col_nash, seed);
  throw std::invalid_argument(
      fmt::format("unknown learner '{}'; known: {}", kind, fmt::join(kLearnerNames, ", ")));
}

MatrixResult play_matrix(const MatrixGame& game, MatrixLearner& row, MatrixLearner& col,
                         std::int64_t steps, std::uint64_t seed, std::int64_t every,
                         const std::function<void(const MatrixSample&)>& sample) {
  if (row.policy().size() != static_cast<std::size_t>(game.rows) ||
      col.policy().size() != static_cast<std::size_t>(game.cols))
    throw std::invalid_argument(fmt::format("{} is {} x {}: the learners have the wrong number of actions",
                                            game.name, game.rows, game.cols));
  Rng row_rng(derive_seed(seed, 1)), col_rng(derive_seed(seed, 2));
  std::array<double, kMaxActions> g_row, g_col;
  const auto r = static_cast<std::size_t>(game.rows), c = static_cast<std::size_t>(game.cols);
  MatrixResult res;
  const std::int64_t late_from = steps - steps / 5;
  for (std::int64_t t = 1; t <= steps; ++t) {
    const int a = row.choose(row_rng);
    const int b = col.choose(col_rng);
    // what each action earns against the other's current strategy
    const auto pr = row.policy(), pc = col.policy();
    for (std::size_t i = 0; i < r; ++i) {
      g_row[i] = 0.0;
      for (std::size_t j = 0; j < c; ++j) g_row[i] += game.row_payoff[i * c + j] * pc[j];
    }
    for (std::size_t j = 0; j < c; ++j) {
      g_col[j] = 0.0;
      for (std::size_t i = 0; i < r; ++i) g_col[j] += game.col_payoff[i * c + j] * pr[i];
    }
    const auto cell = static_cast<std::size_t>(a) * c + static_cast<std::size_t>(b);
    row.learn(a, game.row_payoff[cell], std::span(g_row.data(), r));
    col.learn(b, game.col_payoff[cell], std::span(g_col.data(), c));
    const double dr = distance(row.policy(), game.row_nash), dc = distance(col.policy(), game.col_nash);
    if (t > late_from) res.late_max_distance = std::max({res.late_max_distance, dr, dc});
    if (sample && ((every > 0 && t % every == 0) || t == steps))
      sample({t, dr, dc, row.policy(), col.policy()});
    if (t == steps) {
      res.row_distance = dr;
      res.col_distance = dc;
    }
  }
  res.steps = steps;
  res.row_policy.assign(row.policy().begin(), row.policy().end());
  res.col_policy.assign(col.policy().begin(), col.policy().end());
  return res;
}

}  // namespace keepout
