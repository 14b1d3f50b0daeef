#include "keepout/robot.h"

#include <cmath>
#include <deque>

#include <fcntl.h>
#include <stdlib.h>
#include <unistd.h>

#include <fmt/format.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace keepout::robot {
namespace {

using nxt::Command;
using nxt::Value;
using ::testing::HasSubstr;

BrickOptions fast() {
  BrickOptions o;
  o.pace = Millis{1};
  o.reply_timeout = Millis{500};
  return o;
}

// a real Brick over a real pseudo-terminal to a simulated brick
TEST(SimulatedBrick, AnswersOverAPseudoTerminalLikeABrick) {
  SimBrick sim(DriveConfig{}, Pose{{1000, 1000}, 0});
  PtyBrick pty(sim);
  {
    Brick brick([&] { return open_serial(pty.slave_path()); }, fast());
    EXPECT_EQ(brick.battery_millivolts(), 7900);
    brick.set_power(1, 60);
    brick.set_power(2, 60);
    // no-reply commands: wait until the brick has read them
    (void)brick.call(Command::kKeepAlive);
    EXPECT_EQ(sim.powers().left, 60);
    EXPECT_EQ(sim.powers().right, 60);
    sim.advance(1.0);
    const auto st = brick.call(Command::kGetOutputState, {{"port", Value::of(1)}});
    EXPECT_EQ(nxt::find(st, "power")->integer, 60);
    // 60% of 160 rpm for a second: 576 degrees
    EXPECT_EQ(nxt::find(st, "tacho_count")->integer, 576);
    EXPECT_NEAR(sim.pose().pos.x, 1000 + 0.6 * DriveConfig{}.max_wheel_speed_mm_s(), 1e-6);
    // error replies become named errors
    try {
      (void)brick.call(Command::kMessageRead,
                       {{"remote_inbox", Value::of(10)}, {"local_inbox", Value::of(0)}, {"remove", Value::of(1)}});
      ADD_FAILURE();
    } catch (const nxt::ProtocolError& e) {
      EXPECT_EQ(e.name(), "NoActiveProgramError");
    }
    (void)brick.call(Command::kStartProgram, {{"name", Value::of_bytes("keepout.rxe")}});
    (void)brick.call(Command::kMessageWrite, {{"inbox", Value::of(3)}, {"message", Value::of_bytes("GO")}});
    const auto m = brick.call(Command::kMessageRead,
                              {{"remote_inbox", Value::of(3)}, {"local_inbox", Value::of(0)}, {"remove", Value::of(1)}});
    EXPECT_EQ(nxt::find(m, "message")->bytes, std::string("GO\0", 3));
    EXPECT_THROW((void)brick.call(Command::kMessageRead, {{"remote_inbox", Value::of(3)},
                                                          {"local_inbox", Value::of(0)},
                                                          {"remove", Value::of(1)}}),
                 nxt::ProtocolError);
    EXPECT_THROW((void)brick.call(Command::kStartProgram, {{"name", Value::of_bytes("missing.rxe")}}),
                 nxt::ProtocolError);
    EXPECT_EQ(brick.reconnects(), 0);
  }
  // the Brick stopped every motor when it went: its last telegrams need no
  // reply, and the pseudo-terminal's brick reads them on its own thread, so
  // wait until both motors are stopped (60 s: a bound only against a hang)
  for (int i = 0; i < 12000 && (sim.powers().left != 0 || sim.powers().right != 0); ++i)
    std::this_thread::sleep_for(Millis{5});
  EXPECT_EQ(sim.powers().left, 0);
  EXPECT_EQ(sim.powers().right, 0);
}

TEST(SimulatedBrick, RefusesWhatTheFirmwareRefuses) {
  SimBrick sim(DriveConfig{}, Pose{});
  EXPECT_EQ(nxt::to_hex(sim.handle(nxt::Bytes{0x00, 0x7f})), "027fbe");      // unknown opcode
  EXPECT_EQ(nxt::to_hex(sim.handle(nxt::Bytes{0x00, 0x06})), "0206bf");      // GETOUTPUTSTATE without a port
  EXPECT_EQ(nxt::to_hex(sim.handle(nxt::Bytes{0x00, 0x06, 0x07})), "0206c0");  // no port 7
  EXPECT_TRUE(sim.handle(nxt::Bytes{0x80, 0x03, 0xb8, 0x01, 0xf4, 0x01}).empty());  // PLAYTONE, no reply
  EXPECT_EQ(nxt::to_hex(sim.handle(nxt::encode(Command::kLsRead, {{"port", Value::of(0)}}))), "0210e0");
}

// an in-memory link that fails on demand and records when it was written
class FlakyLink : public Link {
 public:
  struct Shared {
    int fail_writes = 0;
    std::vector<std::chrono::steady_clock::time_point> writes;
    SimBrick* brick = nullptr;
  };
  explicit FlakyLink(Shared& s) : s_(s) {}
  void write(std::span<const std::uint8_t> b) override {
    if (s_.fail_writes > 0) {
      --s_.fail_writes;
      throw LinkError("flaky: dropped");
    }
    s_.writes.push_back(std::chrono::steady_clock::now());
    const nxt::Bytes reply = s_.brick->handle(nxt::unframe(b));
    if (!reply.empty()) {
      const nxt::Bytes f = nxt::frame(reply);
      pending_.insert(pending_.end(), f.begin(), f.end());
    }
  }
  void read(std::span<std::uint8_t> out, Millis timeout) override {
    if (pending_.size() < out.size()) throw LinkError(fmt::format("flaky: no reply within {} ms", timeout.count()));
    for (auto& b : out) {
      b = pending_.front();
      pending_.pop_front();
    }
  }
  std::string name() const override { return "flaky"; }

