#include "keepout/tiles.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

namespace keepout {

namespace {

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

// hash_coords of tiling t's tuple (t, c_1..c_k, ints...) without building the
// tuple, for a power-of-two number of tilings (1 << shift): the hot path
std::uint64_t hash_tiling(int t, int shift, std::span<const std::int64_t> q, const int* wrap,
                          std::span<const std::int64_t> ints) {
  const std::int64_t mask = (std::int64_t{1} << shift) - 1;
  std::uint64_t h = kHashSeed + 1 + q.size() + ints.size() + static_cast<std::uint64_t>(t) * kPositionKeys[0];
  std::int64_t b = t;
  for (std::size_t i = 0; i < q.size(); ++i) {
    std::int64_t c;
    if (wrap == nullptr) {
      c = (q[i] + b) >> shift;
    } else {
      c = (q[i] + (b & mask)) >> shift;
      const int w = wrap[i];
      if (w != 0 && (c < 0 || c >= w)) c = floor_mod(c, w);
    }
    h += static_cast<std::uint64_t>(c) * kPositionKeys[i + 1];
    b += 2 * t;
  }
  for (std::size_t j = 0; j < ints.size(); ++j)
    h += static_cast<std::uint64_t>(ints[j]) * kPositionKeys[q.size() + 1 + j];
  return h;
}

// tiles3's coordinates of one tiling, into c (without the ints); returns the count
int tiling_coords(int tiling, int num_tilings, std::span<const std::int64_t> q,
                  std::span<const int> wrap, std::int64_t* c) {
  int n = 0;
  c[n++] = tiling;
  std::int64_t b = tiling;
  for (std::size_t i = 0; i < q.size(); ++i) {
    const int width = i < wrap.size() ? wrap[i] : 0;
    if (wrap.empty()) {
      c[n++] = floor_div(q[i] + b, num_tilings);  // tiles()
    } else {
      const std::int64_t v = floor_div(q[i] + floor_mod(b, num_tilings), num_tilings);  // tileswrap()
      c[n++] = width != 0 ? floor_mod(v, width) : v;
    }
    b += 2 * tiling;
  }
  return n;
}

void check_sizes(int num_tilings, std::size_t floats, std::size_t ints, std::span<std::uint32_t> out) {
  if (num_tilings < 1) throw std::invalid_argument("tiles: num_tilings must be at least 1");
  if (1 + floats + ints > static_cast<std::size_t>(kMaxTileCoords))
    throw std::invalid_argument(
        fmt::format("tiles: at most {} floats and ints together", kMaxTileCoords - 1));
  if (out.size() != static_cast<std::size_t>(num_tilings))
    throw std::invalid_argument("tiles: out must hold num_tilings indices");
}

template <class Index>
void code(int num_tilings, std::span<const double> floats, std::span<const int> wrap,
          std::span<const std::int64_t> ints, std::span<std::uint32_t> out, Index&& index) {
  check_sizes(num_tilings, floats.size(), ints.size(), out);
  std::array<std::int64_t, kMaxTileCoords> q;
  for (std::size_t i = 0; i < floats.size(); ++i)
    q[i] = static_cast<std::int64_t>(std::floor(floats[i] * num_tilings));
  std::array<std::int64_t, kMaxTileCoords> c;
  for (int t = 0; t < num_tilings; ++t) {
    int n = tiling_coords(t, num_tilings, std::span(q.data(), floats.size()), wrap, c.data());
    for (std::int64_t v : ints) c[static_cast<std::size_t>(n++)] = v;
    out[static_cast<std::size_t>(t)] = index(std::span<const std::int64_t>(c.data(), static_cast<std::size_t>(n)));
  }
}

}  // namespace

std::uint64_t hash_coords(std::span<const std::int64_t> coords) {
  std::uint64_t h = kHashSeed + coords.size();
  for (std::size_t i = 0; i < coords.size(); ++i) h += static_cast<std::uint64_t>(coords[i]) * kPositionKeys[i];
  return hash_finish(h);
}

IndexHashTable::IndexHashTable(std::uint32_t size) : size_(size) {
  if (size == 0) throw std::invalid_argument("IndexHashTable: size must be positive");
  slots_.assign(std::bit_ceil(static_cast<std::size_t>(size) * 2), 0);
  hashes_.reserve(size);
  offsets_.reserve(static_cast<std::size_t>(size) + 1);
  offsets_.push_back(0);
}

void IndexHashTable::clear() {
  std::fill(slots_.begin(), slots_.end(), 0);
  hashes_.clear();
  offsets_.assign(1, 0);
  keys_.clear();
  overfull_ = 0;
}

std::span<const std::int64_t> IndexHashTable::key(std::uint32_t i) const {
  return std::span<const std::int64_t>(keys_).subspan(offsets_[i], offsets_[i + 1] - offsets_[i]);
}

// the slot holding coords, or the empty slot where they would go
std::uint32_t IndexHashTable::lookup(std::span<const std::int64_t> coords, std::uint64_t h) const {
  const std::size_t mask = slots_.size() - 1;
  for (std::size_t s = h & mask;; s = (s + 1) & mask) {
    const std::uint32_t e = slots_[s];
    if (e == 0) return static_cast<std::uint32_t>(s);
    if (hashes_[e - 1] == h && std::ranges::equal(key(e - 1), coords))
      return static_cast<std::uint32_t>(s);
  }
}

std::optional<std::uint32_t> IndexHashTable::find(std::span<const std::int64_t> coords) const {
  const std::uint64_t h = hash_coords(coords);
  const std::uint32_t e = slots_[lookup(coords, h)];
  if (e != 0) return e - 1;
  if (full()) return reduce(h, size_);
  return std::nullopt;
}

std::uint32_t IndexHashTable::index(std::span<const std::int64_t> coords) {
  const std::uint64_t h = hash_coords(coords);
  const std::uint32_t s = lookup(coords, h);
  if (slots_[s] != 0) return slots_[s] - 1;
  if (full()) {
    ++overfull_;
    return reduce(h, size_);
  }
  const std::uint32_t i = count();
  hashes_.push_back(h);
  keys_.insert(keys_.end(), coords.begin(), coords.end());
  offsets_.push_back(static_cast<std::uint32_t>(keys_.size()));
  slots_[s] = i + 1;
  return i;
}

void tiles(IndexHashTable& iht, int num_tilings, std::span<const double> floats,
           std::span<const std::int64_t> ints, std::span<std::uint32_t> out) {
  code(num_tilings, floats, {}, ints, out, [&](auto c) { return iht.index(c); });
}

void tiles_wrap(IndexHashTable& iht, int num_tilings, std::span<const double> floats,
                std::span<const int> wrap_widths, std::span<const std::int64_t> ints,
                std::span<std::uint32_t> out) {
  // tileswrap zips floats with widths: a missing width means no wrap
  std::array<int, kMaxTileCoords> w{};
  std::copy_n(wrap_widths.begin(), std::min(wrap_widths.size(), floats.size()), w.begin());
  code(num_tilings, floats, std::span<const int>(w.data(), std::max<std::size_t>(floats.size(), 1)),
       ints, out, [&](auto c) { return iht.index(c); });
}

void tiles_hashed(std::uint32_t size, int num_tilings, std::span<const double> floats,
                  std::span<const int> wrap_widths, std::span<const std::int64_t> ints,
                  std::span<std::uint32_t> out) {
  if (size == 0) throw std::invalid_argument("tiles_hashed: size must be positive");
  if (std::has_single_bit(static_cast<unsigned>(num_tilings))) {
    check_sizes(num_tilings, floats.size(), ints.size(), out);
    std::array<std::int64_t, kMaxTileCoords> q;
    for (std::size_t i = 0; i < floats.size(); ++i)
      q[i] = static_cast<std::int64_t>(std::floor(floats[i] * num_tilings));
    std::array<int, kMaxTileCoords> w{};
    std::copy_n(wrap_widths.begin(), std::min(wrap_widths.size(), floats.size()), w.begin());
    const int shift = std::countr_zero(static_cast<unsigned>(num_tilings));
    const std::span<const std::int64_t> qs(q.data(), floats.size());
    for (int t = 0; t < num_tilings; ++t)
      out[static_cast<std::size_t>(t)] =
          reduce(hash_finish(hash_tiling(t, shift, qs, wrap_widths.empty() ? nullptr : w.data(), ints)), size);
    return;
  }
  std::array<int, kMaxTileCoords> w{};
  std::copy_n(wrap_widths.begin(), std::min(wrap_widths.size(), floats.size()), w.begin());
  const std::span<const int> wrap =
      wrap_widths.empty() ? std::span<const int>{}
                          : std::span<const int>(w.data(), std::max<std::size_t>(floats.size(), 1));
  code(num_tilings, floats, wrap, ints, out, [&](auto c) { return reduce(hash_coords(c), size); });
}

// --- Keepout feature map -----------------------------------------------------

void validate(const TileConfig& c) {
  auto fail = [](std::string_view key, std::string_view allowed) {
    throw std::invalid_argument(fmt::format("{}: {}", key, allowed));
  };
  if (c.tilings < 1 || c.tilings > 64) fail("tiles.tilings", "must be in [1, 64]");
  if (!(c.distance_width_mm > 0.0) || !std::isfinite(c.distance_width_mm))
    fail("tiles.distance_width_mm", "must be a positive number");
  if (!(c.speed_width_mm_s > 0.0) || !std::isfinite(c.speed_width_mm_s))
    fail("tiles.speed_width_mm_s", "must be a positive number");
  const double per_turn = 360.0 / c.angle_width_deg;
  if (!(c.angle_width_deg > 0.0) || std::abs(per_turn - std::round(per_turn)) > 1e-9)
    fail("tiles.angle_width_deg", "must divide 360 (angles wrap round)");
  if (c.memory_size < 64) fail("tiles.memory_size", "must be at least 64");
}

KeepoutTiles::KeepoutTiles(const TileConfig& cfg, int actions) : cfg_(cfg), actions_(actions) {
  validate(cfg_);
  const double angle = deg_to_rad(cfg_.angle_width_deg);
  const int per_turn = static_cast<int>(std::lround(360.0 / cfg_.angle_width_deg));
  for (int f = 0; f < kNumFeatures; ++f) {
    const bool is_angle = f == kSeparation || f == kAttackerHeading || f == kDefenderHeading;
    const bool is_speed = f == kAttackerSpeed || f == kDefenderSpeed;
    const double width = is_angle ? angle : is_speed ? cfg_.speed_width_mm_s : cfg_.distance_width_mm;
    inv_width_[static_cast<std::size_t>(f)] = 1.0 / width;
    wrap_[static_cast<std::size_t>(f)] = is_angle ? per_turn : 0;
  }
  if (cfg_.mode == TileMode::kIht) iht_.emplace(cfg_.memory_size);
}

void KeepoutTiles::encode(const Features& f, std::span<std::uint32_t> out) {
  const int n = cfg_.tilings;
  if (out.size() != static_cast<std::size_t>(actions_ * n))
    throw std::invalid_argument("KeepoutTiles::encode: out must hold actions * tilings indices");
  std::array<std::int64_t, kNumFeatures> q;
  for (std::size_t i = 0; i < q.size(); ++i)
    q[i] = static_cast<std::int64_t>(std::floor(f[i] * inv_width_[i] * n));
  const auto k = static_cast<std::uint32_t>(actions_);
  if (!iht_ && std::has_single_bit(static_cast<unsigned>(n))) {
    // fast mode: the state part of a tiling picks a block of K neighbouring
    // entries and the action picks one in it, so the K actions' parameters
    // share a cache line or two (docs/PERFORMANCE.md)
    const std::uint32_t blocks = cfg_.memory_size / k;
    const int shift = std::countr_zero(static_cast<unsigned>(n));
    for (int t = 0; t < n; ++t) {
      const std::uint32_t base = reduce(hash_finish(hash_tiling(t, shift, q, wrap_.data(), {})), blocks) * k;
      for (std::uint32_t a = 0; a < k; ++a) out[a * static_cast<std::uint32_t>(n) + static_cast<std::uint32_t>(t)] = base + a;
    }
    return;
  }
  // coordinates of every tiling, with a slot at the end for the action
  std::array<std::array<std::int64_t, kNumFeatures + 2>, 64> c;
  for (int t = 0; t < n; ++t) tiling_coords(t, n, q, wrap_, c[static_cast<std::size_t>(t)].data());
  if (iht_) {
    // action-major, as K calls of tiles3's tileswrap would insert them
    for (int a = 0; a < actions_; ++a)
      for (int t = 0; t < n; ++t) {
        auto& ct = c[static_cast<std::size_t>(t)];
        ct[kNumFeatures + 1] = a;
        out[static_cast<std::size_t>(a * n + t)] = iht_->index(ct);
      }
    return;
  }
  // fast mode, any number of tilings
  const std::uint32_t blocks = cfg_.memory_size / k;
  for (int t = 0; t < n; ++t) {
    std::uint64_t h = kHashSeed + kNumFeatures + 1;
    const auto& ct = c[static_cast<std::size_t>(t)];
    for (std::size_t i = 0; i < kNumFeatures + 1; ++i) h += static_cast<std::uint64_t>(ct[i]) * kPositionKeys[i];
    const std::uint32_t base = reduce(hash_finish(h), blocks) * k;
    for (std::uint32_t a = 0; a < k; ++a) out[a * static_cast<std::uint32_t>(n) + static_cast<std::uint32_t>(t)] = base + a;
  }
}

}  // namespace keepout
