// The session record: what a robot session (keepout robot --log, keepout
// transfer --log) logs, one JSON line an event, as one type with its codec.
// The session writes its decisions and trials with encode_*; keepout fit
// reads them back with decode_session_line (and read_session_tracks), and
// Python with keepout._keepout.read_session_log. Other events (calibrated,
// input_refused, ...) are lines of the same log that the readers pass over.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "keepout/game.h"
#include "keepout/geom.h"

namespace keepout {

// one robot at one decision, as the rig tracked it
struct LoggedRobot {
  // who it is on the rig: its marker (NXT rigs), or its team and id (SSL)
  std::optional<int> marker;
  std::optional<std::string> team;
  std::optional<int> id;
  Role role = Role::kAttacker;
  Vec2 pos, vel;                   // mm, mm/s: the track
  std::optional<double> heading;   // rad, as tracked
  int action = Agent::kStay;       // the action chosen at this decision
  Vec2 nav;                        // its navigation point, mm
  std::optional<Vec2> ref;         // where its reference robot was (followed drive.lead_s ahead)
  bool impeded = false;
};

// {"event": "decision", "trial": k, "t": s since the trial began, "robots": [...]}
struct DecisionRecord {
  std::int64_t trial = 0;  // from 1
  double t = 0.0;
  std::vector<LoggedRobot> robots;
};

// {"event": "trial", "trial": k, "outcome", "duration_s", "decisions"}, or
// {"event": "trial", "trial": k, "aborted": why}
struct TrialRecord {
  std::int64_t trial = 0;
  std::string aborted;  // why, when it was; else empty
  Outcome outcome = Outcome::kRunning;
  double duration_s = 0.0;
  std::int64_t decisions = 0;
};

// one line of a log: a decision, a trial, or another event (its name kept)
struct SessionLine {
  enum class Kind : std::uint8_t { kDecision, kTrial, kOther };
  Kind kind = Kind::kOther;
  int line = 0;  // its line in the file, from 1 (read_session_log)
  std::string event;
  DecisionRecord decision;
  TrialRecord trial;
};

// the line of a record (no newline); times rounded to the millisecond and
// headings to the milliradian, as logs have always been written
std::string encode_decision(const DecisionRecord& d);
std::string encode_trial(const TrialRecord& t);
// a line back; throws std::invalid_argument saying which field is wrong and
// what was expected (not JSON, nested too deep, a missing role, a point that
// is not two finite numbers)
SessionLine decode_session_line(std::string_view line);
// every decision and trial line of a log file, in order (blank lines and
// other events passed over); a malformed line throws ConfigError naming the
// file and the line, a file that cannot be read std::runtime_error
std::vector<SessionLine> read_session_log(const std::string& path);

}  // namespace keepout
