#include "keepout/nxt.h"

#include <fstream>

#include <gtest/gtest.h>

#include "keepout/nxt_json.h"

namespace keepout::nxt {
namespace {

nlohmann::json vectors() {
  std::ifstream in(std::string(KEEPOUT_SOURCE_DIR) + "/tests/data/robot_protocol_vectors.json");
  if (!in) return {};
  return nlohmann::json::parse(in).at("nxt").at("vectors");
}

Bytes hex(const std::string& s) { return from_hex(s); }

// every nxt vector: the same telegram byte for byte (with the vector's reply
// choice), the same decoded fields, the same error for an error reply
TEST(NxtVectors, EveryTelegramReplyAndErrorAsNxtPython) {
  const auto all = vectors();
  ASSERT_FALSE(all.empty()) << "tests/data/robot_protocol_vectors.json not found in the checkout";
  int telegrams = 0, replies = 0, errors = 0, encode_errors = 0;
  for (const auto& v : all) {
    SCOPED_TRACE(v.at("id").get<std::string>());
    const CommandSpec* s = find_command(v.at("command").get<std::string>());
    ASSERT_NE(s, nullptr);
    const Values args = args_from_json(*s, v.at("args"));
    if (v.at("telegram_hex").is_null()) {
      try {
        (void)encode(s->command, args);
        ADD_FAILURE() << "encoded what nxt-python refuses";
      } catch (const EncodeError& e) {
        EXPECT_EQ(e.what(), v.at("raises").at("message").get<std::string>());
        EXPECT_EQ(e.kind(), v.at("raises").at("type").get<std::string>());
        ++encode_errors;
      }
      continue;
    }
    const bool reply = v.at("reply_requested").get<bool>();
    EXPECT_EQ(reply, s->reply);
    const Bytes t = encode(s->command, args, reply);
    EXPECT_EQ(to_hex(frame(t)), v.at("telegram_hex").get<std::string>());
    EXPECT_EQ(to_hex(t), v.at("telegram_body_hex").get<std::string>());
    ++telegrams;
    // the brick's side reads the same arguments back
    const Request req = decode_request(t);
    EXPECT_EQ(req.command, s->command);
    EXPECT_EQ(req.reply, reply);
    EXPECT_EQ(to_hex(encode(req.command, req.args, req.reply)), to_hex(t));
    if (!v.contains("reply_hex")) continue;
    const Bytes body = unframe(hex(v.at("reply_hex").get<std::string>()));
    EXPECT_EQ(to_hex(body), v.at("reply_body_hex").get<std::string>());
    if (v.contains("decoded")) {
      const Values fields = decode_reply(s->command, body);
      nlohmann::json want = nlohmann::json::object();
      for (const auto& [k, x] : v.at("decoded").items()) want[k] = plain(x);
      EXPECT_EQ(nlohmann::json(fields_to_json(*s, fields)), want);
      ++replies;
    } else {
      const auto& r = v.at("raises");
      try {
        (void)decode_reply(s->command, body);
        ADD_FAILURE() << "decoded an error reply";
      } catch (const ProtocolError& e) {
        EXPECT_EQ(e.name(), r.at("type").get<std::string>());
        EXPECT_EQ(e.what(), r.at("message").get<std::string>());
        EXPECT_EQ(nlohmann::json(e.hierarchy()), r.at("nxt_error_hierarchy"));
        ++errors;
      }
    }
  }
  EXPECT_EQ(telegrams + encode_errors, static_cast<int>(all.size()));
  EXPECT_GT(replies, 10);
  EXPECT_GT(errors, 5);
  EXPECT_GT(encode_errors, 0);
}

// a brick's reply written by encode_reply is decoded to what went in
TEST(Nxt, RepliesRoundTripForEveryCommand) {
  for (const CommandSpec& s : commands()) {
    SCOPED_TRACE(std::string(s.name));
    Values fields;
    int k = 1;
    for (const Field& f : s.reply_fields) {
      if (f.type == Type::kBytes)
        fields.push_back({std::string(f.name), Value::of_bytes("ab\0c")});
      else if (f.type == Type::kFilename)
        fields.push_back({std::string(f.name), Value::of_bytes("demo.rxe")});
      else if (f.type == Type::kBool)
        fields.push_back({std::string(f.name), Value::of(1)});
      else
        fields.push_back({std::string(f.name), Value::of(f.type == Type::kS8 || f.type == Type::kS32 ? -k : k)});
      ++k;
    }
    const Values back = decode_reply(s.command, encode_reply(s.command, 0, fields));
    ASSERT_EQ(back.size(), fields.size());
    for (std::size_t i = 0; i < back.size(); ++i) {
      EXPECT_EQ(back[i].name, fields[i].name);
      EXPECT_EQ(back[i].value.integer, fields[i].value.integer);
      EXPECT_EQ(back[i].value.bytes, fields[i].value.bytes);
    }
  }
}

TEST(Nxt, EveryStatusCodeIsANamedError) {
  for (int code = 1; code < 256; ++code) {
    const ProtocolError e = status_error(static_cast<std::uint8_t>(code));
    EXPECT_EQ(e.status(), code);
    EXPECT_FALSE(std::string(e.what()).empty());
    EXPECT_EQ(e.hierarchy().front(), e.name());
    EXPECT_EQ(e.hierarchy().back(), "ProtocolError");
  }
  EXPECT_EQ(status_error(0x40).name(), "EmptyMailboxError");
  EXPECT_EQ(status_error(0x87).name(), "FileNotFoundError");
  EXPECT_EQ(std::string(status_error(0x01).what()), "unknown status code: 0x1");
  // and an error reply of each one is decoded to it, even cut to its header
  for (std::uint8_t code : known_status_codes()) {
    const Bytes r = encode_reply(Command::kGetBatteryLevel, code, {});
    ASSERT_EQ(r.size(), 3u);
    try {
      (void)decode_reply(Command::kGetBatteryLevel, r);
      ADD_FAILURE() << int(code);
    } catch (const ProtocolError& e) {
      EXPECT_EQ(e.status(), code);
    }
  }
}

TEST(Nxt, MalformedRepliesAreClearErrors) {
  auto message = [](Command c, const Bytes& b) {
    try {
      (void)decode_reply(c, b);
    } catch (const ProtocolError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(message(Command::kKeepAlive, {0x01, 0x0d, 0x00}), "not a reply");
  EXPECT_EQ(message(Command::kKeepAlive, {0x02, 0x0b, 0x00, 0, 0}), "invalid reply opcode 0xb");
  EXPECT_EQ(message(Command::kKeepAlive, {0x02, 0x0d}), "reply too short: no status byte");
  EXPECT_EQ(message(Command::kKeepAlive, {0x02, 0x0d, 0x00, 1, 2}),
            "reply too short: sleep_timeout_ms needs 4 more bytes, 2 left");
  EXPECT_THROW(unframe(Bytes{0x05, 0x00, 0x02}), ProtocolError);
  EXPECT_THROW(from_hex("0g"), std::invalid_argument);
  EXPECT_THROW(from_hex("abc"), std::invalid_argument);
}

TEST(Nxt, ArgumentsOutOfRangeAreRefusedBeforeSending) {
  auto error = [](Command c, const Values& v) {
    try {
      (void)encode(c, v);
    } catch (const EncodeError& e) {
      return e.field() + ": " + e.what();
    }
    return std::string("encoded");
  };
  EXPECT_EQ(error(Command::kPlayTone, {{"frequency_hz", Value::of(70000)}, {"duration_ms", Value::of(1)}}),
            "frequency_hz: ushort format requires 0 <= number <= 65535");
  EXPECT_EQ(error(Command::kPlayTone, {{"frequency_hz", Value::of(440)}}), "duration_ms: missing argument duration_ms");
  EXPECT_EQ(error(Command::kMessageWrite, {{"inbox", Value::of(0)}, {"message", Value::of_bytes(std::string(59, 'x'))}}),
            "message: message too long");
  EXPECT_EQ(error(Command::kStartProgram, {{"name", Value::of_bytes("a_very_long_name.rxe")}}),
            "name: string too long");
  EXPECT_EQ(error(Command::kStartProgram, {{"name", Value::of_bytes("abcdefghijklmno.rxe")}}), "encoded");
}

TEST(Nxt, RequestsFromABrickSideAreChecked) {
  // an unknown opcode and a cut telegram answer with the brick's status codes
  try {
    (void)decode_request(Bytes{0x00, 0x7f});
    ADD_FAILURE();
  } catch (const ProtocolError& e) {
    EXPECT_EQ(e.status(), 0xbe);
  }
  try {
    (void)decode_request(Bytes{0x00, 0x04, 0x00});
    ADD_FAILURE();
  } catch (const ProtocolError& e) {
    EXPECT_EQ(e.status(), 0xbf);
  }
}

TEST(NxtJson, BadArgumentsNameTheField) {
  const CommandSpec& s = spec(Command::kSetOutputState);
  auto field = [&](const nlohmann::json& j) {
    try {
      (void)args_from_json(s, j);
    } catch (const JsonError& e) {
      return e.field() + ": " + e.what();
    }
    return std::string("ok");
  };
  nlohmann::json ok = {{"port", 0}, {"power", 75}, {"mode", 1}, {"regulation_mode", 0},
                       {"turn_ratio", 0}, {"run_state", 32}, {"tacho_limit", 0}};
  EXPECT_EQ(field(ok), "ok");
  auto j = ok;
  j["power"] = "fast";
  EXPECT_EQ(field(j), "args.power: got \"fast\"; expected an integer (enums as their values)");
  j = ok;
  j.erase("mode");
  EXPECT_EQ(field(j), "args.mode: missing; expected an integer (enums as their values)");
  j = ok;
  j["speed"] = 3;
  EXPECT_NE(field(j).find("args.speed: SETOUTPUTSTATE has no argument speed"), std::string::npos);
}

}  // namespace
}  // namespace keepout::nxt
