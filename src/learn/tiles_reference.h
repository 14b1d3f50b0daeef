// The reference path of the tile coders (tiles.cc): one tuple at a time, as
// tiles3's Python computes it, for any number of tilings. The public functions
// of keepout/tiles.h take it when the tiling count is not a power of two up to
// 64 and a fast path otherwise; tiles_test checks that the two agree. Internal
// to the learn module.
#pragma once

#include "keepout/tiles.h"

namespace keepout::tiles_reference {

void tiles(IndexHashTable& iht, int num_tilings, std::span<const double> floats,
           std::span<const std::int64_t> ints, std::span<std::uint32_t> out);
void tiles_wrap(IndexHashTable& iht, int num_tilings, std::span<const double> floats,
                std::span<const int> wrap_widths, std::span<const std::int64_t> ints,
                std::span<std::uint32_t> out);
void tiles_hashed(std::uint32_t size, int num_tilings, std::span<const double> floats,
                  std::span<const int> wrap_widths, std::span<const std::int64_t> ints,
                  std::span<std::uint32_t> out);

}  // namespace keepout::tiles_reference
