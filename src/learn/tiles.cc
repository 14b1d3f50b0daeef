#include "keepout/tiles.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <type_traits>

#include <fmt/format.h>

#include "keepout/learn.h"  // KeepoutTiles, the feature map
#include "tile_math.h"
#include "tiles_reference.h"

namespace keepout {

// the look-ups of IndexHashTable, the one place that reads its slots and records
struct IhtAccess {
  using Slot = IndexHashTable::Slot;

  // where the probe for a tuple of len coordinates hashing to h ends: its slot,
  // or the empty slot it would take; same(key) says whether the record at key is it
  template <class Same>
  [[gnu::always_inline]] static std::size_t probe(const IndexHashTable& t, std::uint64_t h, std::size_t len,
                                                  Same&& same) {
    const std::size_t mask = t.slots_.size() - 1;
    for (std::size_t s = h & mask;; s = (s + 1) & mask) {
      const Slot& slot = t.slots_[s];
      if (slot.at == 0) return s;
      const std::int64_t* key = t.keys_.data() + slot.at;
      if (slot.hash == h && key[-1] == static_cast<std::int64_t>(len) && same(key)) return s;
    }
  }

  // the entry of the record at (a non-empty slot's) at
  static std::uint32_t entry(const IndexHashTable& t, std::uint64_t at) {
    return static_cast<std::uint32_t>(t.keys_[at - 2]);
  }
  static std::uint64_t at(const IndexHashTable& t, std::size_t s) { return t.slots_[s].at; }

  // a new tuple into the empty slot s (or its fall-back index when full); out
  // of line, so that the probes around it keep their registers
  [[gnu::noinline]] static std::uint32_t insert(IndexHashTable& t, std::size_t s, std::uint64_t h,
                                                std::span<const std::int64_t> coords) {
    if (t.full()) {
      ++t.overfull_;
      return reduce(h, t.size_);
    }
    const std::uint32_t entry = t.count_++;
    t.keys_.push_back(entry);
    t.keys_.push_back(static_cast<std::int64_t>(coords.size()));
    const std::size_t at = t.keys_.size();
    t.keys_.insert(t.keys_.end(), coords.begin(), coords.end());
    t.offsets_.push_back(at);
    t.slots_[s] = Slot{h, at};
    return entry;
  }

