// A simulated SSL world standing in for grSim: holonomic robots moved by
// grSim_Packet commands, seen by overhead cameras that send SSL_WrapperPackets
#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "keepout/sim.h"
#include "keepout/ssl.h"

namespace keepout::ssl {

namespace {

constexpr double kSubstep_s = 0.002;  // the bodies move in steps this long

// the key as the world's own config names it (robots.toml reads it under ssl_sim.)
void check(bool ok, const char* key, const char* message) {
  if (!ok) throw InvalidConfig(key, message);
}

}  // namespace

void validate(const SimWorldConfig& c) {
  check(c.field_length_mm > 0 && c.field_length_mm <= 1e5, "field_length_mm", "must be in (0, 100000]");
  check(c.field_width_mm > 0 && c.field_width_mm <= 1e5, "field_width_mm", "must be in (0, 100000]");
  check(c.boundary_mm >= 0 && c.boundary_mm <= 1e4, "boundary_mm", "must be in [0, 10000]");
  check(c.robots_per_team >= 0 && c.robots_per_team <= 16, "robots_per_team", "must be 0 to 16 (SSL ids 0..15)");
  check(c.robot_radius_mm > 0 && c.robot_radius_mm <= 500, "robot_radius_mm", "must be in (0, 500]");
  check(c.max_speed_mm_s > 0 && c.max_speed_mm_s <= 1e5, "max_speed_mm_s", "must be in (0, 100000]");
  check(c.max_accel_mm_s2 > 0 && c.max_accel_mm_s2 <= 1e6, "max_accel_mm_s2", "must be in (0, 1000000]");
  check(c.max_angular_rad_s > 0 && c.max_angular_rad_s <= 1e3, "max_angular_rad_s", "must be in (0, 1000]");
  check(c.command_timeout_s > 0 && c.command_timeout_s <= 1e3, "command_timeout_s", "must be in (0, 1000]");
  check(c.cameras == 1 || c.cameras == 2 || c.cameras == 4, "cameras", "must be 1, 2 or 4");
  check(c.camera_overlap_mm >= 0 && c.camera_overlap_mm <= 1e4, "camera_overlap_mm", "must be in [0, 10000]");
  check(c.frame_rate_hz >= 1 && c.frame_rate_hz <= 1000, "frame_rate_hz", "must be in [1, 1000]");
  check(c.noise_mm >= 0 && c.noise_mm <= 1000, "noise_mm", "must be in [0, 1000]");
  check(c.noise_rad >= 0 && c.noise_rad <= 10, "noise_rad", "must be in [0, 10]");
  check(c.miss_rate >= 0 && c.miss_rate < 1, "miss_rate", "must be in [0, 1)");
  check(c.geometry_period_s > 0 && c.geometry_period_s <= 1e4, "geometry_period_s", "must be in (0, 10000]");
  check(c.time_scale > 0 && c.time_scale <= 1000, "time_scale", "must be in (0, 1000]");
}

SimWorld::SimWorld(const SimWorldConfig& c, const Endpoint& vision_to, const Endpoint& commands_at)
    : c_(c),
      vision_to_(vision_to),
      in_(commands_at),
      simulation_(Endpoint{"127.0.0.1", 0}),
      control_{UdpSocket(Endpoint{"127.0.0.1", 0}), UdpSocket(Endpoint{"127.0.0.1", 0})},
      rng_(c.seed) {
  validate(c_);
  // as grSim starts: each team in a line across its own half
  for (int team = 0; team < 2; ++team)
    for (int i = 0; i < c_.robots_per_team; ++i) {
      Body b;
      b.team = team == 0 ? Team::kYellow : Team::kBlue;
      b.id = i;
      const double side = team == 0 ? -1.0 : 1.0;
      b.pos = {side * c_.field_length_mm / 4, (i - (c_.robots_per_team - 1) / 2.0) * 3 * c_.robot_radius_mm};
      b.orientation = team == 0 ? 0.0 : kPi;
      bodies_.push_back(b);
    }
  thread_ = std::thread([this] { serve(); });
}

SimWorld::~SimWorld() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
}

Endpoint SimWorld::commands_endpoint() const { return {"127.0.0.1", in_.port()}; }
Endpoint SimWorld::simulation_endpoint() const { return {"127.0.0.1", simulation_.port()}; }
Endpoint SimWorld::control_endpoint(Team team) const { return {"127.0.0.1", control_[static_cast<int>(team)].port()}; }

