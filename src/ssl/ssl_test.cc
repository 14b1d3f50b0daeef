#include <algorithm>
#include <chrono>
#include <fstream>
#include <limits>
#include <map>
#include <set>
#include <string>
#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "keepout/nxt.h"
#include "keepout/ssl.h"
#include "keepout/ssl_json.h"

namespace keepout::ssl {
namespace {

using ::testing::HasSubstr;

nlohmann::ordered_json vectors(const char* group) {
  std::ifstream in(std::string(KEEPOUT_SOURCE_DIR) + "/tests/data/robot_protocol_vectors.json");
  EXPECT_TRUE(in) << "tests/data/robot_protocol_vectors.json not found in the checkout";
  return nlohmann::ordered_json::parse(in)[group]["vectors"];
}

std::string bytes(const nlohmann::ordered_json& v) {
  const nxt::Bytes b = nxt::from_hex(v["hex"].get<std::string>());
  return {b.begin(), b.end()};
}

// every vector: its fields encode to its bytes, and its bytes decode to its
// fields, in the same order and with the same float32 values
TEST(SslVectors, EveryPacketEncodesAndDecodesByteExact) {
  int n = 0;
  for (const char* group : {"ssl_vision", "grsim"}) {
    const auto all = vectors(group);
    ASSERT_FALSE(all.empty()) << group;
    for (const auto& v : all) {
      const std::string message = v["message"].get<std::string>();
      EXPECT_EQ(nxt::to_hex(encode_fields(message, v["fields"])), v["hex"].get<std::string>()) << v["id"];
      EXPECT_EQ(decode_fields(message, bytes(v)).dump(), v["fields"].dump()) << v["id"];
      ++n;
    }
  }
  EXPECT_EQ(n, 26);
}

TEST(SslVectors, TypedPacketsReadTheVectors) {
  // sslv-006: a detection from camera 0 with three yellow and three blue robots and a ball
  for (const auto& v : vectors("ssl_vision")) {
    const VisionPacket p = parse_vision(bytes(v));
    const auto& f = v["fields"];
    ASSERT_EQ(p.detection.has_value(), f.contains("detection")) << v["id"];
    ASSERT_EQ(p.field.has_value(), f.contains("geometry")) << v["id"];
    if (p.field) {
      EXPECT_EQ(p.field->length, f["geometry"]["field"]["field_length"].get<double>());
      EXPECT_EQ(p.field->width, f["geometry"]["field"]["field_width"].get<double>());
    }
    if (!p.detection) continue;
    const auto& d = f["detection"];
    EXPECT_EQ(p.detection->camera_id, d["camera_id"].get<std::uint32_t>());
    EXPECT_EQ(p.detection->t_capture, d["t_capture"].get<double>());
    std::size_t k = 0;
    for (const char* team : {"robots_yellow", "robots_blue"}) {
      if (!d.contains(team)) continue;
      for (const auto& r : d[team]) {
        if (!r.contains("robot_id")) continue;  // unidentified: not a robot of anyone's
        ASSERT_LT(k, p.detection->robots.size()) << v["id"];
        const RobotSeen& s = p.detection->robots[k++];
        EXPECT_EQ(s.team, std::string(team) == "robots_yellow" ? Team::kYellow : Team::kBlue);
        EXPECT_EQ(s.id, r["robot_id"].get<int>());
        EXPECT_EQ(s.pos.x, r["x"].get<double>());
        EXPECT_EQ(s.pos.y, r["y"].get<double>());
        EXPECT_EQ(s.orientation.has_value(), r.contains("orientation"));
      }
    }
    EXPECT_EQ(k, p.detection->robots.size()) << v["id"];
  }
  // grsim-003: yellow robot 1 at veltangent -1.5 m/s, velnormal 0.5 m/s, velangular -2 rad/s
  for (const auto& v : vectors("grsim")) {
    if (v["id"] != "grsim-003") continue;
    const GrSimPacket p = parse_grsim(bytes(v));
    ASSERT_TRUE(p.team.has_value());
    EXPECT_EQ(*p.team, Team::kYellow);
    ASSERT_EQ(p.commands.size(), 1u);
    EXPECT_EQ(p.commands[0].id, 1);
    EXPECT_DOUBLE_EQ(p.commands[0].tangent, -1500.0);
    EXPECT_DOUBLE_EQ(p.commands[0].normal, 500.0);
    EXPECT_DOUBLE_EQ(p.commands[0].angular, -2.0);
  }
}

// the league's simulation protocol, against vectors Python's protobuf made
// from the same .proto files (scripts/ssl_simulation_vectors.py). sim-000 by
// hand, from the protocol's public field numbers: 0a 15 RobotControl.robot_commands
// (21 bytes): 08 00 id 0; 12 11 move_command: 12 0f local_velocity: 0d 0000c03f
// forward 1.5, 15 000080be left -0.25, 1d 00000040 angular 2
nlohmann::ordered_json simulation_vectors() {
  std::ifstream in(std::string(KEEPOUT_SOURCE_DIR) + "/tests/data/ssl_simulation_vectors.json");
  EXPECT_TRUE(in) << "tests/data/ssl_simulation_vectors.json not found in the checkout";
  return nlohmann::ordered_json::parse(in)["ssl_simulation"]["vectors"];
}

TEST(SslVectors, TheSimulationProtocolEncodesAndDecodesByteExact) {
  std::map<std::string, nlohmann::ordered_json> by_id;
  for (const auto& v : simulation_vectors()) {
    const std::string message = v["message"].get<std::string>();
    EXPECT_EQ(nxt::to_hex(encode_fields(message, v["fields"])), v["hex"].get<std::string>()) << v["id"];
    EXPECT_EQ(decode_fields(message, bytes(v)).dump(), v["fields"].dump()) << v["id"];
    by_id[v["id"].get<std::string>()] = v;
  }
  ASSERT_EQ(by_id.size(), 12u);
  EXPECT_EQ(by_id["sim-000"]["hex"], "0a1508001211120f0d0000c03f15000080be1d00000040");
  // keepout's own structs: what the rig sends is the vectors' bytes
  RobotControl rc;
  rc.commands.push_back({0, 1500.0, -250.0, 2.0});
  EXPECT_EQ(nxt::to_hex(serialize(rc)), by_id["sim-000"]["hex"].get<std::string>());
  const RobotControl two = parse_robot_control(bytes(by_id["sim-001"]));
  ASSERT_EQ(two.commands.size(), 2u);
  EXPECT_EQ(two.commands[1].id, 15);
  EXPECT_DOUBLE_EQ(two.commands[1].tangent, static_cast<double>(-0.9f) * 1000.0);
  EXPECT_DOUBLE_EQ(two.commands[1].angular, -4.0);
  EXPECT_THAT([&] { (void)parse_robot_control(bytes(by_id["sim-002"])); },
              testing::ThrowsMessage<ProtocolError>(HasSubstr("a move command other than local_velocity")));
  EXPECT_EQ(parse_robot_control(bytes(by_id["sim-003"])).commands.at(0).tangent, 0.0);  // no move: still
  const RobotControlResponse fb = parse_robot_control_response(bytes(by_id["sim-005"]));
  ASSERT_EQ(fb.feedback.size(), 2u);
  EXPECT_EQ(fb.feedback[1].team, Team::kYellow);
  EXPECT_EQ(fb.feedback[1].id, 1);
  EXPECT_EQ(fb.feedback[1].ball_contact, true);
  EXPECT_EQ(nxt::to_hex(serialize(fb)), by_id["sim-005"]["hex"].get<std::string>());
  const RobotControlResponse err = parse_robot_control_response(bytes(by_id["sim-006"]));
  ASSERT_EQ(err.errors.size(), 1u);
  EXPECT_EQ(err.errors[0].code, "UNSUPPORTED");
  SimulatorCommand sc;
  sc.teleports.push_back({Team::kYellow, 0, {-1250.0, 500.0}, kPi / 2});
  sc.teleports.push_back({Team::kBlue, 0, {750.0, -400.0}, -3.0});
  EXPECT_EQ(nxt::to_hex(serialize(sc)), by_id["sim-007"]["hex"].get<std::string>());
  const SimulatorCommand back = parse_simulator_command(bytes(by_id["sim-007"]));
  ASSERT_EQ(back.teleports.size(), 2u);
  EXPECT_EQ(back.teleports[1].team, Team::kBlue);
  EXPECT_NEAR(back.teleports[1].pos.y, -400.0, 1e-3);
  EXPECT_FALSE(back.ball.has_value());
  const SimulatorCommand ball = parse_simulator_command(bytes(by_id["sim-008"]));
  ASSERT_TRUE(ball.ball.has_value());
  EXPECT_NEAR(ball.ball->y, 100.0, 1e-3);
  EXPECT_EQ(parse_simulator_response(bytes(by_id["sim-011"])).errors.at(0).message, "teleport of an unknown robot");
  EXPECT_EQ(nxt::to_hex(serialize(SimulatorResponse{})), by_id["sim-010"]["hex"].get<std::string>());
}

TEST(SslPackets, RoundTripInKeepoutsUnits) {
  GrSimPacket g;
  g.team = Team::kBlue;
  g.timestamp = 2.5;
  g.commands = {{3, 250.0, -125.0, 1.5}};
  g.placements = {{Team::kYellow, 7, Vec2{-1500.0, 250.0}, kPi / 2}};
  g.ball = Vec2{100.0, -200.0};
  const GrSimPacket back = parse_grsim(serialize(g));
  ASSERT_TRUE(back.team.has_value());
  EXPECT_EQ(*back.team, Team::kBlue);
  ASSERT_EQ(back.commands.size(), 1u);
  EXPECT_NEAR(back.commands[0].tangent, 250.0, 1e-3);  // a float on the wire, in m/s
  EXPECT_NEAR(back.commands[0].normal, -125.0, 1e-3);
  ASSERT_EQ(back.placements.size(), 1u);
  EXPECT_DOUBLE_EQ(back.placements[0].pos.x, -1500.0);
  EXPECT_NEAR(back.placements[0].orientation, kPi / 2, 1e-12);  // degrees on the wire
  ASSERT_TRUE(back.ball.has_value());
  EXPECT_DOUBLE_EQ(back.ball->y, -200.0);
  // what grSim reads: m/s and degrees
  const auto fields = decode_fields("grSim_Packet", serialize(g));
  EXPECT_DOUBLE_EQ(fields["commands"]["robot_commands"][0]["veltangent"].get<double>(), 0.25);
  EXPECT_DOUBLE_EQ(fields["replacement"]["robots"][0]["dir"].get<double>(), 90.0);
  EXPECT_DOUBLE_EQ(fields["replacement"]["robots"][0]["x"].get<double>(), -1.5);

  VisionPacket v;
  v.detection = DetectionFrame{};
  v.detection->camera_id = 2;
  v.detection->t_capture = 12.25;
  v.detection->robots = {{Team::kBlue, 4, Vec2{10.0, 20.0}, 0.5, 0.9}};
  v.field = FieldSize{9000, 6000, 300};
  const VisionPacket vb = parse_vision(serialize(v));
  ASSERT_TRUE(vb.detection && vb.field);
  EXPECT_EQ(vb.detection->camera_id, 2u);
  ASSERT_EQ(vb.detection->robots.size(), 1u);
  EXPECT_EQ(vb.detection->robots[0].id, 4);
  EXPECT_EQ(vb.detection->robots[0].team, Team::kBlue);
  EXPECT_EQ(vb.field->width, 6000.0);
}

TEST(SslPackets, BadFieldsAndBytesAreNamed) {
  auto error_of = [](auto f) {
    try {
      f();
    } catch (const FieldError& e) {
      return e.field() + ": " + e.what();
    }
    return std::string("no error");
  };
  EXPECT_THAT(error_of([] { (void)encode_fields("grSim_Packet", nlohmann::json::parse(R"({"commands": {"timestamp": 1}})")); }),
              HasSubstr("commands.isteamyellow: grSim_Packet: required field missing: commands.isteamyellow"));
  EXPECT_THAT(error_of([] {
                (void)encode_fields("SSL_WrapperPacket",
                                    nlohmann::json::parse(R"({"detection": {"frame_number": 1, "t_capture": 0, "t_sent": 0,
                                      "camera_id": 0, "robots_blue": [{"confidence": 1, "x": 0, "y": 0, "pixel_x": 0,
                                      "pixel_y": 0, "robot_id": -1}]}})"));
              }),
              HasSubstr("detection.robots_blue[0].robot_id: -1 is out of the field's range [0, 4294967295]"));
  EXPECT_THAT(error_of([] { (void)encode_fields("SSL_WrapperPacket", nlohmann::json::parse(R"({"detektion": {}})")); }),
              HasSubstr("detektion: SSL_WrapperPacket has no field \"detektion\"; its fields: detection, geometry, source"));
  EXPECT_THAT(error_of([] { (void)encode_fields("SSL_WrapperPacket", nlohmann::json::parse(R"({"source": "SSL_SOURCE_X"})")); }),
              HasSubstr("is not a value of SSL_Source"));
  EXPECT_THAT(error_of([] { (void)encode_fields("grSim_Packet", nlohmann::json::parse(R"({"replacement": {"ball": {"x": 1e300}}})")); }),
              HasSubstr("no error"));  // a double field takes any double
  EXPECT_THAT(error_of([] {
                (void)encode_fields("grSim_Packet", nlohmann::json::parse(R"({"commands": {"timestamp": 0, "isteamyellow": true,
                  "robot_commands": [{"id": 0, "kickspeedx": 1e39, "kickspeedz": 0, "veltangent": 0, "velnormal": 0,
                  "velangular": 0, "spinner": false, "wheelsspeed": false}]}})"));
              }),
              HasSubstr("commands.robot_commands[0].kickspeedx: 1e+39 is out of a float's range"));
  EXPECT_THAT(error_of([] { (void)decode_fields("grSim_Packet", std::string("\x0a\x05\x09\x00", 4)); }), HasSubstr("not a grSim_Packet"));
  EXPECT_THAT(error_of([] { (void)decode_fields("grSim_Packet", std::string("\x0a\x00", 2)); }),
              HasSubstr("required fields missing: commands.timestamp, commands.isteamyellow"));
  EXPECT_THROW((void)parse_vision("\xff\xff\xff"), ProtocolError);
  EXPECT_THROW((void)parse_grsim(std::string("\x0a\x00", 2)), ProtocolError);
}

