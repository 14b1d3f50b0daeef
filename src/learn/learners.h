// The storage and update rules behind the learn module's Learner (learn.h):
// the learners over binary features, GraWoLF and plain PG (GraWolf) and SARSA,
// and the transitions team-mates share (TeamLog). Internal to the learn
// module: the rest of keepout, and users, make learners with make_learner and
// see them as Learner. Tests and benchmarks of the updates include it.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "keepout/learn.h"

namespace keepout {

// the Gibbs distribution of logits into p: p_i = e^(l_i - max) / sum, with a
// vectorised e^x for x <= 0 (exp_nonpositive, within 2 ulp of std::exp)
void softmax(std::span<const double> logits, std::span<double> p);
double exp_nonpositive(double x);
// softmax of both halves of `both` in place, each as softmax() does it
void softmax_pair(std::span<double> both);

// what GraWoLF, PG and SARSA share: the critic, the traces of each episode,
// the generator, the episode bookkeeping; a subclass chooses and learns
class FeatureLearner : public Learner {
 public:
  Kind kind() const final { return kind_; }
  int actions() const final { return actions_; }
  int features_per_action() const final { return n_; }
  std::uint32_t params() const final { return params_; }

  int start(std::span<const std::uint32_t> phi, int episode = 0) final;
  int step(double reward, double tau, std::span<const std::uint32_t> phi, int episode = 0) final;
  void end(double reward, double tau, int episode = 0) final;
  int add_episode() final;
  int episodes() const final { return static_cast<int>(episodes_.size()); }
  int action(int episode = 0) const final { return episodes_[static_cast<std::size_t>(episode)].action; }
  int decisions(int episode = 0) const final { return episodes_[static_cast<std::size_t>(episode)].t; }
  void learn_transition(std::span<const std::uint32_t> s, int a, int t, double reward, double tau,
                        std::span<const std::uint32_t> next, int next_action, bool terminal) final;
  void q_values(std::span<const std::uint32_t> phi, std::span<double> out) const final;

  bool frozen() const final { return frozen_; }
  void set_frozen(bool f) final { frozen_ = f; }
  EvalPolicy evaluation() const final { return evaluation_; }
  void set_evaluation(EvalPolicy e) final { evaluation_ = e; }
  std::int64_t updates() const final { return updates_; }
  double w(std::uint32_t i) const final { return p_[i].w + sum_ * p_[i].et; }
  void set_w(std::uint32_t i, double v) final { p_[i].w = v - sum_ * p_[i].et; }
  double trace(std::uint32_t i, int episode = 0) const final {
    if (episode == 0) return decay_ * p_[i].et;
    const Episode& e = episodes_[static_cast<std::size_t>(episode)];
    const std::int32_t k = e.slot[i];
    return k < 0 ? 0.0 : e.traces[static_cast<std::size_t>(k)].value;
  }
  // the traces at or above the floor below which they stop mattering
  std::size_t active_traces(int episode = 0) const final;

  void save(std::string& out) const final;
  void load(std::string_view& in) final;

 protected:
  FeatureLearner(Kind kind, int actions, int n, std::uint32_t params, std::uint64_t seed);
  // draw an action in phi
  virtual int choose(std::span<const std::uint32_t> phi) = 0;
  // one learning step for the stored (s, a), reward r, and (s', a') unless terminal
  virtual void learn(double reward, double tau, std::span<const std::uint32_t> next, int next_action,
                     bool terminal) = 0;
  virtual void save_extra(std::string&) const {}
  virtual void load_extra(std::string_view&) {}

  std::span<const std::uint32_t> phi_of(std::span<const std::uint32_t> phi, int a) const {
    return phi.subspan(static_cast<std::size_t>(a * n_), static_cast<std::size_t>(n_));
  }
  double q(std::span<const std::uint32_t> phi_a) const;
  // e <- lambda gamma^tau e + phi_sa; w <- w + alpha_k e td
  void critic_update(const LearnerConfig& cfg, std::span<const std::uint32_t> phi_sa, double td,
                     double tau);
  // episode 0's traces and w in the scaled form (Param::et): rebase() writes
  // them out in the basis decay_ = 1, sum_ = 0, dropping the traces below the
  // floor; fold() writes them out and clears them
  void lazy_update(std::span<const std::uint32_t> phi_sa, double decay, double step);
  // a Divergence naming the first w that is not finite, when guard is not
  void check_w(double guard) const;
  void rebase();
  void fold();
  double alpha_scale(const LearnerConfig& cfg) const { return cfg.alpha_per_feature ? 1.0 / n_ : 1.0; }
  [[noreturn]] void diverged(std::string_view what, std::uint32_t index, double value) const;
  int sample(std::span<const double> p);
  // frozen and greedy: p becomes uniform over its largest entries
  void greedy_if_evaluating(std::span<double> p) const;

