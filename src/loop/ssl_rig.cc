// keepout robot's RoboCup SSL rig: SSL-Vision detections in, grSim_Packet
// commands out, on grSim, real robots or keepout's simulated SSL world
#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>
#include <set>

#include <fmt/format.h>

#include "loop/rig.h"

namespace keepout::robot {

namespace {

using Clock = std::chrono::steady_clock;
constexpr double kPlacedNear_mm = 60.0;  // a detection this close to where a replacement put a robot is it there
constexpr double kReplaced_s = 1.0;      // ... and after this long any detection is
constexpr int kGrSimRobots = 11;         // robots of each team a current grSim starts with (ids 0..10)
constexpr double kLearnCameras_s = 0.3;  // wall seconds after the geometry packet: the source's cameras
constexpr int kMaxBatch = 256;           // datagrams read after the first detection, before the session acts
// a detection further from its robot's track than kJumpSpeed_mm_s times the
// time since the robot was last seen, plus kJumpSlack_mm (noise, two cameras'
// calibrations), is of somewhere the robot cannot have got to: left out, it
// starts a hypothesis that replaces the track only once the track has had no
// detection for kHypothesisWins_s while the hypothesis has had kHypothesisFrames
// consistent ones (a robot picked up and put down elsewhere)
constexpr double kJumpSpeed_mm_s = 5000.0;
constexpr double kJumpSlack_mm = 250.0;
constexpr double kHypothesisWins_s = 0.3;
constexpr int kHypothesisFrames = 6;

double wall_now() { return std::chrono::duration<double>(Clock::now().time_since_epoch()).count(); }

// a RoboCup SSL rig: SSL-Vision's detections (every camera's, merged by one
// Kalman filter a robot) in, grSim_Packet velocity commands out, and on grSim
// or the simulated world, replacement packets to place robots and the ball.
// The field's frame (mm, origin at its centre) is the arena's shifted by
// ssl.arena_origin_mm.
class SslRig final : public Rig {
 public:
  SslRig(const SessionConfig& cfg)
      : cfg_(cfg), goals_(cfg.robots.size()), placed_(cfg.robots.size()), hypotheses_(cfg.robots.size()),
        gate_(gate_config(cfg)) {
    gate_.pin(vision_sender(cfg.ssl));
    const SslSessionConfig& c = cfg.ssl;
    const SimConfig& sim = cfg.game.game.sim;
    origin_ = c.arena_origin_mm.empty() ? Vec2{-sim.arena_width_mm / 2, -sim.arena_height_mm / 2}
                                        : c.arena_origin_mm.front();
    if (c.world == SslWorld::kSimulated) {
      // on loopback, at ports of its own: several sessions (and tests) at
      // once; a unicast ssl.vision is where the session listens (and the
      // world sends), so that another program can send there too
      const ssl::Endpoint at = ssl::parse_endpoint(c.vision);
      vision_ = ssl::UdpSocket(at.multicast() ? ssl::Endpoint{"127.0.0.1", 0} : at);
      ssl::SimWorldConfig w = c.sim;
      world_ = std::make_unique<ssl::SimWorld>(w, ssl::Endpoint{"127.0.0.1", vision_.port()});
      commands_ = world_->commands_endpoint();
      simulation_to_ = world_->simulation_endpoint();
      team_to_[0] = world_->control_endpoint(ssl::Team::kYellow);
      team_to_[1] = world_->control_endpoint(ssl::Team::kBlue);
    } else {
      vision_ = ssl::UdpSocket(ssl::parse_endpoint(c.vision), c.interface);
      commands_ = ssl::parse_endpoint(c.commands);
      simulation_to_ = ssl::parse_endpoint(c.simulation_control);
      team_to_[0] = ssl::parse_endpoint(c.yellow_control);
      team_to_[1] = ssl::parse_endpoint(c.blue_control);
    }
    for (const RobotSpec& r : cfg.robots) {
      filters_.emplace_back(cfg.tracker);
      states_.push_back(filters_.back().state());
      traits_.names.push_back(fmt::format("{} {}", ssl::to_string(r.team), r.id));
      traits_.ids.push_back({{"team", ssl::to_string(r.team)}, {"id", r.id}});
    }
    traits_.places_robots = c.world == SslWorld::kSimulated;
    traits_.source_end = "the vision source went quiet: " + quiet_message();
  }

