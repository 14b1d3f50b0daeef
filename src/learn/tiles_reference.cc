// The reference path of the tile coders: tiles3's Python, written out, for any
// number of tilings (tiles_reference.h)
#include "tiles_reference.h"

#include <algorithm>
#include <array>
#include <stdexcept>

#include "tile_math.h"

namespace keepout::tiles_reference {

namespace {

using namespace tile_math;

// --- the reference path: any number of tilings, one tuple at a time ------------
//
// tiles3's Python, written out: each tiling's coordinates, then one look-up.
// The public functions take it when the tiling count is not a power of two up
// to 64; tiles_test checks on random inputs that the fast path agrees with it.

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

template <class Index>
void code(int num_tilings, std::span<const double> floats, std::span<const int> wrap,
          std::span<const std::int64_t> ints, std::span<std::uint32_t> out, Index&& index) {
  std::array<std::int64_t, kMaxTileCoords> q;
  for (std::size_t i = 0; i < floats.size(); ++i) q[i] = floor_int(floats[i] * num_tilings, i);
  std::array<std::int64_t, kMaxTileCoords> c;
  for (int t = 0; t < num_tilings; ++t) {
    int n = tiling_coords(t, num_tilings, std::span(q.data(), floats.size()), wrap, c.data());
    for (std::int64_t v : ints) c[static_cast<std::size_t>(n++)] = v;
    out[static_cast<std::size_t>(t)] = index(std::span<const std::int64_t>(c.data(), static_cast<std::size_t>(n)));
  }
}

}  // namespace

void tiles(IndexHashTable& iht, int num_tilings, std::span<const double> floats,
           std::span<const std::int64_t> ints, std::span<std::uint32_t> out) {
  check_sizes(num_tilings, floats.size(), ints.size(), out);
  code(num_tilings, floats, {}, ints, out, [&](auto c) { return iht.index(c); });
}

void tiles_wrap(IndexHashTable& iht, int num_tilings, std::span<const double> floats,
                std::span<const int> wrap_widths, std::span<const std::int64_t> ints,
                std::span<std::uint32_t> out) {
  check_sizes(num_tilings, floats.size(), ints.size(), out);
  const auto w = zip_widths(floats, wrap_widths);
  // never empty: an empty span is how code() tells tiles() from tileswrap()
  const std::span<const int> widths(w.data(), std::max<std::size_t>(floats.size(), 1));
  code(num_tilings, floats, widths, ints, out, [&](auto c) { return iht.index(c); });
}

void tiles_hashed(std::uint32_t size, int num_tilings, std::span<const double> floats,
                  std::span<const int> wrap_widths, std::span<const std::int64_t> ints,
                  std::span<std::uint32_t> out) {
  if (size == 0) throw std::invalid_argument("tiles_hashed: size must be positive");
  check_sizes(num_tilings, floats.size(), ints.size(), out);
  std::array<int, kMaxTileCoords> w{};
  if (!wrap_widths.empty()) w = zip_widths(floats, wrap_widths);
  const std::span<const int> widths =
      wrap_widths.empty() ? std::span<const int>{}
                          : std::span<const int>(w.data(), std::max<std::size_t>(floats.size(), 1));
  code(num_tilings, floats, widths, ints, out, [&](auto c) { return reduce(hash_coords(c), size); });
}

}  // namespace keepout::tiles_reference
