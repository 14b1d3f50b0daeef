// keepout robot: the closed loop of the report's Fig. 3
#include "keepout/robot_loop.h"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <set>
#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "keepout/learn.h"

namespace keepout::robot {

namespace {

using Clock = std::chrono::steady_clock;
constexpr double kSimStep_s = 0.005;      // the simulated bricks' bodies move in steps this long
constexpr double kAtStart_mm = 40.0;      // a reset is done when every robot is this close to its start
constexpr double kSettled_mm_s = 120.0;   // ... and this slow (a still robot's estimated speed is noisy)
constexpr double kFacing_rad = 0.15;      // ... and, a car, facing the ball within this (8.6 degrees)
constexpr double kMinReset_s = 0.2;       // ... and has lasted this long, so that the tracks have settled
constexpr int kCalibrationFrames = 50;    // frames in which the four corner markers must all be seen
// a simulated brick reads what was sent within this (wall-clock: its thread may wait for a core when the
// machine is busy; 2 s was once too short beside a parallel test run)
constexpr auto kSimBrickRead = std::chrono::seconds(10);
constexpr double kDecisionSlack_s = 1e-9;  // a frame this close before a decision's time is the decision's
constexpr int kZoneSegments = 48;         // the zone's circle on the overlay
constexpr double kPlacedNear_mm = 60.0;   // SSL: a detection this close to where a replacement put a robot is it there
constexpr double kReplaced_s = 1.0;       // ... and after this long any detection is
constexpr int kGrSimRobots = 11;          // robots of each team a current grSim starts with (ids 0..10)

// What a session sees and moves. The session decides where each robot is to
// go; the rig tracks the robots and gets them there: an overhead camera and
// NXT bricks (CameraRig), or SSL-Vision detections and grSim commands (SslRig).
class Rig {
 public:
  virtual ~Rig() = default;
  // before the first trial: where the field is (the camera's calibration, or
  // the field's geometry packet), from session time t on; throws saying
  // what was missing
  virtual void calibrate(double& t) = 0;
  // waits for the next frame (or detection packet) and tracks it; t is its
  // session time. False at the end of the source
  virtual bool next(double& t) = 0;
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
  // the robots at a trial's start: a simulated rig puts them there (those
  // that cannot drive, and with drive_there false the others too); a real
  // one does nothing
  virtual void place(const World& start, bool drive_there) = 0;
  // the overlay of the last frame, for a window (empty: no image)
  virtual cv::Mat overlay(const std::function<void(cv::Mat&, const vision::FieldCalibration&)>& annotate) const = 0;
  // telegrams or packets sent so far
  virtual long sent() const = 0;
  virtual std::string what_calibrated() const = 0;
  // frames (or detection packets) tracked so far
  virtual long frames() const = 0;
  // what a simulated world measured (tracking error, latency), and what the
  // rig refused of its input
  virtual void measured(SessionResult&) const {}
  // input refused so far (datagrams that were not plausible), and why the last was
  virtual long refused() const { return 0; }
  virtual std::string last_refusal() const { return {}; }
};

// one robot of the camera rig: its brick (if any) and, with a simulated
// brick, the stand-in's state
struct Unit {
  RobotSpec spec;
  std::unique_ptr<SimBrick> sim;
  std::unique_ptr<PtyBrick> pty;
  std::unique_ptr<Brick> brick;
  Pose still;  // a robot without a brick, in the simulated rig: where it was put
  WheelPowers sent{-1000, -1000};
};

std::vector<int> markers_of(const SessionConfig& cfg) {
  std::vector<int> m;
  for (const auto& r : cfg.robots) m.push_back(r.marker);
  return m;
}

// the report's rig: an overhead camera (or the synthetic one), ArUco markers
// tracked by Kalman filters, and NXT bricks (or simulated ones on
// pseudo-terminals, moving in simulated time)
class CameraRig final : public Rig {
 public:
  CameraRig(const SessionConfig& cfg)
      : cfg_(cfg), synthetic_(cfg.source == "synthetic"), tracker_(cfg.tracker, markers_of(cfg)) {
    for (const RobotSpec& s : cfg.robots) {
      Unit u;
      u.spec = s;
      const BrickLink link = brick_link(s.brick);
      const bool sim = link.kind == BrickLinkKind::kSimulated;
      if (sim != synthetic_ && link.kind != BrickLinkKind::kNone)
        throw std::invalid_argument(
            fmt::format("{}: robot with marker {} has brick \"{}\" but the camera is \"{}\": simulated bricks "
                        "go with the synthetic camera, real bricks with a real one",
                        cfg.source_name, s.marker, s.brick, cfg.source));
      switch (link.kind) {
        case BrickLinkKind::kSimulated: {
          u.sim = std::make_unique<SimBrick>(cfg.drive, Pose{});
          u.pty = std::make_unique<PtyBrick>(*u.sim);
          const std::string path = u.pty->slave_path();
          u.brick = std::make_unique<Brick>([path] { return open_serial(path); }, cfg.bricks);
          break;
        }
        case BrickLinkKind::kBluetooth:
          u.brick = std::make_unique<Brick>([addr = link.address] { return open_rfcomm(addr); }, cfg.bricks);
          break;
        case BrickLinkKind::kSerial:
          u.brick = std::make_unique<Brick>([path = link.address] { return open_serial(path); }, cfg.bricks);
          break;
        case BrickLinkKind::kNone:
          break;
      }
      units_.push_back(std::move(u));
    }
    if (synthetic_) {
      camera_ = std::make_unique<vision::SyntheticCamera>(cfg.camera, cfg.game.game.sim.arena_width_mm,
                                                          cfg.game.game.sim.arena_height_mm);
    } else {
      source_ = vision::open_source(cfg.source, cfg.fps);
    }
  }

  // the configured pixels, or the corner markers
  void calibrate(double& t) override {
    cal_ = pixel_calibration(cfg_);
    if (cal_.valid()) return;
    const std::array<Vec2, 4> at = corner_marker_positions(cfg_);
    for (int k = 0; k < kCalibrationFrames && !cal_.valid(); ++k) {
      if (!next(t)) break;
      if (auto c = vision::FieldCalibration::from_markers(seen_, cfg_.corner_markers, at)) cal_ = *c;
    }
    if (!cal_.valid()) {
      std::string ids;
      for (const auto& d : seen_) ids += (ids.empty() ? "" : ", ") + std::to_string(d.id);
      throw std::runtime_error(fmt::format("calibration: corner markers {}, {}, {}, {} not all seen in {} frames of "
                                           "{} (last frame showed: {})",
                                           cfg_.corner_markers[0], cfg_.corner_markers[1], cfg_.corner_markers[2],
                                           cfg_.corner_markers[3], frames_, cfg_.source, ids.empty() ? "none" : ids));
    }
  }

