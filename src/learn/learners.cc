#include <algorithm>
#include <cmath>
#include <cstring>
#include <type_traits>
#include <limits>

#include <fmt/format.h>

#include "bytes.h"
#include "lanes.h"
#include "learners.h"

namespace keepout {

namespace {

// traces below this are dropped: at lambda gamma = 0.4 that is 23 decisions
// after a tile was last active, and such a trace moves w by < 1e-9 alpha td
constexpr double kTraceFloor = 1e-9;
// episode 0's scaled traces are written out before their common decay falls
// below this (docs/ALGORITHMS.md): et <= 1 / kRebaseFloor per activation keeps
// w_i + sum_ et_i within five digits of w_i's own rounding (1e-3 rebased every
// 7-8 decisions at lambda gamma = 0.4, 170 instructions a decision more)
constexpr double kRebaseFloor = 1e-5;
// theta_bar's common decay factor is folded back into g_ before it underflows
constexpr double kScaleFloor = 1e-150;

// one field of every entry: a count, then (index, value) for the nonzero ones
template <class P>
void put_sparse(std::string& out, const std::vector<P>& v, double P::*field) {
  std::uint32_t nonzero = 0;
  for (const P& x : v) nonzero += x.*field != 0.0;
  bytes::put_u32(out, nonzero);
  for (std::uint32_t i = 0; i < v.size(); ++i)
    if (v[i].*field != 0.0) {
      bytes::put_u32(out, i);
      bytes::put_f64(out, v[i].*field);
    }
}

template <class P>
void get_sparse(std::string_view& in, std::vector<P>& v, double P::*field, std::string_view what) {
  for (P& x : v) x.*field = 0.0;
  const std::uint32_t nonzero = bytes::get_u32(in, what);
  if (nonzero > v.size()) throw std::runtime_error(fmt::format("{}: {} entries for a table of {}", what, nonzero, v.size()));
  for (std::uint32_t k = 0; k < nonzero; ++k) {
    const std::uint32_t i = bytes::get_u32(in, what);
    if (i >= v.size()) throw std::runtime_error(fmt::format("{}: index {} outside the table of {}", what, i, v.size()));
    const double x = bytes::get_f64(in, what);
    if (!std::isfinite(x)) throw std::runtime_error(fmt::format("{}[{}] is not finite", what, i));
    v[i].*field = x;
  }
}

void require(bool ok, std::string_view prefix, std::string_view key, std::string_view allowed) {
  if (!ok) throw InvalidConfig(fmt::format("{}.{}", prefix, key), std::string(allowed));
}

}  // namespace

std::string_view to_string(Exploration e) { return name_in(kExplorationNames, e); }

std::string_view to_string(EvalPolicy e) { return name_in(kEvalPolicyNames, e); }

std::string_view to_string(TraceTau t) { return name_in(kTraceTauNames, t); }

void validate(const LearnerConfig& c, std::string_view p) {
  visit_learner_settings(c, [&](const auto& setting, const auto& value) {
    if constexpr (std::is_same_v<std::decay_t<decltype(value)>, double>)
      require(setting.ok == nullptr || setting.ok(value), p, setting.name, setting.rule);
  });
}

// --- FeatureLearner ----------------------------------------------------------

FeatureLearner::FeatureLearner(Kind kind, int actions, int n, std::uint32_t params, std::uint64_t seed)
    : kind_(kind), actions_(actions), n_(n), params_(params), rng_(seed) {
  if (actions < 1 || n < 1 || params < 1)
    throw std::invalid_argument("Learner: actions, features per action and params must be positive");
  p_.assign(params, Param{});
  live_.reserve(4096);
  episodes_.reserve(16);
  new_episode();
  ep_ = &episodes_[0];
  scratch_.resize(static_cast<std::size_t>(4 * actions));
}

FeatureLearner::Episode& FeatureLearner::new_episode() {
  if (episodes_.size() == episodes_.capacity()) throw std::logic_error("Learner: at most 16 episodes at once");
  Episode& e = episodes_.emplace_back();
  e.phi.resize(static_cast<std::size_t>(actions_ * n_));
  e.traces.reserve(4096);
  if (episodes_.size() > 1) e.slot.assign(params_, -1);  // episode 0 keeps its slots in p_
  return e;
}

int FeatureLearner::add_episode() {
  new_episode();
  ep_ = &episodes_[0];
  return static_cast<int>(episodes_.size()) - 1;
}

void FeatureLearner::clear_traces(Episode& e) {
  if (&e == &episodes_[0]) return fold();
  for (const Trace& tr : e.traces) e.slot[tr.index] = -1;
  e.traces.clear();
}

std::size_t FeatureLearner::active_traces(int episode) const {
  if (episode != 0) return episodes_[static_cast<std::size_t>(episode)].traces.size();
  return static_cast<std::size_t>(std::count_if(live_.begin(), live_.end(), [&](std::uint32_t i) {
    return decay_ * p_[i].et >= kTraceFloor;
  }));
}

std::string_view Learner::kind_name() const { return name_in(kLearnerKindNames, kind()); }

int FeatureLearner::start(std::span<const std::uint32_t> phi, int episode) {
  ep_ = &episodes_.at(static_cast<std::size_t>(episode));
  ep_->t = 0;
  ep_->last_tau = 1.0;
  std::copy(phi.begin(), phi.end(), ep_->phi.begin());
  ep_->action = choose(phi);
  return ep_->action;
}

int FeatureLearner::step(double reward, double tau, std::span<const std::uint32_t> phi, int episode) {
  ep_ = &episodes_.at(static_cast<std::size_t>(episode));
  const int next = choose(phi);  // a' from the policy before this step's updates
  if (!frozen_) {
    learn(reward, tau, phi, next, false);
    ++updates_;
  }
  std::copy(phi.begin(), phi.end(), ep_->phi.begin());
  ep_->action = next;
  ++ep_->t;
  return next;
}

void FeatureLearner::end(double reward, double tau, int episode) {
  ep_ = &episodes_.at(static_cast<std::size_t>(episode));
  if (!frozen_) {
    learn(reward, tau, {}, -1, true);
    ++updates_;
  }
  clear_traces(*ep_);
  ep_->t = 0;
  ep_->action = -1;
}

void FeatureLearner::learn_transition(std::span<const std::uint32_t> s, int a, int t, double reward, double tau,
                               std::span<const std::uint32_t> next, int next_action, bool terminal) {
  if (frozen_) return;
  if (shadow_.slot.empty()) {
    shadow_.phi.resize(static_cast<std::size_t>(actions_ * n_));
    shadow_.slot.assign(params_, -1);
  }
  Episode* const was = ep_;
  ep_ = &shadow_;
  std::copy(s.begin(), s.end(), shadow_.phi.begin());
  shadow_.action = a;
  shadow_.t = t;
  learn(reward, tau, next, next_action, terminal);
  clear_traces(shadow_);
  ep_ = was;
}

double FeatureLearner::q(std::span<const std::uint32_t> phi_a) const {
  double u = 0.0, e = 0.0;
  for (std::uint32_t i : phi_a) {
    u += p_[i].w;
    e += p_[i].et;
  }
  return u + sum_ * e;
}

void FeatureLearner::q_values(std::span<const std::uint32_t> phi, std::span<double> out) const {
  for (int a = 0; a < actions_; ++a) out[static_cast<std::size_t>(a)] = q(phi_of(phi, a));
}

void FeatureLearner::diverged(std::string_view what, std::uint32_t index, double value) const {
  throw Divergence(fmt::format("{}[{}] became {} at learning step {}", what, index, value, updates_));
}

void greedy_ties(std::span<double> p) {
  const double best = *std::max_element(p.begin(), p.end());
  const double ties = static_cast<double>(std::count(p.begin(), p.end(), best));
  for (double& v : p) v = v == best ? 1.0 / ties : 0.0;
}

int draw_action(std::span<const double> p, Rng& rng) {
  const double u = rng.uniform();
  double c = 0.0;
  for (std::size_t a = 0; a + 1 < p.size(); ++a)
    if (u < (c += p[a])) return static_cast<int>(a);
  return static_cast<int>(p.size()) - 1;
}

void FeatureLearner::greedy_if_evaluating(std::span<double> p) const {
  if (frozen_ && evaluation_ == EvalPolicy::kGreedy) greedy_ties(p);
}

int FeatureLearner::sample(std::span<const double> p) { return draw_action(p, rng_); }

void FeatureLearner::critic_update(const LearnerConfig& cfg, std::span<const std::uint32_t> phi_sa,
                            double td, double tau) {
  Episode& ep = *ep_;
  // the traces were laid down one transition ago: by default (the report's
  // eq. 5) they decay by this transition's tau, or by the previous one's
  const double decay_tau = cfg.trace_tau == TraceTau::kPrevious ? ep.last_tau : tau;
  ep.last_tau = tau;
  const double decay = cfg.lambda * (decay_tau == 1.0 ? cfg.gamma : std::pow(cfg.gamma, decay_tau));
  const double alpha = cfg.alpha * cfg.alpha_scale /
                       (1.0 + static_cast<double>(updates_) / cfg.alpha_decay_steps) * alpha_scale(cfg);
  if (!std::isfinite(td)) diverged("td_error", 0, td);
  const double step = alpha * td;
  if (&ep == &episodes_[0]) return lazy_update(phi_sa, decay, step);

  // the other episodes of a learner (a team sharing one policy, a team-mate's
  // transition): every live trace decays and moves w, in one pass
  for (std::uint32_t i : phi_sa) {  // accumulating traces: e <- decay e + phi, in the pass below
    std::int32_t& k = ep.slot[i];
    if (k < 0) {
      k = static_cast<std::int32_t>(ep.traces.size());
      ep.traces.push_back({i, 0, 0.0});
    }
    ++ep.traces[static_cast<std::size_t>(k)].pending;
  }
  // e >= 0 always (decay >= 0, increments of 1), so the floor needs no abs;
  // w's finiteness is checked once, after the pass, on the sum of the w it
  // moved (finite while they all are; should the sum itself overflow, the
  // table is looked at entry by entry and nothing is found)
  double guard = 0.0;
  Trace* const traces = ep.traces.data();
  Param* const params = p_.data();
  std::int32_t* const slots = ep.slot.data();
  Trace* end = traces + ep.traces.size();
  for (Trace* tr = traces; tr != end;) {
    Param& p = params[tr->index];
    const double e = tr->value * decay + tr->pending;
    tr->pending = 0;
    p.w += step * e;
    guard += p.w;
    if (e < kTraceFloor) [[unlikely]] {
      slots[tr->index] = -1;
      *tr = *--end;
      if (tr != end) slots[tr->index] = static_cast<std::int32_t>(tr - traces);
      continue;
    }
    tr->value = e;
    ++tr;
  }
  ep.traces.resize(static_cast<std::size_t>(end - traces));
  check_w(guard);
}

// guard: the sum of the w a pass moved, finite while they all are; should it
// not be, the table is looked at entry by entry (and, if the sum alone
// overflowed, nothing is found)
void FeatureLearner::check_w(double guard) const {
  if (!(std::abs(guard) <= std::numeric_limits<double>::max()))
    for (std::uint32_t i = 0; i < p_.size(); ++i)
      if (!std::isfinite(w(i))) diverged("w", i, w(i));
}

// Episode 0's traces, scaled (docs/ALGORITHMS.md): with D = decay_ the product
// of the decays since the last rebase and S = sum_ the sum of step * D over
// those steps, entry i's trace is D et_i and its weight w_i + S et_i. A step
// (e <- d e + phi; w <- w + step e) is then D <- D d, et_i += 1 / D and
// w_i -= S / D for the active i, S <- S + step D: the live traces are not
// touched. When D would fall below kRebaseFloor (within 12 or 13 decisions at
// lambda gamma = 0.4), they are first written out (rebase); a decay that small
// on its own is applied to every trace as it stands.
void FeatureLearner::lazy_update(std::span<const std::uint32_t> phi_sa, double decay, double step) {
  Param* const params = p_.data();
  double d = decay_ * decay;
  if (d < kRebaseFloor) {
    rebase();
    d = decay;
  }
  if (d < kRebaseFloor) [[unlikely]] {  // decay_ = 1, sum_ = 0: w_i and e_i as they are
    for (std::uint32_t i : live_) params[i].et *= decay;
    for (std::uint32_t i : phi_sa) {
      if (params[i].et == 0.0) live_.push_back(i);
      params[i].et += 1.0;
    }
    for (std::uint32_t i : live_) params[i].w += step * params[i].et;
    rebase();  // checks w and drops what fell below the floor
    return;
  }
  const double inv = 1.0 / d, shift = sum_ * inv;
  // each entry is written at the end of live_, which grows by one if it was not live
  std::size_t live = live_.size();
  live_.resize(live + phi_sa.size());
  std::uint32_t* const list = live_.data();
#pragma GCC unroll 8
  for (std::uint32_t i : phi_sa) {
    Param& p = params[i];
    list[live] = i;
    live += p.et == 0.0;
    p.et += inv;
    p.w -= shift;
  }
  live_.resize(live);
  decay_ = d;
  sum_ += step * d;
  if (!std::isfinite(sum_)) [[unlikely]]
    for (std::uint32_t i : live_)
      if (!std::isfinite(w(i))) diverged("w", i, w(i));
}

void FeatureLearner::rebase() {
  Param* const params = p_.data();
  double guard = 0.0;
  std::size_t kept = 0;
  for (std::uint32_t i : live_) {
    Param& p = params[i];
    p.w += sum_ * p.et;
    guard += p.w;
    const double e = decay_ * p.et;
    if (e < kTraceFloor) {
      p.et = 0.0;
      continue;
    }
    p.et = e;
    live_[kept++] = i;
  }
  live_.resize(kept);
  decay_ = 1.0;
  sum_ = 0.0;
  check_w(guard);
}

void FeatureLearner::fold() {
  Param* const params = p_.data();
  double guard = 0.0;
  for (std::uint32_t i : live_) {
    Param& p = params[i];
    p.w += sum_ * p.et;
    p.et = 0.0;
    guard += p.w;
  }
  live_.clear();
  decay_ = 1.0;
  sum_ = 0.0;
  check_w(guard);
}

void FeatureLearner::save(std::string& out) const {
  for (const Episode& e : episodes_)
    if (!e.traces.empty() || e.action != -1 || !live_.empty())
      throw std::logic_error("a learner can be saved between episodes only");
  bytes::put_u8(out, static_cast<std::uint8_t>(kind_));
  bytes::put_u32(out, static_cast<std::uint32_t>(actions_));
  bytes::put_u32(out, static_cast<std::uint32_t>(n_));
  bytes::put_u32(out, params_);
  for (int i = 0; i < 4; ++i) bytes::put_u64(out, rng_.state()[i]);
  bytes::put_u64(out, static_cast<std::uint64_t>(updates_));
  put_sparse(out, p_, &Param::w);
  save_extra(out);
}

void FeatureLearner::load(std::string_view& in) {
  const auto kind = bytes::get_u8(in, "learner kind");
  if (kind != static_cast<std::uint8_t>(kind_))
    throw std::runtime_error(fmt::format("learner kind {} where {} was expected", kind, kind_name()));
  const auto a = bytes::get_u32(in, "actions"), n = bytes::get_u32(in, "features"),
             p = bytes::get_u32(in, "params");
  if (a != static_cast<std::uint32_t>(actions_) || n != static_cast<std::uint32_t>(n_) || p != params_)
    throw std::runtime_error(fmt::format(
        "feature layout {} actions x {} features in {} parameters, expected {} x {} in {}", a, n, p,
        actions_, n_, params_));
  std::uint64_t s[4];
  for (auto& v : s) v = bytes::get_u64(in, "generator state");
  rng_.set_state(s);
  updates_ = static_cast<std::int64_t>(bytes::get_u64(in, "update count"));
  for (std::uint32_t i : live_) p_[i].et = 0.0;  // (saved between episodes: no traces)
  live_.clear();
  decay_ = 1.0;
  sum_ = 0.0;
  get_sparse(in, p_, &Param::w, "w");
  load_extra(in);
}

// --- GraWolf -----------------------------------------------------------------

GraWolf::GraWolf(const LearnerConfig& cfg, bool wolf, int actions, int n, std::uint32_t params,
                 std::uint64_t seed)
    : FeatureLearner(wolf ? Kind::kGraWolf : Kind::kPolicyGradient, actions, n, params, seed),
      cfg_(cfg),
      wolf_(wolf) {
  gamma_pow_.reserve(1024);
}

void GraWolf::gibbs(std::span<const std::uint32_t> phi, bool average, std::span<double> out) const {
  std::span<double> logits(scratch_.data() + 3 * actions_, static_cast<std::size_t>(actions_));
  const Param* const params = p_.data();
  const auto n = static_cast<std::size_t>(n_);
  for (std::size_t a = 0; a < static_cast<std::size_t>(actions_); ++a) {
    const std::uint32_t* const idx = phi.data() + a * n;
    if (average) {
      V2d tg = {0.0, 0.0};
      #pragma GCC unroll 8
      for (std::size_t j = 0; j < n; ++j) tg += load2(&params[idx[j]].theta);
      logits[a] = tg[0] + scale_ * tg[1];  // as learn() sums theta_bar . phi
    } else {
      double l = 0.0;
      #pragma GCC unroll 8
      for (std::size_t j = 0; j < n; ++j) l += params[idx[j]].theta;
      logits[a] = l;
    }
  }
  softmax(logits, out);
}

void GraWolf::policy(std::span<const std::uint32_t> phi, std::span<double> out) const {
  gibbs(phi, false, out);
  greedy_if_evaluating(out);
}

int GraWolf::choose(std::span<const std::uint32_t> phi) {
  std::span<double> p(scratch_.data(), static_cast<std::size_t>(actions_));
  gibbs(phi, false, p);
  greedy_if_evaluating(p);
  return sample(p);
}

void GraWolf::learn(double reward, double tau, std::span<const std::uint32_t> next, int next_action,
                    bool terminal) {
  const auto k = static_cast<std::size_t>(actions_);
  std::span<double> pi(scratch_.data(), k), pibar(scratch_.data() + k, k), qs(scratch_.data() + 2 * k, k);
  // everything at s with the parameters before this step (the box's k
  // subscripts): Q, theta . phi and theta_bar . phi in one pass over the entries
  const std::span<const std::uint32_t> s = ep_->phi;
  const int action = ep_->action;
  const int t = ep_->t;
  // (four sums an action, one an entry's field: theta_bar . phi = theta . phi
  // + scale sum g, Q = sum w + sum_ sum et; the loads of two neighbouring
  // fields pair into one vector add)
  const Param* const params = p_.data();
  const auto n = static_cast<std::size_t>(n_);
  for (std::size_t a = 0; a < k; ++a) {
    V2d tg = {0.0, 0.0}, we = {0.0, 0.0};  // (theta, g) and (w, et) summed
    #pragma GCC unroll 8
    for (const std::uint32_t* i = s.data() + a * n, *end = i + n; i != end; ++i) {
      tg += load2(&params[*i].theta);
      we += load2(&params[*i].w);
    }
    qs[a] = we[0] + sum_ * we[1];
    pi[a] = tg[0];
    pibar[a] = tg[0] + scale_ * tg[1];
  }
  softmax_pair(std::span<double>(scratch_.data(), 2 * k));  // pi and pibar
  double v = 0.0, vbar = 0.0;
  for (std::size_t a = 0; a < k; ++a) {
    v += pi[a] * qs[a];
    vbar += pibar[a] * qs[a];
  }
  winning_ = v > vbar;  // eq. 8
  winning_steps_ += winning_;
  ++judged_steps_;
  const double delta = !wolf_ || winning_ ? cfg_.delta_win : cfg_.delta_lose;

  // critic (eqs. 5, 6): Q(s', .) = 0 at the end of the trial
  const double next_q = terminal ? 0.0 : q(phi_of(next, next_action));
  const double discount = tau == 1.0 ? cfg_.gamma : std::pow(cfg_.gamma, tau);
  const double td = reward + discount * next_q - qs[static_cast<std::size_t>(action)];
  critic_update(cfg_, phi_of(s, action), td, tau);

  // actor (eq. 4 with the advantage of eq. 7)
  while (gamma_pow_.size() <= static_cast<std::size_t>(t))
    gamma_pow_.push_back(std::pow(cfg_.gamma, static_cast<double>(gamma_pow_.size())));
  const double step = cfg_.actor_gamma_t ? delta * gamma_pow_[static_cast<std::size_t>(t)] : delta;
  // the sum of the updated entries: finite while they all are (or, rarely, it
  // overflows: then the entries are looked at one by one and nothing is found)
  // (theta, g) += (c, -c / scale) as one vector: g - shift is g + -shift exactly
  V2d guard = {0.0, 0.0};
  Param* const moved = p_.data();
  for (std::size_t a = 0; a < k; ++a) {
    const double c = step * pi[a] * (qs[a] - v);
    if (c == 0.0) continue;
    const V2d change = {c, -(c / scale_)};  // theta_bar stays where it was
    #pragma GCC unroll 8
    for (const std::uint32_t* i = s.data() + a * n, *end = i + n; i != end; ++i) {
      const V2d tg = load2(&moved[*i].theta) + change;
      store2(&moved[*i].theta, tg);
      guard += tg;
    }
  }
  if (!(std::abs(guard[0] + guard[1]) <= std::numeric_limits<double>::max()))
    for (std::uint32_t i : s) {
      if (!std::isfinite(p_[i].theta)) diverged("theta", i, p_[i].theta);
      if (!std::isfinite(p_[i].g)) diverged("theta_bar", i, p_[i].g);
    }
  // theta_bar <- (1 - beta) theta_bar + beta theta, for every entry at once
  scale_ *= 1.0 - cfg_.beta;
  if (scale_ < kScaleFloor) {
    for (Param& p : p_) p.g *= scale_;
    scale_ = 1.0;
  }
}

// g_ and scale_ as they are, so that a resumed learner rounds as the original would
void GraWolf::save_extra(std::string& out) const {
  put_sparse(out, p_, &Param::theta);
  put_sparse(out, p_, &Param::g);
  bytes::put_f64(out, scale_);
}

void GraWolf::load_extra(std::string_view& in) {
  get_sparse(in, p_, &Param::theta, "theta");
  get_sparse(in, p_, &Param::g, "theta_bar");
  scale_ = bytes::get_f64(in, "theta_bar scale");
  if (!(scale_ >= kScaleFloor && scale_ <= 1.0))
    throw std::runtime_error(fmt::format("theta_bar scale {} outside [{}, 1]", scale_, kScaleFloor));
}

// --- Sarsa -------------------------------------------------------------------

Sarsa::Sarsa(const LearnerConfig& cfg, int actions, int n, std::uint32_t params, std::uint64_t seed)
    : FeatureLearner(Kind::kSarsa, actions, n, params, seed), cfg_(cfg) {}

void Sarsa::policy(std::span<const std::uint32_t> phi, std::span<double> out) const {
  const auto k = static_cast<std::size_t>(actions_);
  std::span<double> qs(scratch_.data() + 2 * k, k);
  q_values(phi, qs);
  // learning, or frozen and sampling: the behaviour policy; frozen and greedy: argmax Q
  const bool greedy = frozen_ && evaluation_ == EvalPolicy::kGreedy;
  if (!greedy && cfg_.exploration == Exploration::kSoftmax) {
    for (double& v : qs) v /= cfg_.temperature;
    softmax(qs, out);
    return;
  }
  const double best = *std::max_element(qs.begin(), qs.end());
  const double ties = static_cast<double>(std::count(qs.begin(), qs.end(), best));
  const double eps = greedy ? 0.0 : cfg_.epsilon;
  for (std::size_t a = 0; a < k; ++a)
    out[a] = eps / static_cast<double>(k) + (qs[a] == best ? (1.0 - eps) / ties : 0.0);
}

int Sarsa::choose(std::span<const std::uint32_t> phi) {
  std::span<double> p(scratch_.data(), static_cast<std::size_t>(actions_));
  policy(phi, p);
  return sample(p);
}

void Sarsa::learn(double reward, double tau, std::span<const std::uint32_t> next, int next_action,
                  bool terminal) {
  const double next_q = terminal ? 0.0 : q(phi_of(next, next_action));
  const double discount = tau == 1.0 ? cfg_.gamma : std::pow(cfg_.gamma, tau);
  const double td = reward + discount * next_q - q(phi_of(ep_->phi, ep_->action));
  critic_update(cfg_, phi_of(ep_->phi, ep_->action), td, tau);
}

}  // namespace keepout
