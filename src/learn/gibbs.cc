// the Gibbs distribution (learners.h): softmax with a vectorised e^x for x <= 0
#include <cstdint>
#include <cstring>
#include <span>

#include "lanes.h"
#include "learners.h"

namespace keepout {

namespace {

// e^x for x <= 0, two at a time, within 2 ulp of std::exp (tested): x = n ln 2
// + r with |r| <= ln 2 / 2 (Cody and Waite's two-part ln 2), e^r by its Taylor
// polynomial to r^13 (the remainder < 1e-17), 2^n built in the exponent bits.
// Below -708 (e^x < 3.3e-308) x is taken as -708, so nothing is subnormal
[[gnu::always_inline]] inline V2d exp_lanes(V2d x) {
  constexpr double kShifter = 0x1.8p52;  // adding it rounds to an integer, kept in the low bits
  const V2d lo = {-708.0, -708.0};
  x = x < lo ? lo : x;
  const V2d shifter = {kShifter, kShifter};
  const V2d kd = x * 0x1.71547652b82fep0 + shifter;  // x / ln 2 + 1.5 2^52
  const V2d n = kd - shifter;
  const V2d r = (x - n * 0x1.62e42fee00000p-1) - n * 0x1.a39ef35793c76p-33;
  V2d p = r * (1.0 / 6227020800.0) + 1.0 / 479001600.0;  // 1/13!, 1/12!
  p = p * r + 1.0 / 39916800.0;
  p = p * r + 1.0 / 3628800.0;
  p = p * r + 1.0 / 362880.0;
  p = p * r + 1.0 / 40320.0;
  p = p * r + 1.0 / 5040.0;
  p = p * r + 1.0 / 720.0;
  p = p * r + 1.0 / 120.0;
  p = p * r + 1.0 / 24.0;
  p = p * r + 1.0 / 6.0;
  p = p * r + 0.5;
  p = p * r + 1.0;
  p = p * r + 1.0;
  V2i bits;
  std::memcpy(&bits, &kd, sizeof bits);
  V2i kbits;
  const V2d sh = shifter;
  std::memcpy(&kbits, &sh, sizeof kbits);
  bits = (bits - kbits + 1023) << 52;  // n, from the low bits, into the exponent
  V2d scale;
  std::memcpy(&scale, &bits, sizeof scale);
  return p * scale;
}

}  // namespace

void softmax(std::span<const double> logits, std::span<double> p) {
  const std::size_t n = logits.size();
  double m = logits[0];
  for (std::size_t i = 1; i < n; ++i) m = logits[i] > m ? logits[i] : m;
  V2d z2 = {0.0, 0.0};
  std::size_t i = 0;
  for (; i + 2 <= n; i += 2) {
    const V2d e = exp_lanes(V2d{logits[i] - m, logits[i + 1] - m});
    p[i] = e[0];
    p[i + 1] = e[1];
    z2 += e;
  }
  double z = z2[0] + z2[1];
  if (i < n) z += p[i] = exp_lanes(V2d{logits[i] - m, 0.0})[0];
  const double inv = 1.0 / z;
  for (std::size_t j = 0; j < n; ++j) p[j] *= inv;
}

// the policy and the average policy at once (learn()): two softmaxes over
// neighbouring arrays of k logits each, their 2k exponentials taken in pairs
void softmax_pair(std::span<double> both) {
  const std::size_t k = both.size() / 2;
  double m[2] = {both[0], both[k]};
  for (std::size_t i = 1; i < k; ++i) {
    m[0] = both[i] > m[0] ? both[i] : m[0];
    m[1] = both[k + i] > m[1] ? both[k + i] : m[1];
  }
  const std::size_t n = 2 * k;
  for (std::size_t i = 0; i < n; i += 2) {
    const V2d e = exp_lanes(V2d{both[i] - m[i >= k], both[i + 1] - m[i + 1 >= k]});
    both[i] = e[0];
    both[i + 1] = e[1];
  }
  double z[2] = {0.0, 0.0};
  for (std::size_t i = 0; i < k; ++i) {
    z[0] += both[i];
    z[1] += both[k + i];
  }
  const double inv[2] = {1.0 / z[0], 1.0 / z[1]};
  for (std::size_t i = 0; i < k; ++i) {
    both[i] *= inv[0];
    both[k + i] *= inv[1];
  }
}

double exp_nonpositive(double x) { return exp_lanes(V2d{x, x})[0]; }

}  // namespace keepout