  bool next(double& t) override {
    wait_until(t + (frames_ == 0 ? 0.0 : 1.0 / cfg_.fps));
    if (!frame(img_, t)) return false;
    ++frames_;
    seen_ = vision::detect_markers(img_);
    if (cal_.valid()) tracker_.update(t, seen_, cal_);
    for (Unit& u : units_)
      if (u.brick) u.brick->keep_alive_if_due();
    return true;
  }

  const std::vector<vision::TrackState>& tracks() const override { return tracker_.tracks(); }

  void drive(std::size_t i, Vec2 point, double speed) override {
    const auto& s = tracker_.tracks()[i];
    send(units_[i], drive_to(cfg_.drive, Pose{s.pos, s.heading}, point, speed));
  }
  void command(std::size_t i, Vec2 velocity) override {
    const auto& s = tracker_.tracks()[i];
    // slower than a twentieth of the top wheel speed: stand, rather than
    // turn on the spot for every few mm/s of the tracker's noise
    send(units_[i], velocity_powers(cfg_.drive, Pose{s.pos, s.heading}, velocity,
                                    0.05 * cfg_.drive.max_wheel_speed_mm_s()));
  }
  void hold(std::size_t i) override { send(units_[i], {0, 0}); }
  void face(std::size_t i, Vec2 point) override {
    const auto& s = tracker_.tracks()[i];
    send(units_[i], turn_powers(cfg_.drive, Pose{s.pos, s.heading}, point));
  }

  void stop_all() override {
    for (Unit& u : units_) {
      if (!u.brick) continue;
      try {
        u.brick->stop_motors();
        ++telegrams_;
      } catch (const std::exception&) {  // best effort; the Brick's destructor tries again
      }
      u.sent = {0, 0};
    }
  }

  bool drives(std::size_t i) const override { return units_[i].brick != nullptr; }

  void place(const World& start, bool drive_there) override {
    if (!synthetic_) return;
    const SimConfig& sim = cfg_.game.game.sim;
    for (std::size_t i = 0; i < units_.size(); ++i) {
      const Vec2 p = start.robots[i].pos;
      const Vec2 to_t = sim.target() - p;
      const Pose pose{p, std::atan2(to_t.y, to_t.x)};
      // robots without a brick are put there by hand; with a brick, at the
      // first trial or when a person resets them
      if (!units_[i].sim)
        units_[i].still = pose;
      else if (!drive_there)
        units_[i].sim->place(pose);
    }
  }

  cv::Mat overlay(const std::function<void(cv::Mat&, const vision::FieldCalibration&)>& annotate) const override {
    if (!cal_.valid()) return {};
    cv::Mat o = vision::overlay(img_, seen_, tracker_, cal_);
    annotate(o, cal_);
    return o;
  }

  long sent() const override { return telegrams_; }
  long frames() const override { return frames_; }
  std::string what_calibrated() const override { return "camera"; }

 private:
  void send(Unit& u, WheelPowers p) {
    if (!u.brick) return;
    if (p.left == u.sent.left && p.right == u.sent.right) return;
    u.brick->set_power(cfg_.drive.left_port, p.left);
    u.brick->set_power(cfg_.drive.right_port, p.right);
    u.sent = p;
    telegrams_ += 2;
  }

  // the next frame and its time (session seconds)
  bool frame(cv::Mat& img, double& t) {
    if (!synthetic_) {
      if (!source_->next(img, t)) return false;
      if (!t0_) t0_ = t;
      t -= *t0_;
      return true;
    }
    std::vector<vision::MarkerPose> poses;
    for (const Unit& u : units_) {
      const Pose p = u.sim ? u.sim->pose() : u.still;
      poses.push_back({u.spec.marker, p.pos, p.heading, false});
    }
    img = camera_->render(poses, sim_t_);
    t = sim_t_;
    return true;
  }

  // until session time t: simulated bricks move (synthetic) or the clock runs (real)
  void wait_until(double t) {
    if (!synthetic_) {
      if (!wall0_) wall0_ = Clock::now();
      std::this_thread::sleep_until(*wall0_ + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(t)));
      return;
    }
    const SimConfig& s = cfg_.game.game.sim;
    // every telegram sent has been read by its simulated brick before the
    // world moves on, so a session replays bit for bit whatever the threads do
    for (Unit& u : units_) {
      if (!u.sim) continue;
      const auto deadline = Clock::now() + kSimBrickRead;
      while (u.sim->telegrams() < u.brick->telegrams()) {
        if (Clock::now() > deadline)
          throw LinkError(fmt::format("{}: the simulated brick read {} of {} telegrams within {} s", u.pty->slave_path(),
                                      u.sim->telegrams(), u.brick->telegrams(), kSimBrickRead.count()));
        std::this_thread::sleep_for(std::chrono::microseconds(50));
      }
    }
    while (sim_t_ + 1e-12 < t) {
      const double dt = std::min(kSimStep_s, t - sim_t_);
      for (Unit& u : units_)
        if (u.sim) u.sim->advance(dt);
      // robots of both teams are bodies: the simulator's contact rules, with
      // a robot without a brick as an immovable one, then the walls
      for (std::size_t i = 0; i < units_.size(); ++i)
        for (std::size_t j = i + 1; j < units_.size(); ++j) {
          Unit &a = units_[i], &b = units_[j];
          if (!a.sim && !b.sim) continue;
          Robot ra = body(a), rb = body(b);
          if (!separate(s, ra, rb, !b.sim ? 1.0 : !a.sim ? 0.0 : 0.5)) continue;
          move(a, ra);
          move(b, rb);
        }
      for (Unit& u : units_) {
        if (!u.sim) continue;
        Robot r = body(u);
        clamp_to_arena(s, r);
        if (r.constrained) move(u, r);
      }
      sim_t_ += dt;
    }
  }