  // the first geometry packet: the field's size, which must hold the arena
  std::string calibrate(double& t) override {
    const auto wall0 = Clock::now();
    const std::chrono::duration<double> wait(cfg_.ssl.geometry_timeout_s);
    bool quiet = false;
    while (!field_ && Clock::now() - wall0 < wait)
      if (!next(t)) {
        quiet = true;
        break;
      }
    if (!field_ && quiet)
      throw std::runtime_error(fmt::format("calibration: no geometry packet: {} (after {} detection packets)",
                                           quiet_message(), frames_));
    if (!field_)
      throw std::runtime_error(fmt::format(
          "calibration: no geometry packet {} within {} s ({} detection packets came; ssl.geometry_timeout_s): is "
          "the sender SSL-Vision or grSim (they send the field's geometry), or another program on the port?",
          listening(), cfg_.ssl.geometry_timeout_s, frames_));
    const SimConfig& sim = cfg_.game.game.sim;
    const double hl = field_->length / 2 + field_->boundary, hw = field_->width / 2 + field_->boundary;
    const Vec2 far = origin_ + Vec2{sim.arena_width_mm, sim.arena_height_mm};
    if (origin_.x < -hl || origin_.y < -hw || far.x > hl || far.y > hw)
      throw std::runtime_error(fmt::format(
          "calibration: the arena ({} x {} mm from field point ({}, {}), ssl.arena_origin_mm) does not fit the "
          "field of the geometry packet ({} x {} mm inside a {} mm boundary)",
          sim.arena_width_mm, sim.arena_height_mm, origin_.x, origin_.y, field_->length, field_->width,
          field_->boundary));
    // the vision source: the geometry packet's sender, alone from now on;
    // its cameras, those it sends frames from in the next kLearnCameras_s
    gate_.lock_source(geometry_from_, wall_now());
    const auto learn = Clock::now();
    while (Clock::now() - learn < std::chrono::duration<double>(kLearnCameras_s))
      if (!next(t))
        throw std::runtime_error(fmt::format("calibration: after the geometry packet from {}: {}",
                                             geometry_from_.str(), quiet_message()));
    gate_.lock_cameras();
    calibrated_ = true;
    // what calibration drained may have waited: the clock's place from the next frame
    gate_.reanchor();
    return fmt::format("geometry packet: field {} x {} mm; vision source {}, cameras {}", field_->length,
                       field_->width, cfg_.ssl.world == SslWorld::kSimulated ? "the simulated world" : geometry_from_.str(),
                       camera_list());
  }

