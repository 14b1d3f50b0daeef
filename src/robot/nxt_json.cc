#include "keepout/nxt_json.h"

#include "keepout/json_brief.h"

#include <fmt/format.h>

namespace keepout::nxt {

namespace {

const Field* arg_named(const CommandSpec& s, std::string_view name) {
  for (const Field& f : s.args)
    if (f.name == name) return &f;
  return nullptr;
}

std::string expected_of(Type t) {
  switch (t) {
    case Type::kBool: return "true, false, 0 or 1";
    case Type::kFilename: return "a file name (ASCII text)";
    case Type::kBytes: return "a byte string as hex, e.g. \"474f\"";
    default: return "an integer (enums as their values)";
  }
}

}  // namespace

nlohmann::json plain(const nlohmann::json& v) {
  if (v.is_object() && v.contains("value")) return v.at("value");
  if (v.is_object() && v.contains("hex")) return v.at("hex");
  return v;
}

Values args_from_json(const CommandSpec& s, const nlohmann::json& args) {
  if (!args.is_object()) throw JsonError("args", "args must be an object of the command's arguments");
  for (const auto& [key, _] : args.items())
    if (!arg_named(s, key)) {
      std::string names;
      for (const Field& f : s.args) names += (names.empty() ? "" : ", ") + std::string(f.name);
      throw JsonError("args." + key, fmt::format("{} has no argument {}; its arguments are: {}", s.name, key,
                                                 names.empty() ? "none" : names));
    }
  Values out;
  for (const Field& f : s.args) {
    const std::string field = "args." + std::string(f.name);
    if (!args.contains(f.name)) throw JsonError(field, fmt::format("missing; expected {}", expected_of(f.type)));
    const nlohmann::json v = plain(args.at(std::string(f.name)));
    auto bad = [&] { return JsonError(field, fmt::format("got {}; expected {}", brief(v), expected_of(f.type))); };
    if (f.type == Type::kBytes) {
      if (!v.is_string()) throw bad();
      try {
        const Bytes b = from_hex(v.get<std::string>());
        out.push_back({std::string(f.name), Value::of_bytes(std::string(b.begin(), b.end()))});
      } catch (const std::invalid_argument& e) {
        throw JsonError(field, e.what());
      }
    } else if (f.type == Type::kFilename) {
      if (!v.is_string()) throw bad();
      out.push_back({std::string(f.name), Value::of_bytes(v.get<std::string>())});
    } else if (f.type == Type::kBool) {
      if (v.is_boolean())
        out.push_back({std::string(f.name), Value::of(v.get<bool>() ? 1 : 0)});
      else if (v.is_number_integer() && (v.get<std::int64_t>() == 0 || v.get<std::int64_t>() == 1))
        out.push_back({std::string(f.name), Value::of(v.get<std::int64_t>())});
      else
        throw bad();
    } else {
      if (!v.is_number_integer()) throw bad();
      if (v.is_number_unsigned() && v.get<std::uint64_t>() > static_cast<std::uint64_t>(INT64_MAX))
        out.push_back({std::string(f.name), Value::of(INT64_MAX)});  // out of range of every field
      else
        out.push_back({std::string(f.name), Value::of(v.get<std::int64_t>())});
    }
  }
  return out;
}

nlohmann::ordered_json fields_to_json(const CommandSpec& s, const Values& fields) {
  nlohmann::ordered_json j = nlohmann::ordered_json::object();
  for (const Field& f : s.reply_fields) {
    const Value* v = find(fields, f.name);
    if (!v) continue;
    const std::string key(f.name);
    if (f.type == Type::kBytes)
      j[key] = to_hex(v->bytes);
    else if (f.type == Type::kFilename)
      j[key] = v->bytes;
    else if (f.type == Type::kBool)
      j[key] = v->integer != 0;
    else
      j[key] = v->integer;
  }
  return j;
}

}  // namespace keepout::nxt