TEST(SslUdp, EndpointsAndLoopbackDatagrams) {
  EXPECT_EQ(parse_endpoint("224.5.23.2:10020").port, 10020);
  EXPECT_TRUE(parse_endpoint("224.5.23.2:10020").multicast());
  EXPECT_FALSE(parse_endpoint("127.0.0.1:20011").multicast());
  EXPECT_THROW((void)parse_endpoint("localhost:10020"), std::invalid_argument);
  EXPECT_THROW((void)parse_endpoint("127.0.0.1:70000"), std::invalid_argument);
  EXPECT_THROW((void)parse_endpoint("127.0.0.1"), std::invalid_argument);
  UdpSocket listener(Endpoint{"127.0.0.1", 0});
  ASSERT_GT(listener.port(), 0);
  UdpSocket sender;
  sender.send({"127.0.0.1", listener.port()}, std::string("\x00hello", 6));
  const auto got = listener.receive(std::chrono::milliseconds(2000));
  ASSERT_TRUE(got.has_value());
  EXPECT_EQ(*got, std::string("\x00hello", 6));
  EXPECT_FALSE(listener.receive(std::chrono::milliseconds(10)).has_value());
  try {
    UdpSocket taken(Endpoint{"127.0.0.1", listener.port()});
    // SO_REUSEADDR lets a second unicast listener bind on Linux; that is fine
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("cannot listen"));
  }
}

