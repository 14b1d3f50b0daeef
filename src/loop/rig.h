// What a robot session sees and moves (the library's own header, not public):
// the Rig interface that Session (session.cc) plays its trials through, and
// the two rigs behind it, CameraRig (camera_rig.cc: an overhead camera and NXT
// bricks, real or simulated) and SslRig (ssl_rig.cc: SSL-Vision detections in,
// grSim commands out). A Rig answers every question that depends on the back
// end, so that the session has no `if` on session.backend, ssl.world or
// camera.source.
#pragma once

#include <array>
#include <cstddef>
#include <iterator>
#include <limits>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "keepout/robot_loop.h"

namespace keepout::robot {

// what a rig is and how its robots are called, fixed when it is built
struct RigTraits {
  // place() puts the robots at a trial's start (the synthetic camera's
  // simulated bricks, the simulated SSL world): nobody is asked to place them
  bool places_robots = false;
  // why a trial ends when the input does ("the camera's frames ended")
  std::string source_end;
  // each robot in messages (its marker, or its team and id) and in the log
  // ({"marker": 10}, or {"team": "yellow", "id": 3})
  std::vector<std::string> names;
  std::vector<nlohmann::json> ids;
};

// what a rig has counted and measured so far
struct RigCounts {
  long frames = 0;  // frames (or detection packets) tracked
  long sent = 0;    // telegrams or packets sent
  long refused = 0;  // input refused as implausible (datagrams)
  using Refused = std::array<long, std::size(ssl::kRefusalNames)>;
  Refused refused_by{};  // ... by reason, in ssl::kRefusalNames' order (robots left out among them)
  // ssl: frames refused, robots left out (off the field), clock resyncs (SessionResult's vision_*)
  long refused_frames = 0, left_out_robots = 0, resyncs = 0;
  // ssl.commands_protocol = "simulation": robots' feedback and the simulator's errors (the last one's text)
  long feedback = 0, simulator_errors = 0;
  std::string simulator_error;
  // a simulated world, against its truth (SessionResult's); NaN elsewhere
  double tracking_rmse_mm = std::numeric_limits<double>::quiet_NaN();
  double velocity_rmse_mm_s = std::numeric_limits<double>::quiet_NaN();
  double latency_ms = std::numeric_limits<double>::quiet_NaN();
};

// the last frame drawn for a window, and the calibration that maps the field
// onto it (an empty image: the rig has none to show)
struct RigView {
  cv::Mat image;
  vision::FieldCalibration calibration;
};

// What a session sees and moves. The session decides where each robot is to
// go; the rig tracks the robots and gets them there. A rig borrows the
// SessionConfig it is built from (it must outlive the rig) and is used from
// one thread.
class Rig {
 public:
  virtual ~Rig() = default;
  const RigTraits& traits() const { return traits_; }

  // before the first trial: where the field is (the camera's calibration, or
  // the field's geometry packet), from session time t on; says what it
  // calibrated by (for the log), or throws saying what was missing
  virtual std::string calibrate(double& t) = 0;
  // waits for the next frame (or detection packet) and tracks it; t is its
  // session time. False at the end of the source
  virtual bool next(double& t) = 0;
  // one track a robot, in the session's order; valid until the next next()
  virtual const std::vector<vision::TrackState>& tracks() const = 0;
  // robot i towards `point` at up to `speed` (mm/s) (a reset), or held still
  virtual void drive(std::size_t i, Vec2 point, double speed) = 0;
  // robot i at this velocity (field frame, mm/s; a trial: following its
  // reference robot) until the next command
  virtual void command(std::size_t i, Vec2 velocity) = 0;
  virtual void hold(std::size_t i) = 0;
  // robot i turned on the spot to face `point` (a reset in a differential-drive
  // game, whose trials start with every robot facing the ball); a rig whose
  // robots need no turning holds it
  virtual void face(std::size_t i, Vec2 /*point*/) { hold(i); }
  virtual void stop_all() = 0;
  // whether robot i can be driven at all (a box with a marker cannot)
  virtual bool drives(std::size_t i) const = 0;
  // the robots at a trial's start: a rig that places_robots puts them there
  // (those that cannot drive, and with drive_there false the others too); a
  // real one does nothing
  virtual void place(const World& start, bool drive_there) = 0;
  virtual RigView view() const = 0;
  virtual RigCounts counts() const = 0;

 protected:
  RigTraits traits_;  // set by each rig's constructor
};

// the rig of session.backend: a camera rig (nxt) or an SSL one (ssl), for a
// SessionConfig that validate_session has accepted
std::unique_ptr<Rig> make_rig(const SessionConfig& cfg);
std::unique_ptr<Rig> make_camera_rig(const SessionConfig& cfg);
std::unique_ptr<Rig> make_ssl_rig(const SessionConfig& cfg);

}  // namespace keepout::robot
