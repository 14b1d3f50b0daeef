// little-endian encoding of checkpoint fields
#pragma once

#include <bit>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <string_view>

namespace keepout::bytes {

inline void put_u64(std::string& out, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
inline void put_u32(std::string& out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
inline void put_u8(std::string& out, std::uint8_t v) { out.push_back(static_cast<char>(v)); }
inline void put_f64(std::string& out, double v) { put_u64(out, std::bit_cast<std::uint64_t>(v)); }

inline std::uint64_t get_uint(std::string_view& in, int n, std::string_view what) {
  if (in.size() < static_cast<std::size_t>(n))
    throw std::runtime_error("truncated: ends inside " + std::string(what));
  std::uint64_t v = 0;
  for (int i = 0; i < n; ++i) v |= static_cast<std::uint64_t>(static_cast<unsigned char>(in[static_cast<std::size_t>(i)])) << (8 * i);
  in.remove_prefix(static_cast<std::size_t>(n));
  return v;
}
inline std::uint64_t get_u64(std::string_view& in, std::string_view what) { return get_uint(in, 8, what); }
inline std::uint32_t get_u32(std::string_view& in, std::string_view what) {
  return static_cast<std::uint32_t>(get_uint(in, 4, what));
}
inline std::uint8_t get_u8(std::string_view& in, std::string_view what) {
  return static_cast<std::uint8_t>(get_uint(in, 1, what));
}
inline double get_f64(std::string_view& in, std::string_view what) {
  return std::bit_cast<double>(get_u64(in, what));
}

}  // namespace keepout::bytes