  // every IndexHashTable look-up: the indices of n tuples of len coordinates
  // into out[0 .. n), tuple i hashing to hash(i); same(i, key) says whether the
  // record at key is tuple i, write(i, dst) writes it. The probes go first, with
  // no call that could move the keys (so nothing is reloaded), then the tuples
  // not found are inserted in order, as tiles3 would insert them
  template <class Hash, class Same, class Write>
  [[gnu::always_inline]] static void index_each(IndexHashTable& t, int n, std::size_t len, Hash&& hash, Same&& same,
                                                Write&& write, std::uint32_t* out) {
    const auto find = [&](int i, std::uint64_t h) {
      return probe(t, h, len, [&](const std::int64_t* key) { return same(i, key); });
    };
    bool missed = false;
    for (int i = 0; i < n; ++i) {
      const std::uint64_t a = at(t, find(i, hash(i)));
      missed |= a == 0;
      out[i] = a == 0 ? 0 : entry(t, a);
    }
    if (!missed) [[likely]]
      return;
    for (int i = 0; i < n; ++i) {
      const std::uint64_t h = hash(i);
      const std::size_t s = find(i, h);
      if (const std::uint64_t a = at(t, s); a != 0) {
        out[i] = entry(t, a);
        continue;
      }
      std::array<std::int64_t, kMaxTileCoords> c;
      write(i, c.data());
      out[i] = insert(t, s, h, std::span<const std::int64_t>(c.data(), len));
    }
  }
};


namespace {

using namespace tile_math;

// --- power-of-two tilings: all tilings at once --------------------------------
//
// With n = 2^s tilings, q = floor(x n) = Q n + r (0 <= r < n), and tiling t's
// offset for float i, t (2i + 1) = A n + B (0 <= B < n), the coordinate is
//   tiles():     (q + t(2i+1)) >> s  = Q + A + carry
//   tileswrap(): (q + B) >> s        = Q + carry, then mod the width w
// with carry = (r + B) >> s, 0 or 1. So the hash sum of tiling t's tuple is a
// per-call constant (Q's, ints), a per-(t, float count) constant (the A's), and
// per float a value added in the tilings where it carries: the inner loop is
// an add and a mask, with no multiply, over all tilings (docs/PERFORMANCE.md).


// t K_0 + sum_{i < k} A_{t,i} K_{i+1}: the tiling's own term and tiles()'s
// whole-tile offsets, hashed; [kMaxShift + 1] holds t K_0 alone (tileswrap)
using TilingTerms = std::array<std::array<std::array<std::uint64_t, kMaxFastTilings>, kMaxTileCoords>, kMaxShift + 2>;
const TilingTerms& tiling_terms() {
  static const auto table = [] {
    auto v = std::make_unique<TilingTerms>();
    for (int s = 0; s <= kMaxShift; ++s)
      for (int t = 0; t < (1 << s); ++t) {
        std::uint64_t sum = static_cast<std::uint64_t>(t) * kPositionKeys[0];
        for (std::size_t k = 0; k < static_cast<std::size_t>(kMaxTileCoords); ++k) {
          (*v)[static_cast<std::size_t>(s)][k][static_cast<std::size_t>(t)] = sum;
          const std::int64_t a = (static_cast<std::int64_t>(t) * static_cast<std::int64_t>(2 * k + 1)) >> s;
          if (k + 1 < kPositionKeys.size()) sum += static_cast<std::uint64_t>(a) * kPositionKeys[k + 1];
        }
      }
    for (int t = 0; t < kMaxFastTilings; ++t) (*v)[kMaxShift + 1][0][static_cast<std::size_t>(t)] = static_cast<std::uint64_t>(t) * kPositionKeys[0];
    return v;
  }();
  return *table;
}

// one float's share of every tiling's coordinate
struct FloatPart {
  std::int64_t q;      // floor(x n)
  std::int64_t base;   // Q, or Q mod the wrap width
  std::int64_t r;      // q mod n
  std::int64_t width;  // wrap width, 0 = none
};

struct FastInput {
  bool whole_tiles = false;  // tiles() (true) or tileswrap() (false) offsets
  std::size_t k = 0;
  std::array<FloatPart, kMaxTileCoords> part;
  std::span<const std::int64_t> ints;

