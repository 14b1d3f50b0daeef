// The arithmetic that every tile coder shares (the library's own header):
// the tuple hash and its finishes, Python's floor division and modulo, the
// exact floor of a scaled input, and the size checks. tiles.cc (the fast
// path, the IHT), tiles_reference.cc (the reference path) and features.cc
// (the Keepout feature map) use it; all of it inlines.
#pragma once

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <span>
#include <stdexcept>

#include <fmt/format.h>

#include "keepout/tiles.h"

namespace keepout::tile_math {

constexpr std::uint64_t kMul = 0x9e3779b97f4a7c15ULL;

// the hash of a tuple: each coordinate times its own odd constant, summed
// (independent multiplies, no dependency chain), then one avalanche. Two
// tuples collide before the avalanche only if sum (c_i - c'_i) K_i = 0 mod 2^64
constexpr std::uint64_t position_key(std::size_t i) {
  std::uint64_t z = 0x9e3779b97f4a7c15ULL * (i + 1);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return (z ^ (z >> 31)) | 1;
}
constexpr auto kPositionKeys = [] {
  std::array<std::uint64_t, kMaxTileCoords> k{};
  for (std::size_t i = 0; i < k.size(); ++i) k[i] = position_key(i);
  return k;
}();
constexpr std::uint64_t hash_finish(std::uint64_t h) {
  h ^= h >> 31;
  h *= 0xbf58476d1ce4e5b9ULL;
  h ^= h >> 29;
  h *= kMul;
  return h ^ (h >> 32);
}
constexpr std::uint64_t kHashSeed = 0x243f6a8885a308d3ULL;
// the IndexHashTable's lighter finish: one multiply and a fold. A bijection of
// the sum, like hash_finish, so tuples collide no more often; enough to spread
// the slots, and the fall-back indices of a full table take its top bits
constexpr std::uint64_t iht_finish(std::uint64_t h) {
  h *= kMul;
  return h ^ (h >> 29);
}
inline std::uint64_t coords_sum(std::span<const std::int64_t> coords) {
  std::uint64_t h = kHashSeed + coords.size();
  for (std::size_t i = 0; i < coords.size(); ++i) h += static_cast<std::uint64_t>(coords[i]) * kPositionKeys[i];
  return h;
}

// Python's // and % for a positive divisor; a shift when n is a power of two
// (the usual tiling counts), where >> of a signed value floors
constexpr std::int64_t floor_div(std::int64_t a, std::int64_t n) {
  if ((n & (n - 1)) == 0) return a >> std::countr_zero(static_cast<std::uint64_t>(n));
  const std::int64_t q = a / n;
  return (a % n != 0 && a < 0) ? q - 1 : q;
}
constexpr std::int64_t floor_mod(std::int64_t a, std::int64_t n) {
  if ((n & (n - 1)) == 0) return a & (n - 1);
  const std::int64_t r = a % n;
  return r < 0 ? r + n : r;
}
// floor_mod without a division for the common case of a within one width
constexpr std::int64_t wrap_mod(std::int64_t a, std::int64_t w) {
  if (a >= 0 && a < w) return a;
  if (a < 0 && a >= -w) return a + w;
  return floor_mod(a, w);
}

[[noreturn, gnu::noinline, gnu::cold]] inline void bad_float(double x, std::size_t i) {
  throw std::invalid_argument(fmt::format(
      "tiles: float input {} scaled by the tiling count is {}; expected a finite number below 2^52", i, x));
}

// floor(x) as an integer, exactly, without libm (the default x86-64 build has
// no SSE4.1 round instruction); inputs whose floor is not a safe integer are
// refused rather than turned into garbage indices
[[gnu::always_inline]] inline std::int64_t floor_int(double x, std::size_t i) {
  if (!(std::abs(x) < 0x1p52)) [[unlikely]]
    bad_float(x, i);
  const auto v = static_cast<std::int64_t>(x);  // truncates toward zero
  return v - static_cast<std::int64_t>(static_cast<double>(v) > x);
}

[[noreturn, gnu::noinline, gnu::cold]] inline void bad_sizes(int num_tilings, std::size_t floats, std::size_t ints) {
  if (num_tilings < 1) throw std::invalid_argument("tiles: num_tilings must be at least 1");
  if (1 + floats + ints > static_cast<std::size_t>(kMaxTileCoords))
    throw std::invalid_argument(
        fmt::format("tiles: at most {} floats and ints together", kMaxTileCoords - 1));
  throw std::invalid_argument("tiles: out must hold num_tilings indices");
}

inline void check_sizes(int num_tilings, std::size_t floats, std::size_t ints, std::span<std::uint32_t> out) {
  if (num_tilings < 1 || 1 + floats + ints > static_cast<std::size_t>(kMaxTileCoords) ||
      out.size() != static_cast<std::size_t>(num_tilings)) [[unlikely]]
    bad_sizes(num_tilings, floats, ints);
}

// tileswrap zips floats with widths: a missing width means no wrap
inline std::array<int, kMaxTileCoords> zip_widths(std::span<const double> floats, std::span<const int> wrap_widths) {
  std::array<int, kMaxTileCoords> w{};
  const std::size_t n = std::min(wrap_widths.size(), floats.size());
  for (std::size_t i = 0; i < n; ++i) {
    if (wrap_widths[i] < 0)
      throw std::invalid_argument(fmt::format("tiles: wrap width {} is {}; expected 0 (no wrap) or more", i, wrap_widths[i]));
    w[i] = wrap_widths[i];
  }
  return w;
}

// the fast path (tiles.cc: all tilings at once) takes power-of-two tiling counts up to 64
constexpr int kMaxShift = 6;
constexpr int kMaxFastTilings = 1 << kMaxShift;
constexpr bool fast_path(int num_tilings) {
  return num_tilings >= 1 && num_tilings <= kMaxFastTilings && (num_tilings & (num_tilings - 1)) == 0;
}

}  // namespace keepout::tile_math
