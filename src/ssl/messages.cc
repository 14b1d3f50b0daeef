// SSL-Vision and grSim packets to and from keepout's structs: mm and rad here,
// grSim's m and degrees on its wire
#include <cmath>
#include <limits>

#include <fmt/format.h>

#include "grSim_Packet.pb.h"
#include "keepout/ssl.h"
#include "messages_robocup_ssl_wrapper.pb.h"
#include "ssl_simulation_control.pb.h"
#include "ssl_simulation_robot_control.pb.h"
#include "ssl_simulation_robot_feedback.pb.h"

namespace keepout::ssl {

namespace {

constexpr double kMmPerM = 1000.0;
constexpr double kDegPerRad = 180.0 / kPi;

template <class Message>
Message parse(std::string_view datagram, std::string_view name) {
  // partial: protobuf would log its own error for a missing required field
  Message m;
  if (datagram.size() > static_cast<std::size_t>(std::numeric_limits<int>::max()) ||
      !m.ParsePartialFromArray(datagram.data(), static_cast<int>(datagram.size())))
    throw ProtocolError(fmt::format("a datagram of {} bytes is not a {}", datagram.size(), name));
  if (!m.IsInitialized())
    throw ProtocolError(fmt::format("a {} without its required {}", name, m.InitializationErrorString()));
  return m;
}

template <class Message>
std::string bytes_of(const Message& m) {
  std::string out;
  if (!m.SerializeToString(&out)) throw ProtocolError(fmt::format("{}: cannot be serialized", m.GetTypeName()));
  return out;
}

void put_robot(SSL_DetectionRobot& d, const RobotSeen& r) {
  d.set_confidence(static_cast<float>(r.confidence));
  d.set_robot_id(static_cast<std::uint32_t>(r.id));
  d.set_x(static_cast<float>(r.pos.x));
  d.set_y(static_cast<float>(r.pos.y));
  if (r.orientation) d.set_orientation(static_cast<float>(*r.orientation));
  d.set_pixel_x(0.0f);
  d.set_pixel_y(0.0f);
}

}  // namespace

std::string_view to_string(Team t) { return name_in(kTeamNames, t); }

VisionPacket parse_vision(std::string_view datagram) {
  const auto w = parse<SSL_WrapperPacket>(datagram, "SSL_WrapperPacket");
  VisionPacket p;
  if (w.has_detection()) {
    const SSL_DetectionFrame& d = w.detection();
    DetectionFrame f;
    f.frame_number = d.frame_number();
    f.camera_id = d.camera_id();
    f.t_capture = d.t_capture();
    f.t_sent = d.t_sent();
    for (int team = 0; team < 2; ++team) {
      const auto& list = team == 0 ? d.robots_yellow() : d.robots_blue();
      for (const SSL_DetectionRobot& r : list) {
        if (!r.has_robot_id()) continue;  // a robot SSL-Vision could not identify
        RobotSeen s;
        s.team = team == 0 ? Team::kYellow : Team::kBlue;
        s.id = static_cast<int>(r.robot_id());
        s.pos = {r.x(), r.y()};
        if (r.has_orientation()) s.orientation = r.orientation();
        s.confidence = r.confidence();
        f.robots.push_back(s);
      }
    }
    for (const SSL_DetectionBall& b : d.balls()) f.balls.push_back({b.x(), b.y()});
    p.detection = std::move(f);
  }
  if (w.has_geometry()) {
    const SSL_GeometryFieldSize& g = w.geometry().field();
    p.field = FieldSize{static_cast<double>(g.field_length()), static_cast<double>(g.field_width()),
                        static_cast<double>(g.boundary_width())};
  }
  return p;
}

std::string serialize(const VisionPacket& p) {
  SSL_WrapperPacket w;
  if (p.detection) {
    SSL_DetectionFrame& d = *w.mutable_detection();
    d.set_frame_number(p.detection->frame_number);
    d.set_camera_id(p.detection->camera_id);
    d.set_t_capture(p.detection->t_capture);
    d.set_t_sent(p.detection->t_sent);
    for (const RobotSeen& r : p.detection->robots)
      put_robot(r.team == Team::kYellow ? *d.add_robots_yellow() : *d.add_robots_blue(), r);
    for (const Vec2& b : p.detection->balls) {
      SSL_DetectionBall& ball = *d.add_balls();
      ball.set_confidence(1.0f);
      ball.set_x(static_cast<float>(b.x));
      ball.set_y(static_cast<float>(b.y));
      ball.set_pixel_x(0.0f);
      ball.set_pixel_y(0.0f);
    }
  }
  if (p.field) {
    SSL_GeometryFieldSize& g = *w.mutable_geometry()->mutable_field();
    g.set_field_length(static_cast<std::int32_t>(std::lround(p.field->length)));
    g.set_field_width(static_cast<std::int32_t>(std::lround(p.field->width)));
    g.set_goal_width(0);
    g.set_goal_depth(0);
    g.set_boundary_width(static_cast<std::int32_t>(std::lround(p.field->boundary)));
  }
  w.set_source(SSL_SOURCE_OTHER);
  return bytes_of(w);
}

GrSimPacket parse_grsim(std::string_view datagram) {
  const auto m = parse<grSim_Packet>(datagram, "grSim_Packet");
  GrSimPacket p;
  if (m.has_commands()) {
    p.team = m.commands().isteamyellow() ? Team::kYellow : Team::kBlue;
    p.timestamp = m.commands().timestamp();
    for (const grSim_Robot_Command& c : m.commands().robot_commands())
      p.commands.push_back({static_cast<int>(c.id()), c.veltangent() * kMmPerM, c.velnormal() * kMmPerM, c.velangular()});
  }
  if (m.has_replacement()) {
    for (const grSim_RobotReplacement& r : m.replacement().robots())
      p.placements.push_back({r.yellowteam() ? Team::kYellow : Team::kBlue, static_cast<int>(r.id()),
                              Vec2{r.x() * kMmPerM, r.y() * kMmPerM}, r.dir() / kDegPerRad});
    if (m.replacement().has_ball()) {
      const grSim_BallReplacement& b = m.replacement().ball();
      p.ball = Vec2{b.x() * kMmPerM, b.y() * kMmPerM};
    }
  }
  return p;
}

std::string serialize(const GrSimPacket& p) {
  grSim_Packet m;
  if (p.team) {
    grSim_Commands& c = *m.mutable_commands();
    c.set_timestamp(p.timestamp);
    c.set_isteamyellow(*p.team == Team::kYellow);
    for (const RobotCommand& r : p.commands) {
      grSim_Robot_Command& rc = *c.add_robot_commands();
      rc.set_id(static_cast<std::uint32_t>(r.id));
      rc.set_kickspeedx(0.0f);
      rc.set_kickspeedz(0.0f);
      rc.set_veltangent(static_cast<float>(r.tangent / kMmPerM));
      rc.set_velnormal(static_cast<float>(r.normal / kMmPerM));
      rc.set_velangular(static_cast<float>(r.angular));
      rc.set_spinner(false);
      rc.set_wheelsspeed(false);
    }
  }
  if (!p.placements.empty() || p.ball) {
    grSim_Replacement& rep = *m.mutable_replacement();
    for (const Placement& pl : p.placements) {
      grSim_RobotReplacement& r = *rep.add_robots();
      r.set_x(pl.pos.x / kMmPerM);
      r.set_y(pl.pos.y / kMmPerM);
      r.set_dir(pl.orientation * kDegPerRad);
      r.set_id(static_cast<std::uint32_t>(pl.id));
      r.set_yellowteam(pl.team == Team::kYellow);
      r.set_turnon(true);
    }
    if (p.ball) {
      grSim_BallReplacement& b = *rep.mutable_ball();
      b.set_x(p.ball->x / kMmPerM);
      b.set_y(p.ball->y / kMmPerM);
      b.set_vx(0.0);
      b.set_vy(0.0);
    }
  }
  return bytes_of(m);
}

// --- the league's simulation protocol -------------------------------------------

namespace {

Team team_of(const RobotId& id, std::string_view message) {
  if (id.team() == YELLOW) return Team::kYellow;
  if (id.team() == BLUE) return Team::kBlue;
  throw ProtocolError(fmt::format("a {} with a robot of no team (RobotId.team {})", message, static_cast<int>(id.team())));
}

void put_id(RobotId& to, Team team, int id) {
  to.set_id(static_cast<std::uint32_t>(id));
  to.set_team(team == Team::kYellow ? YELLOW : BLUE);
}

template <class Errors>
std::vector<SimulatorError> errors_of(const Errors& list) {
  std::vector<SimulatorError> out;
  for (const ::SimulatorError& e : list) out.push_back({e.code(), e.message()});
  return out;
}

template <class Errors>
void put_errors(Errors& to, const std::vector<SimulatorError>& errors) {
  for (const SimulatorError& e : errors) {
    ::SimulatorError& m = *to.Add();
    m.set_code(e.code);
    m.set_message(e.message);
  }
}

}  // namespace

RobotControl parse_robot_control(std::string_view datagram) {
  const auto m = parse<::RobotControl>(datagram, "RobotControl");
  RobotControl p;
  for (const ::RobotCommand& c : m.robot_commands()) {
    RobotCommand r;
    r.id = static_cast<int>(c.id());
    if (c.has_move_command()) {
      if (!c.move_command().has_local_velocity())
        throw ProtocolError(fmt::format("RobotControl: robot {}: a move command other than local_velocity "
                                        "(wheel or global velocities are not read)", c.id()));
      const MoveLocalVelocity& v = c.move_command().local_velocity();
      r.tangent = v.forward() * kMmPerM;
      r.normal = v.left() * kMmPerM;
      r.angular = v.angular();
    }
    p.commands.push_back(r);
  }
  return p;
}

std::string serialize(const RobotControl& p) {
  ::RobotControl m;
  for (const RobotCommand& r : p.commands) {
    ::RobotCommand& c = *m.add_robot_commands();
    c.set_id(static_cast<std::uint32_t>(r.id));
    MoveLocalVelocity& v = *c.mutable_move_command()->mutable_local_velocity();
    v.set_forward(static_cast<float>(r.tangent / kMmPerM));
    v.set_left(static_cast<float>(r.normal / kMmPerM));
    v.set_angular(static_cast<float>(r.angular));
  }
  return bytes_of(m);
}

RobotControlResponse parse_robot_control_response(std::string_view datagram) {
  const auto m = parse<::RobotControlResponse>(datagram, "RobotControlResponse");
  RobotControlResponse p;
  p.errors = errors_of(m.errors());
  for (const ::RobotFeedback& f : m.feedback()) {
    RobotFeedback r;
    r.team = team_of(f.id(), "RobotControlResponse");
    r.id = static_cast<int>(f.id().id());
    if (f.has_dribbler_ball_contact()) r.ball_contact = f.dribbler_ball_contact();
    p.feedback.push_back(r);
  }
  return p;
}

std::string serialize(const RobotControlResponse& p) {
  ::RobotControlResponse m;
  put_errors(*m.mutable_errors(), p.errors);
  for (const RobotFeedback& r : p.feedback) {
    ::RobotFeedback& f = *m.add_feedback();
    put_id(*f.mutable_id(), r.team, r.id);
    if (r.ball_contact) f.set_dribbler_ball_contact(*r.ball_contact);
  }
  return bytes_of(m);
}

SimulatorCommand parse_simulator_command(std::string_view datagram) {
  const auto m = parse<::SimulatorCommand>(datagram, "SimulatorCommand");
  SimulatorCommand p;
  if (!m.has_control()) return p;
  for (const TeleportRobot& t : m.control().teleport_robot()) {
    if (!t.has_x() || !t.has_y())
      throw ProtocolError(fmt::format("SimulatorCommand: teleport_robot {}: x and y are needed (keepout's world "
                                      "moves a robot only to a place)", t.id().id()));
    p.teleports.push_back({team_of(t.id(), "SimulatorCommand"), static_cast<int>(t.id().id()),
                           Vec2{t.x() * kMmPerM, t.y() * kMmPerM}, t.has_orientation() ? t.orientation() : 0.0});
  }
  if (m.control().has_teleport_ball()) {
    const TeleportBall& b = m.control().teleport_ball();
    p.ball = Vec2{b.x() * kMmPerM, b.y() * kMmPerM};
  }
  return p;
}

std::string serialize(const SimulatorCommand& p) {
  ::SimulatorCommand m;
  SimulatorControl& c = *m.mutable_control();
  for (const Placement& pl : p.teleports) {
    TeleportRobot& t = *c.add_teleport_robot();
    put_id(*t.mutable_id(), pl.team, pl.id);
    t.set_x(static_cast<float>(pl.pos.x / kMmPerM));
    t.set_y(static_cast<float>(pl.pos.y / kMmPerM));
    t.set_orientation(static_cast<float>(pl.orientation));
    t.set_v_x(0.0f);
    t.set_v_y(0.0f);
    t.set_v_angular(0.0f);
  }
  if (p.ball) {
    TeleportBall& b = *c.mutable_teleport_ball();
    b.set_x(static_cast<float>(p.ball->x / kMmPerM));
    b.set_y(static_cast<float>(p.ball->y / kMmPerM));
    b.set_z(0.0f);
    b.set_vx(0.0f);
    b.set_vy(0.0f);
    b.set_vz(0.0f);
  }
  return bytes_of(m);
}

SimulatorResponse parse_simulator_response(std::string_view datagram) {
  const auto m = parse<::SimulatorResponse>(datagram, "SimulatorResponse");
  return {errors_of(m.errors())};
}

std::string serialize(const SimulatorResponse& p) {
  ::SimulatorResponse m;
  put_errors(*m.mutable_errors(), p.errors);
  return bytes_of(m);
}

}  // namespace keepout::ssl
