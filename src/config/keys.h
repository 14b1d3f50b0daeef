// The machinery behind keepout's config files: a list of keys, each a dotted
// path, a line of documentation and the field it sets, walked by every reader
// (TOML files, --set, --dump, the checks' error locations). The game config
// (config.cc) and the robot loop's robots.toml (src/loop/loop_config.cc) are
// two lists of keys over this one machinery. Internal to keepout: a key list
// is a callable visit(root, f) that calls f(Key, field) for every key.
//
// A field's type is read by Assign and written by format_value. The basic
// types are here; a list may add its own types by overloads of
// assign(const Assign&, T&) and format_value(const T&) in T's namespace, and
// enum types by choices(E) returning the enum's name table.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <deque>
#include <limits>
#include <map>
#include <span>
#include <sstream>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include <fmt/format.h>
#include <toml++/toml.h>

#include "keepout/config.h"
#include "keepout/names.h"
#include "keepout/sim.h"

namespace keepout::keys {

struct Key {
  std::string path;      // dotted, as in the file
  std::string_view doc;  // one line for the dump
};

// key (and parts of keys: arena.obstacles[1]) -> where it was set, "file:line:col" or "--set k=v"
using Where = std::map<std::string, std::string, std::less<>>;

// the table a key sits in: everything before its last dot
inline std::string_view section_of(std::string_view path) {
  const auto dot = path.rfind('.');
  return dot == std::string_view::npos ? std::string_view{} : path.substr(0, dot);
}

inline std::string format_double(double v) {
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  if (std::isnan(v)) return "nan";
  std::string s = fmt::format("{}", v);
  if (s.find_first_of(".e") == std::string::npos) s += ".0";
  return s;
}
// a TOML basic string holding exactly v: quotes, backslashes and control
// characters escaped
inline std::string basic_toml_string(std::string_view v) {
  std::string out = "\"";
  for (const char c : v) {
    const auto u = static_cast<unsigned char>(c);
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (u < 0x20 || u == 0x7f) {
      out += fmt::format("\\u{:04X}", u);
    } else {
      out += c;
    }
  }
  return out + '"';
}
// v as TOML, as toml++ writes it; but toml++ writes a string with a line break
// as a multi-line literal string, whose first line break a reader drops, so
// those are written as basic strings (every other dump's text, which an
// experiment's --resume compares, stays as it was)
inline std::string quote_toml(std::string_view v) {
  if (v.find_first_of("\n\r") != std::string_view::npos) return basic_toml_string(v);
  std::ostringstream os;
  os << toml::value<std::string>(std::string(v));
  return os.str();
}

inline std::string format_value(double v) { return format_double(v); }
inline std::string format_value(int v) { return fmt::format("{}", v); }
inline std::string format_value(bool v) { return v ? "true" : "false"; }
inline std::string format_value(const std::array<double, 2>& v) {
  return fmt::format("[{}, {}]", format_double(v[0]), format_double(v[1]));
}
inline std::string format_value(std::uint32_t v) { return fmt::format("{}", v); }
inline std::string format_value(std::int64_t v) { return fmt::format("{}", v); }
inline std::string format_value(std::uint64_t v) { return fmt::format("{}", v); }
inline std::string format_value(const std::string& v) { return quote_toml(v); }
inline std::string format_value(const std::vector<std::string>& v) {
  std::string out = "[";
  for (const auto& x : v) out += (out.size() > 1 ? ", " : "") + quote_toml(x);
  return out + "]";
}
inline std::string format_value(const std::vector<double>& v) {
  std::string out = "[";
  for (double x : v) out += (out.size() > 1 ? ", " : "") + format_double(x);
  return out + "]";
}
template <class E>
  requires std::is_enum_v<E>
std::string format_value(E v) {
  for (auto [name, value] : choices(v))
    if (value == v) return fmt::format("\"{}\"", name);
  return "\"?\"";
}

template <class E>
  requires std::is_enum_v<E>
std::string format_value(const std::vector<E>& v) {
  std::string out = "[";
  for (E x : v)
    for (auto [name, value] : choices(x))
      if (value == x) out += (out.size() > 1 ? ", " : "") + quote_toml(name);
  return out + "]";
}

inline std::string_view type_name(const toml::node& n) {
  switch (n.type()) {
    case toml::node_type::table: return "a table";
    case toml::node_type::array: return "an array";
    case toml::node_type::string: return "a string";
    case toml::node_type::integer: return "an integer";
    case toml::node_type::floating_point: return "a floating-point number";
    case toml::node_type::boolean: return "a boolean";
    default: return "a date or time";
  }
}

inline std::string location(std::string_view source, const toml::source_region& where) {
  const auto& b = where.begin;
  if (b.line == 0) return std::string(source);
  return fmt::format("{}:{}:{}", source, b.line, b.column);
}

// assigns one TOML value to the field it names, or says what was expected
struct Assign {
  const toml::node& node;
  std::string_view key;
  std::string where;         // the value's file:line:col
  std::string_view source;   // the file (or --set ...), for the places of parts of the value

