// the keepout command, run as a user would: track, robot (rehearsals, the
// SSL back end, signals) and transfer (OpenCV builds)
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>
#include <sstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "cli/cli_test_util.h"


namespace {

using keepout_cli_test::has_ffmpeg;
using keepout_cli_test::Result;
using keepout_cli_test::keepout;
using keepout_cli_test::slurp;
using keepout_cli_test::temp;
using ::testing::HasSubstr;
namespace fs = std::filesystem;

}  // namespace

#ifdef KEEPOUT_HAVE_OPENCV
namespace {

// keepout track on a synthetic sequence written by keepout track itself
TEST(Cli, TrackFollowsASyntheticSequence) {
  const fs::path dir = temp("keepout_track_frames");
  fs::remove_all(dir);
  const Result m = keepout("track --make-synthetic " + dir.string() + " --seconds 2");
  ASSERT_EQ(m.code, 0) << m.out;
  EXPECT_TRUE(fs::exists(dir / "truth.jsonl"));
  const Result r = keepout("track --source " + dir.string() + " --json", false);
  ASSERT_EQ(r.code, 0) << r.out;
  std::istringstream lines(r.out), truth(slurp(dir / "truth.jsonl"));
  std::string line, want;
  int tracked = 0, n = 0;
  double worst = 0;
  while (std::getline(lines, line) && std::getline(truth, want)) {
    const auto j = nlohmann::json::parse(line), w = nlohmann::json::parse(want);
    ++n;
    if (!j.contains("robots")) continue;
    for (std::size_t i = 0; i < 2; ++i) {
      if (j["robots"][i]["status"] != "tracking") continue;
      ++tracked;
      worst = std::max(worst, std::hypot(j["robots"][i]["x"].get<double>() - w["robots"][i]["x"].get<double>(),
                                         j["robots"][i]["y"].get<double>() - w["robots"][i]["y"].get<double>()));
    }
  }
  EXPECT_EQ(n, 51);
  EXPECT_GT(tracked, 90);
  EXPECT_LT(worst, 30.0);
  // the same frames as a video file
  if (has_ffmpeg()) {
    const fs::path video = temp("keepout_track.mp4");
    ASSERT_EQ(std::system(("ffmpeg -loglevel error -y -framerate 25 -i " + (dir / "frame_%05d.png").string() +
                           " -c:v libx264 -pix_fmt yuv420p -crf 18 " + video.string())
                              .c_str()),
              0);
    const Result v = keepout("track --source " + video.string());
    ASSERT_EQ(v.code, 0) << v.out;
    EXPECT_THAT(v.out, HasSubstr("51 frames from " + video.string()));
    EXPECT_THAT(v.out, HasSubstr("      10     100.0%            0"));
    fs::remove(video);
  }
  const Result bad = keepout("track --source " + (dir / "nothing_here").string());
  EXPECT_NE(bad.code, 0);
  EXPECT_THAT(bad.out, HasSubstr("nothing_here: no such file, folder or camera index"));
  fs::remove_all(dir);
}

TEST(Cli, RobotRehearsalRunsTrialsOnSimulatedBricks) {
  const Result r = keepout("robot --config " + std::string(KEEPOUT_SOURCE_DIR) + "/configs/robots_sim.toml --trials 1");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("of 1 finished trials (0 aborted)"));
  const fs::path bad = temp("keepout_bad_robots.toml");
  std::ofstream(bad) << "[[robot]]\nrole = \"attacker\"\nmarker = 99\n";
  const Result b = keepout("robot --config " + bad.string());
  EXPECT_EQ(b.code, 2);
  EXPECT_THAT(b.out, HasSubstr(":3:10: robot[0].marker: expected a marker id of the 4x4 dictionary, 0..49"));
  fs::remove(bad);
}

// --dump and --set as the game config has them, exit 2 for a config error
TEST(Cli, RobotConfigDumpsAndSetsLikeTheGameConfig) {
  const std::string sim = std::string(KEEPOUT_SOURCE_DIR) + "/configs/robots_sim.toml";
  const Result d = keepout("robot --config " + sim + " --set session.trials=4 --dump");
  ASSERT_EQ(d.code, 0) << d.out;
  EXPECT_THAT(d.out, HasSubstr("[session]\ntrials = 4 "));
  EXPECT_THAT(d.out, HasSubstr("pace_ms = 1 "));
  EXPECT_THAT(d.out, Not(HasSubstr("finished trials")));  // it ran nothing
  const Result b = keepout("robot --config " + sim + " --set drive.min_power=101");
  EXPECT_EQ(b.code, 2) << b.out;
  EXPECT_THAT(b.out, HasSubstr("--set drive.min_power=101: drive.min_power: must be in [0, 100] (got 101)"));
  const Result g = keepout("robot --config " + sim + " --set rules.time_limit_s=0 --dump");
  EXPECT_EQ(g.code, 2) << g.out;
  EXPECT_THAT(g.out, HasSubstr("rules.time_limit_s"));
}

