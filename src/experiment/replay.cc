#include <cerrno>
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
  if (std::rename(tmp_.c_str(), path_.c_str()) != 0)
    throw std::runtime_error(
        fmt::format("{}: cannot rename from {}: {}", path_, tmp_, std::strerror(errno)));
  committed_ = true;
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