// the simulated world: commands move a robot in its own frame within the
// limits, a replacement places it, and each camera reports what it sees.
// Judged by events, not by a window of time: the world runs on the wall clock,
// and a loaded machine can delay this thread's commands (a robot whose command
// is older than command_timeout_s stops), so the loop goes on until the robot
// has gone 500 mm and has been seen near its top speed (about 0.6 simulated
// seconds when nothing is late); the bound on its simulated time is only
// against a hang. The speeds are read off the frames (no noise): never above
// the top speed, whatever the command
TEST(SslSimWorld, MovesRobotsByCommandsAndReportsThemFromEveryCamera) {
  UdpSocket vision(Endpoint{"127.0.0.1", 0});
  SimWorldConfig c;
  c.time_scale = 4.0;
  c.noise_mm = 0.0;
  c.noise_rad = 0.0;
  c.miss_rate = 0.0;
  SimWorld world(c, {"127.0.0.1", vision.port()});
  UdpSocket out;
  GrSimPacket place;
  const Vec2 start{-1000.0, -1000.0};
  place.placements = {{Team::kBlue, 2, start, kPi / 2}};  // facing +y
  place.ball = Vec2{0, 0};
  out.send(world.commands_endpoint(), serialize(place));
  const auto placed = [&] {
    for (const auto& b : world.bodies())
      if (b.team == Team::kBlue && b.id == 2) return b.pos == start;
    return false;
  };
  for (int i = 0; i < 60000 && !placed(); ++i) std::this_thread::sleep_for(std::chrono::microseconds(100));
  ASSERT_TRUE(placed()) << "the replacement was not applied";
  // the frames from before it, still waiting on the socket, show the robot where it was
  bool geometry = false, ball = false;
  while (const auto d = vision.receive(std::chrono::milliseconds(0))) geometry |= parse_vision(*d).field.has_value();
  std::set<std::uint32_t> cameras;
  double top_seen = 0.0;
  Vec2 last = start;
  std::map<std::uint32_t, std::pair<double, Vec2>> seen;  // each camera's last sight of the robot
  const double t0 = world.time();
  // forward (+y) and sideways (normal: to its left, -x) commands
  while (last.y < start.y + 500.0 || top_seen < 1500.0) {
    GrSimPacket cmd;
    cmd.team = Team::kBlue;
    cmd.commands = {{2, 5000.0, 400.0, 0.0}};  // past the top speed: clamped to 2000 mm/s
    out.send(world.commands_endpoint(), serialize(cmd));
    const auto d = vision.receive(std::chrono::milliseconds(2000));
    ASSERT_TRUE(d.has_value()) << "the simulated world sent nothing";
    const VisionPacket p = parse_vision(*d);
    geometry |= p.field.has_value();
    if (!p.detection) continue;
    cameras.insert(p.detection->camera_id);
    ball |= !p.detection->balls.empty();
    for (const RobotSeen& r : p.detection->robots) {
      if (r.team != Team::kBlue || r.id != 2) continue;
      const double t = p.detection->t_capture;
      ASSERT_LT(t - t0, 60.0) << "the robot never went 500 mm near its top speed; last seen at (" << r.pos.x << ", "
                              << r.pos.y << "), top speed seen " << top_seen << " mm/s";
      if (const auto it = seen.find(p.detection->camera_id); it != seen.end() && t > it->second.first + 1e-9) {
        const double speed = norm(r.pos - it->second.second) / (t - it->second.first);
        EXPECT_LE(speed, c.max_speed_mm_s + 1e-6);
        top_seen = std::max(top_seen, speed);
      }
      seen[p.detection->camera_id] = {t, r.pos};
      last = r.pos;
    }
  }
  EXPECT_TRUE(geometry);
  EXPECT_TRUE(ball);
  EXPECT_EQ(cameras.size(), 4u);
  EXPECT_GT(world.packets_received(), 10);
  EXPECT_GT(last.y, start.y + 500.0);  // forward is +y after the placement
  EXPECT_LT(last.x, start.x);          // its left is -x
}