  std::size_t tuple_size() const { return 1 + k + ints.size(); }
  // coordinate i of tiling t, with st = t (2i + 1), as tiles3 computes it
  // (shift = log2 of the tiling count, as a constant)
  template <bool WholeTiles, int Shift>
  [[gnu::always_inline]] std::int64_t coord(std::size_t i, std::int64_t st) const {
    const FloatPart& p = part[i];
    if constexpr (WholeTiles) {
      return (p.q + st) >> Shift;
    } else {
      // Q + carry, wrapping round from the last tile to 0 (width 0: c never equals it but at 0)
      const std::int64_t v = p.base + ((p.r + (st & ((std::int64_t{1} << Shift) - 1))) >> Shift);
      return v == p.width ? 0 : v;
    }
  }
  // tiling t's tuple into c[0 .. tuple_size()), tail for the ints
  template <bool WholeTiles, int Shift>
  void write_tuple(std::int64_t* c, std::int64_t t, std::span<const std::int64_t> tail) const {
    c[0] = t;
    for (std::size_t i = 0; i < k; ++i) c[1 + i] = coord<WholeTiles, Shift>(i, t * static_cast<std::int64_t>(2 * i + 1));
    for (std::size_t j = 0; j < tail.size(); ++j) c[1 + k + j] = tail[j];
  }
};

// two 64-bit lanes (GCC and Clang's vector extension: SSE2 on any x86-64)
using U64x2 = std::uint64_t __attribute__((vector_size(16)));

// the coordinate steps of tiling t < 64 by tuple position: 0 for the tiling's
// own position 0, t (2i + 1) at position i + 1 for float i
using TilingSteps = std::array<std::array<std::uint64_t, kMaxTileCoords>, kMaxFastTilings>;
constexpr TilingSteps kTilingSteps = [] {
  TilingSteps v{};
  for (std::size_t t = 0; t < v.size(); ++t)
    for (std::size_t p = 1; p < v[t].size(); ++p) v[t][p] = t * (2 * p - 1);
  return v;
}();

// the IHT probe's comparison of a stored tuple with a tiling's, two positions
// at a time without building the tuple. Per float, as unsigned lanes (so that
// shifts are logical, which SSE2 has for 64 bits):
//   tiles():     c = ((q + 2^52) + t(2i+1)) >> s  -  2^52 >> s   (q + 2^52 >= 0: |q| <= 2^52)
//   tileswrap(): carry = (r + (t(2i+1) & (n-1))) >> s,  c = base + (d & -carry)
// with d = 1, or -base where a carry wraps round to tile 0 (as in tiling_sums).
// Position 0, the tiling, has lanes that give 0, and t is added to it.
template <bool WholeTiles, int Shift>
struct TupleCheck {
  static constexpr std::uint64_t kBias = std::uint64_t{1} << 52;
  const FastInput& in;
  std::size_t pairs;                         // positions 0 .. 2 pairs - 1 go as pairs
  std::array<U64x2, kMaxTileCoords / 2> a;  // q + 2^52, or r
  std::array<U64x2, kMaxTileCoords / 2> base, d;