  // a unit as the simulator's contact rules see it (position only: a
  // simulated brick keeps its own wheel speeds), and back
  static Robot body(const Unit& u) {
    Robot r;
    r.pos = u.sim ? u.sim->pose().pos : u.still.pos;
    return r;
  }
  static void move(Unit& u, const Robot& r) {
    if (!u.sim) return;
    Pose p = u.sim->pose();
    p.pos = r.pos;
    u.sim->place(p);
  }

  const SessionConfig& cfg_;
  bool synthetic_;
  std::vector<Unit> units_;
  std::unique_ptr<vision::SyntheticCamera> camera_;
  std::unique_ptr<vision::FrameSource> source_;
  vision::Tracker tracker_;
  vision::FieldCalibration cal_;
  std::vector<vision::Detection> seen_;
  cv::Mat img_;
  long frames_ = 0;
  long telegrams_ = 0;
  double sim_t_ = 0.0;
  std::optional<double> t0_;
  std::optional<Clock::time_point> wall0_;
};

// a robot's name in messages and the log: its marker, or its team and id
std::string robot_name(const SessionConfig& cfg, std::size_t i) {
  const RobotSpec& r = cfg.robots[i];
  if (cfg.backend == Backend::kSsl) return fmt::format("{} {}", ssl::to_string(r.team), r.id);
  return std::to_string(r.marker);
}

// a RoboCup SSL rig: SSL-Vision's detections (every camera's, merged by one
// Kalman filter a robot) in, grSim_Packet velocity commands out, and on grSim
// or the simulated world, replacement packets to place robots and the ball.
// The field's frame (mm, origin at its centre) is the arena's shifted by
// ssl.arena_origin_mm.
class SslRig final : public Rig {
 public:
  SslRig(const SessionConfig& cfg)
      : cfg_(cfg), goals_(cfg.robots.size()), placed_(cfg.robots.size()), gate_(gate_config(cfg)) {
    const SslSessionConfig& c = cfg.ssl;
    const SimConfig& sim = cfg.game.game.sim;
    origin_ = c.arena_origin_mm.empty() ? Vec2{-sim.arena_width_mm / 2, -sim.arena_height_mm / 2}
                                        : c.arena_origin_mm.front();
    if (c.world == SslWorld::kSimulated) {
      // on loopback, at ports of its own: several sessions (and tests) at once
      vision_ = ssl::UdpSocket(ssl::Endpoint{"127.0.0.1", 0});
      ssl::SimWorldConfig w = c.sim;
      world_ = std::make_unique<ssl::SimWorld>(w, ssl::Endpoint{"127.0.0.1", vision_.port()});
      commands_ = world_->commands_endpoint();
    } else {
      vision_ = ssl::UdpSocket(ssl::parse_endpoint(c.vision), c.interface);
      commands_ = ssl::parse_endpoint(c.commands);
    }
    for (std::size_t i = 0; i < cfg.robots.size(); ++i) {
      filters_.emplace_back(cfg.tracker);
      states_.push_back(filters_.back().state());
    }
  }

  // the first geometry packet: the field's size, which must hold the arena
  void calibrate(double& t) override {
    const auto wall0 = Clock::now();
    const std::chrono::duration<double> wait(cfg_.ssl.geometry_timeout_s);
    bool quiet = false;
    while (!field_ && Clock::now() - wall0 < wait)
      if (!next(t)) {
        quiet = true;
        break;
      }
    const std::string from = cfg_.ssl.world == SslWorld::kSimulated ? "the simulated world" : cfg_.ssl.vision;
    if (!field_ && quiet)
      throw std::runtime_error(fmt::format(
          "calibration: no geometry packet from {}: no datagram came for {} s (ssl.quiet_timeout_s) after {} "
          "detection packets", from, cfg_.ssl.quiet_timeout_s, frames_));
    if (!field_)
      throw std::runtime_error(fmt::format(
          "calibration: no geometry packet from {} within {} s ({} detection packets came; "
          "ssl.geometry_timeout_s)", from, cfg_.ssl.geometry_timeout_s, frames_));
    const SimConfig& sim = cfg_.game.game.sim;
    const double hl = field_->length / 2 + field_->boundary, hw = field_->width / 2 + field_->boundary;
    const Vec2 far = origin_ + Vec2{sim.arena_width_mm, sim.arena_height_mm};
    if (origin_.x < -hl || origin_.y < -hw || far.x > hl || far.y > hw)
      throw std::runtime_error(fmt::format(
          "calibration: the arena ({} x {} mm from field point ({}, {}), ssl.arena_origin_mm) does not fit the "
          "field of the geometry packet ({} x {} mm inside a {} mm boundary)",
          sim.arena_width_mm, sim.arena_height_mm, origin_.x, origin_.y, field_->length, field_->width,
          field_->boundary));
    // what calibration drained may have waited: the clock's place from the next frame
    gate_.reanchor();
  }

  // every datagram waiting (the first waited for): the detections go into
  // the filters in order, and the session acts once on the freshest state.
  // A loop that fell behind (a slow machine, a long learning update) so
  // catches up at once instead of acting on a backlog of old packets
  bool next(double& t) override {
    const auto quiet = std::chrono::milliseconds(static_cast<std::int64_t>(cfg_.ssl.quiet_timeout_s * 1000));
    bool detected = false;
    double last_capture = 0.0;
    while (true) {
      const auto d = vision_.receive(detected ? std::chrono::milliseconds(0) : quiet);
      if (!d) break;
      ssl::VisionPacket p;
      try {
        p = ssl::parse_vision(*d);
      } catch (const ssl::ProtocolError&) {
        continue;  // another program's datagram on the port: not ours to read
      }
      if (p.field && plausible(*p.field)) field_ = p.field;
      if (!p.detection) continue;
      // anyone can send to the port: only a plausible frame is used (VisionGate)
      const auto t = gate_.admit(*p.detection, std::chrono::duration<double>(Clock::now().time_since_epoch()).count(),
                                 field_);
      if (!t) continue;
      t_ = *t;  // never back: cameras' frames may come a little out of order
      track(*p.detection);
      ++frames_;
      last_capture = p.detection->t_capture;
      detected = true;
    }
    if (!detected) return false;
    if (world_) measure(last_capture);  // the state the session acts on
    t = t_;
    if (t_ + 1e-9 >= next_command_) {
      send_commands();
      next_command_ = t_ + 1.0 / cfg_.ssl.command_rate_hz;
    }
    return true;
  }

  const std::vector<vision::TrackState>& tracks() const override { return states_; }

