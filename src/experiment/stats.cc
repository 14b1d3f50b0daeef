#include <cmath>

#include "keepout/experiment.h"

namespace keepout {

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

}  // namespace keepout
