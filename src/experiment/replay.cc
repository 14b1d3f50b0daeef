#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <filesystem>
#include <sstream>
#include <cstdio>
#include <cstring>
#include <iterator>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <nlohmann/json.hpp>

#include "keepout/experiment.h"

namespace keepout {

AtomicFile::AtomicFile(std::string path)
    : path_(std::move(path)), tmp_(path_ + ".partial"), out_(tmp_, std::ios::binary) {
  if (!out_) throw std::runtime_error(fmt::format("{}: cannot open for writing", tmp_));
}

AtomicFile::~AtomicFile() {
  if (!committed_) {
    out_.close();
    std::remove(tmp_.c_str());
  }
}

void AtomicFile::commit() {
  out_.flush();
  if (!out_) throw std::runtime_error(fmt::format("{}: write failed", tmp_));
  out_.close();
  // the data reaches the disk before the name points at it
  const int fd = ::open(tmp_.c_str(), O_RDONLY);
  if (fd < 0 || ::fsync(fd) != 0) {
    if (fd >= 0) ::close(fd);
    throw std::runtime_error(fmt::format("{}: fsync failed: {}", tmp_, std::strerror(errno)));
  }
  ::close(fd);
  if (std::rename(tmp_.c_str(), path_.c_str()) != 0)
    throw std::runtime_error(
        fmt::format("{}: cannot rename from {}: {}", path_, tmp_, std::strerror(errno)));
  committed_ = true;
  const std::string dir = std::filesystem::path(path_).parent_path().string();
  if (const int d = ::open(dir.empty() ? "." : dir.c_str(), O_RDONLY); d >= 0) {
    ::fsync(d);
    ::close(d);
  }
}

void save_checkpoint(const LearningAgent& agent, const std::string& path) {
  AtomicFile f(path);
  f.stream() << encode_checkpoint(agent);
  f.commit();
}

Checkpoint read_checkpoint(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(fmt::format("{}: cannot read checkpoint: {}", path, std::strerror(errno)));
  std::stringstream ss;
  ss << in.rdbuf();
  try {
    return decode_checkpoint(ss.str());
  } catch (const std::exception& e) {
    throw std::runtime_error(fmt::format("{}: {}", path, e.what()));
  }
}

namespace {

std::vector<std::unique_ptr<Agent>> match_members(const Config& cfg, std::string_view attacker_spec,
                                                  std::string_view defender_spec, std::uint64_t seed, bool learning) {
  std::vector<std::unique_ptr<Agent>> all;
  for (Role role : {Role::kAttacker, Role::kDefender}) {
    const int n = role == Role::kAttacker ? cfg.game.attackers : cfg.game.defenders;
    const std::string_view spec = role == Role::kAttacker ? attacker_spec : defender_spec;
    std::vector<std::uint64_t> seeds;
    for (int i = 0; i < n; ++i)
      seeds.push_back(derive_seed(seed, static_cast<std::uint64_t>((role == Role::kAttacker ? 1 : 2) + 2 * i)));
    if (spec.starts_with("ckpt:")) {
      for (int i = 0; i < n; ++i) all.push_back(load_agent(spec, role, cfg, seeds[static_cast<std::size_t>(i)], learning));
      continue;
    }
    for (auto& a : make_team(spec, role, n, cfg.learn, cfg.game.actions.count, seeds)) all.push_back(std::move(a));
  }
  return all;
}

std::vector<Agent*> pointers(const std::vector<std::unique_ptr<Agent>>& v) {
  std::vector<Agent*> out;
  for (const auto& a : v) out.push_back(a.get());
  return out;
}

}  // namespace

Match::Match(const Config& cfg, std::string_view attacker_spec, std::string_view defender_spec,
             std::uint64_t seed, bool learning)
    : attackers(cfg.game.attackers),
      members(match_members(cfg, attacker_spec, defender_spec, seed, learning)),
      agents(pointers(members)),
      trial(cfg.game, agents),
      rng(derive_seed(seed, 0)) {}

std::unique_ptr<Agent> load_agent(std::string_view spec, Role role, const Config& cfg,
                                  std::uint64_t seed, bool learning) {
  if (!spec.starts_with("ckpt:")) return make_agent(spec, role, cfg.learn, cfg.game.actions.count, seed);
  const std::string path(spec.substr(5));
  Checkpoint c = read_checkpoint(path);
  c.agent->learner().set_evaluation(cfg.learn.evaluation);
  if (c.agent->role() != role)
    throw std::runtime_error(fmt::format("{}: a checkpoint of a {} cannot play {}", path,
                                         to_string(c.agent->role()), to_string(role)));
  if (c.agent->learner().actions() != cfg.game.actions.count)
    throw std::runtime_error(fmt::format("{}: learned with {} actions, the config has actions.count = {}",
                                         path, c.agent->learner().actions(), cfg.game.actions.count));
  if (learning) {
    const Learner& l = c.agent->learner();
    if (c.config_hash != learner_config_hash(cfg.learn.tiles, cfg.learn.of(role), l.actions(), l.kind()))
      throw std::runtime_error(fmt::format(
          "{}: saved with other [tiles] or [learner.{}] settings than this config; training can "
          "resume only with the same settings (keepout config --dump shows them)",
          path, to_string(role)));
    c.agent->learner().set_frozen(false);
  }
  return std::move(c.agent);
}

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

}  // namespace keepout