  [[noreturn]] void fail(std::string_view expected) const {
    std::string got(type_name(node));
    if (auto str = node.as_string()) {  // quoted, cut short: a value may be megabytes
      const std::string& v = str->get();
      got += v.size() > 60 ? fmt::format(" \"{}...\" ({} bytes)", v.substr(0, 57), v.size()) : fmt::format(" \"{}\"", v);
    }
    throw ConfigError(fmt::format("{}: {}: expected {}, got {}", where, key, expected, got));
  }
  // a message of its own about this key (or a part of it: "arena.obstacles[1].kind")
  [[noreturn]] void fail_at(std::string_view part, std::string_view message) const {
    throw ConfigError(fmt::format("{}: {}: {}", where, part, message));
  }
  static bool number(const toml::node& n, double& out) {
    if (auto f = n.as_floating_point()) { out = f->get(); return true; }
    if (auto i = n.as_integer()) { out = static_cast<double>(i->get()); return true; }
    return false;
  }
  void operator()(double& field) const {
    if (!number(node, field)) fail("a number");
  }
  void operator()(int& field) const {
    auto i = node.as_integer();
    if (i == nullptr) fail("an integer");
    const std::int64_t v = i->get();
    if (v < std::numeric_limits<int>::min() || v > std::numeric_limits<int>::max())
      throw ConfigError(fmt::format("{}: {}: {} does not fit an int", where, key, v));
    field = static_cast<int>(v);
  }
  void operator()(bool& field) const {
    auto b = node.as_boolean();
    if (b == nullptr) fail("true or false");
    field = b->get();
  }
  void operator()(std::array<double, 2>& field) const {
    auto a = node.as_array();
    if (a == nullptr || a->size() != 2 || !number(*a->get(0), field[0]) || !number(*a->get(1), field[1]))
      fail("[min, max], two numbers");
  }
  void operator()(std::int64_t& field) const {
    auto i = node.as_integer();
    if (i == nullptr) fail("an integer");
    field = i->get();
  }
  void operator()(std::uint64_t& field) const {
    auto i = node.as_integer();
    if (i == nullptr || i->get() < 0) fail("an integer, 0 or more");
    field = static_cast<std::uint64_t>(i->get());
  }
  void operator()(std::string& field) const {
    auto str = node.as_string();
    if (str == nullptr) fail("a string");
    field = str->get();
  }
  void operator()(std::vector<std::string>& field) const {
    auto a = node.as_array();
    if (a == nullptr) fail("an array of strings");
    std::vector<std::string> out;
    for (const auto& x : *a) {
      if (!x.is_string()) fail("an array of strings");
      out.push_back(x.as_string()->get());
    }
    field = std::move(out);
  }
  void operator()(std::vector<double>& field) const {
    auto a = node.as_array();
    if (a == nullptr) fail("an array of numbers");
    std::vector<double> out;
    for (const auto& x : *a) {
      double v;
      if (!number(x, v)) fail("an array of numbers");
      out.push_back(v);
    }
    field = std::move(out);
  }
  void operator()(std::uint32_t& field) const {
    auto i = node.as_integer();
    if (i == nullptr) fail("an integer");
    const std::int64_t v = i->get();
    if (v < 0 || v > std::numeric_limits<std::uint32_t>::max())
      throw ConfigError(fmt::format("{}: {}: {} is outside [0, {}]", where, key, v,
                                    std::numeric_limits<std::uint32_t>::max()));
    field = static_cast<std::uint32_t>(v);
  }
  template <class E>
    requires std::is_enum_v<E>
  void operator()(E& field) const {
    auto s = node.as_string();
    if (s != nullptr)
      for (auto [name, value] : choices(field))
        if (name == s->get()) { field = value; return; }
    std::string allowed;
    for (auto [name, value] : choices(field))
      allowed += fmt::format("{}\"{}\"", allowed.empty() ? "" : " or ", name);
    fail(allowed);
  }
  // an array of an enum's names
  template <class E>
    requires std::is_enum_v<E>
  void operator()(std::vector<E>& field) const {
    const auto allowed = [] {  // built only for an error
      std::string names;
      for (auto [name, value] : choices(E{})) names += fmt::format("{}\"{}\"", names.empty() ? "" : ", ", name);
      return names;
    };
    auto a = node.as_array();
    if (a == nullptr) fail(fmt::format("an array of {}", allowed()));
    std::vector<E> out;
    for (const auto& x : *a) {
      const auto s = x.as_string();
      bool found = false;
      if (s != nullptr)
        for (auto [name, value] : choices(E{}))
          if (name == s->get()) {
            out.push_back(value);
            found = true;
          }
      if (!found) {
        const Assign element{x, key, location(source, x.source()), source};
        element.fail(fmt::format("one of {}", allowed()));
      }
    }
    field = std::move(out);
  }
  // a type of a key list's own: assign(*this, field) in its namespace
  template <class T>
    requires(!std::is_enum_v<T>)
  void operator()(T& field) const {
    assign(*this, field);
  }
};

// One table of an array of tables (arena.obstacles[i], [[robot]] i): the one
// way both are read, so that their places and wording are the same. Each
// value is an Assign at its own file:line:col; the entry's own errors (a key
// missing, a key unknown) are placed at the entry or at the key.
class Entry {
 public:
  // element i of the array `array` assigns; fails unless it is a table
  Entry(const Assign& array, std::size_t i, std::string_view what)
      : source_(array.source), part_(fmt::format("{}[{}]", array.key, i)), what_(what) {
    const toml::node* n = array.node.as_array()->get(i);
    table_ = n ? n->as_table() : nullptr;
    if (table_ == nullptr) array.fail_at(part_, fmt::format("expected {} table", what));
    where_ = location(source_, table_->source());
  }
  const toml::table& table() const { return *table_; }
  const std::string& part() const { return part_; }
  bool has(std::string_view k) const { return table_->get(k) != nullptr; }
  // the value of key k, which must be there ("expected" says what it takes)
  Assign value(std::string_view k, std::string_view expected) {
    const toml::node* n = table_->get(k);
    keys_.push_back(fmt::format("{}.{}", part_, k));
    if (n == nullptr) throw ConfigError(fmt::format("{}: {}.{}: missing; expected {}", where_, part_, k, expected));
    return Assign{*n, keys_.back(), location(source_, n->source()), source_};
  }
  // every key of the entry is one of `known`, else an error at the key
  void only(std::span<const std::string_view> known, std::string_view kind = {}) const {
    for (auto&& [k, v] : *table_)
      if (std::find(known.begin(), known.end(), k.str()) == known.end())
        throw ConfigError(fmt::format("{}: {}: unknown key '{}' for {} (keys: {})", location(source_, k.source()),
                                      part_, k.str(), kind.empty() ? what_ : kind, fmt::join(known, ", ")));
  }