  Kind kind_;
  int actions_;
  int n_;
  std::uint32_t params_;
  Rng rng_;
  bool frozen_ = false;
  EvalPolicy evaluation_ = EvalPolicy::kSample;
  std::int64_t updates_ = 0;
  // everything a step touches for one feature index sits in one place: with
  // the actions of a tiling hashed to neighbouring indices, a decision reads a
  // few cache lines per tiling instead of one per array per action. The
  // critic's weight of entry i is w + sum_ * et, its trace in episode 0
  // decay_ * et (docs/ALGORITHMS.md, "The critic's traces, scaled"): a step
  // touches the entries it activates, not every live trace
  struct alignas(32) Param {
    double theta = 0.0;  // actor (GraWolf)
    double g = 0.0;      // theta_bar = theta + scale * g (GraWolf)
    double w = 0.0;      // critic, less episode 0's pending sum_ * et
    double et = 0.0;     // episode 0's trace over decay_; 0 for none
  };
  std::vector<Param> p_;
  double decay_ = 1.0;              // the product of episode 0's trace decays since the last rebase
  double sum_ = 0.0;                // the sum of alpha td decay_ over the steps since then
  std::vector<std::uint32_t> live_;  // the entries with et != 0
  struct Trace {
    std::uint32_t index;   // into p_
    std::int32_t pending;  // times it is active in the step being learned
    double value;
  };
  // one trajectory: its state, its action, its traces
  struct Episode {
    std::vector<std::uint32_t> phi;  // the current state's features
    int action = -1;
    int t = 0;                        // decisions since the episode started
    double last_tau = 1.0;            // the previous transition's duration (TraceTau::kPrevious)
    std::vector<Trace> traces;        // the active traces (not episode 0's: they are in p_ and live_)
    std::vector<std::int32_t> slot;   // per parameter, its place in traces, -1 for none (not episode 0)
  };
  Episode& new_episode();
  void clear_traces(Episode& e);
  std::vector<Episode> episodes_;
  Episode* ep_ = nullptr;  // the one being stepped
  Episode shadow_;         // for learn_transition
  mutable std::vector<double> scratch_;  // 4 K values
};

// the policy-gradient actor (Gibbs over theta . phi) with the SARSA(lambda)
// critic: GraWoLF (report 4.4) with wolf = true, plain PG with wolf = false
class GraWolf final : public FeatureLearner {
 public:
  GraWolf(const LearnerConfig& cfg, bool wolf, int actions, int n, std::uint32_t params,
          std::uint64_t seed);
  void policy(std::span<const std::uint32_t> phi, std::span<double> out) const override;
  double theta(std::uint32_t i) const { return p_[i].theta; }
  double theta_bar(std::uint32_t i) const { return p_[i].theta + scale_ * p_[i].g; }
  // for tests and tools: set theta_i, keeping theta_bar_i
  void set_theta(std::uint32_t i, double v) {
    p_[i].g -= (v - p_[i].theta) / scale_;
    p_[i].theta = v;
  }
  bool last_was_winning() const { return winning_; }
  // learning steps WoLF judged winning (eq. 8), of all learning steps since
  // construction or load (not saved); PG counts them too, though it ignores them
  std::int64_t winning_steps() const { return winning_steps_; }
  std::int64_t judged_steps() const { return judged_steps_; }
  Agent::WolfSteps wolf_steps() const override { return {winning_steps_, judged_steps_}; }
  const LearnerConfig& config() const { return cfg_; }

 private:
  int choose(std::span<const std::uint32_t> phi) override;
  void learn(double reward, double tau, std::span<const std::uint32_t> next, int next_action,
             bool terminal) override;
  void save_extra(std::string& out) const override;
  void load_extra(std::string_view& in) override;
  void gibbs(std::span<const std::uint32_t> phi, bool average, std::span<double> out) const;

  LearnerConfig cfg_;
  bool wolf_;
  // theta_bar = theta + scale_ * g: the average decays toward theta for every
  // entry at once through scale_, so a step touches only the active entries
  double scale_ = 1.0;
  bool winning_ = false;
  std::int64_t winning_steps_ = 0, judged_steps_ = 0;
  std::vector<double> gamma_pow_;  // gamma^t, std::pow's values, grown as trials get longer
};

// SARSA(lambda) acting softmax or epsilon-greedy on its own Q; frozen, as its
// evaluation() says (sampling that policy, or greedy on Q)
class Sarsa final : public FeatureLearner {
 public:
  Sarsa(const LearnerConfig& cfg, int actions, int n, std::uint32_t params, std::uint64_t seed);
  void policy(std::span<const std::uint32_t> phi, std::span<double> out) const override;

 private:
  int choose(std::span<const std::uint32_t> phi) override;
  void learn(double reward, double tau, std::span<const std::uint32_t> next, int next_action,
             bool terminal) override;
  LearnerConfig cfg_;
};

// the transitions the learners of a team share (Cooperation::kShareEpisodes):
// each member posts what it learned from, and reads what the others posted
// since it last looked. Entries are reused: no allocation once warm.
class TeamLog {
 public:
  explicit TeamLog(int members) : cursor_(static_cast<std::size_t>(members), 0) {}
  void post(int member, std::span<const std::uint32_t> s, int a, int t, double reward, double tau,
            std::span<const std::uint32_t> next, int next_action, bool terminal);
  // learner.learn_transition for every transition of the others not yet read by `member`
  void read(int member, Learner& learner);
  std::size_t pending() const { return used_; }

 private:
  struct Entry {
    int member;
    std::vector<std::uint32_t> s, next;
    int a, t, next_action;
    double reward, tau;
    bool terminal;
  };
  std::vector<Entry> entries_;
  std::size_t used_ = 0;
  std::vector<std::size_t> cursor_;
};

}  // namespace keepout