  void drive(std::size_t i, Vec2 point, double speed) override { goals_[i] = Goal{point, {}, speed, false}; }
  void command(std::size_t i, Vec2 velocity) override { goals_[i] = Goal{{}, velocity, 0.0, true}; }
  void hold(std::size_t i) override { goals_[i].reset(); }

  void stop_all() override {
    for (auto& g : goals_) g.reset();
    // twice: a datagram may be lost
    send_commands();
    send_commands();
  }

  bool drives(std::size_t) const override { return true; }

  void place(const World& start, bool drive_there) override {
    if (cfg_.ssl.world == SslWorld::kReal || drive_there) return;
    const SimConfig& sim = cfg_.game.game.sim;
    ssl::GrSimPacket p;
    for (std::size_t i = 0; i < cfg_.robots.size(); ++i) {
      const Vec2 to_t = sim.target() - start.robots[i].pos;
      p.placements.push_back({cfg_.robots[i].team, cfg_.robots[i].id, start.robots[i].pos + origin_,
                              std::atan2(to_t.y, to_t.x)});
    }
    p.ball = sim.target() + origin_;
    if (cfg_.ssl.others == OtherRobots::kRemove) {
      // the robots that are not the session's, in two rows below the arena:
      // at the start every id grSim may start with (0..10 of each team: 11 a
      // team in current grSim, 8 in older ones), and at every reset each
      // other robot seen since (any id 0..15)
      if (!removed_)
        for (const ssl::Team team : {ssl::Team::kYellow, ssl::Team::kBlue})
          for (int id = 0; id < kGrSimRobots; ++id) others_.insert({static_cast<int>(team), id});
      for (const auto& [team, id] : others_) {
        const int k = team * 16 + id;  // a place of its own, the same each time
        const double x = sim.arena_width_mm / 2 + (k % 16 - 7.5) * 2.5 * sim.robot_radius_mm;
        const double y = -(4.0 + 2.5 * (k / 16)) * sim.robot_radius_mm;
        p.placements.push_back({static_cast<ssl::Team>(team), id, origin_ + Vec2{x, y}, kPi / 2});
      }
      removed_ = true;
    }
    send(ssl::serialize(p));
    // the robots jump: their filters start again from the first detection at
    // the new place (packets already on their way show the old one)
    for (std::size_t i = 0; i < filters_.size(); ++i) {
      filters_[i] = vision::KalmanTrack(cfg_.tracker);
      states_[i] = filters_[i].state();
      placed_[i] = start.robots[i].pos;
    }
    placed_at_ = t_;
  }

  cv::Mat overlay(const std::function<void(cv::Mat&, const vision::FieldCalibration&)>&) const override { return {}; }
  long sent() const override { return sent_; }
  long frames() const override { return frames_; }
  long refused() const override { return gate_.refused_total(); }
  std::string last_refusal() const override { return std::string(name_in(ssl::kRefusalNames, gate_.last_refusal())); }
  void measured(SessionResult& r) const override {
    const auto& n = gate_.refused();
    r.vision_refused_frames = gate_.refused_total() - n[static_cast<std::size_t>(ssl::Refusal::kRobotOffField)];
    r.vision_left_out_robots = n[static_cast<std::size_t>(ssl::Refusal::kRobotOffField)];
    r.vision_resyncs = gate_.resyncs();
    if (error_n_ > 0) {
      r.tracking_rmse_mm = std::sqrt(error2_ / static_cast<double>(error_n_));
      r.velocity_rmse_mm_s = std::sqrt(verror2_ / static_cast<double>(error_n_));
    }
    if (measured_ > 0) r.latency_ms = 1000.0 * age_s_ / static_cast<double>(measured_) / cfg_.ssl.sim.time_scale;
  }
  std::string what_calibrated() const override {
    return fmt::format("geometry packet: field {} x {} mm", field_->length, field_->width);
  }

 private:
  struct Goal {
    Vec2 point;     // a reset: drive there at up to speed
    Vec2 velocity;  // a trial: this velocity (field frame)
    double speed = 0;
    bool follow = false;
  };

  static ssl::VisionGateConfig gate_config(const SessionConfig& cfg) {
    ssl::VisionGateConfig g;
    g.time_scale = cfg.ssl.world == SslWorld::kSimulated ? cfg.ssl.sim.time_scale : 1.0;
    return g;
  }
  // a geometry packet's field: finite, positive, and no larger than 100 m
  static bool plausible(const ssl::FieldSize& f) {
    const auto ok = [](double v, double lo) { return std::isfinite(v) && v >= lo && v <= 1e5; };
    return ok(f.length, 1.0) && ok(f.width, 1.0) && ok(f.boundary, 0.0);
  }

  // every session robot: this camera's detection of it (the most confident),
  // or a prediction; in the arena's frame
  void track(const ssl::DetectionFrame& f) {
    if (cfg_.ssl.others == OtherRobots::kRemove)
      for (const ssl::RobotSeen& seen : f.robots) {
        bool ours = false;
        for (const RobotSpec& r : cfg_.robots) ours |= r.team == seen.team && r.id == seen.id;
        if (!ours && seen.id >= 0 && seen.id < 16) others_.insert({static_cast<int>(seen.team), seen.id});
      }
    for (std::size_t i = 0; i < cfg_.robots.size(); ++i) {
      const RobotSpec& r = cfg_.robots[i];
      const ssl::RobotSeen* best = nullptr;
      for (const ssl::RobotSeen& s : f.robots)
        if (s.team == r.team && s.id == r.id && (!best || s.confidence > best->confidence)) best = &s;
      if (placed_[i]) {
        // after a replacement: only a detection at the new place (or, after
        // kReplaced_s, any) starts the robot's filter
        if (t_ - placed_at_ < kReplaced_s && (!best || distance(best->pos - origin_, *placed_[i]) > kPlacedNear_mm))
          continue;
        placed_[i].reset();
      }
      if (best)
        filters_[i].update(t_, best->pos - origin_, best->orientation);
      else
        filters_[i].update(t_, std::nullopt);
      states_[i] = filters_[i].state();
    }
  }

