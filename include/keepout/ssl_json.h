// SSL-Vision and grSim messages as JSON, for `keepout ssl` and the tests: the
// test vectors' own shape, fields keyed by their .proto names in field-number
// order, nested messages as objects, repeated fields as lists, enums by name,
// floats as the exact float32 value written as a double. Both directions go
// through protobuf's reflection, so every field of the .proto files works.
#pragma once

#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

namespace keepout::ssl {

// a field that cannot be encoded or decoded: field() is its path
// ("detection.robots_blue[0].x"), empty for the message as a whole
class FieldError : public std::invalid_argument {
 public:
  FieldError(std::string field, const std::string& message)
      : std::invalid_argument(message), field_(std::move(field)) {}
  const std::string& field() const { return field_; }

 private:
  std::string field_;
};

// the messages that travel alone in a datagram: SSL_WrapperPacket (vision),
// grSim_Packet (commands and replacements), and the league's simulation
// protocol's RobotControl, RobotControlResponse, SimulatorCommand, SimulatorResponse
std::vector<std::string> message_names();
bool is_message_name(std::string_view name);

// the serialized bytes of `message` with these fields; every required field
// must be given, and no field the message lacks
std::string encode_fields(std::string_view message, const nlohmann::json& fields);
// the fields of a serialized message; a FieldError when the bytes are not
// such a message (or lack a required field)
nlohmann::ordered_json decode_fields(std::string_view message, std::string_view bytes);

}  // namespace keepout::ssl
