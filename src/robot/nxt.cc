#include "keepout/nxt.h"

#include <algorithm>
#include <array>
#include <cctype>

#include <fmt/format.h>

namespace keepout::nxt {

namespace {

constexpr std::uint8_t kDirect = 0x00;
constexpr std::uint8_t kSystem = 0x01;
constexpr std::uint8_t kReplyType = 0x02;
constexpr std::uint8_t kNoReply = 0x80;
constexpr std::size_t kFilenameBytes = 20;
constexpr std::size_t kMaxMessage = 58;      // MESSAGEWRITE: 58 bytes and the NUL
constexpr std::size_t kMessageField = 59;    // MESSAGEREAD's reply field
constexpr std::size_t kLsDataField = 16;     // LSREAD's reply field

using T = Type;

std::vector<CommandSpec> make_commands() {
  const std::vector<Field> output_state = {{"port", T::kU8},          {"power", T::kS8},
                                           {"mode", T::kU8},          {"regulation_mode", T::kU8},
                                           {"turn_ratio", T::kS8},    {"run_state", T::kU8},
                                           {"tacho_limit", T::kU32}};
  std::vector<Field> output_reply = output_state;
  output_reply.push_back({"tacho_count", T::kS32});
  output_reply.push_back({"block_tacho_count", T::kS32});
  output_reply.push_back({"rotation_count", T::kS32});
  using C = Command;
  return {
      {C::kStartProgram, "STARTPROGRAM", true, {{"name", T::kFilename}}, {}},
      {C::kStopProgram, "STOPPROGRAM", true, {}, {}},
      {C::kPlaySoundFile, "PLAYSOUNDFILE", false, {{"loop", T::kBool}, {"name", T::kFilename}}, {}},
      {C::kPlayTone, "PLAYTONE", false, {{"frequency_hz", T::kU16}, {"duration_ms", T::kU16}}, {}},
      {C::kSetOutputState, "SETOUTPUTSTATE", false, output_state, {}},
      {C::kSetInputMode, "SETINPUTMODE", false,
       {{"port", T::kU8}, {"sensor_type", T::kU8}, {"sensor_mode", T::kU8}}, {}},
      {C::kGetOutputState, "GETOUTPUTSTATE", true, {{"port", T::kU8}}, output_reply},
      {C::kGetInputValues, "GETINPUTVALUES", true, {{"port", T::kU8}},
       {{"port", T::kU8},
        {"valid", T::kBool},
        {"calibrated", T::kBool},
        {"sensor_type", T::kU8},
        {"sensor_mode", T::kU8},
        {"raw_value", T::kU16},
        {"normalized_value", T::kU16},
        {"scaled_value", T::kS16},
        {"calibrated_value", T::kS16}}},
      {C::kResetInputScaledValue, "RESETINPUTSCALEDVALUE", true, {{"port", T::kU8}}, {}},
      // telegram: inbox, size (with the NUL), message, NUL
      {C::kMessageWrite, "MESSAGEWRITE", true, {{"inbox", T::kU8}, {"message", T::kBytes}}, {}},
      {C::kResetMotorPosition, "RESETMOTORPOSITION", true, {{"port", T::kU8}, {"relative", T::kBool}}, {}},
      {C::kGetBatteryLevel, "GETBATTERYLEVEL", true, {}, {{"millivolts", T::kU16}}},
      {C::kStopSoundPlayback, "STOPSOUNDPLAYBACK", true, {}, {}},
      {C::kKeepAlive, "KEEPALIVE", true, {}, {{"sleep_timeout_ms", T::kU32}}},
      {C::kLsGetStatus, "LSGETSTATUS", true, {{"port", T::kU8}}, {{"bytes_ready", T::kU8}}},
      // telegram: port, tx length, rx_bytes, tx_data
      {C::kLsWrite, "LSWRITE", true, {{"port", T::kU8}, {"tx_data", T::kBytes}, {"rx_bytes", T::kU8}}, {}},
      // reply: size, 16 data bytes of which size count
      {C::kLsRead, "LSREAD", true, {{"port", T::kU8}}, {{"rx_data", T::kBytes}}},
      {C::kGetCurrentProgramName, "GETCURRENTPROGRAMNAME", true, {}, {{"name", T::kFilename}}},
      // reply: local inbox, size, 59 message bytes of which size count
      {C::kMessageRead, "MESSAGEREAD", true,
       {{"remote_inbox", T::kU8}, {"local_inbox", T::kU8}, {"remove", T::kBool}},
       {{"local_inbox", T::kU8}, {"message", T::kBytes}}},
  };
}

struct StatusInfo {
  std::uint8_t code;
  std::string_view name;
  std::string_view message;
};

// the LEGO documentation's status codes and nxt-python's classes for them
constexpr std::array<StatusInfo, 36> kStatus = {{
    {0x20, "I2CPendingError", "pending communication transaction in progress"},
    {0x40, "EmptyMailboxError", "specified mailbox queue is empty"},
    {0x81, "SystemProtocolError", "no more handles"},
    {0x82, "SystemProtocolError", "no space"},
    {0x83, "SystemProtocolError", "no more files"},
    {0x84, "SystemProtocolError", "end of file expected"},
    {0x85, "SystemProtocolError", "end of file"},
    {0x86, "SystemProtocolError", "not a linear file"},
    {0x87, "FileNotFoundError", "file not found"},
    {0x88, "SystemProtocolError", "handle already closed"},
    {0x89, "SystemProtocolError", "no linear space"},
    {0x8a, "SystemProtocolError", "undefined error"},
    {0x8b, "SystemProtocolError", "file is busy"},
    {0x8c, "SystemProtocolError", "no write buffers"},
    {0x8d, "SystemProtocolError", "append not possible"},
    {0x8e, "SystemProtocolError", "file is full"},
    {0x8f, "FileExistsError", "file exists"},
    {0x90, "ModuleNotFoundError", "module not found"},
    {0x91, "SystemProtocolError", "out of bounds"},
    {0x92, "SystemProtocolError", "illegal file name"},
    {0x93, "SystemProtocolError", "illegal handle"},
    {0xbd, "DirectProtocolError", "request failed (i.e. specified file not found)"},
    {0xbe, "DirectProtocolError", "unknown command opcode"},
    {0xbf, "DirectProtocolError", "insane packet"},
    {0xc0, "DirectProtocolError", "data contains out-of-range values"},
    {0xdd, "DirectProtocolError", "communication bus error"},
    {0xde, "DirectProtocolError", "no free memory in communication buffer"},
    {0xdf, "DirectProtocolError", "specified channel/connection is not valid"},
    {0xe0, "I2CError", "specified channel/connection not configured or busy"},
    {0xec, "NoActiveProgramError", "no active program"},
    {0xed, "DirectProtocolError", "illegal size specified"},
    {0xee, "DirectProtocolError", "illegal mailbox queue ID specified"},
    {0xef, "DirectProtocolError", "attempted to access invalid field of a structure"},
    {0xf0, "DirectProtocolError", "bad input or output specified"},
    {0xfb, "DirectProtocolError", "insufficient memory available"},
    {0xff, "DirectProtocolError", "bad arguments"},
}};

std::vector<std::string> hierarchy_of(std::string_view name) {
  if (name == "ProtocolError") return {"ProtocolError"};
  if (name == "DirectProtocolError" || name == "SystemProtocolError") return {std::string(name), "ProtocolError"};
  if (name == "FileNotFoundError" || name == "FileExistsError" || name == "ModuleNotFoundError")
    return {std::string(name), "SystemProtocolError", "ProtocolError"};
  if (name == "I2CPendingError") return {"I2CPendingError", "I2CError", "DirectProtocolError", "ProtocolError"};
  return {std::string(name), "DirectProtocolError", "ProtocolError"};  // I2CError, EmptyMailbox, NoActiveProgram
}

ProtocolError protocol_error(const std::string& message) {
  return ProtocolError("ProtocolError", {"ProtocolError"}, message, std::nullopt);
}

// Python's '%#02x': 0x1, 0xa5
std::string py_hex(unsigned v) { return fmt::format("{:#x}", v); }

// --- writing -----------------------------------------------------------------

struct Range {
  std::int64_t lo, hi;
  std::string_view message;
};

Range range_of(Type t) {
  switch (t) {
    case T::kU8: return {0, 255, "ubyte format requires 0 <= number <= 255"};
    case T::kS8: return {-128, 127, "byte format requires -128 <= number <= 127"};
    case T::kU16: return {0, 65535, "ushort format requires 0 <= number <= 65535"};
    case T::kS16: return {-32768, 32767, "short format requires -32768 <= number <= 32767"};
    case T::kU32: return {0, 4294967295LL, "'I' format requires 0 <= number <= 4294967295"};
    case T::kS32: return {-2147483648LL, 2147483647LL, "'i' format requires -2147483648 <= number <= 2147483647"};
    default: return {0, 1, ""};
  }
}

int width_of(Type t) {
  switch (t) {
    case T::kU8: case T::kS8: case T::kBool: return 1;
    case T::kU16: case T::kS16: return 2;
    case T::kU32: case T::kS32: return 4;
    case T::kFilename: return static_cast<int>(kFilenameBytes);
    default: return 0;
  }
}

void put_le(Bytes& out, std::uint64_t v, int width) {
  for (int i = 0; i < width; ++i) out.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
}

const Value& need(const Values& args, std::string_view name) {
  const Value* v = find(args, name);
  if (!v) throw EncodeError(std::string(name), "ValueError", fmt::format("missing argument {}", name));
  return *v;
}

void put_int(Bytes& out, const Field& f, std::int64_t v) {
  if (f.type == T::kBool) {
    out.push_back(v != 0 ? 1 : 0);
    return;
  }
  const Range r = range_of(f.type);
  if (v < r.lo || v > r.hi) {
    // Python's struct says "argument out of range" for a negative unsigned int
    const bool negative_u32 = f.type == T::kU32 && v < 0;
    throw EncodeError(std::string(f.name), "error", negative_u32 ? "argument out of range" : std::string(r.message));
  }
  put_le(out, static_cast<std::uint64_t>(v), width_of(f.type));
}

void put_filename(Bytes& out, const Field& f, const std::string& name) {
  for (unsigned char c : name)
    if (c > 0x7f) throw EncodeError(std::string(f.name), "ValueError", "string is not ASCII");
  if (name.size() > kFilenameBytes - 1) throw EncodeError(std::string(f.name), "ValueError", "string too long");
  out.insert(out.end(), name.begin(), name.end());
  out.resize(out.size() + kFilenameBytes - name.size(), 0);
}

void put_field(Bytes& out, const Field& f, const Value& v) {
  if (f.type == T::kFilename)
    put_filename(out, f, v.bytes);
  else if (f.type == T::kBytes)
    out.insert(out.end(), v.bytes.begin(), v.bytes.end());
  else
    put_int(out, f, v.integer);
}

// --- reading -----------------------------------------------------------------

class Reader {
 public:
  explicit Reader(std::span<const std::uint8_t> b) : b_(b) {}
  std::size_t left() const { return b_.size() - at_; }
  std::uint64_t le(int width, std::string_view what) {
    if (left() < static_cast<std::size_t>(width))
      throw protocol_error(fmt::format("reply too short: {} needs {} more byte{}, {} left", what, width,
                                       width == 1 ? "" : "s", left()));
    std::uint64_t v = 0;
    for (int i = 0; i < width; ++i) v |= static_cast<std::uint64_t>(b_[at_ + static_cast<std::size_t>(i)]) << (8 * i);
    at_ += static_cast<std::size_t>(width);
    return v;
  }
  // up to n bytes (fewer if the telegram ends first)
  std::string take(std::size_t n) {
    const std::size_t k = std::min(n, left());
    std::string s(reinterpret_cast<const char*>(b_.data() + at_), k);
    at_ += k;
    return s;
  }