 private:
  Shared& s_;
  std::deque<std::uint8_t> pending_;
};

TEST(Brick, ReconnectsAndResendsWhenTheLinkDrops) {
  SimBrick sim(DriveConfig{}, Pose{});
  FlakyLink::Shared s;
  s.brick = &sim;
  s.fail_writes = 2;
  Brick brick([&] { return std::make_unique<FlakyLink>(s); }, fast());
  EXPECT_EQ(brick.battery_millivolts(), 7900);
  EXPECT_EQ(brick.reconnects(), 2);
  s.fail_writes = 5;  // more than the retries
  try {
    (void)brick.battery_millivolts();
    ADD_FAILURE();
  } catch (const LinkError& e) {
    EXPECT_THAT(e.what(), HasSubstr("gave up after 3 tries"));
  }
}

TEST(Brick, WaitsThePaceBetweenTelegrams) {
  SimBrick sim(DriveConfig{}, Pose{});
  FlakyLink::Shared s;
  s.brick = &sim;
  BrickOptions o;
  o.pace = Millis{30};
  Brick brick([&] { return std::make_unique<FlakyLink>(s); }, o);
  brick.set_power(1, 50);  // no reply
  brick.set_power(2, 50);
  (void)brick.battery_millivolts();  // a reply
  brick.set_power(1, 0);
  ASSERT_EQ(s.writes.size(), 4u);
  // a lower bound: a loaded machine only makes the gaps longer
  for (std::size_t i = 1; i < s.writes.size(); ++i)
    EXPECT_GE(s.writes[i] - s.writes[i - 1], Millis{30}) << i;
}

TEST(Brick, TimesOutWhenNoBrickAnswers) {
  // a pseudo-terminal nobody answers on
  const int master = ::posix_openpt(O_RDWR | O_NOCTTY);
  ASSERT_GE(master, 0);
  ASSERT_EQ(::grantpt(master), 0);
  ASSERT_EQ(::unlockpt(master), 0);
  const std::string slave = ::ptsname(master);
  auto o = fast();
  o.reply_timeout = Millis{50};
  o.retries = 1;
  {
    Brick brick([&] { return open_serial(slave); }, o);
    try {
      (void)brick.battery_millivolts();
      ADD_FAILURE();
    } catch (const LinkError& e) {
      EXPECT_THAT(e.what(), HasSubstr(slave + ": no reply within 50 ms"));
      EXPECT_THAT(e.what(), HasSubstr("gave up after 2 tries"));
    }
  }
  ::close(master);
  Brick gone([]() -> std::unique_ptr<Link> { return open_serial("/nonexistent/rfcomm0"); }, o);
  try {
    (void)gone.battery_millivolts();
    ADD_FAILURE();
  } catch (const LinkError& e) {
    EXPECT_THAT(e.what(), HasSubstr("/nonexistent/rfcomm0: cannot open"));
  }
}

TEST(Brick, RfcommAddressesAreChecked) {
  try {
    (void)open_rfcomm("00:16:53");
    ADD_FAILURE();
  } catch (const LinkError& e) {
    // with BlueZ: the address is refused; without: it says how to get BlueZ
    EXPECT_THAT(e.what(), HasSubstr("00:16:53"));
    EXPECT_THAT(e.what(), have_bluetooth() ? HasSubstr("expected six hex pairs") : HasSubstr("without BlueZ"));
  }
}

TEST(Drive, TurnsTowardsThePointAndArrives) {
  const DriveConfig c;
  const Pose p{{0, 0}, 0};
  const auto ahead = drive_to(c, p, {500, 0}, 1000);
  EXPECT_EQ(ahead.left, ahead.right);
  EXPECT_GT(ahead.left, 50);
  const auto left = drive_to(c, p, {500, 300}, 1000);
  EXPECT_GT(left.right, left.left);
  const auto behind = drive_to(c, p, {-500, 10}, 1000);
  EXPECT_EQ(behind.left, -behind.right);
  EXPECT_LT(behind.left, 0);  // spins anticlockwise towards +y side
  EXPECT_EQ(drive_to(c, p, {10, 0}, 1000).left, 0);
  DriveConfig r = c;
  r.reverse = true;
  EXPECT_EQ(drive_to(r, p, {500, 0}, 1000).left, -ahead.left);
  // closed loop: from any heading it gets there
  for (int k = 0; k < 8; ++k) {
    Pose q{{0, 0}, k * kPi / 4};
    const Vec2 goal{800, -400};
    for (int i = 0; i < 1000 && distance(q.pos, goal) > c.arrive_mm; ++i) move(c, drive_to(c, q, goal, 400), 0.01, q);
    EXPECT_LE(distance(q.pos, goal), c.arrive_mm + 1) << k;
  }
  DriveConfig bad = c;
  bad.left_port = bad.right_port;
  EXPECT_THROW(validate(bad), std::invalid_argument);
}

}  // namespace
}  // namespace keepout::robot

