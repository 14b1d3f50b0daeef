#include "keepout/ssl_json.h"

#include "keepout/json_brief.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

#include <fmt/format.h>
#include <google/protobuf/descriptor.h>
#include <google/protobuf/message.h>

#include "grSim_Packet.pb.h"
#include "messages_robocup_ssl_wrapper.pb.h"
#include "ssl_simulation_control.pb.h"
#include "ssl_simulation_robot_control.pb.h"
#include "ssl_simulation_robot_feedback.pb.h"

namespace keepout::ssl {

namespace {

namespace pb = google::protobuf;
using nlohmann::json;
using nlohmann::ordered_json;

// the messages that travel alone in a datagram, each with a new one of it
struct Datagram {
  const char* name;
  std::unique_ptr<pb::Message> (*make)();
};
template <class M>
std::unique_ptr<pb::Message> make() {
  return std::make_unique<M>();
}
constexpr Datagram kDatagrams[] = {
    {"SSL_WrapperPacket", make<SSL_WrapperPacket>},       {"grSim_Packet", make<grSim_Packet>},
    {"RobotControl", make<::RobotControl>},               {"RobotControlResponse", make<::RobotControlResponse>},
    {"SimulatorCommand", make<::SimulatorCommand>},       {"SimulatorResponse", make<::SimulatorResponse>},
};

std::string datagram_names() {
  std::string s;
  for (const Datagram& d : kDatagrams) s += (s.empty() ? "" : ", ") + std::string(d.name);
  return s;
}

std::unique_ptr<pb::Message> new_message(std::string_view name) {
  for (const Datagram& d : kDatagrams)
    if (name == d.name) return d.make();
  throw FieldError("message", fmt::format("unknown message \"{}\"; expected one of {}", name, datagram_names()));
}

std::string join(const std::string& path, std::string_view name) {
  return path.empty() ? std::string(name) : path + "." + std::string(name);
}

std::string field_names(const pb::Descriptor* d) {
  std::string s;
  for (int i = 0; i < d->field_count(); ++i) s += (i ? ", " : "") + d->field(i)->name();
  return s;
}

template <class Int>
Int integer(const json& v, const std::string& path) {
  if (!v.is_number_integer()) throw FieldError(path, fmt::format("expected an integer, got {}", brief(v)));
  if (v.is_number_unsigned()) {
    const auto u = v.get<std::uint64_t>();
    if (u > static_cast<std::uint64_t>(std::numeric_limits<Int>::max()))
      throw FieldError(path, fmt::format("{} is out of the field's range [{}, {}]", u, std::numeric_limits<Int>::min(),
                                         std::numeric_limits<Int>::max()));
    return static_cast<Int>(u);
  }
  const auto s = v.get<std::int64_t>();
  if (s < static_cast<std::int64_t>(std::numeric_limits<Int>::min()) ||
      (s > 0 && static_cast<std::uint64_t>(s) > static_cast<std::uint64_t>(std::numeric_limits<Int>::max())))
    throw FieldError(path, fmt::format("{} is out of the field's range [{}, {}]", s, std::numeric_limits<Int>::min(),
                                       std::numeric_limits<Int>::max()));
  return static_cast<Int>(s);
}

double number(const json& v, const std::string& path) {
  if (!v.is_number()) throw FieldError(path, fmt::format("expected a number, got {}", brief(v)));
  return v.get<double>();
}

const pb::EnumValueDescriptor* enum_value(const pb::FieldDescriptor* f, const json& v, const std::string& path) {
  const pb::EnumDescriptor* e = f->enum_type();
  const pb::EnumValueDescriptor* ev = nullptr;
  if (v.is_string())
    ev = e->FindValueByName(v.get<std::string>());
  else if (v.is_number_integer())
    ev = e->FindValueByNumber(integer<int>(v, path));
  if (!ev) {
    std::string names;
    for (int i = 0; i < e->value_count(); ++i) names += (i ? ", " : "") + e->value(i)->name();
    throw FieldError(path, fmt::format("{} is not a value of {}; expected one of {}", brief(v), e->name(), names));
  }
  return ev;
}

void set_from_json(pb::Message& m, const json& j, const std::string& path);

// one value of field f (the n-th of a repeated field, or the field itself)
void put(pb::Message& m, const pb::FieldDescriptor* f, const json& v, const std::string& path) {
  const pb::Reflection* r = m.GetReflection();
  const bool rep = f->is_repeated();
  switch (f->cpp_type()) {
    case pb::FieldDescriptor::CPPTYPE_INT32: {
      const auto x = integer<std::int32_t>(v, path);
      rep ? r->AddInt32(&m, f, x) : r->SetInt32(&m, f, x);
      break;
    }
    case pb::FieldDescriptor::CPPTYPE_INT64: {
      const auto x = integer<std::int64_t>(v, path);
      rep ? r->AddInt64(&m, f, x) : r->SetInt64(&m, f, x);
      break;
    }
    case pb::FieldDescriptor::CPPTYPE_UINT32: {
      const auto x = integer<std::uint32_t>(v, path);
      rep ? r->AddUInt32(&m, f, x) : r->SetUInt32(&m, f, x);
      break;
    }
    case pb::FieldDescriptor::CPPTYPE_UINT64: {
      const auto x = integer<std::uint64_t>(v, path);
      rep ? r->AddUInt64(&m, f, x) : r->SetUInt64(&m, f, x);
      break;
    }
    case pb::FieldDescriptor::CPPTYPE_DOUBLE: {
      const double x = number(v, path);
      rep ? r->AddDouble(&m, f, x) : r->SetDouble(&m, f, x);
      break;
    }
    case pb::FieldDescriptor::CPPTYPE_FLOAT: {
      const double x = number(v, path);
      if (std::abs(x) > std::numeric_limits<float>::max())
        throw FieldError(path, fmt::format("{} is out of a float's range", brief(v)));
      const auto y = static_cast<float>(x);
      rep ? r->AddFloat(&m, f, y) : r->SetFloat(&m, f, y);
      break;
    }
    case pb::FieldDescriptor::CPPTYPE_BOOL: {
      if (!v.is_boolean()) throw FieldError(path, fmt::format("expected true or false, got {}", brief(v)));
      rep ? r->AddBool(&m, f, v.get<bool>()) : r->SetBool(&m, f, v.get<bool>());
      break;
    }
    case pb::FieldDescriptor::CPPTYPE_ENUM: {
      const pb::EnumValueDescriptor* ev = enum_value(f, v, path);
      rep ? r->AddEnum(&m, f, ev) : r->SetEnum(&m, f, ev);
      break;
    }
    case pb::FieldDescriptor::CPPTYPE_STRING: {
      if (!v.is_string()) throw FieldError(path, fmt::format("expected a string, got {}", brief(v)));
      rep ? r->AddString(&m, f, v.get<std::string>()) : r->SetString(&m, f, v.get<std::string>());
      break;
    }
    case pb::FieldDescriptor::CPPTYPE_MESSAGE:
      set_from_json(rep ? *r->AddMessage(&m, f) : *r->MutableMessage(&m, f), v, path);
      break;
  }
}

void set_from_json(pb::Message& m, const json& j, const std::string& path) {
  const pb::Descriptor* d = m.GetDescriptor();
  if (!j.is_object()) throw FieldError(path, fmt::format("expected an object (a {}), got {}", d->name(), brief(j)));
  for (const auto& [key, v] : j.items()) {
    const pb::FieldDescriptor* f = d->FindFieldByName(key);
    const std::string here = join(path, key);
    if (!f) throw FieldError(here, fmt::format("{} has no field \"{}\"; its fields: {}", d->name(), key, field_names(d)));
    if (!f->is_repeated()) {
      put(m, f, v, here);
      continue;
    }
    if (!v.is_array()) throw FieldError(here, fmt::format("expected a list, got {}", brief(v)));
    for (std::size_t i = 0; i < v.size(); ++i) put(m, f, v[i], fmt::format("{}[{}]", here, i));
  }
}

ordered_json fields_of(const pb::Message& m);

// one value of field f (the i-th of a repeated field)
ordered_json value(const pb::Message& m, const pb::FieldDescriptor* f, int i) {
  const pb::Reflection* r = m.GetReflection();
  const bool rep = f->is_repeated();
  switch (f->cpp_type()) {
    case pb::FieldDescriptor::CPPTYPE_INT32:
      return rep ? r->GetRepeatedInt32(m, f, i) : r->GetInt32(m, f);
    case pb::FieldDescriptor::CPPTYPE_INT64:
      return rep ? r->GetRepeatedInt64(m, f, i) : r->GetInt64(m, f);
    case pb::FieldDescriptor::CPPTYPE_UINT32:
      return rep ? r->GetRepeatedUInt32(m, f, i) : r->GetUInt32(m, f);
    case pb::FieldDescriptor::CPPTYPE_UINT64:
      return rep ? r->GetRepeatedUInt64(m, f, i) : r->GetUInt64(m, f);
    case pb::FieldDescriptor::CPPTYPE_DOUBLE:
      return rep ? r->GetRepeatedDouble(m, f, i) : r->GetDouble(m, f);
    case pb::FieldDescriptor::CPPTYPE_FLOAT:
      return static_cast<double>(rep ? r->GetRepeatedFloat(m, f, i) : r->GetFloat(m, f));
    case pb::FieldDescriptor::CPPTYPE_BOOL:
      return rep ? r->GetRepeatedBool(m, f, i) : r->GetBool(m, f);
    case pb::FieldDescriptor::CPPTYPE_ENUM:
      return (rep ? r->GetRepeatedEnum(m, f, i) : r->GetEnum(m, f))->name();
    case pb::FieldDescriptor::CPPTYPE_STRING:
      return rep ? r->GetRepeatedString(m, f, i) : r->GetString(m, f);
    case pb::FieldDescriptor::CPPTYPE_MESSAGE:
      break;
  }
  return fields_of(rep ? r->GetRepeatedMessage(m, f, i) : r->GetMessage(m, f));
}

// a message's set fields, in field-number order
ordered_json fields_of(const pb::Message& m) {
  ordered_json o = ordered_json::object();
  std::vector<const pb::FieldDescriptor*> set;
  m.GetReflection()->ListFields(m, &set);  // in field-number order
  for (const pb::FieldDescriptor* g : set) {
    if (!g->is_repeated()) {
      o[g->name()] = value(m, g, 0);
      continue;
    }
    ordered_json list = ordered_json::array();
    for (int k = 0; k < m.GetReflection()->FieldSize(m, g); ++k) list.push_back(value(m, g, k));
    o[g->name()] = std::move(list);
  }
  return o;
}

void require_initialized(const pb::Message& m, std::string_view what) {
  if (m.IsInitialized()) return;
  std::vector<std::string> missing;
  m.FindInitializationErrors(&missing);
  std::string all;
  for (const auto& s : missing) all += (all.empty() ? "" : ", ") + s;
  throw FieldError(missing.empty() ? "" : missing.front(),
                   fmt::format("{}: required field{} missing: {}", what, missing.size() == 1 ? "" : "s", all));
}

}  // namespace

std::vector<std::string> message_names() {
  std::vector<std::string> names;
  for (const Datagram& d : kDatagrams) names.emplace_back(d.name);
  return names;
}

bool is_message_name(std::string_view name) {
  return std::any_of(std::begin(kDatagrams), std::end(kDatagrams), [&](const Datagram& d) { return name == d.name; });
}

std::string encode_fields(std::string_view message, const nlohmann::json& fields) {
  const auto m = new_message(message);
  set_from_json(*m, fields, "");
  require_initialized(*m, m->GetDescriptor()->name());
  std::string out;
  if (!m->SerializeToString(&out)) throw FieldError("", fmt::format("{}: cannot be serialized", message));
  return out;
}

nlohmann::ordered_json decode_fields(std::string_view message, std::string_view bytes) {
  const auto m = new_message(message);
  if (bytes.size() > static_cast<std::size_t>(std::numeric_limits<int>::max()) ||
      !m->ParsePartialFromArray(bytes.data(), static_cast<int>(bytes.size())))
    throw FieldError("", fmt::format("the {} bytes are not a {}: not valid protobuf for its fields", bytes.size(), message));
  require_initialized(*m, message);
  return fields_of(*m);
}

}  // namespace keepout::ssl
