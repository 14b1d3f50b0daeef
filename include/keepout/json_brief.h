// brief: a JSON value as an error message quotes it, cut short, so that a bad
// value of 10 MB gives a message of one line (header-only: the command line,
// the SSL and NXT codecs share it)
#pragma once

#include <cstddef>
#include <string>

namespace keepout {

// its JSON (bytes that are not UTF-8 as U+FFFD), cut to max_bytes at a
// character's boundary, with "..." where it was cut
template <class Json>
std::string brief(const Json& j, std::size_t max_bytes = 60) {
  std::string s = j.dump(-1, ' ', false, Json::error_handler_t::replace);
  if (s.size() <= max_bytes) return s;
  s.resize(max_bytes);
  while (!s.empty() && (static_cast<unsigned char>(s.back()) & 0xC0) == 0x80) s.pop_back();
  if (!s.empty() && static_cast<unsigned char>(s.back()) >= 0xC0) s.pop_back();
  return s + "...";
}

}  // namespace keepout