 private:
  std::string_view source_;
  std::string part_;
  std::string_view what_;
  const toml::table* table_ = nullptr;
  std::string where_;
  std::deque<std::string> keys_;  // the Assigns' keys (views into these; a deque keeps them in place)
};


// a TOML value as text, numbers in their shortest exact form
inline std::string toml_text(const toml::node& n) {
  if (auto f = n.as_floating_point()) return format_double(f->get());
  if (auto i = n.as_integer()) return fmt::format("{}", i->get());
  if (auto b = n.as_boolean()) return b->get() ? "true" : "false";
  if (auto str = n.as_string()) return quote_toml(str->get());
  if (auto a = n.as_array()) {
    std::string out = "[";
    for (const auto& x : *a) out += (out.size() > 1 ? ", " : "") + toml_text(x);
    return out + "]";
  }
  std::ostringstream os;
  n.visit([&](auto&& x) { os << x; });
  return os.str();
}

inline std::string_view trim(std::string_view s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) s.remove_prefix(1);
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.remove_suffix(1);
  return s;
}

// a key set again: forget where its parts (arena.obstacles[1], ...) were set
inline void forget_parts(Where& where, const std::string& path) {
  const std::string parts = path + "[";
  for (auto it = where.lower_bound(parts); it != where.end() && it->first.starts_with(parts);) it = where.erase(it);
}

