// replay: trials written as JSON lines, and read back (keepout render and view). Part
// of the experiment module; needs nothing of learning.
#pragma once

#include <cstdint>
#include <istream>
#include <ostream>
#include <string>
#include <vector>

#include "keepout/env.h"

namespace keepout {

// A replay read back: the header's settings and every trial's frames (one per
// tick, from tick 0). A malformed line fails with the file, the line number
// and what was wrong; a last trial cut short is kept, with a warning.
struct Replay {
  struct Robot {
    Role role = Role::kAttacker;
    Vec2 pos, vel;
    int action = -1;
    Vec2 target;
    bool impeded = false;  // an attacker that left play
  };
  struct Frame {
    std::int64_t tick = 0;
    double time_s = 0.0;
    std::vector<Robot> robots;
  };
  struct Trial {
    int index = 0;
    std::vector<Frame> frames;
    std::string outcome;  // empty when the file ends inside the trial
  };
  SimConfig sim;
  ActionConfig actions;
  std::vector<Trial> trials;
  std::vector<std::string> warnings;
};
Replay read_replay(const std::string& path);
// the same from a stream; `path` names it in messages
Replay read_replay(std::istream& in, const std::string& path);

// Writes a replay as JSON lines: a header with the arena, then per trial one
// object per tick (time, positions, velocities, chosen actions and their
// points) and an outcome line. Format in docs/MODEL.md.
class ReplayWriter final : public TrialObserver {
 public:
  explicit ReplayWriter(std::ostream& out) : out_(out) {}
  void on_start(const Trial& trial) override;
  void on_tick(const Trial& trial) override;
  void on_end(const Trial& trial) override;

 private:
  std::ostream& out_;
  int trial_ = -1;
  bool header_written_ = false;
  std::string line_;
};

}  // namespace keepout
