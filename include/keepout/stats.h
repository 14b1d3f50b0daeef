// stats: intervals and win tables: what every result is reported with. Part of the
// experiment module.
#pragma once

#include <cstdint>
#include <span>

#include "keepout/game.h"

namespace keepout {

// --- statistics --------------------------------------------------------------

// the mean of samples with its 95% Student-t interval (half width 0 for one sample)
struct MeanInterval {
  double mean = 0.0;
  double half_width = 0.0;
  int n = 0;
};
MeanInterval mean_interval(std::span<const double> samples);
// mean -+ half width, clamped to what the quantity can take ([0, 1] for a
// fraction: a t interval of win fractions may otherwise leave it)
struct Interval;
Interval bounds(const MeanInterval& m, double lo = 0.0, double hi = 1.0);
// Student's t quantile for a two-sided 95% interval
double t_quantile_975(int degrees_of_freedom);

struct Interval {
  double lo = 0.0;
  double hi = 0.0;
};

// the Wilson score interval for `successes` out of `n`, 95% by default
Interval wilson(std::int64_t successes, std::int64_t n, double z = 1.959963984540054);

// Newcombe's hybrid score interval (his method 10) for the difference of two
// proportions, a/n - b/m, from their Wilson intervals; 95% by default
Interval difference_interval(std::int64_t a, std::int64_t n, std::int64_t b, std::int64_t m,
                             double z = 1.959963984540054);

// Two worlds' outcomes on the same starts (keepout transfer: the rig's trial
// k and the simulator's trial k from the same seed): how often they agree,
// and the paired difference of their win fractions, (a only - b only) / n,
// with the normal 95% interval of a paired difference of proportions
struct PairedOutcomes {
  std::int64_t n = 0, agree = 0, a_only = 0, b_only = 0;  // a won and b lost: a_only
  void add(bool a_won, bool b_won) {
    ++n;
    agree += a_won == b_won;
    a_only += a_won && !b_won;
    b_only += b_won && !a_won;
  }
  double gap() const;
  Interval gap_interval(double z = 1.959963984540054) const;
};

// outcome counts of a series of trials
struct WinTable {
  std::int64_t trials = 0;
  std::int64_t attacker_wins = 0;
  std::int64_t impeded = 0;
  std::int64_t timeouts = 0;
  double total_seconds = 0.0;  // simulated time, summed over trials

  void add(const TrialResult& r);
  std::int64_t defender_wins() const { return impeded + timeouts; }
  double fraction(std::int64_t count) const {
    return trials > 0 ? static_cast<double>(count) / static_cast<double>(trials) : 0.0;
  }
  double mean_trial_seconds() const {
    return trials > 0 ? total_seconds / static_cast<double>(trials) : 0.0;
  }
};

}  // namespace keepout
