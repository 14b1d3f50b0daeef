// keepout ssl encode / decode: SSL-Vision and grSim packets on JSON lines, in
// the test vectors' shape, for people debugging a rig with captured datagrams
// (docs/ROBOTS.md)
#include <iostream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "cli.h"
#include "json_lines.h"
#include "keepout/nxt.h"
#ifdef KEEPOUT_HAVE_SSL
#include "keepout/ssl_json.h"
#endif

namespace keepout::cli {

#ifdef KEEPOUT_HAVE_SSL

namespace {

std::string message_of(const nlohmann::json& j) {
  if (!j.is_object()) throw LineError{"", "expected a JSON object"};
  if (!j.contains("message")) throw LineError{"message", "missing; expected \"SSL_WrapperPacket\" or \"grSim_Packet\""};
  if (!j["message"].is_string())
    throw LineError{"message", fmt::format("{} is not a string; expected \"SSL_WrapperPacket\" or \"grSim_Packet\"",
                                           brief(j["message"]))};
  auto name = j["message"].get<std::string>();
  if (!ssl::is_message_name(name))
    throw LineError{"message", fmt::format("unknown message {}; expected \"SSL_WrapperPacket\" or \"grSim_Packet\"", brief(j["message"]))};
  return name;
}

std::string encode_ssl_line(const nlohmann::json& j) {
  const std::string message = message_of(j);
  if (!j.contains("fields")) throw LineError{"fields", "missing; expected the message's fields as an object"};
  try {
    return nxt::to_hex(ssl::encode_fields(message, j["fields"]));
  } catch (const ssl::FieldError& e) {
    throw LineError{e.field().empty() ? "fields" : "fields." + e.field(), e.what()};
  }
}

std::string decode_ssl_line(const nlohmann::json& j) {
  const std::string message = message_of(j);
  if (!j.contains("hex")) throw LineError{"hex", "missing; expected the datagram's bytes as a hex string"};
  if (!j["hex"].is_string())
    throw LineError{"hex", fmt::format("{} is not a string; expected the datagram's bytes as a hex string",
                                       brief(j["hex"]))};
  nxt::Bytes bytes;
  try {
    bytes = nxt::from_hex(j["hex"].get<std::string>());
  } catch (const std::invalid_argument& e) {
    throw LineError{"hex", e.what()};
  }
  try {
    const nlohmann::ordered_json out = {
        {"fields", ssl::decode_fields(message, {reinterpret_cast<const char*>(bytes.data()), bytes.size()})}};
    return line_of_json(out);
  } catch (const ssl::FieldError& e) {
    throw LineError{"hex", e.what()};
  }
}

}  // namespace

int ssl_lines(bool decode, std::istream& in, std::FILE* out, std::FILE* err) {
  return decode ? json_lines("ssl decode", decode_ssl_line, in, out, err) : json_lines("ssl encode", encode_ssl_line, in, out, err);
}

#else

int ssl_lines(bool, std::istream&, std::FILE*, std::FILE* err) {
  fmt::print(err, "keepout ssl: this keepout was built without its SSL component (protobuf): apt-get install "
                  "libprotobuf-dev protobuf-compiler, then configure again (docs/INSTALL.md)\n");
  return 2;
}

#endif

Action add_ssl(CLI::App& app) {
  auto* sub = app.add_subcommand("ssl", "SSL-Vision and grSim packets (protobuf) on JSON lines (stdin to stdout)");
  sub->require_subcommand(1);
  auto* enc = sub->add_subcommand(
      "encode", R"(lines {"message": "SSL_WrapperPacket" or "grSim_Packet", "fields": {...}} -> the datagram as hex)");
  auto* dec = sub->add_subcommand("decode", R"(lines {"message": "grSim_Packet", "hex": "..."} -> {"fields": {...}})");
  return [sub, enc, dec]() {
    if (!sub->parsed()) return -1;
    if (enc->parsed()) return ssl_lines(false, std::cin, stdout, stderr);
    if (dec->parsed()) return ssl_lines(true, std::cin, stdout, stderr);
    return 2;
  };
}

}  // namespace keepout::cli