  // against the simulated world's truth: each usable track's position error,
  // and the age (simulated seconds) of the newest detection behind it
  void measure(double t_capture) {
    age_s_ += world_->time() - t_capture;
    ++measured_;
    const std::vector<ssl::SimWorld::Body> truth = world_->bodies();
    for (std::size_t i = 0; i < cfg_.robots.size(); ++i) {
      if (!states_[i].usable()) continue;
      for (const auto& b : truth)
        if (b.team == cfg_.robots[i].team && b.id == cfg_.robots[i].id) {
          error2_ += norm2(states_[i].pos - (b.pos - origin_));
          verror2_ += norm2(states_[i].vel - b.vel);
          ++error_n_;
        }
    }
  }

  // one grSim_Packet a team: each of its session robots towards its goal
  // (holonomic, facing the ball), or still
  void send_commands() {
    const SimConfig& sim = cfg_.game.game.sim;
    for (const ssl::Team team : {ssl::Team::kYellow, ssl::Team::kBlue}) {
      ssl::GrSimPacket p;
      p.team = team;
      p.timestamp = t_;
      for (std::size_t i = 0; i < cfg_.robots.size(); ++i) {
        if (cfg_.robots[i].team != team) continue;
        ssl::RobotCommand c;
        c.id = cfg_.robots[i].id;
        if (goals_[i] && states_[i].usable()) {
          const Pose pose{states_[i].pos, states_[i].heading};
          const HolonomicCommand h =
              goals_[i]->follow ? holonomic_velocity(cfg_.drive, pose, goals_[i]->velocity, sim.target(),
                                                     cfg_.ssl.max_turn_rad_s)
                                : holonomic_to(cfg_.drive, pose, goals_[i]->point, sim.target(), goals_[i]->speed,
                                               cfg_.ssl.max_turn_rad_s);
          c.tangent = h.tangent;
          c.normal = h.normal;
          c.angular = h.angular;
        }
        p.commands.push_back(c);
      }
      if (!p.commands.empty()) send(ssl::serialize(p));
    }
  }

  void send(const std::string& bytes) {
    out_.send(commands_, bytes);
    ++sent_;
  }

  const SessionConfig& cfg_;
  Vec2 origin_;
  ssl::UdpSocket vision_, out_;
  ssl::Endpoint commands_;
  std::unique_ptr<ssl::SimWorld> world_;
  std::vector<vision::KalmanTrack> filters_;
  std::vector<vision::TrackState> states_;
  std::vector<std::optional<Goal>> goals_;
  std::vector<std::optional<Vec2>> placed_;  // where a replacement put each robot, until it is seen there
  double placed_at_ = 0.0;
  std::optional<ssl::FieldSize> field_;
  ssl::VisionGate gate_;
  double t_ = 0.0, next_command_ = 0.0;
  long frames_ = 0, sent_ = 0;
  bool removed_ = false;
  std::set<std::pair<int, int>> others_;  // (team, id) of the robots not the session's, to be removed
  double error2_ = 0.0, verror2_ = 0.0, age_s_ = 0.0;  // measure()
  long error_n_ = 0, measured_ = 0;
};
nlohmann::json vec(Vec2 v) { return {std::round(v.x * 10) / 10, std::round(v.y * 10) / 10}; }

// One session: calibration, then per trial a reset to new start points and the
// trial itself, with the log. Every frame goes through next_frame.
class Session {
 public:
  Session(const SessionConfig& cfg, const std::atomic<bool>& stop, const std::function<void(const cv::Mat&)>& on_frame);
  SessionResult run();

 private:
  void calibrate();
  // the robots to `start`: placed by the rig (synthetic, replacement), by
  // hand (key), or driven there; empty when every one is there and still,
  // else why not
  std::string reset(const World& start, int k);
  // one trial from where the robots stand; nullopt when stopped by a signal
  std::optional<SessionTrial> play(int k);
  // waits for the next frame, tracks it, shows it; false at the end of the source
  bool next_frame();
  void annotate(cv::Mat& o, const vision::FieldCalibration& cal) const;
  void log(const nlohmann::json& j);
  void log_trial(int k, const SessionTrial& st);
  void save_learners() const;
  const std::vector<vision::TrackState>& tracks() const { return rig_->tracks(); }

  const SessionConfig& cfg_;
  const SimConfig& sim_;
  const std::atomic<bool>& stop_;
  const std::function<void(const cv::Mat&)>& on_frame_;
  std::unique_ptr<Rig> rig_;
  std::size_t n_;
  std::vector<std::unique_ptr<Agent>> agents_;
  std::unique_ptr<Trial> trial_;
  Rng start_rng_;
  // advances the reference robots to session time t (the trial started at t0)
  void advance_guide(double t, double t0);
  // the velocity that takes robot i after its reference robot, braking for
  // the walls and (a defender) the zone as a rig's robot must
  Vec2 follow(std::size_t i) const;
  // each robot's top speed: its role's in the game (run_session checked that
  // the rig's limit, session.max_speed_mm_s, allows it)
  double top_speed(std::size_t i) const { return sim_.limits(cfg_.robots[i].role).max_speed_mm_s; }
  // the reference robots: the simulator's, moved by its own physics (with no
  // latency of its own: the rig has its own) from where the robots stand at a
  // trial's start, towards each decision's navigation points (one further
  // than drive.leash_mm from its robot at a decision starts again from it);
  // the rig's robots follow them, so that they drive as the game's robots do,
  // zone rule, walls and obstacles included
  SimConfig guide_sim_;
  World guide_;
  std::vector<Command> guide_commands_;  // the last decision's, for the reference's first tick
  std::vector<Vec2> heading_to_;    // drawn: where each robot is heading (nav point, or start in a reset)
  std::vector<bool> heading_set_;
  std::ofstream log_;
  SessionResult result_;
  double t_ = 0.0;  // session time of the last frame
  bool source_ended_ = false;  // the camera's frames (or the vision datagrams) ended
  long logged_refused_ = 0;    // the rig's refused input, as far as the log has it
  std::string logged_why_;
  // the next trial's start positions, drawn from the start stream exactly as
  // Env::reset draws them (with observation errors it also draws its
  // errors' generator), so that trial k starts where keepout play's trial k
  // of the same seed does
  World next_start() {
    World w = start_world(cfg_.game.game, start_rng_);
    if (!cfg_.game.game.observation.exact()) (void)start_rng_.next_u64();
    return w;
  }
  std::string source_end() const {
    return cfg_.backend == Backend::kSsl ? "the vision source went quiet" : "the camera's frames ended";
  }
};

}  // namespace