// keepout transfer: the pairing on the rig and in the simulator, one JSON
// object; keepout fit reads the rig's log it wrote; a checkpoint of another
// game is a warning, and with --strict an error
TEST(Cli, TransferComparesTheRigWithTheSimulatorAndFitReadsItsLog) {
  const std::string ssl = std::string(KEEPOUT_SOURCE_DIR) + "/configs/robots_ssl.toml";
  const fs::path log = temp("keepout_transfer_log.jsonl");
  fs::remove(log);
  const Result r = keepout("transfer --config " + ssl + " --attacker heuristic --defender heuristic --trials 4 "
                           "--set ssl_sim.time_scale=8 --set session.learn=false --json --log " + log.string(), false);
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["sim"]["trials"], 40);  // ten times the rig's
  const int robot_trials = j["robot"]["trials"];
  EXPECT_GE(robot_trials, 3);
  EXPECT_LE(robot_trials, 4);
  EXPECT_NEAR(j["gap"].get<double>(),
              j["robot"]["attacker_wins_fraction"].get<double>() - j["sim"]["attacker_wins_fraction"].get<double>(),
              1e-12);
  EXPECT_EQ(j["paired"]["trials"], robot_trials);
  EXPECT_LT(j["robot"]["tracking_rmse_mm"].get<double>(), 30.0);
  std::ifstream in(log);
  std::string line;
  std::getline(in, line);
  while (line.find("\"event\":\"decision\"") == std::string::npos && std::getline(in, line)) {
  }
  EXPECT_THAT(line, HasSubstr("\"role\":\"attacker\""));
  EXPECT_THAT(line, HasSubstr("\"ref\":["));
  EXPECT_THAT(line, HasSubstr("\"heading\":"));

  const Result f = keepout("fit " + log.string());
  ASSERT_EQ(f.code, 0) << f.out;
  EXPECT_THAT(f.out, HasSubstr("[attacker]"));
  EXPECT_THAT(f.out, HasSubstr("[defender]"));
  EXPECT_THAT(f.out, HasSubstr("velocity_noise_mm_s = "));
  const auto fj = nlohmann::json::parse(keepout("fit --json " + log.string(), false).out);
  // the heuristic attacker drives at the game's 1,500 mm/s, and up to drive.catch_up (1.25) times it to catch
  // its reference up (1,875 mm/s: a loaded machine, as under ASan, measured 1,871), give or take the tracks' noise
  EXPECT_GT(fj["attacker"]["max_speed_mm_s"]["value"].get<double>(), 1300.0);
  EXPECT_LT(fj["attacker"]["max_speed_mm_s"]["value"].get<double>(), 1.25 * 1500.0 + 100.0);
  // the SSL robots turn to face the ball: their turn rate, from the logged headings
  ASSERT_TRUE(fj["attacker"].contains("max_turn_rate_rad_s")) << fj.dump();
  EXPECT_GT(fj["attacker"]["max_turn_rate_rad_s"]["value"].get<double>(), 0.0);
  const fs::path bad = temp("keepout_bad_log.jsonl");
  std::ofstream(bad) << "{\"event\": \"decision\", \"trial\": 1, \"t\": 0, \"robots\": [{\"pos\": [1, 2]}]}\n"
                     << std::string(5000, '[') << "\n";
  const Result b = keepout("fit " + bad.string());
  EXPECT_EQ(b.code, 2) << b.out;
  EXPECT_THAT(b.out, HasSubstr(bad.string() + ":1: robots[0].role: expected"));
  std::ofstream(bad) << std::string(100000, '[') << "\n";
  const Result deep = keepout("fit " + bad.string());
  EXPECT_EQ(deep.code, 2) << deep.out;
  EXPECT_THAT(deep.out, HasSubstr(":1: nested deeper than 16 levels"));
  fs::remove(bad);
  fs::remove(log);

  // a checkpoint trained in the open game, played on the SSL rig's
  const fs::path dir = temp("keepout_transfer_ckpt");
  fs::remove_all(dir);
  ASSERT_EQ(keepout("train --attacker grawolf --defender heuristic --trials 200 --save " + dir.string()).code, 0);
  const std::string play = "robot --config " + ssl + " --trials 1 --set ssl_sim.time_scale=8 --set "
                           "'robot=[{role=\"attacker\",agent=\"ckpt:" + (dir / "attacker.ckpt").string() +
                           "\",team=\"yellow\",id=0},{role=\"defender\",agent=\"heuristic\",team=\"blue\",id=0}]'";
  const Result warn = keepout(play + " --set session.learn=false");
  EXPECT_EQ(warn.code, 0) << warn.out;
  EXPECT_THAT(warn.out, HasSubstr("warning: " + (dir / "attacker.ckpt").string() + ": trained in another game"));
  EXPECT_THAT(warn.out, HasSubstr("observation.velocity_noise_mm_s = 150.0 here, 0.0 in training"));
  const Result strict = keepout(play + " --set session.learn=false --strict");
  EXPECT_EQ(strict.code, 2) << strict.out;
  EXPECT_THAT(strict.out, HasSubstr("(--strict)"));
  fs::remove_all(dir);
}

