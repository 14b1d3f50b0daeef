// NXT arguments and reply fields as JSON, for `keepout nxt` and the tests:
// integers (enums as their values), booleans, byte strings as hex, names as
// text. The vectors file's own forms ({"enum", "name", "value"} and {"hex"})
// are read too, so its lines can be fed in as they are.
#pragma once

#include <stdexcept>
#include <string>

#include <nlohmann/json.hpp>

#include "keepout/nxt.h"

namespace keepout::nxt {

// a bad argument: field() names it ("args.tacho_limit")
class JsonError : public std::invalid_argument {
 public:
  JsonError(std::string field, const std::string& message)
      : std::invalid_argument(message), field_(std::move(field)) {}
  const std::string& field() const { return field_; }

 private:
  std::string field_;
};

// every argument of the command must be there, no others
Values args_from_json(const CommandSpec& s, const nlohmann::json& args);
// the fields of a reply, in the command's order
nlohmann::ordered_json fields_to_json(const CommandSpec& s, const Values& fields);
// a reply or argument value in the vectors' form, reduced to the plain one
nlohmann::json plain(const nlohmann::json& v);

}  // namespace keepout::nxt