Config session_game(const SessionConfig& cfg) {
  Config game = cfg.game;
  int attackers = 0;
  for (const auto& r : cfg.robots) attackers += r.role == Role::kAttacker;
  game.game.attackers = attackers;
  game.game.defenders = static_cast<int>(cfg.robots.size()) - attackers;
  return game;
}

namespace {

std::unique_ptr<Rig> make_rig(const SessionConfig& cfg) {
  if (cfg.backend == Backend::kSsl) return std::make_unique<SslRig>(cfg);
  return std::make_unique<CameraRig>(cfg);
}

Session::Session(const SessionConfig& cfg, const std::atomic<bool>& stop,
                 const std::function<void(const cv::Mat&)>& on_frame)
    : cfg_(cfg),
      sim_(cfg.game.game.sim),
      stop_(stop),
      on_frame_(on_frame),
      rig_(make_rig(cfg)),
      n_(cfg.robots.size()),
      start_rng_(match_start_seed(static_cast<std::uint64_t>(cfg.game.experiment.seed))),
      heading_to_(n_),
      heading_set_(n_, false) {
  // the agents, built as keepout play and experiments build them (make_match_agents:
  // each robot's agent, a team of one name whole, with cooperation.*)
  std::vector<std::string> names;
  for (const RobotSpec& r : cfg.robots) names.push_back(r.agent);
  agents_ = make_match_agents(cfg.game, names, static_cast<std::uint64_t>(cfg.game.experiment.seed), cfg.learn);
  std::vector<Agent*> ptrs;
  for (auto& a : agents_) {
    // session.learn = false: every learner plays frozen, a fresh one too
    if (!cfg.learn) a->set_frozen(true);
    ptrs.push_back(a.get());
  }
  trial_ = std::make_unique<Trial>(cfg.game.game, ptrs);
  std::vector<Role> roles;
  for (const RobotSpec& r : cfg.robots) roles.push_back(r.role);
  guide_sim_ = sim_;
  guide_sim_.latency_s = 0.0;
  guide_ = make_world(guide_sim_, roles, std::vector<Vec2>(n_));
  if (!cfg.log.empty()) {
    log_.open(cfg.log, std::ios::app);
    if (!log_) throw std::runtime_error(fmt::format("{}: cannot open the log for appending", cfg.log));
  }
}

void Session::log(const nlohmann::json& j) {
  if (log_) log_ << j.dump() << "\n" << std::flush;
}

void Session::log_trial(int k, const SessionTrial& st) {
  if (st.aborted)
    log({{"event", "trial"}, {"trial", k + 1}, {"aborted", st.why}});
  else
    log({{"event", "trial"},
         {"trial", k + 1},
         {"outcome", std::string(to_string(st.outcome))},
         {"duration_s", st.duration_s},
         {"decisions", st.decisions}});
}

// the game over the camera's view: the zone, the ball, and where each robot
// is heading (its navigation point in a trial, its start point in a reset)
void Session::annotate(cv::Mat& o, const vision::FieldCalibration& cal) const {
  auto px = [&](Vec2 p) {
    const Vec2 q = cal.to_image(p);
    return cv::Point(static_cast<int>(std::lround(q.x)), static_cast<int>(std::lround(q.y)));
  };
  std::vector<cv::Point> zone;
  for (int k = 0; k < kZoneSegments; ++k) {
    const double a = 2 * kPi * k / kZoneSegments;
    zone.push_back(px(sim_.target() + Vec2{std::cos(a), std::sin(a)} * sim_.zone_radius_mm));
  }
  cv::polylines(o, zone, true, cv::Scalar(200, 200, 0), 1, cv::LINE_AA);
  cv::circle(o, px(sim_.target()), 4, cv::Scalar(0, 140, 255), cv::FILLED, cv::LINE_AA);
  for (std::size_t i = 0; i < n_; ++i) {
    if (!heading_set_[i] || !tracks()[i].usable()) continue;
    const cv::Scalar colour = cfg_.robots[i].role == Role::kAttacker ? cv::Scalar(60, 180, 60) : cv::Scalar(200, 120, 40);
    cv::line(o, px(tracks()[i].pos), px(heading_to_[i]), colour, 1, cv::LINE_AA);
    cv::drawMarker(o, px(heading_to_[i]), colour, cv::MARKER_CROSS, 10, 2, cv::LINE_AA);
  }
}

bool Session::next_frame() {
  const bool more = rig_->next(t_);
  // input the rig refused: a line of the log while there are up to 20, then
  // one a thousand, and one whenever the reason changes
  if (const long r = rig_->refused(); r > logged_refused_) {
    std::string why = rig_->last_refusal();
    if (r <= 20 || r / 1000 > logged_refused_ / 1000 || why != logged_why_)
      log({{"event", "input_refused"}, {"t", t_}, {"why", why}, {"refused_so_far", r}});
    logged_refused_ = r;
    logged_why_ = std::move(why);
  }
  if (!more) {
    source_ended_ = true;
    return false;
  }
  if (on_frame_) {
    const cv::Mat o = rig_->overlay([this](cv::Mat& img, const vision::FieldCalibration& cal) { annotate(img, cal); });
    if (!o.empty()) on_frame_(o);
  }
  return true;
}

void Session::calibrate() {
  rig_->calibrate(t_);
  log({{"event", "calibrated"}, {"t", t_}, {"frames", rig_->frames()}, {"by", rig_->what_calibrated()}});
}

std::string Session::reset(const World& start, int k) {
  if (cfg_.reset == ResetMode::kKey && !(cfg_.backend == Backend::kNxt && cfg_.source == "synthetic") &&
      !(cfg_.backend == Backend::kSsl && cfg_.ssl.world == SslWorld::kSimulated)) {
    fmt::print(stderr, "keepout robot: trial {}: place the robots at their start points, then press Enter:", k + 1);
    for (std::size_t i = 0; i < n_; ++i)
      fmt::print(stderr, " {}@({:.0f}, {:.0f})", robot_name(cfg_, i), start.robots[i].pos.x, start.robots[i].pos.y);
    fmt::print(stderr, "\n");
    std::string line;
    std::getline(std::cin, line);
  }
  // drive there (also after a manual placement: it settles the tracks)
  const double t0 = t_;
  bool ready = false;
  std::vector<bool> turning(n_, false);  // a car that arrived, turning to face the ball
  while (!stop_ && next_frame()) {
    bool all = true;
    for (std::size_t i = 0; i < n_; ++i) {
      const auto& s = tracks()[i];
      if (!s.usable()) {
        all = false;
        rig_->hold(i);
        continue;
      }
      const Vec2 goal = start.robots[i].pos;
      heading_to_[i] = goal;
      heading_set_[i] = true;
      const double off = distance(s.pos, goal);
      const bool there = off <= kAtStart_mm;
      if (!rig_->drives(i)) continue;  // nothing to drive: it is where it is
      // a car starts its trial facing the ball, as the simulator's do
      const Vec2 to_ball = sim_.target() - s.pos;
      const bool facing = sim_.drive != DriveModel::kDifferential ||
                          std::abs(wrap_angle(std::atan2(to_ball.y, to_ball.x) - s.heading)) <= kFacing_rad;
      if (!there || !facing || norm(s.vel) > kSettled_mm_s) all = false;
      if (there && facing)
        rig_->hold(i);
      else if (there && (turning[i] || off <= cfg_.drive.arrive_mm)) {
        // it turns on the spot once it has arrived, and goes on turning while
        // it is there (turning moves the marker a little)
        turning[i] = true;
        rig_->face(i, sim_.target());
      } else {
        turning[i] = false;
        rig_->drive(i, goal, top_speed(i));
      }
    }
    if (all && t_ - t0 > kMinReset_s) {
      ready = true;
      break;
    }
    if (t_ - t0 > cfg_.reset_timeout_s) break;
  }
  rig_->stop_all();
  if (ready || stop_) return {};
  std::string who;
  for (std::size_t i = 0; i < n_; ++i) {
    const auto& s = tracks()[i];
    who += fmt::format("; robot {} {} {:.0f} mm from its start at {:.0f} mm/s", robot_name(cfg_, i),
                       to_string(s.status), distance(s.pos, start.robots[i].pos), norm(s.vel));
  }
  return fmt::format("reset: not every robot reached its start point within {} s{}", cfg_.reset_timeout_s, who);
}

Vec2 Session::follow(std::size_t i) const {
  const Robot& g = guide_.robots[i];
  const Role role = cfg_.robots[i].role;
  // up to drive.catch_up times the role's speed, within the rig's limit: a
  // robot behind a reference driving at the role's top speed must be a little
  // faster to catch it up (at the role's speed a defender's car stayed 0.13 s behind)
  const Vec2 v = follow_velocity(cfg_.drive, tracks()[i].pos, Reference{g.pos, g.vel},
                                 std::min(cfg_.max_speed_mm_s, cfg_.drive.catch_up * top_speed(i)));
  return brake_for_rules(sim_, role, tracks()[i].pos, v, sim_.limits(role).max_accel_mm_s2, cfg_.drive.lead_s);
}

void Session::advance_guide(double t, double t0) {
  const auto tick = static_cast<std::int64_t>(std::llround((t + cfg_.drive.lead_s - t0) / sim_.tick_s));
  while (guide_.tick < tick) {
    move_robots(guide_sim_, guide_, guide_commands_);
    guide_commands_.clear();
  }
}

std::optional<SessionTrial> Session::play(int k) {
  Trial& trial = *trial_;
  SessionTrial st;
  std::vector<Vec2> pos(n_), vel(n_);
  for (std::size_t i = 0; i < n_; ++i) pos[i] = tracks()[i].pos;
  trial.begin_measured(pos);
  const double t0 = t_;
  double next_decision = t0;
  double lost_since = -1;
  bool running = true;
  for (std::size_t i = 0; i < n_; ++i) {
    Robot& g = guide_.robots[i];
    g = Robot{};
    g.role = cfg_.robots[i].role;
    g.pos = g.nav_point = pos[i];
    g.heading = tracks()[i].heading;  // a car's reference starts as the car stands
  }
  guide_.tick = 0;
  guide_commands_.clear();
  while (running && !stop_ && next_frame()) {
    bool all = true;
    for (std::size_t i = 0; i < n_; ++i) {
      pos[i] = tracks()[i].pos;
      vel[i] = tracks()[i].vel;
      if (!tracks()[i].usable() && !trial.world().robots[i].impeded) all = false;
    }
    if (!all) {  // someone is lost: hold still and wait
      if (lost_since < 0) lost_since = t_;
      for (std::size_t i = 0; i < n_; ++i) rig_->hold(i);
      if (t_ - lost_since > cfg_.lost_timeout_s) {
        st.aborted = true;
        st.why = fmt::format("a robot was lost for {} s", cfg_.lost_timeout_s);
        break;
      }
      continue;
    }
    lost_since = -1;
    const auto tick = static_cast<std::int64_t>(std::llround((t_ - t0) / sim_.tick_s));
    if (t_ + kDecisionSlack_s < next_decision) {
      // between decisions the rules are judged at every frame, as the
      // simulator judges them at every tick
      running = trial.judge_measured(pos, vel, tick);
    } else {
      running = trial.measure(pos, vel, tick);
      next_decision += sim_.decision_period_s;
      if (running) {
        // the reference robots head for the new navigation points; one that
        // its robot has fallen behind (pushed, held, lost a while) starts
        // again from the robot's measured state
        guide_commands_.clear();
        for (std::size_t i = 0; i < n_; ++i) {
          Robot& g = guide_.robots[i];
          const Robot& r = trial.world().robots[i];
          g.impeded = r.impeded;
          if (r.impeded) {
            g.vel = {};
            continue;
          }
          if (distance(g.pos, pos[i]) > cfg_.drive.leash_mm) {
            g.pos = g.nav_point = pos[i];
            g.vel = vel[i];
            g.heading = tracks()[i].heading;
            g.path.clear();
            ++result_.guide_resets;
          }
          guide_commands_.push_back({static_cast<int>(i), r.nav_point});
        }
      }
      nlohmann::json robots = nlohmann::json::array();
      for (std::size_t i = 0; i < n_; ++i) {
        nlohmann::json robot;
        if (cfg_.backend == Backend::kSsl) {
          robot["team"] = ssl::to_string(cfg_.robots[i].team);
          robot["id"] = cfg_.robots[i].id;
        } else {
          robot["marker"] = cfg_.robots[i].marker;
        }
        robot["role"] = std::string(to_string(cfg_.robots[i].role));
        robot["pos"] = vec(pos[i]);
        robot["vel"] = vec(vel[i]);
        robot["heading"] = std::round(tracks()[i].heading * 1000) / 1000;  // rad, as tracked
        robot["action"] = trial.actions()[i];
        robot["nav"] = vec(trial.world().robots[i].nav_point);
        // where its reference robot was at this time (it is followed drive.lead_s ahead)
        robot["ref"] = vec(guide_.robots[i].pos - guide_.robots[i].vel * cfg_.drive.lead_s);
        robot["impeded"] = trial.world().robots[i].impeded;
        robots.push_back(std::move(robot));
      }
      log({{"event", "decision"}, {"trial", k + 1}, {"t", std::round((t_ - t0) * 1000) / 1000}, {"robots", robots}});
    }
    if (!running) break;
    advance_guide(t_, t0);
    for (std::size_t i = 0; i < n_; ++i) {
      const Robot& r = trial.world().robots[i];
      heading_to_[i] = r.nav_point;
      if (r.impeded)
        rig_->hold(i);
      else
        rig_->command(i, follow(i));
    }
  }
  rig_->stop_all();
  if (stop_ && trial.result().outcome == Outcome::kRunning) return std::nullopt;
  if (st.aborted || trial.result().outcome == Outcome::kRunning) {
    if (!st.aborted) {
      st.aborted = true;
      st.source_ended = true;
      st.why = source_end();
    }
    return st;
  }
  st.outcome = trial.result().outcome;
  st.duration_s = trial.result().duration_s;
  st.decisions = trial.result().decisions;
  return st;
}

void Session::save_learners() const {
  if (cfg_.save_dir.empty() || !cfg_.learn) return;
  std::filesystem::create_directories(cfg_.save_dir);
  for (std::size_t i = 0; i < n_; ++i)  // the agents that learn; the others have nothing to save
    save_checkpoint(*agents_[i], fmt::format("{}/robot{}_{}.ckpt", cfg_.save_dir, i + 1, to_string(cfg_.robots[i].role)));
}

SessionResult Session::run() {
  const auto wall_start = Clock::now();
  World start = next_start();
  rig_->place(start, false);  // before calibrating: nobody stands on a corner marker
  try {
    calibrate();
    for (int k = 0; k < cfg_.trials && !stop_; ++k) {
      if (k > 0) {
        start = next_start();
        rig_->place(start, cfg_.reset == ResetMode::kDrive);
      }
      const std::string not_ready = reset(start, k);
      if (stop_) break;
      if (!not_ready.empty() || source_ended_) {
        SessionTrial st;
        st.aborted = true;
        // the source ended during the reset: so does the session (a reset
        // for each trial left would find it ended, one quiet time-out each)
        st.source_ended = source_ended_;
        st.why = source_ended_ ? fmt::format("{} during the reset", source_end()) : not_ready;
        result_.trials.push_back(st);
        ++result_.aborted;
        log_trial(k, st);
        if (source_ended_) break;
        continue;
      }
      const std::optional<SessionTrial> st = play(k);
      if (!st) break;  // stopped by a signal
      result_.trials.push_back(*st);
      log_trial(k, *st);
      if (st->aborted) {
        ++result_.aborted;
        if (st->source_ended) break;
        continue;
      }
      (st->outcome == Outcome::kAttackerWins ? result_.attacker_wins : result_.defender_wins) += 1;
    }
  } catch (...) {
    rig_->stop_all();
    throw;
  }
  rig_->stop_all();
  result_.telegrams = rig_->sent();
  rig_->measured(result_);
  const double wall = std::chrono::duration<double>(Clock::now() - wall_start).count();
  result_.frame_rate = wall > 0 ? static_cast<double>(rig_->frames()) / wall : 0.0;
  save_learners();
  return result_;
}

}  // namespace

