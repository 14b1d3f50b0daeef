// The LEGO Mindstorms NXT direct-command protocol, byte for byte: telegrams
// (type, opcode, arguments), the Bluetooth framing (a 2-byte little-endian
// length before each telegram), and replies (0x02, opcode, status, fields)
// with every status code turned into a named error. The Actuation Module of
// the report's Fig. 3 drives its robots with these; docs/ROBOTS.md.
//
// Names follow the LEGO documentation ("SETOUTPUTSTATE") and, for arguments
// and reply fields, the public nxt-python library, whose telegrams the tests
// reproduce (tests/data/robot_protocol_vectors.json).
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace keepout::nxt {

using Bytes = std::vector<std::uint8_t>;

enum class Command : std::uint8_t {
  kStartProgram = 0x00,
  kStopProgram = 0x01,
  kPlaySoundFile = 0x02,
  kPlayTone = 0x03,
  kSetOutputState = 0x04,
  kSetInputMode = 0x05,
  kGetOutputState = 0x06,
  kGetInputValues = 0x07,
  kResetInputScaledValue = 0x08,
  kMessageWrite = 0x09,
  kResetMotorPosition = 0x0a,
  kGetBatteryLevel = 0x0b,
  kStopSoundPlayback = 0x0c,
  kKeepAlive = 0x0d,
  kLsGetStatus = 0x0e,
  kLsWrite = 0x0f,
  kLsRead = 0x10,
  kGetCurrentProgramName = 0x11,
  kMessageRead = 0x13,
};

// how an argument or a reply field is laid out
enum class Type : std::uint8_t {
  kU8, kS8, kU16, kS16, kU32, kS32, kBool,
  kFilename,  // 20 bytes: ASCII, NUL-padded, at most 19 characters
  kBytes,     // a byte string (its length goes where the command puts it)
};

struct Field {
  std::string_view name;
  Type type;
};

struct CommandSpec {
  Command command;
  std::string_view name;             // "SETOUTPUTSTATE"
  bool reply;                        // nxt-python's choice: does it ask for a reply?
  std::vector<Field> args;           // in the order a caller gives them
  std::vector<Field> reply_fields;   // in the order they are decoded
};

const std::vector<CommandSpec>& commands();
const CommandSpec& spec(Command c);
// by name, case-insensitive; nullptr if there is none
const CommandSpec* find_command(std::string_view name);

// an argument or a decoded field: an integer (enums and bools too: Type says
// which), or bytes (kBytes raw, kFilename as its text)
struct Value {
  std::int64_t integer = 0;
  std::string bytes;

  static Value of(std::int64_t i) { return Value{i, {}}; }
  static Value of_bytes(std::string b) { return Value{0, std::move(b)}; }
};

struct NamedValue {
  std::string name;
  Value value;
};
using Values = std::vector<NamedValue>;

// looks up a name; nullptr if absent
const Value* find(const Values& v, std::string_view name);

// Raised before anything is sent: an argument missing, out of the range of its
// field ("argument out of range", as Python's struct says), a message or a
// string too long. field() names the argument.
class EncodeError : public std::invalid_argument {
 public:
  EncodeError(std::string field, std::string kind, const std::string& message)
      : std::invalid_argument(message), field_(std::move(field)), kind_(std::move(kind)) {}
  const std::string& field() const { return field_; }
  // "error" (struct.error: a value out of range) or "ValueError" (too long, missing)
  const std::string& kind() const { return kind_; }

 private:
  std::string field_, kind_;
};

// A reply that reports a failure, or is not a well-formed reply. name() is the
// error's class as nxt-python names it ("DirectProtocolError", "I2CPendingError",
// ...), hierarchy() that class and its bases, status() the status byte when the
// brick sent one.
class ProtocolError : public std::runtime_error {
 public:
  ProtocolError(std::string name, std::vector<std::string> hierarchy, const std::string& message,
                std::optional<int> status)
      : std::runtime_error(message), name_(std::move(name)), hierarchy_(std::move(hierarchy)), status_(status) {}
  const std::string& name() const { return name_; }
  const std::vector<std::string>& hierarchy() const { return hierarchy_; }
  std::optional<int> status() const { return status_; }

 private:
  std::string name_;
  std::vector<std::string> hierarchy_;
  std::optional<int> status_;
};

// The error a status byte stands for (status != 0): the LEGO documentation's
// table, with nxt-python's class for each; unknown codes give ProtocolError
// "unknown status code: 0xa5".
ProtocolError status_error(std::uint8_t status);
// every status code with a meaning (for the simulated brick and the docs)
std::vector<std::uint8_t> known_status_codes();

// The telegram of a command (no length prefix): 0x00 (direct, reply wanted)
// or 0x80 (no reply), the opcode, the arguments. Throws EncodeError.
Bytes encode(Command c, const Values& args, bool reply);
Bytes encode(Command c, const Values& args);  // with nxt-python's reply choice

// Bluetooth framing: the 2-byte little-endian length, then the telegram
Bytes frame(std::span<const std::uint8_t> telegram);
// The telegram inside a framed packet; throws ProtocolError if the prefix
// disagrees with the length
Bytes unframe(std::span<const std::uint8_t> packet);

// The fields of a reply telegram (no prefix) to command c: checks the type
// byte (0x02), the opcode, then the status (throws ProtocolError), then parses
// the fields as nxt-python does (byte strings cut to their size field, names
// to their first NUL). A reply too short for its fields throws ProtocolError.
Values decode_reply(Command c, std::span<const std::uint8_t> reply);

// A reply telegram as a brick sends it (no prefix): 0x02, opcode, status, and
// for status 0 the fields of `fields` in the command's layout.
Bytes encode_reply(Command c, std::uint8_t status, const Values& fields);

// A received command telegram (no prefix), as the brick reads it
struct Request {
  Command command;
  bool reply;
  Values args;
};
// parses a command telegram; nullopt-free: throws ProtocolError for a system
// command, an unknown opcode (status 0xbe) or a short telegram (status 0xbf)
Request decode_request(std::span<const std::uint8_t> telegram);

// hex helpers for the tools and tests: lowercase, no separators
std::string to_hex(std::span<const std::uint8_t> b);
std::string to_hex(std::string_view b);
// throws std::invalid_argument naming the offending character position
Bytes from_hex(std::string_view hex);

}  // namespace keepout::nxt
