// keepout nxt encode / decode: the NXT direct-command protocol on JSON lines,
// for people debugging a brick with captured bytes (docs/ROBOTS.md)
#include <iostream>
#include <memory>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "cli.h"
#include "json_lines.h"
#include "keepout/nxt.h"
#include "keepout/nxt_json.h"

namespace keepout::cli {

namespace {

const nxt::CommandSpec& command_of(const nlohmann::json& j) {
  if (!j.is_object()) throw LineError{"", "expected a JSON object"};
  if (!j.contains("command") || !j["command"].is_string())
    throw LineError{"command", "missing; expected a command name such as \"SETOUTPUTSTATE\""};
  const auto name = j["command"].get<std::string>();
  const nxt::CommandSpec* s = nxt::find_command(name);
  if (!s) {
    std::string names;
    for (const auto& c : nxt::commands()) names += (names.empty() ? "" : ", ") + std::string(c.name);
    throw LineError{"command", fmt::format("unknown command \"{}\"; expected one of {}", name, names)};
  }
  return *s;
}

std::string encode_line(const nlohmann::json& j) {
  const nxt::CommandSpec& s = command_of(j);
  bool reply = s.reply;
  if (j.contains("reply")) {
    if (!j["reply"].is_boolean()) throw LineError{"reply", "expected true or false"};
    reply = j["reply"].get<bool>();
  }
  try {
    const nxt::Values args = nxt::args_from_json(s, j.contains("args") ? j["args"] : nlohmann::json::object());
    return nxt::to_hex(nxt::frame(nxt::encode(s.command, args, reply)));
  } catch (const nxt::JsonError& e) {
    throw LineError{e.field(), e.what()};
  } catch (const nxt::EncodeError& e) {
    throw LineError{"args." + e.field(), e.what()};
  }
}

std::string decode_line(const nlohmann::json& j) {
  const nxt::CommandSpec& s = command_of(j);
  const bool framed = j.contains("reply_hex");
  const char* key = framed ? "reply_hex" : "reply_body_hex";
  if (!j.contains(key) || !j[key].is_string())
    throw LineError{"reply_hex", "missing; expected the reply's bytes as hex, length prefix included"};
  nxt::Bytes bytes;
  try {
    bytes = nxt::from_hex(j[key].get<std::string>());
  } catch (const std::invalid_argument& e) {
    throw LineError{key, e.what()};
  }
  try {
    const nxt::Bytes body = framed ? nxt::unframe(bytes) : bytes;
    return line_of_json(nxt::fields_to_json(s, nxt::decode_reply(s.command, body)));
  } catch (const nxt::ProtocolError& e) {
    nlohmann::ordered_json out = {{"error", e.name()}};
    if (e.status())
      out["status"] = *e.status();
    else
      out["message"] = e.what();
    return line_of_json(out);
  }
}

}  // namespace

int nxt_lines(bool decode, std::istream& in, std::FILE* out, std::FILE* err) {
  return decode ? json_lines("nxt decode", decode_line, in, out, err) : json_lines("nxt encode", encode_line, in, out, err);
}

Action add_nxt(CLI::App& app) {
  auto* sub = app.add_subcommand("nxt", "the LEGO NXT direct-command protocol on JSON lines (stdin to stdout)");
  sub->require_subcommand(1);
  auto* enc = sub->add_subcommand(
      "encode", R"(lines {"command": "SETOUTPUTSTATE", "args": {...}, "reply": false} -> hex telegrams, prefix included)");
  auto* dec = sub->add_subcommand(
      "decode", R"(lines {"command": "GETBATTERYLEVEL", "reply_hex": "..."} -> decoded fields, or {"error", "status"})");
  return [sub, enc, dec]() {
    if (!sub->parsed()) return -1;
    if (enc->parsed()) return nxt_lines(false, std::cin, stdout, stderr);
    if (dec->parsed()) return nxt_lines(true, std::cin, stdout, stderr);
    return 2;
  };
}

}  // namespace keepout::cli
