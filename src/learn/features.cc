// The Keepout feature map: the seven features (and a team-mate's four)
// scaled by their tile widths and tile coded for every action
// (KeepoutTiles). Its fast path, encode_fast, is in tiles.cc, beside the
// all-tilings-at-once coder it is made of.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include <fmt/format.h>

#include "keepout/features.h"
#include "tile_math.h"
#include "tiles_reference.h"

namespace keepout {

using namespace tile_math;

void validate(const TileConfig& c) {
  auto fail = [](std::string_view key, std::string_view allowed) {
    throw InvalidConfig(std::string(key), std::string(allowed));
  };
  if (c.tilings < 1 || c.tilings > 64) fail("tiles.tilings", "must be in [1, 64]");
  if (!(c.distance_width_mm > 0.0) || !std::isfinite(c.distance_width_mm))
    fail("tiles.distance_width_mm", "must be a positive number");
  if (!(c.speed_width_mm_s > 0.0) || !std::isfinite(c.speed_width_mm_s))
    fail("tiles.speed_width_mm_s", "must be a positive number");
  const double per_turn = 360.0 / c.angle_width_deg;
  if (!(c.angle_width_deg > 0.0) || std::abs(per_turn - std::round(per_turn)) > 1e-9)
    fail("tiles.angle_width_deg", "must divide 360 (angles wrap round)");
  // a learner holds a few vectors of memory_size doubles: 2^26 of them are 512 MiB each
  if (c.memory_size < 64 || c.memory_size > (1u << 26))
    fail("tiles.memory_size", "must be in [64, 67108864] (2^26: a learner keeps several vectors of this many doubles)");
}

KeepoutTiles::KeepoutTiles(const TileConfig& cfg, int actions, int mate_features)
    : cfg_(cfg), actions_(actions), inputs_(kNumFeatures + mate_features) {
  validate(cfg_);
  if (mate_features != 0 && mate_features != kMateFeatures)
    throw std::invalid_argument(fmt::format("KeepoutTiles: {} or 0 team-mate features", kMateFeatures));
  const double angle = deg_to_rad(cfg_.angle_width_deg);
  const int per_turn = static_cast<int>(std::lround(360.0 / cfg_.angle_width_deg));
  for (int f = 0; f < inputs_; ++f) {
    bool is_angle, is_speed;
    if (f < kNumFeatures) {
      is_angle = f == kSeparation || f == kAttackerHeading || f == kDefenderHeading;
      is_speed = f == kAttackerSpeed || f == kDefenderSpeed;
    } else {
      const int m = f - kNumFeatures;
      is_angle = m == kMateAngle || m == kMateHeading;
      is_speed = m == kMateSpeed;
    }
    const double width = is_angle ? angle : is_speed ? cfg_.speed_width_mm_s : cfg_.distance_width_mm;
    inv_width_[static_cast<std::size_t>(f)] = 1.0 / width;
    wrap_[static_cast<std::size_t>(f)] = is_angle ? per_turn : 0;
  }
  if (cfg_.mode == TileMode::kIht) iht_.emplace(cfg_.memory_size);
}

void KeepoutTiles::encode(const Features& f, std::span<std::uint32_t> out) { encode(f, {}, out); }

void KeepoutTiles::encode(const Features& f, std::span<const double> mate, std::span<std::uint32_t> out) {
  if (out.size() != static_cast<std::size_t>(actions_ * cfg_.tilings))
    throw std::invalid_argument("KeepoutTiles::encode: out must hold actions * tilings indices");
  if (static_cast<int>(mate.size()) != inputs_ - kNumFeatures)
    throw std::invalid_argument(fmt::format("KeepoutTiles::encode: {} team-mate features given, {} expected",
                                            mate.size(), inputs_ - kNumFeatures));
  std::array<double, kMaxKeepoutInputs> x{};
  std::copy(f.begin(), f.end(), x.begin());
  if (!mate.empty()) std::copy(mate.begin(), mate.end(), x.begin() + kNumFeatures);
  if (!fast_path(cfg_.tilings)) return encode_reference(x, out);
  if (iht_) return encode_fast(x, out);  // (the table fills as it encodes: no memo)
  // fast mode is a function of the inputs and the settings alone: the last
  // encoding in this thread is reused when both are the same (in a 1 v 1 match
  // the two learners tile the same features one after the other)
  thread_local LastEncoding last;
  if (last.same(*this, x)) {
    std::copy(last.out.begin(), last.out.end(), out.begin());
    return;
  }
  encode_fast(x, out);
  last.keep(*this, x, out);
}

bool KeepoutTiles::LastEncoding::same(const KeepoutTiles& t, const std::array<double, kMaxKeepoutInputs>& in) const {
  const auto n = static_cast<std::size_t>(t.inputs_) * sizeof(double);
  return inputs == t.inputs_ && std::memcmp(x.data(), in.data(), n) == 0 && actions == t.actions_ &&
         tilings == t.cfg_.tilings && memory_size == t.cfg_.memory_size &&
         std::memcmp(inv_width.data(), t.inv_width_.data(), n) == 0 &&
         std::memcmp(wrap.data(), t.wrap_.data(), static_cast<std::size_t>(t.inputs_) * sizeof(int)) == 0;
}

void KeepoutTiles::LastEncoding::keep(const KeepoutTiles& t, const std::array<double, kMaxKeepoutInputs>& in,
                                      std::span<const std::uint32_t> indices) {
  inputs = t.inputs_;
  x = in;
  actions = t.actions_;
  tilings = t.cfg_.tilings;
  memory_size = t.cfg_.memory_size;
  inv_width = t.inv_width_;
  wrap = t.wrap_;
  out.assign(indices.begin(), indices.end());
}

// tiles3's calls on the scaled features: in IHT mode K calls of tileswrap, one
// an action (with the action as the int); in fast mode the state's tuple of each
// tiling hashed to one of memory_size / K blocks, and action a the a-th in it
void KeepoutTiles::encode_reference(const std::array<double, kMaxKeepoutInputs>& x, std::span<std::uint32_t> out) {
  const auto n = static_cast<std::size_t>(cfg_.tilings);
  const auto inputs = static_cast<std::size_t>(inputs_);
  std::array<double, kMaxKeepoutInputs> scaled;
  for (std::size_t i = 0; i < inputs; ++i) scaled[i] = x[i] * inv_width_[i];
  const std::span<const double> xs(scaled.data(), inputs);
  const std::span<const int> ws(wrap_.data(), inputs);
  if (iht_) {
    for (int a = 0; a < actions_; ++a) {
      const std::array<std::int64_t, 1> action = {a};
      tiles_reference::tiles_wrap(*iht_, cfg_.tilings, xs, ws, action, out.subspan(static_cast<std::size_t>(a) * n, n));
    }
    return;
  }
  const auto k = static_cast<std::uint32_t>(actions_);
  std::array<std::uint32_t, 64> block;
  tiles_reference::tiles_hashed(cfg_.memory_size / k, cfg_.tilings, xs, ws, {}, std::span(block.data(), n));
  for (std::uint32_t a = 0; a < k; ++a)
    for (std::size_t t = 0; t < n; ++t) out[a * n + t] = block[t] * k + a;
}

}  // namespace keepout
