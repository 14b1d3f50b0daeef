// keepout fit's statistics: what a rig's robots did, measured from session
// records (session_log.h), as the game keys that describe them. The command
// line (keepout fit) only reads its options and prints these.
#pragma once

#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "keepout/geom.h"
#include "keepout/session_log.h"
#include "keepout/sim.h"

namespace keepout {

// one robot through one trial: its decision records in order
struct RobotTrack {
  Role role = Role::kAttacker;
  std::vector<LoggedRobot> samples;
  std::vector<double> t;  // each sample's time in the trial, s
};

struct SessionTracks {
  std::vector<RobotTrack> tracks;  // every robot of every trial of every log
  double period = 0.0;             // the median time between two decisions of a trial, s
};

// every robot's track in every trial of the logs (decision records; the other
// lines are read for their shape and passed over). Throws ConfigError-like
// std::invalid_argument naming the file and line of a malformed record, and
// when the logs hold no two decisions of one trial; std::runtime_error for a
// file that cannot be read.
SessionTracks read_session_tracks(const std::vector<std::string>& paths);
// the same from records already decoded, log by log
void add_session_records(const std::vector<DecisionRecord>& log, SessionTracks& out, std::vector<double>& gaps);

struct FitEstimate {
  double value = std::numeric_limits<double>::quiet_NaN();
  double lo = std::numeric_limits<double>::quiet_NaN(), hi = std::numeric_limits<double>::quiet_NaN();
};
struct RoleFit {
  FitEstimate speed;  // the 99th percentile of the speed over a decision period, mm/s
  FitEstimate accel;  // ... of the acceleration over two periods each side (an upper bound), mm/s^2
  FitEstimate lag;    // how far behind their reference robots, s
  FitEstimate turn;   // the 99th percentile of the turn rate over a period, rad/s (NaN without headings)
  std::size_t decisions = 0;  // decision periods in play
};
struct RigFit {
  RoleFit role[2];             // attacker, defender
  FitEstimate velocity_noise;  // RMS of the tracked velocity against the positions' central difference, mm/s
  // that error as a lag behind the robot's velocity (error = -lag times the
  // acceleration: observation.velocity_lag_s), and the RMS of what is left
  // (observation.velocity_noise_mm_s beside that lag)
  FitEstimate velocity_lag, velocity_rest;
  double period = 0.0;
  std::size_t robot_tracks = 0;
};

// the point estimates and their 95% intervals from kFitResamples bootstrap
// resamples of each role's tracks (seeded: the same logs give the same fit)
inline constexpr int kFitResamples = 200;
RigFit fit_rig(const SessionTracks& tracks);

}  // namespace keepout