namespace keepout {

namespace {

using nlohmann::json;

double number(const json& j, const char* key, const std::string& where) {
  if (!j.contains(key) || !j[key].is_number())
    throw std::runtime_error(fmt::format("{}: expected a number \"{}\"", where, key));
  return j[key].get<double>();
}

Vec2 point(const json& j, const std::string& where) {
  if (!j.is_array() || j.size() != 2 || !j[0].is_number() || !j[1].is_number())
    throw std::runtime_error(fmt::format("{}: expected a point [x, y]", where));
  return {j[0].get<double>(), j[1].get<double>()};
}

}  // namespace

Replay read_replay(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(fmt::format("{}: cannot read replay: {}", path, std::strerror(errno)));
  Replay r;
  std::string line;
  int n = 0;
  bool header = false;
  while (std::getline(in, line)) {
    ++n;
    const std::string where = fmt::format("{}:{}", path, n);
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    json j;
    try {
      j = json::parse(line);
    } catch (const json::parse_error& e) {
      // a last line cut off mid-write is a truncated replay, anything else is damage
      if (in.peek() == std::char_traits<char>::eof() && !r.trials.empty()) {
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
      r.actions.count = static_cast<int>(number(j, "actions", where));
      if (j.contains("line_length_factor")) r.actions.line_length_factor = number(j, "line_length_factor", where);
      if (j.contains("obstacles")) {
        if (!j["obstacles"].is_array()) throw std::runtime_error(fmt::format("{}: expected \"obstacles\": [...]", where));
        for (const json& o : j["obstacles"]) {
          Obstacle ob;
          const std::string kind = o.is_object() ? o.value("kind", "") : "";
          if (kind == "circle") ob.kind = Obstacle::Kind::kCircle;
          else if (kind == "rect") ob.kind = Obstacle::Kind::kRect;
          else if (kind == "wall") ob.kind = Obstacle::Kind::kWall;
          else throw std::runtime_error(fmt::format("{}: obstacle kind \"{}\"; expected circle, rect or wall", where, kind));
          ob.a = point(o.value("a", json()), where);
          ob.b = point(o.value("b", json()), where);
          ob.size = number(o, "size", where);
          r.sim.obstacles.push_back(ob);
        }
      }
      try {
        validate(r.sim);
      } catch (const std::invalid_argument& e) {
        throw std::runtime_error(fmt::format("{}: header: {}", where, e.what()));
      }
      header = true;
      continue;
    }
    const int trial = static_cast<int>(number(j, "trial", where));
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
    f.tick = static_cast<std::int64_t>(number(j, "tick", where));
    f.time_s = number(j, "t", where);
    if (!t.frames.empty() && f.tick != t.frames.back().tick + 1)
      throw std::runtime_error(fmt::format("{}: tick {} follows tick {}", where, f.tick, t.frames.back().tick));
    if (!j.contains("robots") || !j["robots"].is_array())
      throw std::runtime_error(fmt::format("{}: expected \"robots\": [...]", where));
    for (const json& b : j["robots"]) {
      Replay::Robot rb;
      const std::string role = b.value("role", "");
      if (role != "attacker" && role != "defender")
        throw std::runtime_error(fmt::format("{}: robot role \"{}\"; expected attacker or defender", where, role));
      rb.role = role == "attacker" ? Role::kAttacker : Role::kDefender;
      rb.pos = {number(b, "x", where), number(b, "y", where)};
      rb.vel = {number(b, "vx", where), number(b, "vy", where)};
      rb.action = static_cast<int>(number(b, "action", where));
      if (!b.contains("target")) throw std::runtime_error(fmt::format("{}: expected a robot \"target\"", where));
      rb.target = point(b["target"], where);
      rb.impeded = b.value("impeded", false);
      f.robots.push_back(rb);
    }
    if (!t.frames.empty() && f.robots.size() != t.frames.back().robots.size())
      throw std::runtime_error(fmt::format("{}: the number of robots changed", where));
    t.frames.push_back(std::move(f));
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
