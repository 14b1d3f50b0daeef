// libFuzzer: a checkpoint file (a tile-coded learner or a deep policy). The first byte chooses: odd, the rest is
// decoded as it is (the length and CRC-32 checks meet it first); even, the
// length and CRC-32 are set right first, so the fuzzer reaches every field
// behind them.
#include <zlib.h>

#include <cstdint>
#include <string>

#include "keepout/learn.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  std::string bytes(reinterpret_cast<const char*>(data + 1), size - 1);
  if ((data[0] & 1) == 0 && bytes.size() >= 8 + 4 + 8 + 4) {
    const std::uint64_t total = bytes.size();
    for (int i = 0; i < 8; ++i) bytes[12 + static_cast<std::size_t>(i)] = static_cast<char>((total >> (8 * i)) & 0xff);
    const auto crc = static_cast<std::uint32_t>(
        crc32(0L, reinterpret_cast<const Bytef*>(bytes.data()), static_cast<uInt>(bytes.size() - 4)));
    for (int i = 0; i < 4; ++i) bytes[bytes.size() - 4 + static_cast<std::size_t>(i)] = static_cast<char>((crc >> (8 * i)) & 0xff);
  }
  try {
    keepout::Checkpoint c = keepout::decode_checkpoint(bytes);
    // what decodes is a learner (or a deep policy) that saves again and loads again
    (void)keepout::decode_checkpoint(c.deep ? c.deep->checkpoint() : keepout::encode_checkpoint(*c.agent));
  } catch (const std::runtime_error&) {
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
