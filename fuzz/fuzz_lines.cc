// libFuzzer: JSON lines on standard input, as keepout tiles, keepout nxt
// encode and keepout nxt decode read them (one target each: KEEPOUT_FUZZ_LINES)
#include <cstdint>
#include <cstdio>
#include <sstream>
#include <string>

#include "cli.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static std::FILE* null = std::fopen("/dev/null", "w");
  std::istringstream in(std::string(reinterpret_cast<const char*>(data), size));
#if KEEPOUT_FUZZ_LINES == 0
  // the input's length chooses the coder: odd, hashed with wrapping; even, an
  // IHT. The IHT is small: it fills (and takes the overfull path) within an
  // input, and its slots stay under ASan's large-allocation size, which would
  // otherwise map and fault in fresh pages for every input (a third of the speed)
  keepout::cli::TilesArgs a;
  a.tilings = 8;
  a.iht = 1024;
  if (size % 2 == 1) {
    a.hashed = 1024;
    a.wrap = {4, 0};
  }
  (void)keepout::cli::tiles_lines(a, in, null, null);
#else
  (void)keepout::cli::nxt_lines(KEEPOUT_FUZZ_LINES == 2, in, null, null);
#endif
  return 0;
}
