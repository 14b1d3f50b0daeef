// libFuzzer: a replay file (JSON lines), read as keepout render and view read it
#include <cstdint>
#include <sstream>
#include <string>

#include "keepout/experiment.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::istringstream in(std::string(reinterpret_cast<const char*>(data), size));
  try {
    const keepout::Replay r = keepout::read_replay(in, "fuzz.jsonl");
    (void)r;
  } catch (const std::runtime_error&) {
  }
  return 0;
}
