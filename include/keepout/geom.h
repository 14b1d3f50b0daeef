// geom: plane vectors, angles and the seeded random generator that every other
// module draws from. Millimetres, seconds and radians throughout.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstddef>
#include <numbers>

namespace keepout {

struct Vec2 {
  double x = 0.0;
  double y = 0.0;

  constexpr Vec2& operator+=(Vec2 o) { x += o.x; y += o.y; return *this; }
  constexpr Vec2& operator-=(Vec2 o) { x -= o.x; y -= o.y; return *this; }
  constexpr Vec2& operator*=(double s) { x *= s; y *= s; return *this; }
  friend constexpr Vec2 operator+(Vec2 a, Vec2 b) { return {a.x + b.x, a.y + b.y}; }
  friend constexpr Vec2 operator-(Vec2 a, Vec2 b) { return {a.x - b.x, a.y - b.y}; }
  friend constexpr Vec2 operator-(Vec2 a) { return {-a.x, -a.y}; }
  friend constexpr Vec2 operator*(Vec2 a, double s) { return {a.x * s, a.y * s}; }
  friend constexpr Vec2 operator*(double s, Vec2 a) { return {a.x * s, a.y * s}; }
  friend constexpr Vec2 operator/(Vec2 a, double s) { return {a.x / s, a.y / s}; }
  friend constexpr bool operator==(Vec2, Vec2) = default;
};

constexpr double dot(Vec2 a, Vec2 b) { return a.x * b.x + a.y * b.y; }
// z component of the 3-d cross product: positive when b is counter-clockwise of a
constexpr double cross(Vec2 a, Vec2 b) { return a.x * b.y - a.y * b.x; }
constexpr double norm2(Vec2 a) { return dot(a, a); }
// sqrt of the dot product: hypot's overflow care costs several times more,
// and keepout's lengths are millimetres, nowhere near overflow
inline double norm(Vec2 a) { return std::sqrt(dot(a, a)); }
inline double distance(Vec2 a, Vec2 b) { return norm(a - b); }
// a rotated by +90 degrees (counter-clockwise)
constexpr Vec2 perp_ccw(Vec2 a) { return {-a.y, a.x}; }
// unit vector along a, or fallback when a is (numerically) zero
inline Vec2 unit_or(Vec2 a, Vec2 fallback) {
  const double n = norm(a);
  return n > 1e-12 ? a / n : fallback;
}
inline Vec2 rotate(Vec2 a, double radians) {
  const double c = std::cos(radians), s = std::sin(radians);
  return {c * a.x - s * a.y, s * a.x + c * a.y};
}
inline Vec2 polar(double length, double radians) {
  return {length * std::cos(radians), length * std::sin(radians)};
}

constexpr double kPi = std::numbers::pi;
constexpr double deg_to_rad(double deg) { return deg * (kPi / 180.0); }

// angle wrapped to (-pi, pi]
double wrap_angle(double radians);
// signed angle that turns direction `from` onto direction `to`, in (-pi, pi];
// 0 when either vector is zero
double signed_angle(Vec2 from, Vec2 to);

// xoshiro256** seeded through splitmix64: small, fast, and the same stream on
// every platform (std:: distributions are implementation-defined, so keepout
// never uses them)
class Rng {
 public:
  explicit Rng(std::uint64_t seed);

  std::uint64_t next_u64();
  // uniform in [0, 1), 53 random bits
  double uniform();
  // uniform in [lo, hi)
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  // standard normal (Box-Muller, one of the pair; two uniforms a draw)
  double normal();
  // uniform integer in [0, n), unbiased; n > 0
  std::uint32_t below(std::uint32_t n);

  // the whole generator state, for checkpoints
  const std::uint64_t* state() const { return s_; }
  void set_state(const std::uint64_t (&s)[4]) { for (int i = 0; i < 4; ++i) s_[i] = s[i]; }

 private:
  std::uint64_t s_[4];
};

// seed for stream `stream` of experiment seed `seed`: independent generators
// for the world and each agent that do not depend on run order or threads
std::uint64_t derive_seed(std::uint64_t seed, std::uint64_t stream);

}  // namespace keepout