// --- VisionGate: untrusted detections -----------------------------------------

DetectionFrame at(double t, std::uint32_t camera = 0, Vec2 pos = {100, 200}) {
  DetectionFrame f;
  f.t_capture = t;
  f.camera_id = camera;
  f.robots.push_back({Team::kYellow, 0, pos, 0.5, 0.9});
  return f;
}

long refused(const VisionGate& g, Refusal r) { return g.refused()[static_cast<std::size_t>(r)]; }

// the league's simulation protocol: a teleport and a local velocity move the
// world's robot as grSim's replacement and command do, and each is answered to
// its sender (feedback of the commanded robot; an error for wheel velocities)
TEST(SslSimWorld, SpeaksTheLeaguesSimulationProtocol) {
  UdpSocket vision(Endpoint{"127.0.0.1", 0});
  SimWorldConfig c;
  c.time_scale = 4.0;
  SimWorld world(c, {"127.0.0.1", vision.port()});
  UdpSocket control, yellow;
  const auto body = [&] {
    for (const auto& b : world.bodies())
      if (b.team == Team::kYellow && b.id == 4) return b;
    return SimWorld::Body{};
  };
  SimulatorCommand t;
  t.teleports = {{Team::kYellow, 4, {500.0, -700.0}, 0.0}};  // facing +x
  control.send(world.simulation_endpoint(), serialize(t));
  const auto answer = control.receive(std::chrono::milliseconds(5000));
  ASSERT_TRUE(answer.has_value()) << "no SimulatorResponse";
  EXPECT_TRUE(parse_simulator_response(*answer).errors.empty());
  EXPECT_LT(distance(body().pos, Vec2{500.0, -700.0}), 0.01);  // applied before the answer (float32 metres)
  long feedback = 0;
  while (body().pos.x < 1000.0) {  // forward at 1 m/s: +x
    yellow.send(world.control_endpoint(Team::kYellow), serialize(RobotControl{{{4, 1000.0, 0.0, 0.0}}}));
    const auto r = yellow.receive(std::chrono::milliseconds(5000));
    ASSERT_TRUE(r.has_value()) << "no RobotControlResponse";
    const RobotControlResponse resp = parse_robot_control_response(*r);
    ASSERT_EQ(resp.feedback.size(), 1u);
    EXPECT_EQ(resp.feedback[0].id, 4);
    EXPECT_EQ(resp.feedback[0].team, Team::kYellow);
    ++feedback;
    ASSERT_LT(feedback, 100000) << "the robot never moved forward";
  }
  EXPECT_NEAR(body().pos.y, -700.0, 1.0);  // straight ahead, not sideways
  // a command the world cannot read is answered with an error, and moves nothing
  const std::string wheels = encode_fields(
      "RobotControl", nlohmann::json::parse(R"({"robot_commands": [{"id": 4, "move_command": {"wheel_velocity":
        {"front_right": 1, "back_right": 1, "back_left": 1, "front_left": 1}}}]})"));
  yellow.send(world.control_endpoint(Team::kYellow), wheels);
  const auto r = yellow.receive(std::chrono::milliseconds(5000));
  ASSERT_TRUE(r.has_value());
  const RobotControlResponse resp = parse_robot_control_response(*r);
  ASSERT_EQ(resp.errors.size(), 1u);
  EXPECT_THAT(resp.errors[0].message, HasSubstr("a move command other than local_velocity"));
}

