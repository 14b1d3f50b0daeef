#include "keepout/robot_loop.h"

#include <chrono>
#include <cmath>
#include <functional>
#include <filesystem>
#include <fstream>
#include <thread>

#include <fmt/format.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "keepout/stats.h"
#include "loop/loop_test_util.h"
#include "loop/rig.h"

namespace keepout::robot {
namespace {

using ::testing::HasSubstr;
using test::fresh_temp_path;
using test::rehearsal;
using test::session_error;


// hardware in the loop, with stand-ins: the synthetic camera renders the
// simulated bricks' robots, the real tracker follows them, the agents choose,
// and the real protocol drives the simulated bricks over pseudo-terminals
TEST(RobotLoop, HeuristicAttackerReachesTheBallPastAStillDefender) {
  SessionConfig cfg = rehearsal("heuristic", 3);
  const auto log = fresh_temp_path("robot_log.jsonl");
  cfg.log = log.string();
  std::atomic<bool> stop{false};
  const SessionResult r = run_session(cfg, stop);
  ASSERT_EQ(r.trials.size(), 3u);
  for (const auto& t : r.trials) EXPECT_FALSE(t.aborted) << t.why;
  EXPECT_GE(r.attacker_wins, 2);
  EXPECT_GT(r.telegrams, 20);
  std::ifstream in(log);
  std::string line;
  int decisions = 0, trials = 0, last_trial = 0;
  const Vec2 ball = cfg.game.game.sim.target();
  while (std::getline(in, line)) {
    decisions += line.find("\"event\":\"decision\"") != std::string::npos;
    trials += line.find("\"event\":\"trial\"") != std::string::npos;
    const auto j = nlohmann::json::parse(line);
    if (j["event"] != "decision" || j["trial"] == last_trial) continue;
    // each trial (the second and third after the car drove back to its start)
    // begins with the car facing the ball, as the simulator's cars do
    last_trial = j["trial"].get<int>();
    const auto& car = j["robots"][0];
    const Vec2 pos{car["pos"][0].get<double>(), car["pos"][1].get<double>()};
    const double err = wrap_angle(std::atan2(ball.y - pos.y, ball.x - pos.x) - car["heading"].get<double>());
    EXPECT_LT(std::abs(err), 0.2) << "trial " << last_trial << " starts with the car " << err << " rad off the ball";
  }
  EXPECT_EQ(trials, 3);
  EXPECT_EQ(last_trial, 3);
  EXPECT_GT(decisions, 3);
  // the same seed and config: the same session, whatever the threads did
  cfg.log.clear();
  cfg.trials = 2;
  const SessionResult again = run_session(cfg, stop);
  ASSERT_EQ(again.trials.size(), 2u);
  for (std::size_t i = 0; i < again.trials.size(); ++i) {
    EXPECT_EQ(again.trials[i].outcome, r.trials[i].outcome) << i;
    EXPECT_EQ(again.trials[i].duration_s, r.trials[i].duration_s) << i;
    EXPECT_EQ(again.trials[i].decisions, r.trials[i].decisions) << i;
  }
  std::printf("robot loop, 3 trials in simulated time: %d attacker wins, %d decisions, %ld telegrams, %.0f frames/s\n",
              r.attacker_wins, decisions, r.telegrams, r.frame_rate);
  std::filesystem::remove(log);
}

// learning online on the robots, and the learner's checkpoint at the end
TEST(RobotLoop, LearnersLearnOnlineAndAreSaved) {
  SessionConfig cfg = rehearsal("grawolf", 1);
  const auto dir = fresh_temp_path("robot_ckpt");
  cfg.save = dir.string();
  std::atomic<bool> stop{false};
  const SessionResult r = run_session(cfg, stop);
  ASSERT_EQ(r.trials.size(), 1u);
  EXPECT_FALSE(r.trials[0].aborted) << r.trials[0].why;
  const auto ckpt = dir / "robot1_attacker.ckpt";
  ASSERT_TRUE(std::filesystem::exists(ckpt));
  // the saved learner is the one that played: an attacker GraWoLF that has
  // played the session's trial and changed its values by learning
  const Checkpoint c = read_checkpoint(ckpt.string());
  EXPECT_EQ(c.agent->role(), Role::kAttacker);
  EXPECT_EQ(c.agent->learner().kind(), Learner::Kind::kGraWolf);
  EXPECT_EQ(c.agent->trials(), 1);
  EXPECT_GT(c.agent->learner().updates(), 0);
  std::size_t learned = 0;
  for (std::uint32_t i = 0; i < c.agent->learner().params(); ++i) learned += c.agent->learner().w(i) != 0.0;
  EXPECT_GT(learned, 0u);
  EXPECT_FALSE(std::filesystem::exists(dir / "robot2_defender.ckpt"));  // random does not learn
  std::filesystem::remove_all(dir);
}

TEST(RobotLoop, SslSessionOnTheSimulatedWorldBothLearning) {
  SessionConfig cfg = read_session(std::string(KEEPOUT_SOURCE_DIR) + "/configs/robots_ssl.toml",
                                   {"ssl_sim.time_scale=8", "session.trials=3"});
  ASSERT_EQ(cfg.backend, Backend::kSsl);
  const auto log = fresh_temp_path("ssl_log.jsonl");
  const auto dir = fresh_temp_path("ssl_ckpt");
  cfg.log = log.string();
  cfg.save = dir.string();
  std::atomic<bool> stop{false};
  const SessionResult r = run_session(cfg, stop);
  ASSERT_EQ(r.trials.size(), 3u);
  int finished = 0;
  for (const auto& t : r.trials) finished += !t.aborted;
  EXPECT_GE(finished, 2) << r.trials[0].why;
  EXPECT_EQ(r.attacker_wins + r.defender_wins, finished);
  EXPECT_GT(r.telegrams, 50);  // command packets, and the replacements
  // the merged tracks against the simulated world's truth (noise 3 mm, 3% missed).
  // The world runs on the wall clock, so both depend on how late the loop
  // reads: 4.2-4.5 mm and 0.00-0.02 ms, alone and beside four busy processes
  // on two cores. The bounds are many times that: a loop that acted on a
  // backlog, or tracks in the wrong frame, cross them; a loaded machine does not
  EXPECT_LT(r.tracking_rmse_mm, 30.0);
  EXPECT_LT(r.latency_ms, 50.0);
  EXPECT_TRUE(std::filesystem::exists(dir / "robot1_attacker.ckpt"));
  EXPECT_TRUE(std::filesystem::exists(dir / "robot2_defender.ckpt"));
  std::ifstream in(log);
  std::string line;
  int decisions = 0, moved = 0;
  while (std::getline(in, line)) {
    if (line.find("\"event\":\"calibrated\"") != std::string::npos) {
      EXPECT_NE(line.find("geometry packet: field 9000 x 6000 mm"), std::string::npos) << line;
    }
    if (line.find("\"event\":\"decision\"") == std::string::npos) continue;
    ++decisions;
    EXPECT_NE(line.find("\"team\":\"yellow\""), std::string::npos) << line;
    EXPECT_NE(line.find("\"team\":\"blue\""), std::string::npos) << line;
    moved += line.find("\"vel\":[0.0,0.0]") == std::string::npos;
  }
  EXPECT_GT(decisions, 10);
  EXPECT_GT(moved, decisions / 2);  // the robots were driven
  std::printf("ssl loop, 3 trials on the simulated world: %d attacker wins, %d defender wins, %d decisions, "
              "%ld packets sent, %.0f detection packets/s, tracking RMSE %.1f mm, detections %.2f ms old\n",
              r.attacker_wins, r.defender_wins, decisions, r.telegrams, r.frame_rate, r.tracking_rmse_mm, r.latency_ms);
  std::filesystem::remove(log);
  std::filesystem::remove_all(dir);
}

// ssl.others = "remove" moves every robot but the session's: after each
// replacement the session's robots stand at their starts (a packet that also
// parked ids 0..10 of both teams once put them in the parked row below the
// arena, and every reset drove them back from there)
TEST(RobotLoop, RemovingTheOtherRobotsLeavesTheSessionsAtTheirStarts) {
  SessionConfig cfg = read_session(std::string(KEEPOUT_SOURCE_DIR) + "/configs/robots_ssl.toml",
                                   {"ssl_sim.time_scale=8", "ssl.others=\"remove\""});
  validate_session(cfg);
  cfg.game = session_game(cfg);
  const std::unique_ptr<Rig> rig = make_rig(cfg);
  double t = 0;
  (void)rig->calibrate(t);
  const std::vector<Role> roles = {Role::kAttacker, Role::kDefender};
  for (const std::vector<Vec2>& at : {std::vector<Vec2>{{300, 400}, {1500, 1200}},
                                      std::vector<Vec2>{{2200, 300}, {900, 1700}}}) {
    const World start = make_world(cfg.game.game.sim, roles, at);
    rig->place(start, false);
    const double placed = t;
    // 1.5 session seconds of frames: a track starts again from the first detection at its new place, or after 1 s from any
    while (t - placed < 1.5) ASSERT_TRUE(rig->next(t));
    for (std::size_t i = 0; i < roles.size(); ++i) {
      const vision::TrackState& s = rig->tracks()[i];
      ASSERT_TRUE(s.usable()) << i;
      EXPECT_LT(distance(s.pos, at[i]), 30.0) << "robot " << i << " at (" << s.pos.x << ", " << s.pos.y
                                              << "), placed at (" << at[i].x << ", " << at[i].y << ")";
    }
  }
}

// ssl.commands_protocol = "simulation" plays the session through the league's
// simulation protocol (RobotControl to each team's port, teleports for the
// resets) as grsim does through grSim_Packet: on the simulated world the
// heuristic pair plays the same trials, and every command is answered
TEST(RobotLoop, TheLeaguesSimulationProtocolPlaysAsGrSimsDoes) {
  const auto play = [](const char* protocol) {
    SessionConfig cfg = read_session(
        std::string(KEEPOUT_SOURCE_DIR) + "/configs/robots_ssl.toml",
        {"ssl_sim.time_scale=8", "session.trials=6", "session.learn=false",
         fmt::format("ssl.commands_protocol=\"{}\"", protocol),
         "robot=[{role=\"attacker\",agent=\"heuristic\",team=\"yellow\",id=0},"
         "{role=\"defender\",agent=\"heuristic\",team=\"blue\",id=0}]"});
    std::atomic<bool> stop{false};
    return run_session(cfg, stop);
  };
  const SessionResult grsim = play("grsim"), simulation = play("simulation");
  EXPECT_EQ(grsim.aborted, 0);
  EXPECT_EQ(simulation.aborted, 0);
  ASSERT_EQ(simulation.trials.size(), grsim.trials.size());
  int agree = 0;
  for (std::size_t k = 0; k < grsim.trials.size(); ++k) agree += simulation.trials[k].outcome == grsim.trials[k].outcome;
  EXPECT_GE(agree, 4);  // the same starts and heuristics; UDP timing varies a trial's end by a few ms
  EXPECT_LT(simulation.tracking_rmse_mm, 30.0);
  EXPECT_EQ(grsim.simulator_feedback, 0);
  EXPECT_GT(simulation.simulator_feedback, 100);  // an answer for every command packet
  EXPECT_EQ(simulation.simulator_errors, 0) << simulation.simulator_error;
}

// What is learned in the simulator keeps working on the robots: a GraWoLF
// attacker trained briefly in the SSL rig's game (configs/ssl.toml) against
// the heuristic defender, then frozen and greedy, wins on the simulated SSL
// world as often as in the simulator, on the same starts. Before the robot
// loop played the game's rules (reference robots, the rules at every frame)
// and the game modelled the tracks' errors, the rig's attacker won about a
// fifth of what it won in the simulator
TEST(RobotLoop, WhatIsLearnedInTheSimulatorWinsAsOftenOnTheSslWorld) {
  SessionConfig cfg = read_session(std::string(KEEPOUT_SOURCE_DIR) + "/configs/robots_ssl.toml",
                                   {"ssl_sim.time_scale=8", "session.learn=false", "evaluation.policy=\"greedy\""});
  const auto dir = fresh_temp_path("transfer_ckpt");
  {
    Match train(cfg.game, "grawolf", "heuristic", 1, true);
    for (int i = 0; i < 4000; ++i) train.run();
    std::filesystem::create_directories(dir);
    ASSERT_TRUE(save_checkpoint(train.attacker(), (dir / "attacker.ckpt").string()));
  }
  const std::string attacker = "ckpt:" + (dir / "attacker.ckpt").string();
  cfg.robots[0].agent = attacker;
  cfg.robots[1].agent = "heuristic";
  constexpr int kTrials = 80;
  cfg.trials = kTrials;
  std::atomic<bool> stop{false};
  const SessionResult rig = run_session(cfg, stop);
  const int robot_trials = rig.attacker_wins + rig.defender_wins;
  ASSERT_GE(robot_trials, kTrials - 2);
  // the simulator: the same game, agents and seed, so the same starts first
  WinTable sim;
  for (std::uint64_t session = 0; session < 10; ++session) {
    Match m(cfg.game, attacker, "heuristic", 1 + session);
    for (int i = 0; i < kTrials; ++i) sim.add(m.run());
  }
  const double robot = static_cast<double>(rig.attacker_wins) / robot_trials, in_sim = sim.fraction(sim.attacker_wins);
  // the target gap, 0.05, plus what chance allows with these counts: the 99%
  // interval of the difference (Newcombe)
  const Interval ci = difference_interval(rig.attacker_wins, robot_trials, sim.attacker_wins, sim.trials, 2.576);
  const double chance = 0.5 * (ci.hi - ci.lo);
  std::printf("transfer on the simulated SSL world: robot %d of %d (%.3f), simulator %lld of %lld (%.3f), gap %+.3f, "
              "allowed %.3f\n", rig.attacker_wins, robot_trials, robot, static_cast<long long>(sim.attacker_wins),
              static_cast<long long>(sim.trials), in_sim, robot - in_sim, 0.05 + chance);
  EXPECT_GT(in_sim, 0.6);  // it learned something to transfer
  EXPECT_LE(std::abs(robot - in_sim), 0.05 + chance);
  std::filesystem::remove_all(dir);
}

// teams on the robots, built as keepout play builds them: two attackers
// sharing one policy (cooperation.attacker = "share-policy", Tan) learn
// online on the SSL world, and their checkpoints hold the one policy; a team
// whose robots name two agents is refused at its line
TEST(RobotLoop, TeamsOnTheSslWorldCooperateAsInPlay) {
  const std::string file = std::string(KEEPOUT_SOURCE_DIR) + "/configs/robots_ssl.toml";
  const std::string team = "robot=[{role=\"attacker\",agent=\"grawolf\",team=\"yellow\",id=0},"
                           "{role=\"attacker\",agent=\"grawolf\",team=\"yellow\",id=1},"
                           "{role=\"defender\",agent=\"heuristic\",team=\"blue\",id=0},"
                           "{role=\"defender\",agent=\"heuristic\",team=\"blue\",id=1}]";
  SessionConfig cfg = read_session(file, {"ssl_sim.time_scale=8", "session.trials=2", team,
                                          "cooperation.attacker=\"share-policy\""});
  const auto dir = fresh_temp_path("team_ckpt");
  cfg.save = dir.string();
  std::atomic<bool> stop{false};
  const SessionResult r = run_session(cfg, stop);
  ASSERT_EQ(r.trials.size(), 2u);
  EXPECT_EQ(r.attacker_wins + r.defender_wins + r.aborted, 2);
  const Checkpoint a = read_checkpoint((dir / "robot1_attacker.ckpt").string());
  const Checkpoint b = read_checkpoint((dir / "robot2_attacker.ckpt").string());
  EXPECT_GT(a.agent->learner().updates(), 0);
  ASSERT_EQ(a.agent->learner().params(), b.agent->learner().params());
  std::size_t same = 0, learned = 0;
  for (std::uint32_t i = 0; i < a.agent->learner().params(); ++i) {
    same += a.agent->learner().w(i) == b.agent->learner().w(i);
    learned += a.agent->learner().w(i) != 0.0;
  }
  EXPECT_EQ(same, a.agent->learner().params());  // one shared policy
  EXPECT_GT(learned, 0u);
  std::filesystem::remove_all(dir);
  // each robot's agent is checked by the match builder's rules before anything runs
  const std::string two = "robot=[{role=\"attacker\",agent=\"grawolf\",team=\"yellow\",id=0},"
                          "{role=\"attacker\",agent=\"pg\",team=\"yellow\",id=1},"
                          "{role=\"defender\",agent=\"DEFENDER\",team=\"blue\",id=0}]";
  auto with = [&](std::string defender) {
    std::string t = two;
    return t.replace(t.find("DEFENDER"), 8, defender);
  };
  auto error_of = [&](std::vector<std::string> sets) { return session_error(file, std::move(sets)); };
  // two agents in a team that learns independently: each robot its own
  EXPECT_EQ(error_of({with("heuristic")}), "no error");
  EXPECT_THAT(error_of({with("heuristic"), "cooperation.attacker=\"share-policy\""}),
              HasSubstr("robot[1].agent: 'pg', but the first attacker plays 'grawolf': a team that cooperates "
                        "(cooperation.attacker = \"share-policy\") plays one agent"));
  EXPECT_THAT(error_of({with("nobody")}), HasSubstr("robot[2].agent: unknown agent 'nobody'"));
  EXPECT_THAT(error_of({with("fixed:7")}), HasSubstr("robot[2].agent: agent 'fixed:7': fixed:K takes an action index"));
  EXPECT_THAT(error_of({with("ckpt:/nonexistent.ckpt")}),
              HasSubstr("robot[2].agent: /nonexistent.ckpt: cannot read checkpoint"));
}

// a stand-in for SSL-Vision on loopback: the field's geometry and every
// session robot standing still at `at` (arena mm), 60 packets a second of
// wall-clock for `seconds`, then nothing
void feed_vision(int port, const SessionConfig& cfg, std::vector<Vec2> at, double seconds) {
  ssl::UdpSocket out;
  const ssl::Endpoint to{"127.0.0.1", port};
  const Vec2 origin{-cfg.game.game.sim.arena_width_mm / 2, -cfg.game.game.sim.arena_height_mm / 2};
  const int packets = static_cast<int>(seconds * 60);
  for (int k = 0; k < packets; ++k) {
    ssl::VisionPacket p;
    if (k % 30 == 0) p.field = ssl::FieldSize{9000, 6000, 300};
    ssl::DetectionFrame f;
    f.frame_number = static_cast<std::uint32_t>(k);
    f.t_capture = f.t_sent = k / 60.0;
    for (std::size_t i = 0; i < cfg.robots.size(); ++i)
      f.robots.push_back({cfg.robots[i].team, cfg.robots[i].id, at[i] + origin, 0.0, 1.0});
    p.detection = f;
    out.send(to, ssl::serialize(p));
    std::this_thread::sleep_for(std::chrono::microseconds(16667));
  }
}

// a vision source that goes quiet ends the session, mid-trial or in a reset,
// as an aborted trial marked source_ended (keepout robot then exits 1); a reset
// that found the source ended used to abort every trial left, one quiet
// time-out each: counted here by the trials, not by the session's wall time.
// The reset time-out is of the session's clock (the frames' times), so the
// trials are counted in frames; the quiet time-out is of the wall clock, and is
// 1 s here, 60 of the feeder's periods, so that a loaded machine that delays
// the feeder is not taken for a source that ended
TEST(RobotLoop, AVisionSourceThatGoesQuietEndsTheSession) {
  int port = 0;
  {
    ssl::UdpSocket probe(ssl::Endpoint{"127.0.0.1", 0});
    port = probe.port();
  }
  ssl::UdpSocket sink(ssl::Endpoint{"127.0.0.1", 0});  // the commands go here, unread
  const std::string file = std::string(KEEPOUT_SOURCE_DIR) + "/configs/robots_ssl.toml";
  SessionConfig cfg = read_session(
      file, {"ssl.world=\"grsim\"", fmt::format("ssl.vision=\"127.0.0.1:{}\"", port),
             fmt::format("ssl.commands=\"127.0.0.1:{}\"", sink.port()), "session.reset=\"drive\"",
             "ssl.others=\"ignore\"", "ssl.quiet_timeout_s=1", "session.reset_timeout_s=0.4", "session.trials=50",
             "session.learn=false", "robot=[{role=\"attacker\",agent=\"still\",team=\"yellow\",id=0},"
             "{role=\"defender\",agent=\"still\",team=\"blue\",id=0}]"});
  // the robots where the first trial starts (start positions from stream 0 of the seed)
  Rng starts(derive_seed(static_cast<std::uint64_t>(cfg.game.experiment.seed), 0));
  const World first = start_world(cfg.game.game, starts);
  std::vector<Vec2> at;
  for (const Robot& r : first.robots) at.push_back(r.pos);
  std::atomic<bool> stop{false};
  {
    // 3 s of frames: the session calibrates, resets at once and starts the trial well within them
    std::thread feeder(feed_vision, port, cfg, at, 3.0);
    const SessionResult r = run_session(cfg, stop);
    feeder.join();
    ASSERT_EQ(r.trials.size(), 1u);  // reset at once, then the trial, then quiet
    EXPECT_TRUE(r.trials[0].aborted);
    EXPECT_TRUE(r.trials[0].source_ended);
    EXPECT_THAT(r.trials[0].why, testing::StartsWith("the vision source went quiet: no datagram came for 1 s "
                                                     "(ssl.quiet_timeout_s) on 127.0.0.1:"));
  }
  {
    // the robots away from their starts: each reset fails (0.4 s of frames), until the source goes quiet
    for (Vec2& p : at) p += Vec2{300, 0};
    std::thread feeder(feed_vision, port, cfg, at, 2.0);
    const SessionResult r = run_session(cfg, stop);
    feeder.join();
    ASSERT_GE(r.trials.size(), 2u);
    EXPECT_LT(r.trials.size(), 10u);  // 2 s of frames: five resets of 0.4 s, not the 50 trials
    EXPECT_FALSE(r.trials.front().source_ended);
    EXPECT_NE(r.trials.front().why.find("reset: not every robot reached its start point"), std::string::npos)
        << r.trials.front().why;
    EXPECT_TRUE(r.trials.back().source_ended);
    EXPECT_THAT(r.trials.back().why, testing::StartsWith("the vision source went quiet: no datagram came"));
    EXPECT_THAT(r.trials.back().why, testing::EndsWith(" during the reset"));
  }
}

TEST(RobotLoop, ImplausibleVisionInputIsCountedNeverActedOn) {
  int port = 0;
  {
    ssl::UdpSocket probe(ssl::Endpoint{"127.0.0.1", 0});
    port = probe.port();
  }
  ssl::UdpSocket sink(ssl::Endpoint{"127.0.0.1", 0});
  const std::string file = std::string(KEEPOUT_SOURCE_DIR) + "/configs/robots_ssl.toml";
  const auto log = fresh_temp_path("hostile_vision.jsonl");
  // quiet after 2 s of the wall clock: only a stalled feeder, not a loaded machine, ends the trial early
  SessionConfig cfg = read_session(
      file, {"ssl.world=\"grsim\"", fmt::format("ssl.vision=\"127.0.0.1:{}\"", port),
             fmt::format("ssl.commands=\"127.0.0.1:{}\"", sink.port()), "session.reset=\"drive\"",
             "ssl.others=\"ignore\"", "ssl.quiet_timeout_s=2", "session.trials=1", "session.learn=false",
             "rules.time_limit_s=1.5", fmt::format("session.log=\"{}\"", log.string()),
             "robot=[{role=\"attacker\",agent=\"still\",team=\"yellow\",id=0},"
             "{role=\"defender\",agent=\"still\",team=\"blue\",id=0}]"});
  Rng starts(derive_seed(static_cast<std::uint64_t>(cfg.game.experiment.seed), 0));
  const World first = start_world(cfg.game.game, starts);
  const Vec2 origin{-cfg.game.game.sim.arena_width_mm / 2, -cfg.game.game.sim.arena_height_mm / 2};
  std::thread feeder([&] {
    ssl::UdpSocket out;
    const ssl::Endpoint to{"127.0.0.1", port};
    const auto frame = [&](double t, double x_offset) {
      ssl::VisionPacket p;
      ssl::DetectionFrame f;
      f.t_capture = f.t_sent = t;
      for (std::size_t i = 0; i < cfg.robots.size(); ++i)
        f.robots.push_back({cfg.robots[i].team, cfg.robots[i].id, first.robots[i].pos + origin + Vec2{x_offset, 0},
                            0.0, 1.0});
      p.detection = f;
      return ssl::serialize(p);
    };
    for (int k = 0; k < 60 * 4; ++k) {
      const double t = 100.0 + k / 60.0;  // the sender's clock
      ssl::VisionPacket geometry;
      if (k % 30 == 0) {
        geometry.field = ssl::FieldSize{9000, 6000, 300};
        out.send(to, ssl::serialize(geometry));
      }
      out.send(to, frame(t, 0.0));
      // each hostile kind every half second of the feed, so that the trial's 1.5 s
      // meet every kind whenever the session's calibration let the trial begin
      // (a loaded machine starts it later: judged by what was fed, not by when)
      if (k % 30 == 5) out.send(to, frame(1e6, 0.0));
      if (k % 30 == 10) out.send(to, frame(t + 30.0, 0.0));
      if (k % 30 == 15) out.send(to, frame(std::numeric_limits<double>::infinity(), 0.0));
      if (k % 30 == 20) out.send(to, frame(t - 50.0, 0.0));
      if (k % 30 == 25)
        for (int j = 0; j < 200; ++j) out.send(to, frame(t + j * 1e-5, std::numeric_limits<double>::quiet_NaN()));
      std::this_thread::sleep_for(std::chrono::microseconds(16667));
    }
  });
  std::atomic<bool> stop{false};
  const SessionResult r = run_session(cfg, stop);
  feeder.join();
  ASSERT_GE(r.trials.size(), 1u);
  const SessionTrial& t = r.trials[0];
  // no freeze waiting for a clock that jumped: a session that froze would see
  // no frame it accepts and end aborted when the feeder stops (the source went
  // quiet), not at the trial's time limit. Judged so, not by the wall time
  ASSERT_FALSE(t.aborted) << t.why;
  EXPECT_EQ(t.outcome, Outcome::kTimeout);
  EXPECT_NEAR(t.duration_s, 1.5, 0.1);
  // the trial's frames of hostile times (three of each kind at least), and the NaN frames the socket kept
  EXPECT_GE(r.vision_refused_frames, 4 + 100);
  std::ifstream in(log);
  std::string line, all, refusals;  // refusals: the log's input_refused lines, for the messages
  while (std::getline(in, line)) {
    all += line + "\n";
    if (line.find("\"event\":\"input_refused\"") != std::string::npos) refusals += line + "\n";
  }
  EXPECT_NE(all.find("\"event\":\"input_refused\""), std::string::npos);
  EXPECT_NE(all.find("t_capture far from the session clock"), std::string::npos) << refusals;
  EXPECT_NE(all.find("a robot not finite"), std::string::npos) << refusals;
  EXPECT_NE(all.find("t_capture not finite"), std::string::npos) << refusals;
}


// A field's network carries other senders on the vision group: other teams'
// vision, a second SSL-Vision, simulators, a hostile program. Each of them
// here sends to the session's vision port beside the world (grSim's stand-in)
// and the session plays the trials it plays without it: no abort, the same
// outcomes within the world's own trial-to-trial noise, and the refusals
// counted under the right reason. Before the source was locked at calibration
// a sender 0.45 s ahead aborted 6 of 20 trials, a fake robot at the ball 3 of
// 20, a NaN flood turned 1.1 s wins into time-outs, and a geometry packet
// replaced the field
struct Hostile {
  const char* name;
  // sends (from its own socket) to `to` while `stop` is false; `w` gives the world's time and truth
  std::function<void(const ssl::SimWorld& w, const ssl::Endpoint& to, const std::atomic<bool>& stop)> send;
};

struct HostileRun {
  SessionResult r;
  std::string log;
};

HostileRun play_beside(const Hostile* hostile, int trials) {
  int port = 0;
  {
    ssl::UdpSocket probe(ssl::Endpoint{"127.0.0.1", 0});
    port = probe.port();
  }
  const auto log = fresh_temp_path(std::string("hostile_") + (hostile ? hostile->name : "none") + ".jsonl");
  SessionConfig cfg = read_session(
      std::string(KEEPOUT_SOURCE_DIR) + "/configs/robots_ssl.toml",
      {fmt::format("ssl.vision=\"127.0.0.1:{}\"", port), "ssl_sim.time_scale=4", "ssl.others=\"remove\"",
       fmt::format("session.trials={}", trials), "session.learn=false", fmt::format("session.log=\"{}\"", log.string()),
       "robot=[{role=\"attacker\",agent=\"heuristic\",team=\"yellow\",id=0},"
       "{role=\"defender\",agent=\"heuristic\",team=\"blue\",id=0}]"});
  std::atomic<bool> stop_hostile{false}, stop{false};
  std::thread sender;
  // the world's truth for the hostile sender to copy: a second world of the same seed
  ssl::UdpSocket drain(ssl::Endpoint{"127.0.0.1", 0});
  ssl::SimWorldConfig wc = cfg.ssl.sim;
  ssl::SimWorld world(wc, ssl::Endpoint{"127.0.0.1", drain.port()});
  if (hostile) sender = std::thread([&] { hostile->send(world, ssl::Endpoint{"127.0.0.1", port}, stop_hostile); });
  HostileRun out;
  try {
    out.r = run_session(cfg, stop);
  } catch (const std::exception& e) {
    ADD_FAILURE() << (hostile ? hostile->name : "none") << ": " << e.what();
  }
  stop_hostile = true;
  if (sender.joinable()) sender.join();
  std::ifstream in(log);
  std::string line;
  while (std::getline(in, line))
    if (line.find("\"event\":\"input_refused\"") != std::string::npos) out.log += line + "\n";
  std::filesystem::remove(log);
  return out;
}

// the world's robots as a camera would report them, shifted in time by `ahead_s`
std::string frame_of(const ssl::SimWorld& w, std::uint32_t camera, double ahead_s, std::uint32_t number) {
  ssl::VisionPacket p;
  ssl::DetectionFrame f;
  f.camera_id = camera;
  f.frame_number = number;
  f.t_capture = f.t_sent = w.time() + ahead_s;
  for (const auto& b : w.bodies()) f.robots.push_back({b.team, b.id, b.pos, b.orientation, 0.9});
  p.detection = f;
  return ssl::serialize(p);
}

TEST(RobotLoop, AnotherSenderOnTheVisionPortChangesNoOutcome) {
  using namespace std::chrono_literals;
  const Hostile hostiles[] = {
      {"clock_ahead",
       [](const ssl::SimWorld& w, const ssl::Endpoint& to, const std::atomic<bool>& stop) {
         ssl::UdpSocket out;
         for (std::uint32_t k = 0; !stop; ++k) {  // every camera, 0.45 s ahead, 60 frames a second
           for (std::uint32_t c = 0; c < 4; ++c) out.send(to, frame_of(w, c, 0.45, k));
           std::this_thread::sleep_for(16ms);
         }
       }},
      {"fake_robot",
       [](const ssl::SimWorld& w, const ssl::Endpoint& to, const std::atomic<bool>& stop) {
         ssl::UdpSocket out;
         for (std::uint32_t k = 0; !stop; ++k) {  // the attacker at the ball, from camera 1, on time
           ssl::VisionPacket p;
           ssl::DetectionFrame f;
           f.camera_id = 1;
           f.frame_number = k;
           f.t_capture = f.t_sent = w.time();
           f.robots.push_back({ssl::Team::kYellow, 0, Vec2{0, 0}, 0.0, 1.0});
           p.detection = f;
           out.send(to, ssl::serialize(p));
           std::this_thread::sleep_for(8ms);
         }
       }},
      {"nan_flood",
       [](const ssl::SimWorld& w, const ssl::Endpoint& to, const std::atomic<bool>& stop) {
         ssl::UdpSocket out;
         ssl::VisionPacket p;
         ssl::DetectionFrame f;
         f.robots.push_back({ssl::Team::kYellow, 0, Vec2{std::nan(""), 0}, 0.0, 1.0});
         p.detection = f;
         for (std::uint32_t k = 0; !stop; ++k) {  // as fast as one core sends
           p.detection->t_capture = w.time();
           p.detection->camera_id = k % 4;
           out.send(to, ssl::serialize(p));
         }
       }},
      {"geometry",
       [](const ssl::SimWorld&, const ssl::Endpoint& to, const std::atomic<bool>& stop) {
         ssl::UdpSocket out;
         ssl::VisionPacket p;
         p.field = ssl::FieldSize{2000, 1500, 100};  // a field the arena does not fit
         std::this_thread::sleep_for(300ms);        // after the world's first geometry packet
         while (!stop) {
           out.send(to, ssl::serialize(p));
           std::this_thread::sleep_for(20ms);
         }
       }},
  };
  constexpr int kTrials = 6;
  const HostileRun base = play_beside(nullptr, kTrials);
  ASSERT_EQ(base.r.aborted, 0) << base.r.trials.front().why;
  double base_s = 0;
  for (const auto& t : base.r.trials) base_s += t.duration_s;
  for (const Hostile& h : hostiles) {
    const HostileRun run = play_beside(&h, kTrials);
    ASSERT_EQ(run.r.trials.size(), static_cast<std::size_t>(kTrials)) << h.name;
    EXPECT_EQ(run.r.aborted, 0) << h.name << ": " << run.r.trials.front().why;
    int agree = 0;
    double s = 0;
    for (int k = 0; k < kTrials; ++k) {
      agree += run.r.trials[k].outcome == base.r.trials[k].outcome;
      s += run.r.trials[k].duration_s;
    }
    // the same starts, the same heuristics: what a trial's outcome varies by
    // over UDP is a few ms of timing, not a blinded session
    EXPECT_GE(agree, kTrials - 2) << h.name;
    EXPECT_NEAR(s / kTrials, base_s / kTrials, 1.0) << h.name;
    EXPECT_THAT(run.log, HasSubstr("another sender than the vision source locked at calibration")) << h.name;
    EXPECT_GT(run.r.vision_refused_frames, 10) << h.name;
    std::printf("beside a hostile sender (%s): attacker wins %d of %d (without it %d), %ld datagrams refused, "
                "mean trial %.2f s (without it %.2f s)\n", h.name, run.r.attacker_wins, kTrials, base.r.attacker_wins,
                run.r.vision_refused_frames, s / kTrials, base_s / kTrials);
  }
}

}  // namespace
}  // namespace keepout::robot
