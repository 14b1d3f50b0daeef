// the session record and its codec (session_log.h)
#include "keepout/session_log.h"

#include <cmath>
#include <fstream>
#include <stdexcept>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "keepout/config.h"
#include "keepout/files.h"
#include "keepout/names.h"
#include "keepout/sim.h"

namespace keepout {

namespace {

constexpr int kMaxDepth = 16;  // a decision record nests 4 deep; deeper is not a log of ours

double rounded(double v, double per) { return std::round(v * per) / per; }
nlohmann::json point(Vec2 v) { return {rounded(v.x, 10), rounded(v.y, 10)}; }

Vec2 point_of(const nlohmann::json& j, const char* key, const std::string& where) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_array() || it->size() != 2 || !(*it)[0].is_number() || !(*it)[1].is_number())
    throw std::invalid_argument(fmt::format("{}{}: expected [x, y], two numbers", where, key));
  const Vec2 v{(*it)[0].get<double>(), (*it)[1].get<double>()};
  if (!std::isfinite(v.x) || !std::isfinite(v.y)) throw std::invalid_argument(fmt::format("{}{}: not finite", where, key));
  return v;
}

std::int64_t trial_of(const nlohmann::json& j) {
  if (!j.contains("trial") || !j["trial"].is_number_integer()) throw std::invalid_argument("trial: expected an integer");
  return j["trial"].get<std::int64_t>();
}

LoggedRobot robot_of(const nlohmann::json& r, std::size_t i) {
  const std::string where = fmt::format("robots[{}].", i);
  if (!r.is_object()) throw std::invalid_argument(fmt::format("robots[{}]: expected an object", i));
  LoggedRobot out;
  const auto role_it = r.find("role");
  if (role_it == r.end() || !role_it->is_string())
    throw std::invalid_argument(fmt::format("{}role: expected \"attacker\" or \"defender\" (logs written before keepout "
                                            "fit existed have no roles)", where));
  const auto role = value_in(kRoleNames, role_it->get<std::string>());
  if (!role) throw std::invalid_argument(fmt::format("{}role: expected \"attacker\" or \"defender\"", where));
  out.role = *role;
  out.pos = point_of(r, "pos", where);
  out.vel = point_of(r, "vel", where);
  if (r.contains("ref")) out.ref = point_of(r, "ref", where);
  if (r.contains("nav")) out.nav = point_of(r, "nav", where);
  if (const auto h = r.find("heading"); h != r.end()) {
    if (!h->is_number() || !std::isfinite(h->get<double>()))
      throw std::invalid_argument(fmt::format("{}heading: expected a number (rad)", where));
    out.heading = h->get<double>();
  }
  if (const auto a = r.find("action"); a != r.end()) {
    if (!a->is_number_integer()) throw std::invalid_argument(fmt::format("{}action: expected an integer", where));
    out.action = a->get<int>();
  }
  if (const auto m = r.find("marker"); m != r.end() && m->is_number_integer()) out.marker = m->get<int>();
  if (const auto t = r.find("team"); t != r.end() && t->is_string()) out.team = t->get<std::string>();
  if (const auto id = r.find("id"); id != r.end() && id->is_number_integer()) out.id = id->get<int>();
  if (const auto imp = r.find("impeded"); imp != r.end()) {
    if (!imp->is_boolean()) throw std::invalid_argument(fmt::format("{}impeded: expected true or false", where));
    out.impeded = imp->get<bool>();
  }
  return out;
}

}  // namespace

std::string encode_decision(const DecisionRecord& d) {
  nlohmann::json robots = nlohmann::json::array();
  for (const LoggedRobot& r : d.robots) {
    nlohmann::json j = nlohmann::json::object();
    if (r.marker) j["marker"] = *r.marker;
    if (r.team) j["team"] = *r.team;
    if (r.id) j["id"] = *r.id;
    j["role"] = std::string(to_string(r.role));
    j["pos"] = point(r.pos);
    j["vel"] = point(r.vel);
    if (r.heading) j["heading"] = rounded(*r.heading, 1000);
    j["action"] = r.action;
    j["nav"] = point(r.nav);
    if (r.ref) j["ref"] = point(*r.ref);
    j["impeded"] = r.impeded;
    robots.push_back(std::move(j));
  }
  const nlohmann::json line = {{"event", "decision"}, {"trial", d.trial}, {"t", rounded(d.t, 1000)}, {"robots", robots}};
  return line.dump();
}