TEST(VisionGate, FramesFarFromTheClockAreRefusedAndTheClockNeverGoesBack) {
  VisionGate g;
  const FieldSize field{9000, 6000, 300};
  double wall = 50.0;  // the receiver's clock; the sender's starts at 1000
  std::vector<double> clock;
  for (int k = 0; k < 120; ++k, wall += 1.0 / 60) {
    auto f = at(1000 + k / 60.0, static_cast<std::uint32_t>(k % 2));
    const auto t = g.admit(f, wall, field);
    ASSERT_TRUE(t) << k;
    clock.push_back(*t);
    // the hostile ones, among them
    for (double bad : {1e6, 1000 + k / 60.0 + 30, std::numeric_limits<double>::infinity(),
                       std::numeric_limits<double>::quiet_NaN(), 1000 + k / 60.0 - 50}) {
      auto h = at(bad);
      EXPECT_FALSE(g.admit(h, wall, field)) << bad;
    }
  }
  EXPECT_NEAR(clock.back(), 119 / 60.0, 1e-9);
  EXPECT_TRUE(std::is_sorted(clock.begin(), clock.end()));
  EXPECT_EQ(refused(g, Refusal::kTimeNotFinite), 240);
  EXPECT_EQ(g.used(), 120);
  // a camera's frame again, or older: refused; another camera's a little late: used, the clock stays
  auto again = at(1000 + 119 / 60.0, 1);
  EXPECT_FALSE(g.admit(again, wall, field));
  EXPECT_EQ(g.last_refusal(), Refusal::kTimeBeforeCamera);
  auto late = at(1000 + 118.5 / 60.0, 7);
  EXPECT_EQ(g.admit(late, wall, field), clock.back());
}

