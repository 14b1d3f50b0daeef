// robots.toml and the sessions it describes: read, checked, refused with the place of the fault
#include "keepout/robot_loop.h"

#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

#include <fmt/format.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "keepout/stats.h"
#include "loop/loop_test_util.h"

namespace keepout::robot {
namespace {

using ::testing::HasSubstr;
using test::fresh_temp_path;
using test::rehearsal;
using test::session_error;

TEST(RobotLoop, BadSessionsAreRefused) {
  SessionConfig cfg;
  cfg.game = ConfigBuilder().build();
  cfg.max_speed_mm_s = 1500;  // the open game's attacker
  std::atomic<bool> stop{false};
  cfg.robots = {{Role::kDefender, 10, "sim", "random"}, {Role::kAttacker, 11, "sim", "random"}};
  EXPECT_THROW(run_session(cfg, stop), std::invalid_argument);  // attackers first
  cfg.robots = {{Role::kAttacker, 10, "sim", "random"}, {Role::kDefender, 10, "sim", "random"}};
  EXPECT_THROW(run_session(cfg, stop), std::invalid_argument);  // one marker twice
  cfg.robots = {{Role::kAttacker, 10, "/dev/rfcomm0", "random"}, {Role::kDefender, 11, "sim", "random"}};
  EXPECT_THROW(run_session(cfg, stop), std::invalid_argument);  // a real brick and a synthetic camera
  // a game that draws its dynamics per trial is for training: a rig plays its own
  SessionConfig drawn = rehearsal("random", 1);
  drawn.game.game.randomize.latency_s = {0.0, 0.04};
  try {
    run_session(drawn, stop);
    ADD_FAILURE() << "a game with randomize.* ranges was played on a rig";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("randomize: the game draws its dynamics per trial"), std::string::npos)
        << e.what();
  }
}

TEST(RobotLoop, SessionFileErrorsNameFileLineAndKey) {
  const auto dir = fresh_temp_path("robots");
  std::filesystem::create_directories(dir);
  const auto f = dir / "robots.toml";
  std::ofstream(f) << "[session]\ntrials = 2\nspeed = 3\n";
  try {
    (void)read_session(f.string());
    ADD_FAILURE();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("robots.toml:3:1: unknown key 'session.speed'; keys in [session]: trials, "),
              std::string::npos)
        << e.what();
  }
  std::ofstream(f) << "[[robot]]\nrole = \"goalie\"\nmarker = 3\n";
  try {
    (void)read_session(f.string());
    ADD_FAILURE();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("robots.toml:2:8: robot[0].role: expected \"attacker\" or \"defender\""),
              std::string::npos)
        << e.what();
  }
  std::ofstream(f) << "[session]\nreset = \"walk\"\n";
  try {
    (void)read_session(f.string());
    ADD_FAILURE();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("robots.toml:2:9: session.reset: expected \"drive\" or \"key\""),
              std::string::npos)
        << e.what();
  }
  std::ofstream(f) << "[[robot]]\nrole = \"attacker\"\nmarker = 10\nbrick = \"sim\"\n[camera]\nfps = 30\n"
                      "[session]\nreset = \"key\"\n";
  const SessionConfig s = read_session(f.string(), {"rules.time_limit_s=20"});
  EXPECT_EQ(s.robots.size(), 1u);
  EXPECT_EQ(s.fps, 30);
  EXPECT_EQ(s.reset, ResetMode::kKey);
  EXPECT_EQ(s.game.game.sim.time_limit_s, 20);
  std::filesystem::remove_all(dir);
}

