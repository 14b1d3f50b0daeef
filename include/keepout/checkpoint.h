// learn's checkpoints as bytes: a LearningAgent encoded and decoded
// (versioned, CRC-32), and the config hash a resumed learner must match.
// Files are experiment's (save_checkpoint, read_checkpoint in match.h).
#pragma once

#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "keepout/agents.h"
#include "keepout/deep.h"
#include "keepout/learner.h"
#include "keepout/names.h"

namespace keepout {

// --- what a checkpoint holds: the kind byte ----------------------------------

// Every checkpoint's body starts with one byte saying what it holds. This is
// the one table of those bytes: a tile-coded learner's is its Learner::Kind,
// a deep policy's is kMlp. A learner added by docs/ARCHITECTURE.md's recipe
// gets the next Learner::Kind and must be entered here; the checks below stop
// the build if it is not, or if its byte is one already taken (the bytes are
// in files: none may change meaning).
enum class CheckpointKind : std::uint8_t { kGraWolf = 0, kPolicyGradient = 1, kSarsa = 2, kMlp = 3 };
inline constexpr Name<CheckpointKind> kCheckpointKinds[] = {{"grawolf", CheckpointKind::kGraWolf},
                                                            {"pg", CheckpointKind::kPolicyGradient},
                                                            {"sarsa", CheckpointKind::kSarsa},
                                                            {"mlp", CheckpointKind::kMlp}};

// the byte a learner's checkpoints start with
constexpr CheckpointKind checkpoint_kind(Learner::Kind k) { return static_cast<CheckpointKind>(k); }
// the learner a byte names, or nullopt (a deep policy, or no kind at all)
constexpr std::optional<Learner::Kind> learner_of_checkpoint(std::uint8_t byte) {
  for (const auto& [name, k] : kLearnerKindNames)
    if (static_cast<std::uint8_t>(checkpoint_kind(k)) == byte) return k;
  return std::nullopt;
}

namespace detail {
constexpr bool checkpoint_kinds_distinct() {
  for (std::size_t i = 0; i < std::size(kCheckpointKinds); ++i)
    for (std::size_t j = i + 1; j < std::size(kCheckpointKinds); ++j)
      if (kCheckpointKinds[i].second == kCheckpointKinds[j].second ||
          kCheckpointKinds[i].first == kCheckpointKinds[j].first)
        return false;
  return true;
}
// every learner is in the table under its own name, and no learner's byte is the deep policy's
constexpr bool every_learner_has_its_kind() {
  for (const auto& [name, k] : kLearnerKindNames) {
    if (checkpoint_kind(k) == CheckpointKind::kMlp) return false;
    if (name_in(kCheckpointKinds, checkpoint_kind(k)) != name) return false;
  }
  return std::size(kCheckpointKinds) == std::size(kLearnerKindNames) + 1;  // the learners and the deep policy
}
}  // namespace detail
static_assert(detail::checkpoint_kinds_distinct(), "two checkpoint kinds share a byte or a name");
static_assert(detail::every_learner_has_its_kind(),
              "a Learner::Kind is missing from kCheckpointKinds, named differently, or takes the deep policy's byte");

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
