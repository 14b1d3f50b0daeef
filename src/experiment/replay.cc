// replay.h: trials written as JSON lines (ReplayWriter) and read back
#include "keepout/replay.h"
#include "keepout/json_brief.h"

#include <cmath>
#include <istream>
#include <limits>
#include <sstream>
#include <stdexcept>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <nlohmann/json.hpp>

#include "keepout/experiment.h"

namespace keepout {

namespace {

void write_robots(std::string& line, const Trial& trial) {
  const auto& robots = trial.world().robots;
  line += "\"robots\":[";
  for (std::size_t i = 0; i < robots.size(); ++i) {
    const Robot& r = robots[i];
    const Vec2 p = trial.action_targets()[i];
    fmt::format_to(std::back_inserter(line),
                   R"({}{{"role":"{}","x":{},"y":{},"vx":{},"vy":{},"action":{},"target":[{},{}]{}}})",
                   i == 0 ? "" : ",", to_string(r.role), r.pos.x, r.pos.y, r.vel.x, r.vel.y,
                   trial.actions()[i], p.x, p.y,
                   // an attacker that left play while the trial goes on (1 v 1, impeding ends it)
                   r.impeded && trial.world().outcome == Outcome::kRunning ? R"(,"impeded":true)" : "");
  }
  line += "]";
}

}  // namespace

void ReplayWriter::on_start(const Trial& trial) {
  ++trial_;
  line_.clear();
  if (!header_written_) {
    const SimConfig& s = trial.config().sim;
    fmt::format_to(std::back_inserter(line_),
                   R"({{"keepout_replay":1,"arena":{{"width_mm":{},"height_mm":{},)"
                   R"("ball_radius_mm":{},"zone_radius_mm":{}}},"robot_radius_mm":{},)"
                   R"("tick_s":{},"decision_period_s":{},"actions":{},"line_length_factor":{})",
                   s.arena_width_mm, s.arena_height_mm, s.ball_radius_mm, s.zone_radius_mm,
                   s.robot_radius_mm, s.tick_s, s.decision_period_s, trial.config().actions.count,
                   trial.config().actions.line_length_factor);
    if (!s.obstacles.empty()) {
      line_ += R"(,"obstacles":[)";
      for (std::size_t i = 0; i < s.obstacles.size(); ++i) {
        const Obstacle& o = s.obstacles[i];
        fmt::format_to(std::back_inserter(line_), R"({}{{"kind":"{}","a":[{},{}],"b":[{},{}],"size":{}}})",
                       i == 0 ? "" : ",", to_string(o.kind), o.a.x, o.a.y, o.b.x, o.b.y, o.size);
      }
      line_ += "]";
    }
    line_ += "}\n";
    header_written_ = true;
  }
  on_tick(trial);
}

void ReplayWriter::on_tick(const Trial& trial) {
  const World& w = trial.world();
  fmt::format_to(std::back_inserter(line_), R"({{"trial":{},"tick":{},"t":{},)", trial_, w.tick,
                 w.time_s(trial.config().sim));
  write_robots(line_, trial);
  line_ += "}\n";
  out_ << line_;
  line_.clear();
}

void ReplayWriter::on_end(const Trial& trial) {
  const TrialResult& r = trial.result();
  fmt::format_to(std::back_inserter(line_),
                 R"({{"trial":{},"outcome":"{}","ticks":{},"duration_s":{},"decisions":{},)"
                 R"("returns":[{}]}})"
                 "\n",
                 trial_, to_string(r.outcome), r.ticks, r.duration_s, r.decisions,
                 fmt::join(r.returns, ","));
  out_ << line_;
  line_.clear();
}

namespace {

using nlohmann::json;

double number(const json& j, const char* key, const std::string& where) {
  if (!j.contains(key) || !j[key].is_number())
    throw std::runtime_error(fmt::format("{}: expected a number \"{}\"", where, key));
  return j[key].get<double>();
}

// a whole number within [lo, hi] (nlohmann would truncate 2.5 and wrap 2^64)
std::int64_t integer(const json& j, const char* key, const std::string& where, std::int64_t lo, std::int64_t hi) {
  if (!j.contains(key) || !j[key].is_number())
    throw std::runtime_error(fmt::format("{}: expected an integer \"{}\"", where, key));
  const json& v = j[key];
  const double d = v.get<double>();  // finite: the parser refuses numbers past a double
  const bool whole = v.is_number_integer() || std::trunc(d) == d;
  if (!whole || d < static_cast<double>(lo) || d > static_cast<double>(hi))
    throw std::runtime_error(fmt::format("{}: \"{}\": {} is not an integer in [{}, {}]", where, key, v.dump(), lo, hi));
  return v.is_number_unsigned() ? static_cast<std::int64_t>(v.get<std::uint64_t>())
         : v.is_number_integer() ? v.get<std::int64_t>() : static_cast<std::int64_t>(d);
}

Vec2 point(const json& j, const std::string& where) {
  if (!j.is_array() || j.size() != 2 || !j[0].is_number() || !j[1].is_number())
    throw std::runtime_error(fmt::format("{}: expected a point [x, y]", where));
  return {j[0].get<double>(), j[1].get<double>()};
}

}  // namespace

Replay read_replay(const std::string& path) {
  if (std::filesystem::is_directory(path))
    throw std::runtime_error(fmt::format("{}: is a directory, not a replay", path));
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(fmt::format("{}: cannot read replay: {}", path, std::strerror(errno)));
  return read_replay(in, path);
}

Replay read_replay(std::istream& in, const std::string& path) {
  Replay r;
  std::string line;
  int n = 0;
  bool header = false;
  // positions further than this outside the arena are not a robot's
  double reach = 0.0;
  try {
    while (read_bounded_line(in, line, kMaxLineBytes, fmt::format("{}:{}", path, n + 1))) {
      ++n;
      const std::string where = fmt::format("{}:{}", path, n);
      if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
      json j;
      try {
        j = json::parse(line);
      } catch (const json::out_of_range& e) {
        throw std::runtime_error(fmt::format("{}: a number out of range: {}", where, e.what()));
      } catch (const json::parse_error& e) {
        // a last line cut off mid-write (no newline, and its JSON ends early) is a
        // truncated replay; anything else, a last line too, is damage
        if (in.eof() && e.byte > line.size() && !r.trials.empty()) {
          r.warnings.push_back(fmt::format("{}: the last line is cut off; ignored", where));
          break;
        }
        throw std::runtime_error(fmt::format("{}: not JSON: {}", where, e.what()));
      }
      if (!j.is_object()) throw std::runtime_error(fmt::format("{}: expected a JSON object", where));
      if (!header) {
        if (!j.contains("keepout_replay"))
          throw std::runtime_error(fmt::format("{}: expected the replay header {{\"keepout_replay\": 1, ...}}", where));
        if (j["keepout_replay"] != 1)
          throw std::runtime_error(fmt::format("{}: replay format {}; this keepout reads 1", where, j["keepout_replay"].dump()));
        if (!j.contains("arena") || !j["arena"].is_object())
          throw std::runtime_error(fmt::format("{}: expected \"arena\" in the header", where));
        const json& a = j["arena"];
        r.sim.arena_width_mm = number(a, "width_mm", where);
        r.sim.arena_height_mm = number(a, "height_mm", where);
        r.sim.ball_radius_mm = number(a, "ball_radius_mm", where);
        r.sim.zone_radius_mm = number(a, "zone_radius_mm", where);
        r.sim.robot_radius_mm = number(j, "robot_radius_mm", where);
        r.sim.tick_s = number(j, "tick_s", where);
        r.sim.decision_period_s = number(j, "decision_period_s", where);
        r.actions.count = static_cast<int>(integer(j, "actions", where, 1, 64));
        if (j.contains("line_length_factor")) r.actions.line_length_factor = number(j, "line_length_factor", where);
        if (j.contains("obstacles")) {
          if (!j["obstacles"].is_array()) throw std::runtime_error(fmt::format("{}: expected \"obstacles\": [...]", where));
          for (const json& o : j["obstacles"]) {
            Obstacle ob;
            const std::string kind = o.is_object() && o.contains("kind") && o["kind"].is_string() ? o["kind"].get<std::string>() : "";
            const auto k = value_in(kObstacleKindNames, kind);
            if (!k) throw std::runtime_error(fmt::format("{}: obstacle kind \"{}\"; expected circle, rect or wall", where, kind));
            ob.kind = *k;
            ob.a = point(o.value("a", json()), where);
            ob.b = point(o.value("b", json()), where);
            ob.size = number(o, "size", where);
            r.sim.obstacles.push_back(ob);
          }
        }
        if (!std::isfinite(r.actions.line_length_factor) || r.actions.line_length_factor <= 0.0)
          throw std::runtime_error(fmt::format("{}: header: line_length_factor must be a positive number", where));
        try {
          validate(r.sim);  // the limits a config has apply to a replay's header too
        } catch (const std::invalid_argument& e) {
          throw std::runtime_error(fmt::format("{}: header: {}", where, e.what()));
        }
        reach = std::max(r.sim.arena_width_mm, r.sim.arena_height_mm);
        header = true;
        continue;
      }
      const int trial = static_cast<int>(integer(j, "trial", where, 0, std::numeric_limits<int>::max()));
      if (r.trials.empty() || r.trials.back().index != trial) {
        if (!r.trials.empty() && r.trials.back().outcome.empty())
          throw std::runtime_error(fmt::format("{}: trial {} starts before trial {} ended", where, trial,
                                               r.trials.back().index));
        r.trials.push_back({trial, {}, {}});
      }
      Replay::Trial& t = r.trials.back();
      if (!t.outcome.empty())
        throw std::runtime_error(fmt::format("{}: trial {} goes on after its outcome", where, trial));
      if (j.contains("outcome")) {
        if (!j["outcome"].is_string()) throw std::runtime_error(fmt::format("{}: expected \"outcome\" as text", where));
        t.outcome = j["outcome"].get<std::string>();
        continue;
      }
      Replay::Frame f;
      f.tick = integer(j, "tick", where, 0, kMaxTrialTicks);
      f.time_s = number(j, "t", where);
      if (!t.frames.empty() && f.tick != t.frames.back().tick + 1)
        throw std::runtime_error(fmt::format("{}: tick {} follows tick {}", where, f.tick, t.frames.back().tick));
      if (!j.contains("robots") || !j["robots"].is_array())
        throw std::runtime_error(fmt::format("{}: expected \"robots\": [...]", where));
      if (j["robots"].empty() || j["robots"].size() > 16)
        throw std::runtime_error(fmt::format("{}: {} robots; a game has 2 to 16", where, j["robots"].size()));
      for (const json& b : j["robots"]) {
        if (!b.is_object()) throw std::runtime_error(fmt::format("{}: expected each robot as an object", where));
        Replay::Robot rb;
        if (!b.contains("role")) throw std::runtime_error(fmt::format("{}: a robot without its role", where));
        if (!b["role"].is_string())
          throw std::runtime_error(fmt::format("{}: robot role {} is not a string; expected \"attacker\" or \"defender\"",
                                               where, brief(b["role"])));
        const std::string role = b["role"].get<std::string>();
        if (role != "attacker" && role != "defender")
          throw std::runtime_error(fmt::format("{}: robot role {}; expected attacker or defender", where,
                                               brief(b["role"])));
        rb.role = role == "attacker" ? Role::kAttacker : Role::kDefender;
        rb.pos = {number(b, "x", where), number(b, "y", where)};
        rb.vel = {number(b, "vx", where), number(b, "vy", where)};
        rb.action = static_cast<int>(integer(b, "action", where, -2, r.actions.count - 1));
        if (!b.contains("target")) throw std::runtime_error(fmt::format("{}: expected a robot \"target\"", where));
        rb.target = point(b["target"], where);
        for (const Vec2 p : {rb.pos, rb.target})
          if (!(std::abs(p.x) <= 2.0 * reach && std::abs(p.y) <= 2.0 * reach))
            throw std::runtime_error(fmt::format("{}: a robot at ({}, {}) mm, far outside the {} x {} mm arena", where,
                                                 p.x, p.y, r.sim.arena_width_mm, r.sim.arena_height_mm));
        if (!(std::abs(rb.vel.x) < 1e9 && std::abs(rb.vel.y) < 1e9))
          throw std::runtime_error(fmt::format("{}: a robot velocity of ({}, {}) mm/s", where, rb.vel.x, rb.vel.y));
        if (b.contains("impeded") && !b["impeded"].is_boolean())
          throw std::runtime_error(fmt::format("{}: \"impeded\" must be true or false", where));
        rb.impeded = b.value("impeded", false);
        f.robots.push_back(rb);
      }
      if (!t.frames.empty() && f.robots.size() != t.frames.back().robots.size())
        throw std::runtime_error(fmt::format("{}: the number of robots changed", where));
      t.frames.push_back(std::move(f));
    }
  } catch (const json::exception& e) {  // a value of the wrong type where nlohmann reads one
    throw std::runtime_error(fmt::format("{}:{}: {}", path, n, e.what()));
  }
  if (!header) throw std::runtime_error(fmt::format("{}: empty: no replay header", path));
  if (r.trials.empty()) throw std::runtime_error(fmt::format("{}: no trial in the replay", path));
  if (r.trials.back().outcome.empty())
    r.warnings.push_back(fmt::format("{}: trial {} has no outcome line: the replay is truncated; rendered up to tick {}",
                                     path, r.trials.back().index,
                                     r.trials.back().frames.empty() ? 0 : r.trials.back().frames.back().tick));
  return r;
}

}  // namespace keepout