  // every datagram waiting (the first waited for): the detections go into
  // the filters in order, and the session acts once on the freshest state.
  // A loop that fell behind (a slow machine, a long learning update) so
  // catches up at once instead of acting on a backlog of old packets
  bool next(double& t) override {
    const auto begun = Clock::now();
    const std::chrono::duration<double> quiet(cfg_.ssl.quiet_timeout_s);
    bool detected = false;
    double last_capture = 0.0;
    int batch = 0;
    while (true) {
      // waiting for the first detection: until ssl.quiet_timeout_s since this
      // call began, however many refused datagrams come meanwhile (a flood
      // cannot hold the loop); then at most kMaxBatch more before acting
      std::chrono::milliseconds wait(0);
      if (!detected) {
        const auto left = quiet - (Clock::now() - begun);
        if (left.count() <= 0) break;
        wait = std::chrono::ceil<std::chrono::milliseconds>(left);
      } else if (++batch > kMaxBatch) {
        break;
      }
      if (!vision_.receive(datagram_, from_, wait)) {
        if (detected || Clock::now() - begun >= quiet) break;
        continue;
      }
      // anyone can send to the port: another sender than the source is
      // refused before its datagram is parsed (VisionGate::admit_sender)
      const double wall = wall_now();
      if (!gate_.admit_sender(from_, wall)) continue;
      ssl::VisionPacket p;
      try {
        p = ssl::parse_vision(datagram_);
      } catch (const ssl::ProtocolError&) {
        continue;  // another program's datagram on the port: not ours to read
      }
      if (p.field && plausible(*p.field)) {
        if (!calibrated_) {
          if (!field_) geometry_from_ = from_;
          if (from_ == geometry_from_) field_ = p.field;
        } else if (cfg_.ssl.geometry == GeometryMode::kFollow) {
          field_ = p.field;
        } else if (p.field->length != field_->length || p.field->width != field_->width ||
                   p.field->boundary != field_->boundary) {
          gate_.count(ssl::Refusal::kGeometryChanged);
        }
      }
      if (!p.detection) continue;
      // only a plausible frame is used (VisionGate)
      const auto t = gate_.admit(*p.detection, wall, field_);
      if (!t) continue;
      t_ = *t;  // never back: cameras' frames may come a little out of order
      track(*p.detection);
      ++frames_;
      last_capture = p.detection->t_capture;
      detected = true;
    }
    read_responses();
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
    if (cfg_.ssl.others == OtherRobots::kRemove) {
      // the robots that are not the session's, in two rows below the arena:
      // at the start every id grSim may start with (0..10 of each team: 11 a
      // team in current grSim, 8 in older ones), and at every reset each
      // other robot seen since (any id 0..15). Never a session robot, and
      // before the session's placements: grSim applies a packet's placements
      // in order, so nothing here can move a session robot away from its start
      if (!removed_)
        for (const ssl::Team team : {ssl::Team::kYellow, ssl::Team::kBlue})
          for (int id = 0; id < kGrSimRobots; ++id)
            if (!ours(team, id)) others_.insert({static_cast<int>(team), id});
      for (const auto& [team, id] : others_) {
        const int k = team * 16 + id;  // a place of its own, the same each time
        const double x = sim.arena_width_mm / 2 + (k % 16 - 7.5) * 2.5 * sim.robot_radius_mm;
        const double y = -(4.0 + 2.5 * (k / 16)) * sim.robot_radius_mm;
        p.placements.push_back({static_cast<ssl::Team>(team), id, origin_ + Vec2{x, y}, kPi / 2});
      }
      removed_ = true;
    }
    for (std::size_t i = 0; i < cfg_.robots.size(); ++i) {
      const Vec2 to_t = sim.target() - start.robots[i].pos;
      p.placements.push_back({cfg_.robots[i].team, cfg_.robots[i].id, start.robots[i].pos + origin_,
                              std::atan2(to_t.y, to_t.x)});
    }
    p.ball = sim.target() + origin_;
    if (simulation_protocol()) {
      // the league's simulation protocol: the same places as teleports, at rest
      ssl::SimulatorCommand t;
      t.teleports = p.placements;
      t.ball = p.ball;
      sim_out_.send(simulation_to_, ssl::serialize(t));
      ++sent_;
    } else {
      send(ssl::serialize(p));
    }
    // the robots jump: their filters start again from the first detection at
    // the new place (packets already on their way show the old one)
    for (std::size_t i = 0; i < filters_.size(); ++i) {
      filters_[i] = vision::KalmanTrack(cfg_.tracker);
      states_[i] = filters_[i].state();
      placed_[i] = start.robots[i].pos;
    }
    placed_at_ = t_;
  }