// where each element of an array of tables, and each of its keys, was set:
// arena.obstacles[1], arena.obstacles[1].radius_mm, so that a check of one
// element names its line
inline void record_parts(Where& where, const std::string& path, const toml::node& node, std::string_view source) {
  const toml::array* a = node.as_array();
  if (a == nullptr) return;
  for (std::size_t i = 0; i < a->size(); ++i) {
    const std::string at = fmt::format("{}[{}]", path, i);
    where[at] = location(source, a->get(i)->source());
    if (const toml::table* t = a->get(i)->as_table())
      for (auto&& entry : *t) where[fmt::format("{}.{}", at, entry.first.str())] = location(source, entry.second.source());
  }
}

// the recorded place of `key`, or of the nearest part that contains it
// (arena.obstacles[1].radius_mm, then arena.obstacles[1], then arena.obstacles)
inline Where::const_iterator find_set(const Where& where, std::string_view key) {
  while (!key.empty()) {
    if (auto it = where.find(key); it != where.end()) return it;
    const auto cut = key.find_last_of(".[");
    if (cut == std::string_view::npos) break;
    key = key.substr(0, cut);
  }
  return where.end();
}

// One list of keys over a root type: visit(root, f) calls f(Key, field) for each
template <class Root, class Visit>
class KeyList {
 public:
  explicit KeyList(Visit visit) : visit_(visit) {
    Root r;
    visit_(r, [&](const Key& k, auto&) { paths_.push_back(k.path); });
  }

  const std::vector<std::string>& paths() const { return paths_; }
  bool is_key(std::string_view path) const { return std::find(paths_.begin(), paths_.end(), path) != paths_.end(); }
  bool is_section(std::string_view path) const {
    for (const std::string& k : paths_)
      if (k.size() > path.size() && k.starts_with(path) && k[path.size()] == '.') return true;
    return false;
  }
  // the keys and sub-tables directly inside a table
  std::string known_in(std::string_view section) const {
    std::vector<std::string_view> names;
    for (const std::string& k : paths_) {
      if (k.size() <= section.size() || !k.starts_with(section) || k[section.size()] != '.') continue;
      std::string_view rest = std::string_view(k).substr(section.size() + 1);
      rest = rest.substr(0, rest.find('.'));
      if (std::find(names.begin(), names.end(), rest) == names.end()) names.push_back(rest);
    }
    std::string out;
    for (auto n : names) out += (out.empty() ? "" : ", ") + std::string(n);
    return out;
  }
  // the tables, and the keys at the top level
  std::string known_sections() const {
    std::string out;
    std::string_view last = "\x01";
    for (const std::string& k : paths_) {
      const std::string_view s = section_of(k).empty() ? std::string_view(k) : section_of(k);
      if (s == last) continue;
      last = s;
      if (!out.empty()) out += ", ";
      out += s;
    }
    return out;
  }

  // every value of `table` into root (where records the source of each key).
  // other(path, node) is asked about what is not a key or a table of keys
  // ([sweep]); it returns whether it took it
  template <class Other>
  void read(const toml::table& table, const std::string& prefix, std::string_view source, Root& root, Where& where,
            Other&& other) const {
    for (auto&& entry : table) {
      // not a structured binding: clang 14 (the fuzzers' compiler) cannot capture one in a lambda
      const toml::key& k = entry.first;
      const toml::node& node = entry.second;
      const std::string path = prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
      const std::string loc = location(source, node.source());
      const std::string key_loc = location(source, k.source());
      bool assigned = false;
      visit_(root, [&](const Key& key, auto& field) {
        if (key.path != path) return;
        Assign{node, key.path, loc, source}(field);
        assigned = true;
      });
      if (assigned) {
        forget_parts(where, path);
        where[path] = loc;
        record_parts(where, path, node, source);
        continue;
      }
      if (other(path, node)) continue;
      if (auto sub = node.as_table(); sub != nullptr && is_section(path)) {
        read(*sub, path, source, root, where, other);
        continue;
      }
      if (is_section(path))
        throw ConfigError(fmt::format("{}: {}: expected a table of keys ({}), got {}", loc, path, known_in(path),
                                      type_name(node)));
      if (!is_section(section_of(path)))
        throw ConfigError(fmt::format("{}: unknown section or key '{}'; sections: {}", key_loc, path,
                                      known_sections()));
      throw ConfigError(fmt::format("{}: unknown key '{}'; keys in [{}]: {}", key_loc, path, section_of(path),
                                    known_in(section_of(path))));
    }
  }

