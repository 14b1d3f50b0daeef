#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cmath>
#include <limits>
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

std::string read_input_file(const std::string& path, std::string_view what, std::size_t max_bytes) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (fs::is_directory(st)) throw std::runtime_error(fmt::format("{}: is a directory, not a {}", path, what));
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(fmt::format("{}: cannot read {}: {}", path, what, std::strerror(errno)));
  std::string out;
  char buf[1 << 16];
  while (in.read(buf, sizeof buf) || in.gcount() > 0) {
    out.append(buf, static_cast<std::size_t>(in.gcount()));
    if (out.size() > max_bytes)
      throw std::runtime_error(fmt::format("{}: larger than {} bytes; not a {}", path, max_bytes, what));
  }
  if (in.bad()) throw std::runtime_error(fmt::format("{}: cannot read {}: {}", path, what, std::strerror(errno)));
  return out;
}

bool read_bounded_line(std::istream& in, std::string& line, std::size_t max_bytes, std::string_view where) {
  line.clear();
  std::streambuf* sb = in.rdbuf();
  for (;;) {
    const int c = sb->sbumpc();
    if (c == std::char_traits<char>::eof()) {
      in.setstate(std::ios::eofbit);
      return !line.empty();
    }
    if (c == '\n') return true;
    if (line.size() == max_bytes)
      throw std::runtime_error(fmt::format("{}: a line longer than {} bytes", where, max_bytes));
    line.push_back(static_cast<char>(c));
  }
}

OutputTarget output_target(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::path p = path;
  // follow a chain of links by hand, so that a dangling one names a new file
  for (int hops = 0; fs::is_symlink(fs::symlink_status(p, ec)); ++hops) {
    if (hops == 40) throw std::runtime_error(fmt::format("{}: too many levels of symbolic links", path));
    const fs::path to = fs::read_symlink(p, ec);
    if (ec) throw std::runtime_error(fmt::format("{}: cannot read the link: {}", path, ec.message()));
    p = to.is_absolute() ? to : p.parent_path() / to;
  }
  const fs::file_status st = fs::status(p, ec);
  if (fs::is_directory(st))
    throw std::runtime_error(fmt::format("{}: is a directory, not a file to write", path));
  return {p.string(), fs::exists(st) && !fs::is_regular_file(st)};
}

std::string temporary_beside(const std::string& path, std::string_view ext) {
  static std::atomic<std::uint64_t> counter{0};
  return fmt::format("{}.partial-{}-{}{}", path, ::getpid(), counter.fetch_add(1), ext);
}

namespace {

void sync_file(const std::string& tmp) {
  const int fd = ::open(tmp.c_str(), O_RDONLY);
  if (fd < 0 || ::fsync(fd) != 0) {
    const int err = errno;
    if (fd >= 0) ::close(fd);
    throw std::runtime_error(fmt::format("{}: fsync failed: {}", tmp, std::strerror(err)));
  }
  ::close(fd);
}

void rename_over(const std::string& tmp, const std::string& path) {
  if (std::rename(tmp.c_str(), path.c_str()) != 0)
    throw std::runtime_error(
        fmt::format("{}: cannot rename from {}: {}", path, tmp, std::strerror(errno)));
  const std::string dir = std::filesystem::path(path).parent_path().string();
  if (const int d = ::open(dir.empty() ? "." : dir.c_str(), O_RDONLY); d >= 0) {
    ::fsync(d);
    ::close(d);
  }
}

}  // namespace

void publish(const std::string& tmp, const std::string& path) {
  sync_file(tmp);  // the data reaches the disk before the name points at it
  rename_over(tmp, path);
}

AtomicFile::AtomicFile(std::string path) : path_(std::move(path)), target_(output_target(path_)) {
  if (!target_.through) tmp_ = temporary_beside(target_.path);
  const std::string& name = target_.through ? target_.path : tmp_;
  errno = 0;
  // through a device or FIFO: no truncation to ask for, and none possible
  out_.open(name, target_.through ? std::ios::binary | std::ios::out
                                  : std::ios::binary | std::ios::out | std::ios::trunc);
  if (!out_)
    throw std::runtime_error(fmt::format("{}: cannot open for writing: {}", path_,
                                         errno ? std::strerror(errno) : "unknown error"));
}

AtomicFile::~AtomicFile() {
  if (!committed_) {
    out_.close();
    if (!tmp_.empty()) std::remove(tmp_.c_str());
  }
}

void AtomicFile::prepare() {
  if (prepared_) return;
  // errno is what the stream's failing write left (ENOSPC for a full device)
  out_.flush();
  if (!out_)
    throw std::runtime_error(fmt::format("{}: write failed: {}", target_.through ? path_ : tmp_,
                                         errno ? std::strerror(errno) : "unknown error"));
  out_.close();
  if (!out_) throw std::runtime_error(fmt::format("{}: write failed on close", target_.through ? path_ : tmp_));
  if (!target_.through) sync_file(tmp_);
  prepared_ = true;
}

void AtomicFile::commit() {
  prepare();
  if (!target_.through) rename_over(tmp_, target_.path);
  committed_ = true;
}

void save_checkpoint(const LearningAgent& agent, const std::string& path) {
  AtomicFile f(path);
  f.stream() << encode_checkpoint(agent);
  f.commit();
}

Checkpoint read_checkpoint(const std::string& path) {
  const std::string bytes = read_input_file(path, "checkpoint", kMaxCheckpointBytes);
  try {
    return decode_checkpoint(bytes);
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
  // a share-sensation learner reads its nearest team-mate's features: it plays
  // only where it has a team-mate and the team shares sensations, and no other learner does
  const int team = role == Role::kAttacker ? cfg.game.attackers : cfg.game.defenders;
  const int wanted = team > 1 && cfg.learn.cooperation(role) == Cooperation::kShareSensation ? kMateFeatures : 0;
  const int has = c.agent->tiles().mate_features();
  if (has != wanted)
    throw std::runtime_error(
        has != 0 ? fmt::format("{}: learned with share-sensation (its nearest team-mate's {} features as inputs); "
                               "it plays only in a team of {}s that shares sensations (teams.{}s > 1, "
                               "cooperation.{} = \"share-sensation\")", path, has, to_string(role), to_string(role),
                               to_string(role))
                 : fmt::format("{}: learned without team-mate inputs; this config's {}s share sensations "
                               "(cooperation.{} = \"share-sensation\")", path, to_string(role), to_string(role)));
  if (learning) {
    const Learner& l = c.agent->learner();
    if (c.config_hash != learner_config_hash(cfg.learn.tiles, cfg.learn.of(role), l.actions(), l.kind(), wanted))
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
        const std::string role = b.contains("role") && b["role"].is_string() ? b["role"].get<std::string>() : "";
        if (role != "attacker" && role != "defender")
          throw std::runtime_error(fmt::format("{}: robot role \"{}\"; expected attacker or defender", where, role));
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