  RigView view() const override { return {}; }  // no image: detections only
  RigCounts counts() const override {
    RigCounts c;
    c.frames = frames_;
    c.sent = sent_;
    c.refused = gate_.refused_total();
    const auto& n = gate_.refused();
    c.refused_by = n;
    c.left_out_robots = n[static_cast<std::size_t>(ssl::Refusal::kRobotOffField)] +
                        n[static_cast<std::size_t>(ssl::Refusal::kRobotJump)];
    c.refused_frames = c.refused - c.left_out_robots;
    c.resyncs = gate_.resyncs();
    c.feedback = feedback_;
    c.simulator_errors = simulator_errors_;
    c.simulator_error = simulator_error_;
    if (error_n_ > 0) {
      c.tracking_rmse_mm = std::sqrt(error2_ / static_cast<double>(error_n_));
      c.velocity_rmse_mm_s = std::sqrt(verror2_ / static_cast<double>(error_n_));
    }
    if (measured_ > 0) c.latency_ms = 1000.0 * age_s_ / static_cast<double>(measured_) / cfg_.ssl.sim.time_scale;
    return c;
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

  // whether robot i can have got to `at` (arena mm) since it was last seen:
  // always, for a track that is not usable (never seen, lost: it starts there)
  bool reachable(std::size_t i, Vec2 at) const {
    const vision::TrackState& s = states_[i];
    if (!s.usable()) return true;
    return distance(at, s.pos) <= kJumpSpeed_mm_s * std::max(0.0, t_ - s.last_seen_s) + kJumpSlack_mm;
  }

  // where the session listens, for messages
  std::string listening() const {
    if (cfg_.ssl.world == SslWorld::kSimulated) return fmt::format("from the simulated world (127.0.0.1:{})", vision_.port());
    const ssl::Endpoint at = ssl::parse_endpoint(cfg_.ssl.vision);
    return fmt::format("on {}{}", at.str(),
                       at.multicast() ? fmt::format(" (multicast, joined on {})", cfg_.ssl.interface.empty()
                                                                                    ? "the system's default interface"
                                                                                    : "interface " + cfg_.ssl.interface)
                                      : "");
  }

  // no datagram came: where the session listened and the likely causes
  std::string quiet_message() const {
    if (cfg_.ssl.world == SslWorld::kSimulated)
      return fmt::format("no datagram came for {} s (ssl.quiet_timeout_s) {}: the simulated world stopped",
                         cfg_.ssl.quiet_timeout_s, listening());
    return fmt::format(
        "no datagram came for {} s (ssl.quiet_timeout_s) {}. Likely causes: SSL-Vision or grSim is not running or "
        "sends elsewhere; the wrong port (SSL-Vision sends on 10006, grSim on 10020: ssl.vision); the multicast "
        "group joined on the wrong interface (ssl.interface: the address of the network card the vision comes in "
        "on){}", cfg_.ssl.quiet_timeout_s, listening(),
        gate_.refused()[static_cast<std::size_t>(ssl::Refusal::kOtherSource)] > 0
            ? fmt::format("; {} datagrams came from senders other than the vision source {} and were refused",
                          gate_.refused()[static_cast<std::size_t>(ssl::Refusal::kOtherSource)],
                          gate_.source() ? gate_.source()->str() : cfg_.ssl.vision_sender)
            : "");
  }

  std::string camera_list() const {
    std::string s;
    for (std::uint32_t c : gate_.locked_cameras()) s += (s.empty() ? "" : ", ") + std::to_string(c);
    return s.empty() ? "none" : s;
  }

  // whether (team, id) is one of the session's robots
  bool ours(ssl::Team team, int id) const {
    return std::any_of(cfg_.robots.begin(), cfg_.robots.end(),
                       [&](const RobotSpec& r) { return r.team == team && r.id == id; });
  }

  // every session robot: this camera's detection of it (the most confident),
  // or a prediction; in the arena's frame
  void track(const ssl::DetectionFrame& f) {
    if (cfg_.ssl.others == OtherRobots::kRemove)
      for (const ssl::RobotSeen& seen : f.robots)
        if (!ours(seen.team, seen.id) && seen.id >= 0 && seen.id < 16)
          others_.insert({static_cast<int>(seen.team), seen.id});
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
      if (best && !reachable(i, best->pos - origin_)) {
        // somewhere the robot cannot have got to: left out, and a hypothesis
        // of its own, which wins only once the track has gone unseen a while
        gate_.count(ssl::Refusal::kRobotJump);
        const Vec2 at = best->pos - origin_;
        auto& h = hypotheses_[i];
        if (h && distance(h->pos, at) <= kJumpSpeed_mm_s * (t_ - h->last_t) + kJumpSlack_mm) {
          h->pos = at;
          h->last_t = t_;
          ++h->frames;
        } else {
          h = Hypothesis{at, t_, 1};
        }
        if (h->frames >= kHypothesisFrames && t_ - states_[i].last_seen_s >= kHypothesisWins_s) {
          filters_[i] = vision::KalmanTrack(cfg_.tracker);
          filters_[i].update(t_, at, best->orientation);
          h.reset();
        } else {
          filters_[i].update(t_, std::nullopt);
        }
      } else if (best) {
        filters_[i].update(t_, best->pos - origin_, best->orientation);
      } else {
        filters_[i].update(t_, std::nullopt);
      }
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
          // the command holds until the next, 1 / ssl.command_rate_hz later, while the robot turns
          const double hold = cfg_.ssl.turn_compensation ? 1.0 / cfg_.ssl.command_rate_hz : 0.0;
          const HolonomicCommand h =
              goals_[i]->follow ? holonomic_velocity(cfg_.drive, pose, goals_[i]->velocity, sim.target(),
                                                     cfg_.ssl.max_turn_rad_s, hold)
                                : holonomic_to(cfg_.drive, pose, goals_[i]->point, sim.target(), goals_[i]->speed,
                                               cfg_.ssl.max_turn_rad_s, hold);
          c.tangent = h.tangent;
          c.normal = h.normal;
          c.angular = h.angular;
        }
        p.commands.push_back(c);
      }
      if (p.commands.empty()) continue;
      if (simulation_protocol()) {
        const int k = team == ssl::Team::kYellow ? 0 : 1;
        team_out_[k].send(team_to_[k], ssl::serialize(ssl::RobotControl{p.commands}));
        ++sent_;
      } else {
        send(ssl::serialize(p));
      }
    }
  }

