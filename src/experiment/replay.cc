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

std::unique_ptr<Agent> load_agent(std::string_view spec, Role role, const Config& cfg,
                                  std::uint64_t seed, bool learning) {
  if (!spec.starts_with("ckpt:")) return make_agent(spec, role, cfg.learn, cfg.game.actions.count, seed);
  const std::string path(spec.substr(5));
  Checkpoint c = read_checkpoint(path);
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
                   R"({}{{"role":"{}","x":{},"y":{},"vx":{},"vy":{},"action":{},"target":[{},{}]}})",
                   i == 0 ? "" : ",", to_string(r.role), r.pos.x, r.pos.y, r.vel.x, r.vel.y,
                   trial.actions()[i], p.x, p.y);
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
                   R"("tick_s":{},"decision_period_s":{},"actions":{}}})"
                   "\n",
                   s.arena_width_mm, s.arena_height_mm, s.ball_radius_mm, s.zone_radius_mm,
                   s.robot_radius_mm, s.tick_s, s.decision_period_s, trial.config().actions.count);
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