TEST(VisionGate, AFloodOfFramesAheadCannotRunTheClockFast) {
  VisionGate g;
  double sender = 0.0;
  for (int k = 0; k < 10000; ++k) {  // 10,000 frames in 1 s of wall time, each 0.4 s ahead of the last
    auto f = at(sender, static_cast<std::uint32_t>(k % 4));
    const auto t = g.admit(f, k * 1e-4, std::nullopt);
    if (t) sender = *t;  // the flood follows whatever the gate took
    sender += 0.4;
  }
  EXPECT_LT(g.clock(), 1.0 + 0.5 + 0.02);  // at most the wall time, max_jump_s, and 1% a second
}

// the vision source: any sender until it is locked (only the pinned host's
// when one is given), then the source alone and the cameras it had; its host
// from a new port once it has been quiet resync_s is the source restarted
TEST(VisionGate, TheSourceAndItsCamerasAreLockedAtCalibration) {
  const Endpoint vision{"10.0.0.5", 40000}, other{"10.0.0.9", 40000}, restarted{"10.0.0.5", 41234};
  VisionGate pinned;
  pinned.pin(Endpoint{"10.0.0.5", 0});  // ssl.vision_sender = "10.0.0.5"
  EXPECT_TRUE(pinned.admit_sender(vision, 0.0));
  EXPECT_FALSE(pinned.admit_sender(other, 0.0));
  EXPECT_EQ(refused(pinned, Refusal::kOtherSource), 1);

  VisionGate g;  // resync_s = 1
  EXPECT_TRUE(g.admit_sender(other, 0.0));  // before calibration: anyone
  g.lock_source(vision, 10.0);
  for (int k = 0; k < 10; ++k) {
    ASSERT_TRUE(g.admit_sender(vision, 10.0 + k * 0.01));
    DetectionFrame f = at(1.0 + k * 0.01, static_cast<std::uint32_t>(k % 2));  // cameras 0 and 1
    ASSERT_TRUE(g.admit(f, 10.0 + k * 0.01, std::nullopt));
  }
  g.lock_cameras();
  EXPECT_EQ(g.locked_cameras(), (std::vector<std::uint32_t>{0, 1}));
  EXPECT_FALSE(g.admit_sender(other, 10.2));
  EXPECT_FALSE(g.admit_sender(restarted, 10.5));  // the source spoke 0.41 s ago: not a restart
  EXPECT_EQ(refused(g, Refusal::kOtherSource), 2);
  auto third_camera = at(1.2, 2);
  EXPECT_FALSE(g.admit(third_camera, 10.2, std::nullopt));
  EXPECT_EQ(g.last_refusal(), Refusal::kUnknownCamera);
  auto camera_one = at(1.2, 1);
  EXPECT_TRUE(g.admit(camera_one, 10.2, std::nullopt));
  // the source quiet for 1 s: its host from a new port is followed
  EXPECT_TRUE(g.admit_sender(restarted, 11.2));
  EXPECT_EQ(g.relocks(), 1);
  ASSERT_TRUE(g.source().has_value());
  EXPECT_EQ(*g.source(), restarted);
  EXPECT_FALSE(g.admit_sender(vision, 11.21));  // the old port is another sender now
}