  bool simulation_protocol() const { return cfg_.ssl.commands_protocol == CommandsProtocol::kSimulation; }

  // the simulation protocol's answers, each to the socket that sent its
  // command: robot feedback counted, errors counted and kept for the log
  void read_responses() {
    if (!simulation_protocol()) return;
    const auto errors = [this](const std::vector<ssl::SimulatorError>& list) {
      for (const ssl::SimulatorError& e : list) {
        ++simulator_errors_;
        simulator_error_ = e.code.empty() ? e.message : e.code + ": " + e.message;
      }
    };
    ssl::Endpoint from;
    for (int n = 0; n < kMaxBatch && sim_out_.receive(response_, from, std::chrono::milliseconds(0)); ++n) {
      try {
        errors(ssl::parse_simulator_response(response_).errors);
      } catch (const ssl::ProtocolError&) {
      }
    }
    for (ssl::UdpSocket& out : team_out_)
      for (int n = 0; n < kMaxBatch && out.receive(response_, from, std::chrono::milliseconds(0)); ++n) {
        try {
          const ssl::RobotControlResponse r = ssl::parse_robot_control_response(response_);
          errors(r.errors);
          feedback_ += static_cast<long>(r.feedback.size());
        } catch (const ssl::ProtocolError&) {
        }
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
  // commands_protocol = "simulation": one socket a port, so that each answer comes back to it
  ssl::UdpSocket sim_out_, team_out_[2];  // teleports; yellow's and blue's RobotControl
  ssl::Endpoint simulation_to_, team_to_[2];
  std::string response_;
  long feedback_ = 0, simulator_errors_ = 0;
  std::string simulator_error_;  // the last
  std::unique_ptr<ssl::SimWorld> world_;
  std::vector<vision::KalmanTrack> filters_;
  std::vector<vision::TrackState> states_;
  std::vector<std::optional<Goal>> goals_;
  std::vector<std::optional<Vec2>> placed_;  // where a replacement put each robot, until it is seen there
  struct Hypothesis {
    Vec2 pos;
    double last_t = 0.0;
    int frames = 0;
  };
  std::vector<std::optional<Hypothesis>> hypotheses_;  // a robot's detections somewhere its track cannot reach
  double placed_at_ = 0.0;
  std::optional<ssl::FieldSize> field_;
  ssl::VisionGate gate_;
  double t_ = 0.0, next_command_ = 0.0;
  long frames_ = 0, sent_ = 0;
  bool removed_ = false;
  bool calibrated_ = false;   // the source, its cameras and the field are locked
  std::string datagram_;      // the last datagram read (its storage reused)
  ssl::Endpoint from_, geometry_from_;  // its sender; the first geometry packet's
  std::set<std::pair<int, int>> others_;  // (team, id) of the robots not the session's, to be removed
  double error2_ = 0.0, verror2_ = 0.0, age_s_ = 0.0;  // measure()
  long error_n_ = 0, measured_ = 0;
};

}  // namespace

std::unique_ptr<Rig> make_ssl_rig(const SessionConfig& cfg) { return std::make_unique<SslRig>(cfg); }

}  // namespace keepout::robot
