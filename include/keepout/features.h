// learn's feature map: the Keepout game's seven features (eq. 3 of the
// report), tile coded for every action at once (KeepoutTiles), and the tiles
// settings, listed once (visit_tile_settings).
#pragma once

#include <cmath>
#include <cstdint>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>
#include <optional>

#include "keepout/game.h"
#include "keepout/tiles.h"

namespace keepout {

// --- the Keepout feature map: the seven features, tile coded -----------------

enum class TileMode : std::uint8_t { kHash, kIht };
inline constexpr Name<TileMode> kTileModeNames[] = {{"hash", TileMode::kHash}, {"iht", TileMode::kIht}};

struct TileConfig {
  int tilings = 16;
  double distance_width_mm = 800.0;
  double speed_width_mm_s = 1600.0;
  double angle_width_deg = 20.0;        // angles are wrapped: 360 / width tiles round
  std::uint32_t memory_size = 1u << 18;  // parameters per learner
  TileMode mode = TileMode::kHash;
};
void validate(const TileConfig& cfg);  // throws std::invalid_argument naming the key

// Every tiles setting, once, in the order a checkpoint stores them: the config
// keys (tiles.NAME), the checkpoint's tile layout and the config hash all walk
// this list, so a new setting reaches all three by construction (a field
// above, a line here; a field of a type the checkpoint cannot store does not
// compile). f(name, doc, field); C is TileConfig or const TileConfig.
template <class C, class F>
void visit_tile_settings(C& t, F&& f) {
  f("tilings", "tilings per feature vector (report: 16)", t.tilings);
  f("mode", "hash (fast, fixed table) or iht (tiles3's index hash table)", t.mode);
  f("memory_size", "parameters per learner", t.memory_size);
  f("distance_width_mm", "tile width for distances (report: 800)", t.distance_width_mm);
  f("speed_width_mm_s", "tile width for speeds (report: 1600)", t.speed_width_mm_s);
  f("angle_width_deg", "tile width for angles, wrapped (report: 20)", t.angle_width_deg);
}

// phi_sa for every action a of one state: the seven features scaled by their
// tile widths, the action as the int input. The per-tiling coordinates of the
// state are computed once and shared by the K actions. In IHT mode the
// indices are tiles3's; in fast mode the state's tuple is hashed to a block of
// K neighbouring indices and action a takes the a-th. Owns its IHT (iht mode),
// which encoding fills: not thread-safe; a team that shares it shares a thread.
class KeepoutTiles {
 public:
  // mate_features: 0, or kMateFeatures for a learner that shares sensations
  // with a team-mate (its four features are tiled after the seven)
  KeepoutTiles(const TileConfig& cfg, int actions, int mate_features = 0);

  int tilings() const { return cfg_.tilings; }
  int actions() const { return actions_; }
  std::uint32_t memory_size() const { return cfg_.memory_size; }
  const TileConfig& config() const { return cfg_; }
  IndexHashTable* iht() { return iht_ ? &*iht_ : nullptr; }
  const IndexHashTable* iht() const { return iht_ ? &*iht_ : nullptr; }

  int mate_features() const { return inputs_ - kNumFeatures; }

  // out[a * tilings + i] = index of tiling i for action a; out.size() = K * tilings
  void encode(const Features& f, std::span<std::uint32_t> out);
  void encode(const Features& f, std::span<const double> mate, std::span<std::uint32_t> out);

 private:
  static constexpr int kMaxKeepoutInputs = kNumFeatures + kMateFeatures;
  void encode_fast(const std::array<double, kMaxKeepoutInputs>& x, std::span<std::uint32_t> out);
  void encode_reference(const std::array<double, kMaxKeepoutInputs>& x, std::span<std::uint32_t> out);

  // the inputs, the settings and the indices of an encoding in fast mode
  struct LastEncoding {
    int inputs = -1, actions = 0, tilings = 0;
    std::uint32_t memory_size = 0;
    std::array<double, kMaxKeepoutInputs> x{}, inv_width{};
    std::array<int, kMaxKeepoutInputs> wrap{};
    std::vector<std::uint32_t> out;
    bool same(const KeepoutTiles& t, const std::array<double, kMaxKeepoutInputs>& in) const;
    void keep(const KeepoutTiles& t, const std::array<double, kMaxKeepoutInputs>& in,
              std::span<const std::uint32_t> indices);
  };

  TileConfig cfg_;
  int actions_;
  int inputs_;
  std::array<double, kMaxKeepoutInputs> inv_width_;
  std::array<int, kMaxKeepoutInputs> wrap_;
  std::optional<IndexHashTable> iht_;
};

}  // namespace keepout