  // "dotted.key=value", value in TOML syntax; a bare word is taken as a string
  void set(std::string_view assignment, Root& root, Where& where_set) const {
    const auto eq = assignment.find('=');
    // where the value came from, as messages name it: cut short, a value may be megabytes
    const std::string source = assignment.size() > 100
                                   ? fmt::format("--set {}... ({} bytes)", assignment.substr(0, 80), assignment.size())
                                   : fmt::format("--set {}", assignment);
    if (eq == std::string_view::npos) throw ConfigError(fmt::format("{}: expected key=value", source));
    const std::string_view key = trim(assignment.substr(0, eq));
    const std::string_view value = trim(assignment.substr(eq + 1));
    // "a = 1\nb = 2" would set b too
    if (std::any_of(value.begin(), value.end(),
                    [](char c) { return static_cast<unsigned char>(c) < 0x20 && c != '\t'; }))
      throw ConfigError(fmt::format("--set {}: the value must be one line, without control characters", key));
    if (!is_key(key)) {
      const std::string_view section = section_of(key);
      throw ConfigError(is_section(section)
                            ? fmt::format("{}: unknown key '{}'; keys in [{}]: {}", source, key, section,
                                          known_in(section))
                            : fmt::format("{}: unknown key '{}'; sections: {}", source, key, known_sections()));
    }
    toml::table table;
    try {
      table = toml::parse(fmt::format("{} = {}", key, value), source);
    } catch (const toml::parse_error&) {
      // digits that TOML could not read are a number past its 64 bits, not a word
      const std::string_view digits = value.starts_with('-') || value.starts_with('+') ? value.substr(1) : value;
      if (!digits.empty() && digits.find_first_not_of("0123456789_") == std::string_view::npos)
        throw ConfigError(fmt::format("{}: {}: {} is an integer past 64 bits (TOML's integers are in [-2^63, 2^63))",
                                      source, key, value.size() > 40 ? std::string(value.substr(0, 37)) + "..." :
                                      std::string(value)));
      // a bare word such as shaped: take it as a string
      table = toml::table{};
      toml::table* leaf = &table;
      std::string_view rest = key;
      for (auto dot = rest.find('.'); dot != std::string_view::npos; dot = rest.find('.')) {
        leaf = leaf->emplace<toml::table>(rest.substr(0, dot)).first->second.as_table();
        rest.remove_prefix(dot + 1);
      }
      leaf->insert_or_assign(rest, std::string(value));
    }
    // locations inside the one-line snippet mean nothing to the user
    Where where;
    read(table, "", source, root, where, [](const std::string&, const toml::node&) { return false; });
    forget_parts(where_set, std::string(key));
    for (auto& [k, loc] : where) where_set[k] = source;
  }

  // a failed check as a ConfigError: where the key it names was set (when it
  // was not, the first key its message mentions that was: a check of several
  // keys blames the one the user changed), the message and the value
  [[noreturn]] void fail_check(const InvalidConfig& e, const Root& root, const Where& where,
                               std::string_view unset = "config (default value)") const {
    std::string value;
    visit_(root, [&](const Key& k, const auto& field) {
      if (k.path == e.key()) value = format_value(field);
    });
    auto it = find_set(where, e.key());
    if (it == where.end())
      for (const std::string& k : paths_)
        if (e.message().find(k) != std::string::npos && (it = where.find(k)) != where.end()) break;
    const std::string at = it != where.end() ? it->second : std::string(unset);
    const std::string_view msg = e.what();  // "key: message"
    throw ConfigError(value.empty() ? fmt::format("{}: {}", at, msg) : fmt::format("{}: {} (got {})", at, msg, value));
  }

  // every key with its value and its line of documentation, a table at a time
  std::string dump(const Root& root) const {
    std::string out;
    std::string section = "\x01";
    visit_(root, [&](const Key& k, const auto& field) {
      const std::string_view s = section_of(k.path);
      if (s != section) {
        section = std::string(s);
        if (!section.empty()) out += fmt::format("\n[{}]\n", section);
      }
      const std::string name = section.empty() ? k.path : k.path.substr(section.size() + 1);
      const std::string line = fmt::format("{} = {}", name, format_value(field));
      out += k.doc.empty() ? line + "\n" : fmt::format("{:<40} # {}\n", line, k.doc);
    });
    return out;
  }

 private:
  Visit visit_;
  std::vector<std::string> paths_;
};

// the one KeyList of a root type and its visit, built on first use
template <class Root, class Visit>
const KeyList<Root, Visit>& list_of() {
  static const KeyList<Root, Visit> list{Visit{}};
  return list;
}

}  // namespace keepout::keys