  explicit TupleCheck(const FastInput& fi) : in(fi), pairs((fi.k + 1) / 2) {
    for (std::size_t j = 0; j < pairs; ++j)
      for (int l = 0; l < 2; ++l) {
        const std::size_t pos = 2 * j + static_cast<std::size_t>(l);
        if (pos == 0) {
          a[j][l] = WholeTiles ? kBias : 0;
          base[j][l] = d[j][l] = 0;
          continue;
        }
        const FloatPart& p = fi.part[pos - 1];
        if constexpr (WholeTiles) {
          a[j][l] = static_cast<std::uint64_t>(p.q) + kBias;
        } else {
          a[j][l] = static_cast<std::uint64_t>(p.r);
          base[j][l] = static_cast<std::uint64_t>(p.base);
          d[j][l] = (p.width != 0 && p.base == p.width - 1) ? 0 - static_cast<std::uint64_t>(p.base) : 1;
        }
      }
  }
  // whether key holds tiling t's tuple (t, c_1..c_k, tail...)
  [[gnu::always_inline]] bool same(const std::int64_t* key, std::int64_t t, std::span<const std::int64_t> tail) const {
    const std::uint64_t* st = kTilingSteps[static_cast<std::size_t>(t)].data();
    U64x2 acc = {0, 0};
    U64x2 tiling = {static_cast<std::uint64_t>(t), 0};  // added to position 0 only
    for (std::size_t j = 0; j < pairs; ++j) {
      U64x2 stored, step;
      std::memcpy(&stored, key + 2 * j, sizeof stored);
      std::memcpy(&step, st + 2 * j, sizeof step);
      U64x2 c;
      if constexpr (WholeTiles) {
        c = ((a[j] + step) >> Shift) - (kBias >> Shift);
      } else {
        const U64x2 carry = (a[j] + (step & ((std::uint64_t{1} << Shift) - 1))) >> Shift;
        c = base[j] + (d[j] & (0 - carry));
      }
      acc |= stored ^ (c + tiling);
      tiling = U64x2{0, 0};
    }
    std::int64_t diff = static_cast<std::int64_t>(acc[0] | acc[1]);
    const std::size_t k = in.k;
    if (k % 2 == 0)  // the last float, or the tiling when there are none, on its own
      diff |= key[k] ^ (k == 0 ? t : in.coord<WholeTiles, Shift>(k - 1, t * static_cast<std::int64_t>(2 * k - 1)));
    const std::int64_t* rest = key + 1 + k;
    if (tail.size() == 1) [[likely]]  // the usual single int, without a loop
      diff |= rest[0] ^ tail[0];
    else
      for (std::size_t j = 0; j < tail.size(); ++j) diff |= rest[j] ^ tail[j];
    return diff == 0;
  }
};

// the parts of floats[i] * scale[i] * N (scale null: 1); widths null for tiles()
template <int N>
[[gnu::always_inline]] inline void fast_input(FastInput& in, const double* floats, const double* scale,
                                              std::size_t k, const int* widths,
                                              std::span<const std::int64_t> ints) {
  constexpr int shift = std::countr_zero(static_cast<unsigned>(N));
  in.whole_tiles = widths == nullptr;
  in.k = k;
  in.ints = ints;
  for (std::size_t i = 0; i < k; ++i) {
    const std::int64_t q = floor_int(scale ? floats[i] * scale[i] * N : floats[i] * N, i);
    const std::int64_t w = widths ? widths[i] : 0;
    const std::int64_t big = q >> shift;
    in.part[i] = {q, w != 0 ? wrap_mod(big, w) : big, q & (N - 1), w};
  }
}

// B_{t,i} = t (2i + 1) mod 2^s as bytes, for t < 64 (zero past 2^s)
using CarryOffsets = std::array<std::array<std::array<std::uint8_t, kMaxFastTilings>, kMaxTileCoords>, kMaxShift + 1>;
constexpr CarryOffsets kCarryOffsets = [] {
  CarryOffsets b{};
  for (int s = 0; s <= kMaxShift; ++s)
    for (int i = 0; i < kMaxTileCoords; ++i)
      for (int t = 0; t < (1 << s); ++t)
        b[static_cast<std::size_t>(s)][static_cast<std::size_t>(i)][static_cast<std::size_t>(t)] =
            static_cast<std::uint8_t>((t * (2 * i + 1)) & ((1 << s) - 1));
  return b;
}();

// sixteen bytes as one vector (GCC and Clang's vector extension: SSE2 on any
// x86-64, NEON on ARM, plain loops elsewhere)
using Bytes16 = std::uint8_t __attribute__((vector_size(16)));

// h[t] = the hash sum (before the avalanche) of tiling t's tuple, t < N. The
// floats go in groups of four: per tiling, which of a group's floats carry is
// a 4-bit number (found for 16 tilings at once, a byte each), and the group
// adds the precomputed sum of that subset of its carry values.
template <int N>
[[gnu::always_inline]] inline void tiling_sums(const FastInput& in, std::uint64_t* h) {
  constexpr int shift = std::countr_zero(static_cast<unsigned>(N));
  constexpr std::size_t chunks = (N + 15) / 16;
  constexpr std::size_t kMaxGroups = (kMaxTileCoords + 3) / 4;
  std::uint64_t s0 = kHashSeed + in.tuple_size();
  for (std::size_t j = 0; j < in.ints.size(); ++j)
    s0 += static_cast<std::uint64_t>(in.ints[j]) * kPositionKeys[1 + in.k + j];
  const std::size_t groups = (in.k + 3) / 4;
  alignas(16) std::array<std::array<std::uint8_t, chunks * 16>, kMaxGroups> bits;
  std::array<std::array<std::uint64_t, 16>, kMaxGroups> subset;
  for (std::size_t g = 0; g < groups; ++g) {
    std::array<std::uint64_t, 4> d{};
    std::array<std::uint8_t, 4> r{};
    const std::size_t members = std::min<std::size_t>(4, in.k - 4 * g);
    for (std::size_t j = 0; j < members; ++j) {
      const FloatPart& p = in.part[4 * g + j];
      const std::uint64_t key = kPositionKeys[4 * g + j + 1];
      const std::uint64_t bk = static_cast<std::uint64_t>(p.base) * key;
      s0 += bk;
      // what a carry adds: one tile more, or back round to 0 from the last
      d[j] = (p.width != 0 && p.base == p.width - 1) ? 0 - bk : key;
      r[j] = static_cast<std::uint8_t>(p.r);
    }
    // sums[m] = the sum of d[j] over the bits j of m, built by doubling in
    // 2-lane vectors (integer sums: any order gives the same value)
    std::array<U64x2, 8> sums;
    sums[0] = U64x2{0, d[0]};
    sums[1] = sums[0] + d[1];
    sums[2] = sums[0] + d[2];
    sums[3] = sums[1] + d[2];
    for (std::size_t m = 0; m < 4; ++m) sums[4 + m] = sums[m] + d[3];
    std::memcpy(subset[g].data(), sums.data(), sizeof sums);
    for (std::size_t c = 0; c < chunks; ++c) {
      Bytes16 acc = {};
      for (std::size_t j = 0; j < members; ++j) {
        Bytes16 b;
        std::memcpy(&b, &kCarryOffsets[shift][4 * g + j][16 * c], sizeof b);
        const Bytes16 carry = (b + r[j]) >> shift;  // 0 or 1: r + B < 2n <= 128
        acc |= carry << static_cast<int>(j);
      }
      std::memcpy(&bits[g][16 * c], &acc, sizeof acc);
    }
  }
  const auto& terms = in.whole_tiles ? tiling_terms()[shift][in.k] : tiling_terms()[kMaxShift + 1][0];
  for (std::size_t t = 0; t < static_cast<std::size_t>(N); ++t) h[t] = s0 + terms[t];
  for (std::size_t g = 0; g < groups; ++g)
    for (std::size_t t = 0; t < static_cast<std::size_t>(N); ++t) h[t] += subset[g][bits[g][t]];
}

// f(std::integral_constant<int, n>{}) for a power-of-two n <= 64
template <class F>
void with_tilings(int n, F&& f) {
  switch (n) {
    case 1: return f(std::integral_constant<int, 1>{});
    case 2: return f(std::integral_constant<int, 2>{});
    case 4: return f(std::integral_constant<int, 4>{});
    case 8: return f(std::integral_constant<int, 8>{});
    case 16: return f(std::integral_constant<int, 16>{});
    case 32: return f(std::integral_constant<int, 32>{});
    default: return f(std::integral_constant<int, 64>{});
  }
}



// the fast path of tiles/tiles_wrap/tiles_hashed; widths null for tiles();
// body(h, in, std::integral_constant<int, N>{}) with hash_finish(h[t]) the hash of tiling t's tuple
template <class Body>
void code_fast(int num_tilings, std::span<const double> floats, const int* widths,
               std::span<const std::int64_t> ints, Body&& body) {
  with_tilings(num_tilings, [&](auto n) {
    constexpr int N = decltype(n)::value;
    FastInput in;
    fast_input<N>(in, floats.data(), nullptr, floats.size(), widths, ints);
    alignas(64) std::array<std::uint64_t, N> h;
    tiling_sums<N>(in, h.data());
    body(h.data(), in, n);
  });
}

// the indices in iht of the N tilings' tuples (t, the coordinates of in,
// tail), whose hashes are h(t), into out[0 .. N)
template <bool WholeTiles, int N, class Hash>
[[gnu::always_inline]] inline void iht_indices(IndexHashTable& iht,
                                               const TupleCheck<WholeTiles, std::countr_zero(unsigned{N})>& check,
                                               std::span<const std::int64_t> tail, Hash&& h, std::uint32_t* out) {
  constexpr int kShift = std::countr_zero(unsigned{N});
  const FastInput& in = check.in;
  const std::size_t len = 1 + in.k + tail.size();
  IhtAccess::index_each(
      iht, N, len, h, [&](int t, const std::int64_t* key) { return check.same(key, t, tail); },
      [&](int t, std::int64_t* c) { in.write_tuple<WholeTiles, kShift>(c, t, tail); }, out);
}

}  // namespace

std::uint64_t hash_coords(std::span<const std::int64_t> coords) { return hash_finish(coords_sum(coords)); }

std::uint64_t coord_key(std::size_t i) {
  if (i >= kPositionKeys.size()) throw std::out_of_range("coord_key: position past kMaxTileCoords");
  return kPositionKeys[i];
}

double IndexHashTable::bytes_for(std::uint32_t size) {
  return static_cast<double>(sizeof(Slot)) * static_cast<double>(std::bit_ceil(static_cast<std::size_t>(size) * 2)) +
         8.0 * size;
}

IndexHashTable::IndexHashTable(std::uint32_t size) : size_(size) {
  if (size == 0) throw std::invalid_argument("IndexHashTable: size must be positive");
  slots_.assign(std::bit_ceil(static_cast<std::size_t>(size) * 2), Slot{0, 0});
  offsets_.reserve(static_cast<std::size_t>(size));
}

void IndexHashTable::clear() {
  std::fill(slots_.begin(), slots_.end(), Slot{0, 0});
  offsets_.clear();
  keys_.clear();
  count_ = 0;
  overfull_ = 0;
}

std::span<const std::int64_t> IndexHashTable::key(std::uint32_t i) const {
  const std::size_t at = offsets_[i];
  return std::span<const std::int64_t>(keys_).subspan(at, static_cast<std::size_t>(keys_[at - 1]));
}

std::uint32_t IndexHashTable::index(std::span<const std::int64_t> coords) {
  if (coords.size() > static_cast<std::size_t>(kMaxTileCoords))
    throw std::invalid_argument(fmt::format("IndexHashTable: a tuple of {} coordinates; at most {}", coords.size(), kMaxTileCoords));
  const std::uint64_t h = iht_finish(coords_sum(coords));
  std::uint32_t out;
  IhtAccess::index_each(
      *this, 1, coords.size(), [&](int) { return h; },
      [&](int, const std::int64_t* key) { return std::equal(coords.begin(), coords.end(), key); },
      [&](int, std::int64_t* c) { std::copy(coords.begin(), coords.end(), c); }, &out);
  return out;
}

std::optional<std::uint32_t> IndexHashTable::find(std::span<const std::int64_t> coords) const {
  const std::uint64_t h = iht_finish(coords_sum(coords));
  const std::size_t s = IhtAccess::probe(
      *this, h, coords.size(), [&](const std::int64_t* key) { return std::equal(coords.begin(), coords.end(), key); });
  if (const std::uint64_t at = IhtAccess::at(*this, s); at != 0) return IhtAccess::entry(*this, at);
  if (full()) return reduce(h, size_);
  return std::nullopt;
}


// --- the public functions: the fast path, or the reference -------------------

void tiles(IndexHashTable& iht, int num_tilings, std::span<const double> floats,
           std::span<const std::int64_t> ints, std::span<std::uint32_t> out) {
  if (!fast_path(num_tilings)) return tiles_reference::tiles(iht, num_tilings, floats, ints, out);  // checks too
  check_sizes(num_tilings, floats.size(), ints.size(), out);
  code_fast(num_tilings, floats, nullptr, ints, [&](const std::uint64_t* h, const FastInput& in, auto n) {
    constexpr int N = decltype(n)::value;
    const TupleCheck<true, std::countr_zero(unsigned{N})> check(in);
    iht_indices<true, N>(iht, check, ints, [&](int t) { return iht_finish(h[t]); }, out.data());
  });
}

void tiles_wrap(IndexHashTable& iht, int num_tilings, std::span<const double> floats,
                std::span<const int> wrap_widths, std::span<const std::int64_t> ints,
                std::span<std::uint32_t> out) {
  if (!fast_path(num_tilings)) return tiles_reference::tiles_wrap(iht, num_tilings, floats, wrap_widths, ints, out);
  check_sizes(num_tilings, floats.size(), ints.size(), out);
  const auto w = zip_widths(floats, wrap_widths);
  code_fast(num_tilings, floats, w.data(), ints, [&](const std::uint64_t* h, const FastInput& in, auto n) {
    constexpr int N = decltype(n)::value;
    const TupleCheck<false, std::countr_zero(unsigned{N})> check(in);
    iht_indices<false, N>(iht, check, ints, [&](int t) { return iht_finish(h[t]); }, out.data());
  });
}

void tiles_hashed(std::uint32_t size, int num_tilings, std::span<const double> floats,
                  std::span<const int> wrap_widths, std::span<const std::int64_t> ints,
                  std::span<std::uint32_t> out) {
  if (!fast_path(num_tilings))
    return tiles_reference::tiles_hashed(size, num_tilings, floats, wrap_widths, ints, out);  // checks too
  if (size == 0) throw std::invalid_argument("tiles_hashed: size must be positive");
  check_sizes(num_tilings, floats.size(), ints.size(), out);
  std::array<int, kMaxTileCoords> w;
  if (!wrap_widths.empty()) w = zip_widths(floats, wrap_widths);
  code_fast(num_tilings, floats, wrap_widths.empty() ? nullptr : w.data(), ints,
            [&, size](const std::uint64_t* h, const FastInput&, auto n) {
              std::uint32_t* const o = out.data();
              for (int t = 0; t < decltype(n)::value; ++t) o[t] = reduce(hash_finish(h[t]), size);
            });
}

// --- Keepout feature map: its fast path (the rest is features.cc) ----------

// the same indices, all tilings at once (power-of-two tiling counts)
void KeepoutTiles::encode_fast(const std::array<double, kMaxKeepoutInputs>& x, std::span<std::uint32_t> out) {
  const auto inputs = static_cast<std::size_t>(inputs_);
  const auto k = static_cast<std::uint32_t>(actions_);
  with_tilings(cfg_.tilings, [&](auto nt) {
    constexpr int N = decltype(nt)::value;
    alignas(64) std::array<std::uint64_t, N> h;
    FastInput in;
    if (!iht_) {
      // fast mode: the K actions' parameters of a tiling are neighbours, and
      // share a cache line or two (docs/PERFORMANCE.md); the input count is a
      // constant (7, or 11 with a team-mate)
      auto hashed = [&](auto count) {
        fast_input<N>(in, x.data(), inv_width_.data(), decltype(count)::value, wrap_.data(), {});
        tiling_sums<N>(in, h.data());
        const std::uint32_t blocks = cfg_.memory_size / k;
        alignas(64) std::array<std::uint32_t, N> base;
        for (std::uint32_t t = 0; t < N; ++t) base[t] = reduce(hash_finish(h[t]), blocks) * k;
        for (std::uint32_t a = 0; a < k; ++a) {
          std::uint32_t* o = out.data() + a * N;
          for (std::uint32_t t = 0; t < N; ++t) o[t] = base[t] + a;
        }
      };
      if (inputs == kNumFeatures)
        hashed(std::integral_constant<std::size_t, kNumFeatures>{});
      else
        hashed(std::integral_constant<std::size_t, kMaxKeepoutInputs>{});
      return;
    }
    // IHT mode, action-major, as the K calls of tileswrap insert them; the
    // action only adds its own term to each tiling's hash sum
    const std::array<std::int64_t, 1> action = {0};
    fast_input<N>(in, x.data(), inv_width_.data(), inputs, wrap_.data(), action);
    tiling_sums<N>(in, h.data());
    const std::uint64_t action_key = kPositionKeys[1 + inputs];
    const TupleCheck<false, std::countr_zero(unsigned{N})> check(in);
    for (std::uint32_t a = 0; a < k; ++a) {
      const std::array<std::int64_t, 1> tail = {a};
      iht_indices<false, N>(*iht_, check, tail,
                            [&](int t) { return iht_finish(h[static_cast<std::size_t>(t)] + a * action_key); },
                            out.data() + a * N);
    }
  });
}

}  // namespace keepout