namespace keepout::robot {
namespace {

// following a reference robot: its velocity plus the gain times the distance
// to it, at most the top speed
TEST(Drive, FollowsAReferenceRobot) {
  DriveConfig c;
  c.follow_gain = 4.0;
  const Vec2 v = follow_velocity(c, {0, 0}, Reference{{100, 0}, {0, 500}}, 1500);
  EXPECT_NEAR(v.x, 400, 1e-9);
  EXPECT_NEAR(v.y, 500, 1e-9);
  const Vec2 capped = follow_velocity(c, {0, 0}, Reference{{0, 0}, {3000, 0}}, 1500);
  EXPECT_NEAR(capped.x, 1500, 1e-9);
  // on a differential drive: ahead, both wheels forward alike; behind, a turn on the spot
  const WheelPowers ahead = velocity_powers(c, Pose{{0, 0}, 0.0}, {300, 0});
  EXPECT_GT(ahead.left, 0);
  EXPECT_EQ(ahead.left, ahead.right);
  const WheelPowers behind = velocity_powers(c, Pose{{0, 0}, 0.0}, {-300, 0.1});
  EXPECT_EQ(behind.left, -behind.right);
  EXPECT_NE(behind.left, 0);
  // slower than the car's stand-still share (5% of 469 mm/s): it stands
  const WheelPowers still = velocity_powers(c, Pose{{0, 0}, 0.0}, {20, 5});
  EXPECT_EQ(still.left, 0);
  EXPECT_EQ(still.right, 0);
  EXPECT_NE(velocity_powers(c, Pose{{0, 0}, 0.0}, {30, 5}).left, 0);
}

// a holonomic robot that turns while its command holds (as the simulated SSL
// world and grSim apply a local velocity until the next command) drives the
// velocity asked on average when the command is given in the frame it has half
// way through; given in its frame when sent, the mean velocity is turned by
// half the rotation: 1,500 mm/s turning at 4 rad/s for 1/60 s is 50 mm/s off
TEST(Drive, AHolonomicRobotThatTurnsDrivesTheVelocityAsked) {
  DriveConfig c;
  c.turn_gain = 100.0;  // turns at the limit, 4 rad/s
  const Pose pose{{0, 0}, 0.3};
  const Vec2 asked{0, 1500};
  const Vec2 face{-1000, 10};  // far to its left: a full-speed turn
  const double hold = 1.0 / 60;
  // the field velocity averaged over the hold, the robot turning at h.angular
  const auto mean_velocity = [&](const HolonomicCommand& h) {
    Vec2 sum;
    constexpr int kSteps = 1000;
    for (int k = 0; k < kSteps; ++k) {
      const double heading = pose.heading + h.angular * hold * (k + 0.5) / kSteps;
      const Vec2 fwd{std::cos(heading), std::sin(heading)}, left{-fwd.y, fwd.x};
      sum += fwd * h.tangent + left * h.normal;
    }
    return sum * (1.0 / kSteps);
  };
  const HolonomicCommand now = holonomic_velocity(c, pose, asked, face, 4.0);
  const HolonomicCommand mid = holonomic_velocity(c, pose, asked, face, 4.0, hold);
  ASSERT_DOUBLE_EQ(now.angular, 4.0);
  ASSERT_DOUBLE_EQ(mid.angular, 4.0);
  EXPECT_NEAR(distance(mean_velocity(now), asked), 1500 * 4.0 * hold / 2, 1.0);  // 50 mm/s off
  // what is left is second order: the mean of a turning vector is shorter by θ²/24 (0.28 mm/s)
  EXPECT_LT(distance(mean_velocity(mid), asked), 0.5);
  // not turning, the hold changes nothing
  const HolonomicCommand straight = holonomic_velocity(c, Pose{{0, 0}, kPi / 2}, asked, {0, 1000}, 4.0, hold);
  EXPECT_NEAR(straight.tangent, 1500, 1e-9);
  EXPECT_NEAR(straight.normal, 0, 1e-9);
}

// one car: the robot loop's controller (velocity_powers) driving the simulated
// NXT car (move) is the simulator's car (car_steer, car_wheel_limit, car_move)
// with the rig's keys, up to the motors' whole powers (1% of 469 mm/s)
TEST(Drive, TheRigsCarIsTheSimulatorsCar) {
  const DriveConfig c;
  const CarConfig car = c.car();
  EXPECT_NEAR(car.wheel_speed_mm_s, 469.0, 0.5);  // the game's default robots.wheel_speed_mm_s
  EXPECT_EQ(car.turn_gain_per_s, CarConfig{}.turn_gain_per_s);
  EXPECT_EQ(car.wheel_base_mm, CarConfig{}.wheel_base_mm);
  for (const Vec2 wanted : {Vec2{300, 0}, Vec2{150, 260}, Vec2{-300, 100}, Vec2{0, -1000}, Vec2{10, 10}}) {
    Pose rig{{0, 0}, 0.3};
    Vec2 pos{0, 0};
    double heading = 0.3;
    for (int i = 0; i < 100; ++i) {  // 1 s in 10 ms steps
      move(c, velocity_powers(c, rig, wanted), 0.01, rig);
      car_move(car_wheel_limit(car, car_steer(car, heading, wanted)), 0.01, pos, heading);
    }
    EXPECT_LT(distance(rig.pos, pos), 6.0) << wanted.x << ", " << wanted.y;
    EXPECT_LT(std::abs(wrap_angle(rig.heading - heading)), 0.02) << wanted.x << ", " << wanted.y;
  }
}

// the walls and the zone kept as a robot that cannot stop at once must keep
// them: the part of the velocity towards them cut to what lets it stop there
TEST(Drive, BrakesForTheWallsAndTheZone) {
  const SimConfig game;  // zone 300 mm at (1400, 1150), robots 90 mm
  const Vec2 t = game.target();
  const double keep = game.zone_radius_mm + game.robot_radius_mm;
  // a defender 100 mm from the zone's edge, heading straight in at 1,000 mm/s
  const Vec2 d = t + Vec2{0, -(keep + 100)};
  const Vec2 v = brake_for_rules(game, Role::kDefender, d, {0, 1000}, 3000, 0.0);
  EXPECT_NEAR(v.y, std::sqrt(2 * 3000 * 100.0), 1e-9);
  // with a delay the room shrinks by what it covers meanwhile
  EXPECT_LT(brake_for_rules(game, Role::kDefender, d, {0, 1000}, 3000, 0.03).y, v.y);
  // on the edge it may not go in at all, and sliding along it is free
  const Vec2 edge = t + Vec2{0, -keep};
  EXPECT_NEAR(brake_for_rules(game, Role::kDefender, edge, {0, 500}, 3000, 0.0).y, 0.0, 1e-9);
  EXPECT_NEAR(brake_for_rules(game, Role::kDefender, edge, {700, 0}, 3000, 0.0).x, 700.0, 1e-9);
  // an attacker, and a defender in a game that lets it in, are not held back
  EXPECT_NEAR(brake_for_rules(game, Role::kAttacker, d, {0, 1000}, 3000, 0.0).y, 1000.0, 1e-9);
  SimConfig open = game;
  open.defender_may_enter_zone = true;
  EXPECT_NEAR(brake_for_rules(open, Role::kDefender, d, {0, 1000}, 3000, 0.0).y, 1000.0, 1e-9);
  // a wall: 50 mm of room towards the left wall, at 1,500 mm/s
  const Vec2 w = brake_for_rules(game, Role::kAttacker, {game.robot_radius_mm + 50, 600}, {-1500, 200}, 3000, 0.0);
  EXPECT_NEAR(w.x, -std::sqrt(2 * 3000 * 50.0), 1e-9);
  EXPECT_NEAR(w.y, 200.0, 1e-9);
}

}  // namespace
}  // namespace keepout::robot