TEST(VisionGate, RobotsNotFiniteRefuseTheFrameAndRobotsOffTheFieldAreLeftOut) {
  VisionGate g;
  const FieldSize field{9000, 6000, 300};
  auto nan = at(1.0, 0, {std::numeric_limits<double>::quiet_NaN(), 0});
  EXPECT_FALSE(g.admit(nan, 0.0, field));
  EXPECT_EQ(g.last_refusal(), Refusal::kRobotNotFinite);
  auto f = at(1.0);
  f.robots.push_back({Team::kBlue, 3, {1e7, 0}, std::nullopt, 1.0});
  f.robots.push_back({Team::kBlue, 4, {4000, 3000}, std::nullopt, 1.0});  // on the boundary
  ASSERT_TRUE(g.admit(f, 0.0, field));
  ASSERT_EQ(f.robots.size(), 2u);
  EXPECT_EQ(f.robots[1].id, 4);
  EXPECT_EQ(refused(g, Refusal::kRobotOffField), 1);
}

// after a backlog (calibration drained frames that had waited), reanchor()
// sets the wall-clock expectation anew from the next frame that goes on from
// the clock. A forged frame far ahead that comes first does not take the
// clock: it used to, and the session then refused every real frame for
// resync_s (found by RobotLoop.ImplausibleVisionInputIsCountedNeverActedOn on
// a loaded machine, where calibration ended just before such a frame)
TEST(VisionGate, AfterABacklogTheClockIsReanchoredByARealFrameNotAForgedOne) {
  VisionGate g;
  // the sender started at wall 49.6; its first 0.4 s of frames are read at wall 50 at once
  const auto sender_at = [](double wall) { return 100.0 + (wall - 49.6); };
  for (int k = 0; k < 24; ++k) {
    DetectionFrame f = at(100.0 + k / 60.0);
    ASSERT_TRUE(g.admit(f, 50.0, std::nullopt)) << k;
  }
  const double before = g.clock();
  g.reanchor();
  DetectionFrame forged = at(sender_at(50.0) + 30.0);
  EXPECT_FALSE(g.admit(forged, 50.0, std::nullopt));
  EXPECT_EQ(g.last_refusal(), Refusal::kTimeJump);
  EXPECT_EQ(g.clock(), before);
  // the real frames go on from the clock, by the sender's time
  for (int j = 0; j < 60; ++j) {
    const double wall = 50.0 + j / 60.0;
    DetectionFrame f = at(sender_at(wall));
    const auto t = g.admit(f, wall, std::nullopt);
    ASSERT_TRUE(t) << j << ": " << name_in(kRefusalNames, g.last_refusal());
    EXPECT_NEAR(*t, 0.4 + j / 60.0, 1e-9);
  }
  // the expectation is the real one (wall 49.6 is session time 0), not the
  // backlog's (wall 50): a frame 0.45 s ahead of it is still used
  DetectionFrame ahead = at(sender_at(51.0) + 0.45);
  EXPECT_TRUE(g.admit(ahead, 51.0, std::nullopt));
  EXPECT_EQ(g.refused_total(), 1);
  EXPECT_EQ(g.resyncs(), 0);
}

TEST(VisionGate, ASenderWhoseClockJumpedAndStaysIsFollowedAfterResyncSeconds) {
  VisionGate g;
  double wall = 0.0;
  for (int k = 0; k < 60; ++k, wall += 1.0 / 60) {
    auto f = at(k / 60.0);
    ASSERT_TRUE(g.admit(f, wall, std::nullopt));
  }
  // vision restarted: its clock is at 5000 now, and goes on from there
  int refused_for = 0;
  std::optional<double> t;
  for (int k = 0; k < 120 && !t; ++k, wall += 1.0 / 60) {
    auto f = at(5000 + k / 60.0);
    t = g.admit(f, wall, std::nullopt);
    if (!t) ++refused_for;
  }
  ASSERT_TRUE(t);
  EXPECT_NEAR(refused_for / 60.0, 1.0, 0.05);  // resync_s
  EXPECT_NEAR(*t, wall, 0.05);                 // the clock went on from where it should be
  EXPECT_EQ(g.resyncs(), 1);
}

}  // namespace
}  // namespace keepout::ssl
