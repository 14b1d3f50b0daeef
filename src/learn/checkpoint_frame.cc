// the checkpoint frame (checkpoint_frame.h)
#include "checkpoint_frame.h"

#include <cstring>
#include <stdexcept>

#include <fmt/format.h>
#include <zlib.h>

#include "bytes.h"

namespace keepout::frame {

namespace {

constexpr char kMagic[8] = {'K', 'O', 'C', 'K', 'P', 'T', '\r', '\n'};
constexpr std::size_t kHeader = 8 + 4 + 8;  // magic, version, total length

std::uint32_t crc32_of(std::string_view s) {
  return static_cast<std::uint32_t>(
      crc32(0L, reinterpret_cast<const Bytef*>(s.data()), static_cast<uInt>(s.size())));
}

}  // namespace

std::string begin(std::uint32_t version) {
  std::string out(kMagic, sizeof kMagic);
  bytes::put_u32(out, version);
  bytes::put_u64(out, 0);  // total length, filled in by finish
  return out;
}

void finish(std::string& out) {
  const std::uint64_t total = out.size() + 4;
  for (int i = 0; i < 8; ++i) out[12 + static_cast<std::size_t>(i)] = static_cast<char>((total >> (8 * i)) & 0xff);
  bytes::put_u32(out, crc32_of(out));
}

Opened open(std::string_view all) {
  if (all.size() < kHeader + 4 || std::memcmp(all.data(), kMagic, sizeof kMagic) != 0)
    throw std::runtime_error(all.size() >= sizeof kMagic && std::memcmp(all.data(), kMagic, sizeof kMagic) != 0
                                 ? "not a keepout checkpoint (bad magic bytes)"
                                 : fmt::format("truncated: {} bytes, shorter than the header", all.size()));
  std::string_view in = all.substr(sizeof kMagic);
  const auto version = bytes::get_u32(in, "version");
  if (version < 1 || version > kCheckpointVersion)
    throw std::runtime_error(fmt::format("format version {}; this keepout reads versions 1 to {}",
                                         version, kCheckpointVersion));
  const auto total = bytes::get_u64(in, "length");
  if (all.size() < total)
    throw std::runtime_error(fmt::format("truncated: {} bytes of {}", all.size(), total));
  if (all.size() > total)
    throw std::runtime_error(fmt::format("{} bytes after the end of the checkpoint", all.size() - total));
  const std::string_view body = all.substr(0, all.size() - 4);
  std::string_view tail = all.substr(all.size() - 4);
  const auto stored = bytes::get_u32(tail, "checksum");
  if (stored != crc32_of(body))
    throw std::runtime_error(fmt::format("corrupted: CRC-32 {:08x}, computed {:08x}", stored, crc32_of(body)));
  return {version, body.substr(kHeader)};
}

}  // namespace keepout::frame