// robots.toml goes through the game config's machinery: its dump is a
// robots.toml that reads back to the same dump, --set takes its keys (and the
// game's), and the session's checks name the file:line:col of the key they blame
TEST(RobotLoop, SessionFileIsReadLikeTheGameConfig) {
  const auto dir = fresh_temp_path("robots");
  std::filesystem::create_directories(dir);
  const auto f = dir / "robots.toml";
  std::ofstream(f) << "[[robot]]\nrole = \"attacker\"\nmarker = 10\nagent = \"grawolf\"\n"
                      "[[robot]]\nrole = \"defender\"\nmarker = 11\nbrick = \"none\"\n"
                      "[calibration]\npixel_corners = [[1, 2], [3, 4], [5, 6], [7, 8]]\n[bricks]\nkeep_alive_s = 5\n";
  const SessionConfig s = read_session(f.string(), {"session.trials=7", "camera.seed=99", "rules.time_limit_s=12"});
  EXPECT_EQ(s.trials, 7);
  EXPECT_EQ(s.camera.seed, 99u);
  EXPECT_EQ(s.game.game.sim.time_limit_s, 12);
  EXPECT_EQ(s.bricks.keep_alive, Millis{5000});
  ASSERT_EQ(s.pixel_corners.size(), 4u);
  EXPECT_EQ(s.pixel_corners[3].y, 8);
  const std::string dump = dump_session(s);
  EXPECT_NE(dump.find("trials = 7"), std::string::npos) << dump;
  EXPECT_NE(dump.find("keep_alive_s = 5"), std::string::npos) << dump;
  const auto again = dir / "again.toml";
  std::ofstream(again) << dump;
  EXPECT_EQ(dump_session(read_session(again.string())), dump);
  EXPECT_EQ(read_session(again.string()).robots[1].brick, "none");
  EXPECT_GT(session_keys().size(), 40u);

  auto error = [&](const std::string& text, const std::vector<std::string>& sets = {}) {
    std::ofstream(f) << text;
    try {
      (void)read_session(f.string(), sets);
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const std::string two = "[[robot]]\nrole = \"attacker\"\nmarker = 10\n[[robot]]\nrole = \"defender\"\nmarker = 11\n";
  EXPECT_NE(error(two + "[camera]\nfps = 0\n").find("robots.toml:8:7: camera.fps: must be a positive number (got 0.0)"),
            std::string::npos);
  EXPECT_NE(error("[[robot]]\nrole = \"attacker\"\nmarker = 10\n[[robot]]\nrole = \"defender\"\nmarker = 10\n")
                .find("robots.toml:6:10: robot[1].marker: robot[0] has the same marker 10"),
            std::string::npos);
  EXPECT_NE(error("[[robot]]\nrole = \"defender\"\nmarker = 10\n[[robot]]\nrole = \"attacker\"\nmarker = 11\n")
                .find("robots.toml:5:8: robot[1].role: attackers come first"),
            std::string::npos);
  EXPECT_NE(error(two, {"session.trials=0"}).find("--set session.trials=0: session.trials: must be at least 1"),
            std::string::npos);
  EXPECT_NE(error(two, {"drive.left_port=2"}).find("--set drive.left_port=2: drive.right_port: must differ"),
            std::string::npos);
  EXPECT_NE(error(two + "[calibration]\npixel_corners = [[1, 2]]\n")
                .find("robots.toml:8:17: calibration.pixel_corners: must be 4 points"),
            std::string::npos);
  EXPECT_NE(error(two + "[bricks]\npace_ms = -1\n").find("robots.toml:8:11: bricks.pace_ms: must be in [0, 1000000000] (got -1)"),
            std::string::npos);
  EXPECT_NE(error(two + "[bricks]\nkeep_alive_s = -1\n")
                .find("robots.toml:8:16: bricks.keep_alive_s: must be in [0, 1000000] (got -1)"),
            std::string::npos);
  EXPECT_NE(error("[[robot]]\nmarker = 10\n").find("robots.toml:1:1: robot[0].role: missing; expected \"attacker\" or \"defender\""), std::string::npos);
  EXPECT_NE(error("[[robot]]\nrole = \"attacker\"\n").find("robot[0].marker: the nxt back end needs each robot's marker id"),
            std::string::npos)
      << error("[[robot]]\nrole = \"attacker\"\n");
  EXPECT_NE(error(two, {"session.speed=1"}).find("unknown key 'session.speed'; keys in [session]"), std::string::npos);
  EXPECT_NE(error("[[robot]]\nrole = \"attacker\"\nmarker = 10\nbrick = \"bt:\"\n")
                .find("robots.toml:4:9: robot[0].brick: bt: needs the brick's Bluetooth address"),
            std::string::npos);
  // a real brick with the synthetic camera (the default) is refused at its entry, before any rig is built
  EXPECT_NE(error("[[robot]]\nrole = \"attacker\"\nmarker = 10\nbrick = \"/dev/rfcomm0\"\n")
                .find("robots.toml:4:9: robot[0].brick: \"/dev/rfcomm0\" with camera.source \"synthetic\": simulated "
                      "bricks go with the synthetic camera"),
            std::string::npos);
  EXPECT_NE(error(two + "[camera]\nsource = \"0\"\n").find("robots.toml:1:1: robot[0].brick: \"sim\" with camera.source \"0\""),
            std::string::npos)
      << error(two + "[camera]\nsource = \"0\"\n");
  // the simulated SSL world's own keys, under ssl_sim., at their line
  EXPECT_NE(error(two + "[ssl_sim]\ncameras = 3\n").find("robots.toml:8:11: ssl_sim.cameras: must be 1, 2 or 4"),
            std::string::npos)
      << error(two + "[ssl_sim]\ncameras = 3\n");
  EXPECT_EQ(brick_link("bt:00:16:53:01:02:03").kind, BrickLinkKind::kBluetooth);
  EXPECT_EQ(brick_link("bt:00:16:53:01:02:03").address, "00:16:53:01:02:03");
  EXPECT_EQ(brick_link("/dev/rfcomm0").kind, BrickLinkKind::kSerial);
  EXPECT_EQ(brick_link("sim").kind, BrickLinkKind::kSimulated);
  EXPECT_EQ(brick_link("none").kind, BrickLinkKind::kNone);
  std::ofstream(f) << "[session]\ntrials = 2\n";  // keepout track reads a calibration alone
  const SessionConfig none = read_session(f.string());
  std::atomic<bool> stop{false};
  try {
    (void)run_session(none, stop);
    ADD_FAILURE();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("robots.toml: robot: a session needs at least one [[robot]]"),
              std::string::npos);
  }
  std::filesystem::remove_all(dir);
}

// the SSL back end end to end over loopback UDP: keepout's simulated SSL
// world (four cameras, noise, missed detections, grSim's other robots) in
// place of grSim, both sides learning, robots placed by replacement packets

TEST(RobotLoop, SslSessionsThatCannotWorkAreRefused) {
  const std::string file = std::string(KEEPOUT_SOURCE_DIR) + "/configs/robots_ssl.toml";
  auto error_of = [&](std::vector<std::string> sets) { return session_error(file, std::move(sets)); };
  EXPECT_NE(error_of({"ssl.world=\"real\""}).find("session.reset: replace needs backend"), std::string::npos);
  EXPECT_NE(error_of({"ssl.vision=\"localhost:10020\""}).find("ssl.vision: \"localhost\" is not an IPv4 address"),
            std::string::npos);
  EXPECT_NE(error_of({"ssl_sim.cameras=3"}).find("ssl_sim.cameras: must be 1, 2 or 4"), std::string::npos);
  EXPECT_THAT(error_of({"ssl.vision_sender=\"vision-pc\""}),
              HasSubstr("ssl.vision_sender: \"vision-pc\" is not an IPv4 address; expected HOST or HOST:PORT"));
  EXPECT_THAT(error_of({"ssl.vision_sender=\"10.0.0.5:70000\""}), HasSubstr("ssl.vision_sender: \"10.0.0.5:70000\""));
  EXPECT_EQ(error_of({"ssl.vision_sender=\"10.0.0.5\""}), "no error");
  EXPECT_THAT(error_of({"ssl.commands_protocol=\"sim\""}), HasSubstr("ssl.commands_protocol"));
  EXPECT_THAT(error_of({"ssl.geometry=\"moving\""}), HasSubstr("ssl.geometry"));
  EXPECT_THAT(error_of({"ssl.blue_control=\"127.0.0.1\""}), HasSubstr("ssl.blue_control: \"127.0.0.1\" is not HOST:PORT"));
  SessionConfig twice = read_session(file);
  twice.robots[1].team = ssl::Team::kYellow;
  try {
    validate_session(twice);
    ADD_FAILURE() << "two robots yellow 0 were not refused";
  } catch (const InvalidConfig& e) {
    EXPECT_EQ(e.key(), "robot[1].id");
    EXPECT_NE(std::string(e.what()).find("robot[0] is also yellow 0"), std::string::npos) << e.what();
  }
  // an arena that does not fit the field of the geometry packet
  SessionConfig cfg = read_session(file, {"ssl.arena_origin_mm=[[4000, 0]]", "ssl_sim.time_scale=8"});
  std::atomic<bool> stop{false};
  try {
    (void)run_session(cfg, stop);
    ADD_FAILURE() << "the arena past the field's edge was not refused";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("does not fit the field of the geometry packet (9000 x 6000 mm"),
              std::string::npos) << e.what();
  }
}