std::string encode_trial(const TrialRecord& t) {
  if (!t.aborted.empty()) return nlohmann::json{{"event", "trial"}, {"trial", t.trial}, {"aborted", t.aborted}}.dump();
  return nlohmann::json{{"event", "trial"},
                        {"trial", t.trial},
                        {"outcome", std::string(to_string(t.outcome))},
                        {"duration_s", t.duration_s},
                        {"decisions", t.decisions}}
      .dump();
}

SessionLine decode_session_line(std::string_view text) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text, [](int depth, nlohmann::json::parse_event_t, nlohmann::json&) {
      if (depth > kMaxDepth)
        throw std::invalid_argument(
            fmt::format("nested deeper than {} levels: not a line of a keepout robot log", kMaxDepth));
      return true;
    });
  } catch (const nlohmann::json::exception& e) {
    throw std::invalid_argument(fmt::format("not JSON: {}", e.what()));
  }
  if (!j.is_object() || !j.contains("event") || !j["event"].is_string())
    throw std::invalid_argument(R"(expected an object with "event" (a line of keepout robot --log))");
  SessionLine out;
  out.event = j["event"].get<std::string>();
  if (out.event == "decision") {
    out.kind = SessionLine::Kind::kDecision;
    DecisionRecord& d = out.decision;
    d.trial = trial_of(j);
    if (!j.contains("t") || !j["t"].is_number()) throw std::invalid_argument("t: expected a number (s)");
    d.t = j["t"].get<double>();
    if (!std::isfinite(d.t)) throw std::invalid_argument("t: not finite");
    if (!j.contains("robots") || !j["robots"].is_array()) throw std::invalid_argument("robots: expected an array");
    for (std::size_t i = 0; i < j["robots"].size(); ++i) d.robots.push_back(robot_of(j["robots"][i], i));
  } else if (out.event == "trial") {
    out.kind = SessionLine::Kind::kTrial;
    TrialRecord& t = out.trial;
    t.trial = trial_of(j);
    if (const auto a = j.find("aborted"); a != j.end()) {
      if (!a->is_string()) throw std::invalid_argument("aborted: expected why, a string");
      t.aborted = a->get<std::string>();
    } else {
      const auto o = j.find("outcome");
      const auto outcome = o != j.end() && o->is_string() ? value_in(kOutcomeNames, o->get<std::string>()) : std::nullopt;
      if (!outcome) throw std::invalid_argument("outcome: expected one of the outcomes (attacker_wins, ...)");
      t.outcome = *outcome;
      if (!j.contains("duration_s") || !j["duration_s"].is_number() || !std::isfinite(j["duration_s"].get<double>()))
        throw std::invalid_argument("duration_s: expected a number (s)");
      t.duration_s = j["duration_s"].get<double>();
      if (!j.contains("decisions") || !j["decisions"].is_number_integer())
        throw std::invalid_argument("decisions: expected an integer");
      t.decisions = j["decisions"].get<std::int64_t>();
    }
  }
  return out;
}

std::vector<SessionLine> read_session_log(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(fmt::format("{}: cannot open the log", path));
  std::vector<SessionLine> out;
  std::string line;
  for (int n = 1; read_bounded_line(in, line, kMaxLineBytes, fmt::format("{}:{}", path, n)); ++n) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    try {
      SessionLine l = decode_session_line(line);
      l.line = n;
      if (l.kind != SessionLine::Kind::kOther) out.push_back(std::move(l));
    } catch (const std::invalid_argument& e) {
      throw ConfigError(fmt::format("{}:{}: {}", path, n, e.what()));
    }
  }
  return out;
}

}  // namespace keepout
