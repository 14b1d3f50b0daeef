#include <algorithm>
#include <cmath>
#include <limits>

#include "keepout/experiment.h"

namespace keepout {

double t_quantile_975(int df) {
  static constexpr double kTable[] = {12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306,
                                      2.262,  2.228, 2.201, 2.179, 2.160, 2.145, 2.131, 2.120,
                                      2.110,  2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064,
                                      2.060,  2.056, 2.052, 2.048, 2.045, 2.042};
  if (df < 1) return std::numeric_limits<double>::infinity();
  if (df <= 30) return kTable[df - 1];
  return 1.959964 + 2.5 / df;  // within 0.002 of the exact quantile beyond 30
}

Interval bounds(const MeanInterval& m, double lo, double hi) {
  return {std::clamp(m.mean - m.half_width, lo, hi), std::clamp(m.mean + m.half_width, lo, hi)};
}

MeanInterval mean_interval(std::span<const double> x) {
  MeanInterval m;
  m.n = static_cast<int>(x.size());
  if (x.empty()) return m;
  double sum = 0.0;
  for (double v : x) sum += v;
  m.mean = sum / m.n;
  if (m.n < 2) return m;
  double ss = 0.0;
  for (double v : x) ss += (v - m.mean) * (v - m.mean);
  m.half_width = t_quantile_975(m.n - 1) * std::sqrt(ss / (m.n - 1) / m.n);
  return m;
}

Interval wilson(std::int64_t successes, std::int64_t n, double z) {
  if (n <= 0) return {0.0, 1.0};
  const double nn = static_cast<double>(n);
  const double p = static_cast<double>(successes) / nn;
  const double z2 = z * z;
  const double denom = 1.0 + z2 / nn;
  const double centre = (p + z2 / (2.0 * nn)) / denom;
  const double half = z / denom * std::sqrt(p * (1.0 - p) / nn + z2 / (4.0 * nn * nn));
  // at p = 0 (p = 1) the bound is exactly 0 (1); rounding would leave 2e-19
  return {successes <= 0 ? 0.0 : std::max(0.0, centre - half), successes >= n ? 1.0 : std::min(1.0, centre + half)};
}

Interval difference_interval(std::int64_t a, std::int64_t n, std::int64_t b, std::int64_t m, double z) {
  if (n <= 0 || m <= 0) return {-1.0, 1.0};
  const double p = static_cast<double>(a) / static_cast<double>(n), q = static_cast<double>(b) / static_cast<double>(m);
  const Interval wp = wilson(a, n, z), wq = wilson(b, m, z);
  const double d = p - q;
  return {std::max(-1.0, d - std::hypot(p - wp.lo, wq.hi - q)), std::min(1.0, d + std::hypot(wp.hi - p, q - wq.lo))};
}

void WinTable::add(const TrialResult& r) {
  ++trials;
  total_seconds += r.duration_s;
  switch (r.outcome) {
    case Outcome::kAttackerWins: ++attacker_wins; break;
    case Outcome::kImpeded: ++impeded; break;
    case Outcome::kTimeout: ++timeouts; break;
    case Outcome::kRunning: break;
  }
}

double PairedOutcomes::gap() const {
  return n > 0 ? static_cast<double>(a_only - b_only) / static_cast<double>(n) : 0.0;
}

Interval PairedOutcomes::gap_interval(double z) const {
  const double d = gap();
  const double nn = static_cast<double>(std::max<std::int64_t>(n, 1));
  const double half = z * std::sqrt(std::max(0.0, static_cast<double>(a_only + b_only) / nn - d * d) / nn);
  return {d - half, d + half};
}

}  // namespace keepout