// `keepout robot ARGS` in the background, stopped with SIGINT once its
// session log shows the first decision (so the session is under way, its
// signal handler set, whatever the machine's load): by the event, not after a
// sleep. The wait is bounded (300 s) only against a hang
Result robot_interrupted(const std::string& args, const std::string& log_name, const char* signal = "INT") {
  const fs::path log = temp(log_name);
  fs::remove(log);
  const Result r = keepout(fmt::format(
      "robot {} --log {} & p=$!; i=0; until grep -q '\"event\":\"decision\"' {} 2>/dev/null || [ $i -ge 3000 ]; "
      "do sleep 0.1; i=$((i+1)); done; kill -{} $p; wait $p", args, log.string(), log.string(), signal));
  fs::remove(log);
  return r;
}

TEST(Cli, RobotStopsEveryMotorOnASignal) {
  const Result r = robot_interrupted(
      "--config " + std::string(KEEPOUT_SOURCE_DIR) + "/configs/robots_sim.toml --trials 1000", "signal_nxt.jsonl");
  EXPECT_EQ(r.code, 130) << r.out;  // not 0: the session did not play what it was asked
  EXPECT_THAT(r.out, HasSubstr("stopped by SIGINT after"));
  EXPECT_THAT(r.out, HasSubstr("of 1000 trials: every motor was stopped"));
}

// the SSL back end: the simulated world, SIGINT, zero velocity to every robot
TEST(Cli, SslRobotSessionRunsAndStopsOnASignal) {
  const std::string ssl = std::string(KEEPOUT_SOURCE_DIR) + "/configs/robots_ssl.toml";
  const Result r = keepout("robot --config " + ssl + " --set ssl_sim.time_scale=8");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("of 3 finished trials"));
  EXPECT_THAT(r.out, HasSubstr("grSim packets sent"));
  EXPECT_THAT(r.out, HasSubstr("on the simulated world: tracking error"));
  const Result s = robot_interrupted("--config " + ssl + " --trials 100000", "signal_ssl.jsonl", "TERM");
  EXPECT_EQ(s.code, 143) << s.out;
  EXPECT_THAT(s.out, HasSubstr("stopped by SIGTERM after"));
  EXPECT_THAT(s.out, HasSubstr("every motor was stopped"));
}

// a log that cannot be written (a full disk: /dev/full) ends the session with
// the reason and a status that is not 0; it used to exit 0 with an empty log
TEST(Cli, ARobotSessionThatCannotWriteItsLogFails) {
  const std::string ssl = std::string(KEEPOUT_SOURCE_DIR) + "/configs/robots_ssl.toml";
  const Result r = keepout("robot --config " + ssl + " --set ssl_sim.time_scale=8 --log /dev/full");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_THAT(r.out, HasSubstr("/dev/full: cannot write the log: No space left on device"));
  EXPECT_THAT(r.out, HasSubstr("every motor was stopped"));
}

// --show with no display says so (exit 2) before anything moves; OpenCV's
// window used to abort inside Qt (exit 134)
TEST(Cli, ShowWithoutADisplaySaysSo) {
  const std::string ssl = std::string(KEEPOUT_SOURCE_DIR) + "/configs/robots_ssl.toml";
  for (const std::string& command : {"robot --config " + ssl + " --show", std::string("track --source 0 --show")}) {
    const Result r = keepout_cli_test::run("env -u DISPLAY -u WAYLAND_DISPLAY -u QT_QPA_PLATFORM " +
                                           std::string(KEEPOUT_CLI) + " " + command + " 2>&1");
    EXPECT_EQ(r.code, 2) << command << ": " << r.out;
    EXPECT_THAT(r.out, HasSubstr("--show: no display to show the window on")) << command;
  }
}

}  // namespace
#endif
