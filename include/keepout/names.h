// names: one table of names for each enum, the only place its names are
// spelled. Config values, to_string, --dump, replays and checkpoints read it.
#pragma once

#include <cstddef>
#include <optional>
#include <string_view>
#include <utility>

namespace keepout {

template <class E>
using Name = std::pair<std::string_view, E>;

// the name of e in the table ("unknown" for a value outside it)
template <class E, std::size_t N>
constexpr std::string_view name_in(const Name<E> (&table)[N], E e) {
  for (const auto& [name, value] : table)
    if (value == e) return name;
  return "unknown";
}

// the value named `name`, or nullopt
template <class E, std::size_t N>
constexpr std::optional<E> value_in(const Name<E> (&table)[N], std::string_view name) {
  for (const auto& [n, value] : table)
    if (n == name) return value;
  return std::nullopt;
}

}  // namespace keepout
