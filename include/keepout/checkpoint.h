// learn's checkpoints as bytes: a LearningAgent encoded and decoded
// (versioned, CRC-32), and the config hash a resumed learner must match.
// Files are experiment's (save_checkpoint, read_checkpoint in match.h).
#pragma once

#include <cmath>
#include <cstdint>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "keepout/agents.h"
#include "keepout/deep.h"

namespace keepout {

// --- checkpoints -------------------------------------------------------------

// A checkpoint (format in docs/ALGORITHMS.md): magic, format version, total
// length, learner kind, role, feature layout, config hash, the learner's
// settings and state, the tile table, then a CRC-32 of everything before it.
// Decoding checks each in turn and says which failed.
// 2 added actor_gamma_t, trace_tau; 3 the team-mate inputs (share-sensation)
// after the trial count; 4 stores the settings by name, from the one list
// (visit_learner_settings); 5 the game it was trained in, as TOML, at the end;
// 6 adds the deep policy (kind "mlp", deep.h), and only it: tile-coded
// learners are still written as 5. 1 to 5 are read too
constexpr std::uint32_t kCheckpointVersion = 6;
std::string encode_checkpoint(const LearningAgent& agent);

// a decoded checkpoint: owns the agent it holds, a tile-coded learner or a
// deep policy (one of the two is set)
struct Checkpoint {
  std::unique_ptr<LearningAgent> agent;  // frozen; unfreeze to go on learning
  std::unique_ptr<MlpAgent> deep;        // a deep policy (keepout.deep): plays frozen
  std::uint64_t config_hash = 0;         // the learner's; 0 for a deep policy
  LearnerConfig learner;

  Role role() const;
  const std::string& game() const;  // the game it was trained in, as TOML (may be empty)
  std::string_view kind() const;    // "grawolf", "pg", "sarsa", "ppo", "dqn"
  std::unique_ptr<Agent> take();    // the agent, whichever it is
};
// throws std::runtime_error saying what is wrong (truncated, corrupted, version, layout)
Checkpoint decode_checkpoint(std::string_view bytes);

// the hash of the settings a checkpoint must match to resume training;
// mate_features (a share-sensation learner's team-mate inputs) adds to it
// only when not 0, so that the hashes of other learners stay what they were
std::uint64_t learner_config_hash(const TileConfig& tiles, const LearnerConfig& cfg, int actions,
                                  Learner::Kind kind, int mate_features = 0);

}  // namespace keepout
