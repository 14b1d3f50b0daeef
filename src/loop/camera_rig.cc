// keepout robot's camera rig: an overhead camera (or the synthetic one),
// ArUco markers tracked by Kalman filters, and NXT bricks (or simulated ones
// on pseudo-terminals, moving in simulated time)
#include <chrono>
#include <cmath>
#include <optional>
#include <thread>

#include <fmt/format.h>

#include "loop/rig.h"

namespace keepout::robot {

namespace {

using Clock = std::chrono::steady_clock;
constexpr double kSimStep_s = 0.005;    // the simulated bricks' bodies move in steps this long
constexpr int kCalibrationFrames = 50;  // frames in which the four corner markers must all be seen
// a simulated brick reads what was sent within this (wall-clock: its thread may wait for a core when the
// machine is busy; 2 s was once too short beside a parallel test run)
constexpr auto kSimBrickRead = std::chrono::seconds(10);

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
      // validate_session has checked that simulated bricks go with the synthetic camera
      const BrickLink link = brick_link(s.brick);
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
      traits_.names.push_back(std::to_string(s.marker));
      traits_.ids.push_back({{"marker", s.marker}});
    }
    traits_.places_robots = synthetic_;
    traits_.source_end = "the camera's frames ended";
    if (synthetic_) {
      camera_ = std::make_unique<vision::SyntheticCamera>(cfg.camera, cfg.game.game.sim.arena_width_mm,
                                                          cfg.game.game.sim.arena_height_mm);
    } else {
      source_ = vision::open_registered_source(cfg.source, cfg.fps);
    }
  }

  // the configured pixels, or the corner markers
  std::string calibrate(double& t) override {
    cal_ = pixel_calibration(cfg_);
    if (cal_.valid()) return "camera";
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
    return "camera";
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
    // the simulator's car: slower than a twentieth of the top wheel speed it
    // stands, rather than turn on the spot for every few mm/s of the tracker's noise
    send(units_[i], velocity_powers(cfg_.drive, Pose{s.pos, s.heading}, velocity));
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

  // the frame with the markers seen and the tracks drawn on it
  RigView view() const override {
    if (!cal_.valid()) return {};
    return {vision::overlay(img_, seen_, tracker_, cal_), cal_};
  }

  RigCounts counts() const override {
    RigCounts c;
    c.frames = frames_;
    c.sent = telegrams_;
    return c;
  }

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

}  // namespace

std::unique_ptr<Rig> make_camera_rig(const SessionConfig& cfg) { return std::make_unique<CameraRig>(cfg); }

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

}  // namespace keepout::robot