// every datagram waiting on the simulation protocol's ports, applied and
// answered to its sender, as the league's simulators do
void SimWorld::answer_simulation() {
  std::string d;
  Endpoint from;
  while (simulation_.receive(d, from, std::chrono::milliseconds(0))) {
    ++received_;
    SimulatorResponse r;
    try {
      const SimulatorCommand cmd = parse_simulator_command(d);
      GrSimPacket p;  // a teleport is a replacement
      p.placements = cmd.teleports;
      p.ball = cmd.ball;
      std::lock_guard lock(mu_);
      apply(p);
    } catch (const ProtocolError& e) {
      r.errors.push_back({"KEEPOUT_SIM_PARSE", e.what()});
    }
    simulation_.send(from, serialize(r));
  }
  for (const Team team : {Team::kYellow, Team::kBlue}) {
    UdpSocket& port = control_[static_cast<int>(team)];
    while (port.receive(d, from, std::chrono::milliseconds(0))) {
      ++received_;
      RobotControlResponse r;
      try {
        GrSimPacket p;
        p.team = team;
        p.commands = parse_robot_control(d).commands;
        std::lock_guard lock(mu_);
        apply(p);
        for (const RobotCommand& c : p.commands)
          for (const Body& b : bodies_)
            if (b.team == team && b.id == c.id)
              r.feedback.push_back({team, c.id, ball_ && distance(b.pos, *ball_) <= c_.robot_radius_mm + 25.0});
      } catch (const ProtocolError& e) {
        r.errors.push_back({"KEEPOUT_SIM_UNSUPPORTED", e.what()});
      }
      port.send(from, serialize(r));
    }
  }
}

std::vector<SimWorld::Body> SimWorld::bodies() const {
  std::lock_guard lock(mu_);
  return bodies_;
}

double SimWorld::time() const {
  std::lock_guard lock(mu_);
  return t_;
}

void SimWorld::apply(const GrSimPacket& p) {
  for (const RobotCommand& rc : p.commands)
    for (Body& b : bodies_)
      if (b.team == *p.team && b.id == rc.id) {
        b.command = rc;
        b.command_t = t_;
      }
  for (const Placement& pl : p.placements)
    for (Body& b : bodies_)
      if (b.team == pl.team && b.id == pl.id) {
        b.pos = pl.pos;
        b.vel = {};
        b.orientation = wrap_angle(pl.orientation);
        b.angular = 0.0;
        b.command = {};
        b.command_t = -1e9;
      }
  if (p.ball) ball_ = p.ball;
}

void SimWorld::advance(double dt) {
  const double half_l = c_.field_length_mm / 2 + c_.boundary_mm - c_.robot_radius_mm;
  const double half_w = c_.field_width_mm / 2 + c_.boundary_mm - c_.robot_radius_mm;
  for (Body& b : bodies_) {
    const bool fresh = t_ - b.command_t <= c_.command_timeout_s;
    const RobotCommand cmd = fresh ? b.command : RobotCommand{};
    // the command is in the robot's frame: tangent along its orientation, normal to its left
    const Vec2 fwd{std::cos(b.orientation), std::sin(b.orientation)};
    const Vec2 left{-fwd.y, fwd.x};
    Vec2 want = fwd * cmd.tangent + left * cmd.normal;
    if (norm(want) > c_.max_speed_mm_s) want = want * (c_.max_speed_mm_s / norm(want));
    Vec2 dv = want - b.vel;
    const double max_dv = c_.max_accel_mm_s2 * dt;
    if (norm(dv) > max_dv) dv = dv * (max_dv / norm(dv));
    b.vel += dv;
    b.angular = std::clamp(cmd.angular, -c_.max_angular_rad_s, c_.max_angular_rad_s);
    b.pos += b.vel * dt;
    b.orientation = wrap_angle(b.orientation + b.angular * dt);
  }
  // robots are discs: pushed apart equally, then kept inside the boundary
  for (std::size_t i = 0; i < bodies_.size(); ++i)
    for (std::size_t j = i + 1; j < bodies_.size(); ++j) {
      Body &a = bodies_[i], &b = bodies_[j];
      const Vec2 d = b.pos - a.pos;
      const double dist = norm(d);
      const double overlap = 2 * c_.robot_radius_mm - dist;
      if (overlap <= 0) continue;
      const Vec2 n = dist > 1e-9 ? d * (1.0 / dist) : Vec2{1, 0};
      a.pos -= n * (overlap / 2);
      b.pos += n * (overlap / 2);
    }
  for (Body& b : bodies_) {
    const Vec2 p{std::clamp(b.pos.x, -half_l, half_l), std::clamp(b.pos.y, -half_w, half_w)};
    if (p.x != b.pos.x) b.vel.x = 0;
    if (p.y != b.pos.y) b.vel.y = 0;
    b.pos = p;
  }
  t_ += dt;
}