// one car: NXT cars in a game of cars drive the game's car; a rig whose
// drive.* keys give another is refused, naming its key and the game's
TEST(RobotLoop, ARigOfCarsDrivesTheGamesCar) {
  const std::string file = std::string(KEEPOUT_SOURCE_DIR) + "/configs/robots_sim.toml";
  auto error_of = [&](std::vector<std::string> sets) { return session_error(file, std::move(sets)); };
  EXPECT_EQ(error_of({}), "no error") << "the shipped rehearsal's car is its game's";
  EXPECT_THAT(error_of({"drive.turn_gain=3"}),
              HasSubstr("drive.turn_gain: 3 /s, but the game (nxt.toml) has robots.turn_gain_per_s = 2.5"));
  EXPECT_THAT(error_of({"drive.wheel_base_mm=140"}), HasSubstr("drive.wheel_base_mm: 140 mm, but the game"));
  EXPECT_THAT(error_of({"drive.max_rpm=200"}),
              HasSubstr("drive.max_rpm: 200 rpm of a 28 mm wheel (drive.wheel_radius_mm) is 586.4 mm/s, but the game "
                        "(nxt.toml) has robots.wheel_speed_mm_s = 469"));
  // both set alike: one car again (the game's attacker is no faster than these wheels)
  EXPECT_EQ(error_of({"drive.turn_gain=3", "robots.turn_gain_per_s=3"}), "no error");
}

// a hostile sender on the vision port: frames whose time is far ahead
// (1e6 s, 30 s), not finite, or whose robots are NaN, among the real ones.
// None is acted on: the trial is the time-out of two still robots at the
// game's limit, not a 999,999 s one or a win at 30 s, and nothing freezes

}  // namespace
}  // namespace keepout::robot