 private:
  std::span<const std::uint8_t> b_;
  std::size_t at_ = 0;
};

std::int64_t read_int(Reader& r, const Field& f) {
  const std::uint64_t u = r.le(width_of(f.type), f.name);
  switch (f.type) {
    case T::kS8: return static_cast<std::int8_t>(u);
    case T::kS16: return static_cast<std::int16_t>(u);
    case T::kS32: return static_cast<std::int32_t>(u);
    case T::kBool: return u != 0 ? 1 : 0;
    default: return static_cast<std::int64_t>(u);
  }
}

// a NUL-padded name: trailing NULs dropped, as nxt-python's parse_string does
std::string read_filename(Reader& r, const Field& f) {
  std::string s = r.take(kFilenameBytes);
  while (!s.empty() && s.back() == '\0') s.pop_back();
  for (unsigned char c : s)
    if (c > 0x7f) throw protocol_error(fmt::format("{}: the name is not ASCII", f.name));
  return s;
}

// the commands whose byte string has a size byte of its own, and where
std::size_t sized_field_capacity(Command c) {
  return c == Command::kLsRead ? kLsDataField : c == Command::kMessageRead ? kMessageField : 0;
}

}  // namespace

const std::vector<CommandSpec>& commands() {
  static const std::vector<CommandSpec> all = make_commands();
  return all;
}

const CommandSpec& spec(Command c) {
  for (const auto& s : commands())
    if (s.command == c) return s;
  throw std::invalid_argument(fmt::format("nxt: no command with opcode {}", py_hex(static_cast<unsigned>(c))));
}

const CommandSpec* find_command(std::string_view name) {
  for (const auto& s : commands()) {
    if (s.name.size() != name.size()) continue;
    bool same = true;
    for (std::size_t i = 0; i < name.size() && same; ++i)
      same = std::toupper(static_cast<unsigned char>(name[i])) == s.name[i];
    if (same) return &s;
  }
  return nullptr;
}

const Value* find(const Values& v, std::string_view name) {
  for (const auto& nv : v)
    if (nv.name == name) return &nv.value;
  return nullptr;
}

ProtocolError status_error(std::uint8_t status) {
  for (const auto& s : kStatus)
    if (s.code == status) return ProtocolError(std::string(s.name), hierarchy_of(s.name), std::string(s.message), status);
  return ProtocolError("ProtocolError", {"ProtocolError"}, "unknown status code: " + py_hex(status), status);
}

std::vector<std::uint8_t> known_status_codes() {
  std::vector<std::uint8_t> v;
  for (const auto& s : kStatus) v.push_back(s.code);
  return v;
}

Bytes encode(Command c, const Values& args) { return encode(c, args, spec(c).reply); }

Bytes encode(Command c, const Values& args, bool reply) {
  const CommandSpec& s = spec(c);
  Bytes out;
  out.push_back(static_cast<std::uint8_t>(kDirect | (reply ? 0 : kNoReply)));
  out.push_back(static_cast<std::uint8_t>(c));
  if (c == Command::kMessageWrite) {
    const Value& inbox = need(args, "inbox");
    const Value& message = need(args, "message");
    if (message.bytes.size() > kMaxMessage) throw EncodeError("message", "ValueError", "message too long");
    put_int(out, s.args[0], inbox.integer);
    out.push_back(static_cast<std::uint8_t>(message.bytes.size() + 1));
    out.insert(out.end(), message.bytes.begin(), message.bytes.end());
    out.push_back(0);
    return out;
  }
  if (c == Command::kLsWrite) {
    const Value& port = need(args, "port");
    const Value& tx = need(args, "tx_data");
    const Value& rx = need(args, "rx_bytes");
    put_int(out, s.args[0], port.integer);
    put_int(out, Field{"tx_data", T::kU8}, static_cast<std::int64_t>(tx.bytes.size()));
    put_int(out, s.args[2], rx.integer);
    out.insert(out.end(), tx.bytes.begin(), tx.bytes.end());
    return out;
  }
  for (const Field& f : s.args) put_field(out, f, need(args, f.name));
  return out;
}

Bytes frame(std::span<const std::uint8_t> telegram) {
  if (telegram.size() > 0xffff) throw std::invalid_argument("nxt: telegram longer than 65535 bytes");
  Bytes out;
  out.reserve(telegram.size() + 2);
  put_le(out, telegram.size(), 2);
  out.insert(out.end(), telegram.begin(), telegram.end());
  return out;
}

Bytes unframe(std::span<const std::uint8_t> packet) {
  if (packet.size() < 2) throw protocol_error("packet too short for its 2-byte length");
  const std::size_t n = packet[0] | (static_cast<std::size_t>(packet[1]) << 8);
  if (n != packet.size() - 2)
    throw protocol_error(fmt::format("length prefix says {} bytes, {} follow", n, packet.size() - 2));
  return Bytes(packet.begin() + 2, packet.end());
}

Values decode_reply(Command c, std::span<const std::uint8_t> reply) {
  const CommandSpec& s = spec(c);
  Reader r(reply);
  if (reply.empty()) throw protocol_error("empty reply");
  if (r.le(1, "type") != kReplyType) throw protocol_error("not a reply");
  if (reply.size() < 2) throw protocol_error("reply too short: no opcode");
  const auto opcode = static_cast<unsigned>(r.le(1, "opcode"));
  if (opcode != static_cast<unsigned>(c)) throw protocol_error("invalid reply opcode " + py_hex(opcode));
  if (reply.size() < 3) throw protocol_error("reply too short: no status byte");
  const auto status = static_cast<std::uint8_t>(r.le(1, "status"));
  if (status != 0) throw status_error(status);
  Values out;
  for (const Field& f : s.reply_fields) {
    if (f.type == T::kBytes) {
      const auto size = static_cast<std::size_t>(r.le(1, "size"));
      out.push_back({std::string(f.name), Value::of_bytes(r.take(size))});
    } else if (f.type == T::kFilename) {
      out.push_back({std::string(f.name), Value::of_bytes(read_filename(r, f))});
    } else {
      out.push_back({std::string(f.name), Value::of(read_int(r, f))});
    }
  }
  return out;
}

Bytes encode_reply(Command c, std::uint8_t status, const Values& fields) {
  const CommandSpec& s = spec(c);
  Bytes out = {kReplyType, static_cast<std::uint8_t>(c), status};
  if (status != 0) return out;
  for (const Field& f : s.reply_fields) {
    const Value& v = need(fields, f.name);
    if (f.type == T::kBytes) {
      const std::size_t cap = sized_field_capacity(c);
      if (v.bytes.size() > cap) throw EncodeError(std::string(f.name), "ValueError", "byte string too long");
      out.push_back(static_cast<std::uint8_t>(v.bytes.size()));
      out.insert(out.end(), v.bytes.begin(), v.bytes.end());
      out.resize(out.size() + cap - v.bytes.size(), 0);
    } else {
      put_field(out, f, v);
    }
  }
  return out;
}

Request decode_request(std::span<const std::uint8_t> telegram) {
  auto insane = [] { return status_error(0xbf); };
  if (telegram.size() < 2) throw insane();
  const std::uint8_t type = telegram[0];
  if ((type & ~kNoReply) == kSystem) throw status_error(0xbe);  // system commands are not spoken here
  if ((type & ~kNoReply) != kDirect) throw insane();
  const auto op = telegram[1];
  const CommandSpec* s = nullptr;
  for (const auto& cs : commands())
    if (static_cast<std::uint8_t>(cs.command) == op) s = &cs;
  if (!s) throw status_error(0xbe);
  Request req{s->command, (type & kNoReply) == 0, {}};
  Reader r(telegram.subspan(2));
  try {
    if (s->command == Command::kMessageWrite) {
      const auto inbox = r.le(1, "inbox");
      const auto size = static_cast<std::size_t>(r.le(1, "size"));
      std::string m = r.take(size);
      if (m.size() != size || size == 0) throw insane();
      m.pop_back();  // the NUL
      req.args = {{"inbox", Value::of(static_cast<std::int64_t>(inbox))}, {"message", Value::of_bytes(m)}};
    } else if (s->command == Command::kLsWrite) {
      const auto port = r.le(1, "port");
      const auto n = static_cast<std::size_t>(r.le(1, "tx length"));
      const auto rx = r.le(1, "rx_bytes");
      std::string tx = r.take(n);
      if (tx.size() != n) throw insane();
      req.args = {{"port", Value::of(static_cast<std::int64_t>(port))},
                  {"tx_data", Value::of_bytes(tx)},
                  {"rx_bytes", Value::of(static_cast<std::int64_t>(rx))}};
    } else {
      for (const Field& f : s->args) {
        if (f.type == T::kFilename)
          req.args.push_back({std::string(f.name), Value::of_bytes(read_filename(r, f))});
        else
          req.args.push_back({std::string(f.name), Value::of(read_int(r, f))});
      }
    }
  } catch (const ProtocolError& e) {
    if (e.status()) throw;
    throw insane();
  }
  return req;
}

std::string to_hex(std::span<const std::uint8_t> b) {
  static constexpr char kDigits[] = "0123456789abcdef";
  std::string s;
  s.reserve(2 * b.size());
  for (std::uint8_t c : b) {
    s.push_back(kDigits[c >> 4]);
    s.push_back(kDigits[c & 15]);
  }
  return s;
}

std::string to_hex(std::string_view b) {
  return to_hex(std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(b.data()), b.size()));
}

Bytes from_hex(std::string_view hex) {
  auto digit = [&](std::size_t i) {
    const char c = hex[i];
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    throw std::invalid_argument(fmt::format("not a hex digit at character {}: '{}'", i + 1, c));
  };
  if (hex.size() % 2 != 0)
    throw std::invalid_argument(fmt::format("odd number of hex digits ({}); expected two per byte", hex.size()));
  Bytes out;
  out.reserve(hex.size() / 2);
  for (std::size_t i = 0; i < hex.size(); i += 2) out.push_back(static_cast<std::uint8_t>(digit(i) * 16 + digit(i + 1)));
  return out;
}

}  // namespace keepout::nxt