// what camera k sees now: the robots in its part of the field (with noise,
// some missed) and the ball
std::string SimWorld::frame_for(int camera, std::uint32_t number) {
  auto in_view = [&](Vec2 p) {
    const double m = c_.camera_overlap_mm;
    const bool x_ok = c_.cameras == 1 || (camera % 2 == 0 ? p.x <= m : p.x >= -m);
    const bool y_ok = c_.cameras < 4 || (camera < 2 ? p.y <= m : p.y >= -m);
    return x_ok && y_ok;
  };
  DetectionFrame f;
  f.frame_number = number;
  f.camera_id = static_cast<std::uint32_t>(camera);
  f.t_capture = t_;
  f.t_sent = t_;
  for (const Body& b : bodies_) {
    if (!in_view(b.pos) || rng_.uniform() < c_.miss_rate) continue;
    RobotSeen r;
    r.team = b.team;
    r.id = b.id;
    r.pos = b.pos + Vec2{c_.noise_mm * rng_.normal(), c_.noise_mm * rng_.normal()};
    r.orientation = wrap_angle(b.orientation + c_.noise_rad * rng_.normal());
    r.confidence = 0.9;
    f.robots.push_back(r);
  }
  if (ball_ && in_view(*ball_)) f.balls.push_back(*ball_);
  VisionPacket p;
  p.detection = std::move(f);
  return serialize(p);
}

void SimWorld::serve() {
  using Clock = std::chrono::steady_clock;
  const auto wall0 = Clock::now();
  const double period = 1.0 / c_.frame_rate_hz;
  std::vector<double> next(static_cast<std::size_t>(c_.cameras));
  std::vector<std::uint32_t> numbers(next.size(), 0);
  // the cameras are not synchronised: each is offset by a share of a period
  for (std::size_t k = 0; k < next.size(); ++k) next[k] = period * static_cast<double>(k) / static_cast<double>(next.size());
  double next_geometry = 0.0;
  try {
    while (!stop_) {
      const auto k = static_cast<std::size_t>(std::min_element(next.begin(), next.end()) - next.begin());
      const double t_event = next[k];
      std::this_thread::sleep_until(wall0 + std::chrono::duration_cast<Clock::duration>(
                                                std::chrono::duration<double>(t_event / c_.time_scale)));
      while (auto d = in_.receive(std::chrono::milliseconds(0))) {
        ++received_;
        try {
          const GrSimPacket p = parse_grsim(*d);
          std::lock_guard lock(mu_);
          apply(p);
        } catch (const ProtocolError&) {  // grSim ignores what it cannot parse; so does its stand-in
        }
      }
      answer_simulation();
      std::string frame, geometry;
      {
        std::lock_guard lock(mu_);
        while (t_ + 1e-12 < t_event) advance(std::min(kSubstep_s, t_event - t_));
        frame = frame_for(static_cast<int>(k), numbers[k]++);
        if (k == 0 && t_event + 1e-12 >= next_geometry) {
          VisionPacket g;
          g.field = FieldSize{c_.field_length_mm, c_.field_width_mm, c_.boundary_mm};
          geometry = serialize(g);
          next_geometry += c_.geometry_period_s;
        }
      }
      if (!geometry.empty()) out_.send(vision_to_, geometry);
      out_.send(vision_to_, frame);
      next[k] += period;
    }
  } catch (const std::exception& e) {  // a socket failed: the world stops, and its silence shows
    fmt::print(stderr, "keepout: the simulated SSL world stopped: {}\n", e.what());
  }
}

}  // namespace keepout::ssl
