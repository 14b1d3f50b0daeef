// tiles: tile coding (CMAC), compatible with Sutton's tiles3. Part of the
// learn module, and knows nothing of the game (the Keepout feature map,
// KeepoutTiles, is in features.h).
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <vector>


namespace keepout {

// coordinates of one tile: [tiling, c_1 .. c_n, ints ...]; n + ints <= this - 1
constexpr int kMaxTileCoords = 32;

// tiles3's index hash table: a coordinate tuple gets the next free index the
// first time it is seen; once the table is full, new tuples are hashed into
// [0, size) and may collide (tiles3 does the same with Python's hash; ours is
// a different hash, so only those fall-back values differ from tiles3's)
class IndexHashTable {
 public:
  explicit IndexHashTable(std::uint32_t size);
  // what a table of `size` entries allocates up front (its slots and offsets), for a check before building one
  static double bytes_for(std::uint32_t size);

  std::uint32_t size() const { return size_; }
  std::uint32_t count() const { return count_; }
  bool full() const { return count() >= size_; }
  std::uint64_t overfull_count() const { return overfull_; }

  // the tuple's index, inserting it if new; at most kMaxTileCoords coordinates
  std::uint32_t index(std::span<const std::int64_t> coords);
  // without inserting (tiles3's readonly): nullopt for unseen tuples while there is room
  std::optional<std::uint32_t> find(std::span<const std::int64_t> coords) const;

  // the stored tuples in index order, for checkpoints
  std::span<const std::int64_t> key(std::uint32_t index) const;
  void clear();

 private:
  friend struct IhtAccess;  // the look-ups of the tile coders (tiles.cc)
  // a tuple is stored as [entry, length, c_1 .. c_length]; a slot points at c_1,
  // so a probe reads the slot and then one record, nothing else
  struct Slot {
    std::uint64_t hash;
    std::uint64_t at;  // position of the record's first coordinate in keys_, 0 = empty
  };

  std::uint32_t size_;
  std::uint32_t count_ = 0;
  std::uint64_t overfull_ = 0;
  std::vector<Slot> slots_;             // open addressing, linear probing
  std::vector<std::size_t> offsets_;    // per entry, its first coordinate in keys_
  std::vector<std::int64_t> keys_;      // the records, one after another
};

// the hash keepout's fast mode uses for coordinate tuples (the IndexHashTable
// finishes the same sum more lightly: its slots and fall-back indices)
std::uint64_t hash_coords(std::span<const std::int64_t> coords);
// the odd multiplier of position i in both hashes' sum (seed + size + sum c_i K_i),
// for tests that need two tuples with the same hash
std::uint64_t coord_key(std::size_t i);
// [0, size) from the top 32 bits of a hash, without division (Lemire's reduction)
inline std::uint32_t reduce(std::uint64_t h, std::uint32_t size) {
  return static_cast<std::uint32_t>(((h >> 32) * size) >> 32);
}

// tiles3: tiles(iht, numtilings, floats, ints); out.size() = num_tilings
void tiles(IndexHashTable& iht, int num_tilings, std::span<const double> floats,
           std::span<const std::int64_t> ints, std::span<std::uint32_t> out);
// tiles3: tileswrap(iht, numtilings, floats, wrapwidths, ints); width 0 = no wrap
void tiles_wrap(IndexHashTable& iht, int num_tilings, std::span<const double> floats,
                std::span<const int> wrap_widths, std::span<const std::int64_t> ints,
                std::span<std::uint32_t> out);
// the fast mode: the same coordinates hashed straight into [0, size)
void tiles_hashed(std::uint32_t size, int num_tilings, std::span<const double> floats,
                  std::span<const int> wrap_widths, std::span<const std::int64_t> ints,
                  std::span<std::uint32_t> out);

}  // namespace keepout