std::array<Vec2, 4> corner_marker_positions(const SessionConfig& s) {
  const double w = s.game.game.sim.arena_width_mm, h = s.game.game.sim.arena_height_mm;
  if (!s.corner_positions_mm.empty()) return {s.corner_positions_mm[0], s.corner_positions_mm[1],
                                              s.corner_positions_mm[2], s.corner_positions_mm[3]};
  const double out = 0.5 * s.camera.corner_marker_mm + 40.0;  // as the synthetic camera puts them
  return {Vec2{-out, -out}, Vec2{w + out, -out}, Vec2{w + out, h + out}, Vec2{-out, h + out}};
}

vision::FieldCalibration pixel_calibration(const SessionConfig& s) {
  if (s.pixel_corners.empty()) return {};
  const double w = s.game.game.sim.arena_width_mm, h = s.game.game.sim.arena_height_mm;
  return vision::FieldCalibration({s.pixel_corners[0], s.pixel_corners[1], s.pixel_corners[2], s.pixel_corners[3]},
                                  {Vec2{0, 0}, Vec2{w, 0}, Vec2{w, h}, Vec2{0, h}});
}

SessionResult run_session(const SessionConfig& cfg_in, const std::atomic<bool>& stop,
                          const std::function<void(const cv::Mat&)>& on_frame) {
  SessionConfig cfg = cfg_in;
  if (cfg.robots.empty()) throw ConfigError(fmt::format("{}: robot: a session needs at least one [[robot]]", cfg.source_name));
  validate_session(cfg);
  cfg.game = session_game(cfg);
  validate(cfg.game.game);
  // the robots drive at the game's speeds: a game faster than the rig may go
  // is refused, not silently slowed (a different game from the one learned)
  for (const RobotSpec& r : cfg.robots) {
    const double v = cfg.game.game.sim.limits(r.role).max_speed_mm_s;
    if (v > cfg.max_speed_mm_s * (1 + 1e-12))
      throw ConfigError(fmt::format(
          "{}: session.max_speed_mm_s: the game's {}.max_speed_mm_s is {} mm/s, faster than this rig's robots may "
          "drive ({} mm/s): play the rig's game (the key game, e.g. game = \"nxt.toml\" or \"ssl.toml\"; "
          "docs/ROBOTS.md) or raise session.max_speed_mm_s to what the robots can do",
          cfg.source_name, to_string(r.role), v, cfg.max_speed_mm_s));
  }
  if (cfg.game.game.randomize.any())
    throw ConfigError(fmt::format("{}: randomize: the game draws its dynamics per trial (randomize.* ranges), but a "
                                  "rig plays its own: train with the ranges, play the rig's game without them",
                                  cfg.source_name));
  return Session(cfg, stop, on_frame).run();
}

}  // namespace keepout::robot
