// The frame every keepout checkpoint has, whatever it holds (a tile-coded
// learner, agents.cc; a deep policy, deep.cc): magic bytes, the format
// version, the total length, the body, and a CRC-32 of everything before it.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "keepout/checkpoint.h"

namespace keepout::frame {

// the frame's start, the length left to fill: append the body, then finish()
std::string begin(std::uint32_t version);
// fills in the total length and appends the CRC-32
void finish(std::string& out);

struct Opened {
  std::uint32_t version = 0;
  std::string_view body;  // after the header, before the CRC
};
// checks magic, version (1 to kCheckpointVersion), length and CRC, saying which failed
Opened open(std::string_view all);

// the kind byte of a deep policy (kCheckpointKinds, checkpoint.h)
constexpr std::uint8_t kMlpKind = static_cast<std::uint8_t>(CheckpointKind::kMlp);
// the first format that holds a deep policy
constexpr std::uint32_t kMlpVersion = 6;

// the body of a deep policy's checkpoint, after its kind byte
Checkpoint decode_mlp(std::string_view body);

}  // namespace keepout::frame
