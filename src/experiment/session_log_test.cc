// the session record (session_log.h) and keepout fit's statistics on it (rig_fit.h)
#include <cmath>
#include <filesystem>
#include <fstream>
#include <unistd.h>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <fmt/format.h>

#include "keepout/config.h"
#include "keepout/rig_fit.h"
#include "keepout/session_log.h"

namespace keepout {
namespace {

using ::testing::HasSubstr;

std::string error_of(std::string_view line) {
  try {
    (void)decode_session_line(line);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "no error";
}

// what the session writes is what fit reads back, field by field
TEST(SessionLog, RecordsRoundTripAndMalformedLinesAreNamed) {
  DecisionRecord d;
  d.trial = 3;
  d.t = 1.23456;
  LoggedRobot a;
  a.marker = 10;
  a.role = Role::kAttacker;
  a.pos = {100.04, 200.0};
  a.vel = {-30.0, 5.55};
  a.heading = 1.00049;
  a.action = 4;
  a.nav = {900, 800};
  a.ref = Vec2{110, 210};
  LoggedRobot b;
  b.team = "yellow";
  b.id = 3;
  b.role = Role::kDefender;
  b.impeded = true;
  d.robots = {a, b};
  const std::string line = encode_decision(d);
  const SessionLine back = decode_session_line(line);
  ASSERT_EQ(back.kind, SessionLine::Kind::kDecision);
  EXPECT_EQ(back.decision.trial, 3);
  EXPECT_DOUBLE_EQ(back.decision.t, 1.235);  // to the millisecond, as logs always were
  ASSERT_EQ(back.decision.robots.size(), 2u);
  const LoggedRobot& ra = back.decision.robots[0];
  EXPECT_EQ(ra.marker, 10);
  EXPECT_FALSE(ra.team);
  EXPECT_EQ(ra.role, Role::kAttacker);
  EXPECT_DOUBLE_EQ(ra.pos.x, 100.0);  // to 0.1 mm
  EXPECT_DOUBLE_EQ(ra.vel.y, 5.6);
  EXPECT_DOUBLE_EQ(*ra.heading, 1.0);
  EXPECT_EQ(ra.action, 4);
  EXPECT_DOUBLE_EQ(ra.ref->x, 110.0);
  const LoggedRobot& rb = back.decision.robots[1];
  EXPECT_EQ(rb.team, "yellow");
  EXPECT_EQ(rb.id, 3);
  EXPECT_TRUE(rb.impeded);
  EXPECT_FALSE(rb.marker);
  EXPECT_EQ(encode_decision(back.decision), line) << "a record read back is written as it was";

  TrialRecord t;
  t.trial = 3;
  t.outcome = Outcome::kImpeded;
  t.duration_s = 2.5;
  t.decisions = 25;
  const SessionLine tb = decode_session_line(encode_trial(t));
  ASSERT_EQ(tb.kind, SessionLine::Kind::kTrial);
  EXPECT_EQ(tb.trial.outcome, Outcome::kImpeded);
  EXPECT_EQ(tb.trial.decisions, 25);
  TrialRecord ab;
  ab.trial = 4;
  ab.aborted = "a robot was lost";
  EXPECT_EQ(decode_session_line(encode_trial(ab)).trial.aborted, "a robot was lost");
  EXPECT_EQ(decode_session_line(R"({"event": "calibrated", "t": 0.5})").kind, SessionLine::Kind::kOther);

  EXPECT_THAT(error_of("{"), HasSubstr("not JSON"));
  EXPECT_THAT(error_of("[1]"), HasSubstr(R"(expected an object with "event")"));
  EXPECT_THAT(error_of(std::string(40, '[') + std::string(40, ']')), HasSubstr("nested deeper than 16 levels"));
  EXPECT_THAT(error_of(R"({"event": "decision", "trial": 1, "t": 0, "robots": [{"pos": [0, 0], "vel": [0, 0]}]})"),
              HasSubstr("robots[0].role: expected \"attacker\" or \"defender\""));
  EXPECT_THAT(error_of(R"({"event": "decision", "trial": 1, "t": 0, "robots": [{"role": "attacker", "pos": [0], "vel": [0, 0]}]})"),
              HasSubstr("robots[0].pos: expected [x, y], two numbers"));
  EXPECT_THAT(error_of(R"({"event": "decision", "trial": 1.5, "t": 0, "robots": []})"), HasSubstr("trial: expected an integer"));
  EXPECT_THAT(error_of(R"({"event": "trial", "trial": 1, "outcome": "draw"})"), HasSubstr("outcome: expected"));
}

// fit's statistics on tracks of known motion: a robot that accelerates at
// 1,000 mm/s^2 to 400 mm/s and drives on, 20 cm behind its reference
TEST(RigFit, RecoversTheTopSpeedAccelerationAndLagOfKnownTracks) {
  SessionTracks in;
  std::vector<DecisionRecord> log;
  for (int trial = 1; trial <= 30; ++trial)
    for (int k = 0; k < 40; ++k) {
      DecisionRecord d;
      d.trial = trial;
      d.t = 0.1 * k;
      const double t = d.t, t1 = 0.4;  // reaches 400 mm/s at 0.4 s
      const double x = t < t1 ? 500.0 * t * t : 80.0 + 400.0 * (t - t1);
      LoggedRobot r;
      r.role = Role::kAttacker;
      r.pos = {x + trial, 100.0};
      r.vel = {t < t1 ? 1000.0 * t : 400.0, 0.0};
      r.ref = Vec2{r.pos.x + 0.2 * 400.0, 100.0};  // 0.2 s ahead at 400 mm/s
      r.heading = 0.0;
      d.robots = {r};
      log.push_back(d);
    }
  std::vector<double> gaps;
  add_session_records(log, in, gaps);
  in.period = 0.1;
  ASSERT_EQ(in.tracks.size(), 30u);
  const RigFit f = fit_rig(in);
  const RoleFit& a = f.role[0];
  EXPECT_NEAR(a.speed.value, 400.0, 1.0);
  EXPECT_LE(a.accel.value, 1000.0 * 1.01);  // over two periods each side: an upper bound, here reached at the start
  EXPECT_GE(a.accel.value, 400.0);
  EXPECT_NEAR(a.lag.value, 0.2, 0.02);
  EXPECT_NEAR(a.turn.value, 0.0, 1e-12);
  EXPECT_LE(a.speed.lo, a.speed.value);
  EXPECT_GE(a.speed.hi, a.speed.value);
  EXPECT_EQ(f.role[1].decisions, 0u);  // no defender
  EXPECT_LT(f.velocity_noise.value, 60.0);  // the tracked velocity is the truth: only the difference's own error
  EXPECT_NEAR(f.velocity_lag.value, 0.0, 0.01);  // ... which lags nothing
  // a log whose times go back is refused, naming the field
  std::vector<DecisionRecord> back = {log[1], log[0]};
  SessionTracks bad;
  EXPECT_THROW(add_session_records(back, bad, gaps), std::invalid_argument);
}

// a tracker's velocity that lags the robot's by 0.05 s: fit reads the lag
// (observation.velocity_lag_s) and nothing left beside it
TEST(RigFit, ReadsATrackersVelocityLag) {
  SessionTracks in;
  std::vector<DecisionRecord> log;
  const auto x_at = [](double t) { return t < 0.4 ? 500.0 * t * t : 80.0 + 400.0 * (t - 0.4); };
  const auto v_at = [](double t) { return t < 0.0 ? 0.0 : t < 0.4 ? 1000.0 * t : 400.0; };
  for (int trial = 1; trial <= 20; ++trial)
    for (int k = 0; k < 30; ++k) {
      DecisionRecord d;
      d.trial = trial;
      d.t = 0.1 * k;
      LoggedRobot r;
      r.role = Role::kAttacker;
      r.pos = {x_at(d.t) + trial, 100.0};
      r.vel = {v_at(d.t - 0.05), 0.0};  // the velocity 0.05 s ago
      d.robots = {r};
      log.push_back(d);
    }
  std::vector<double> gaps;
  add_session_records(log, in, gaps);
  in.period = 0.1;
  const RigFit f = fit_rig(in);
  EXPECT_NEAR(f.velocity_lag.value, 0.05, 0.002);
  EXPECT_LT(f.velocity_rest.value, 5.0);
  EXPECT_GT(f.velocity_noise.value, 10.0);  // the error itself is there: the lag explains it
}

// read from files: an error names the file and the line
TEST(RigFit, ReadingLogsNamesTheFileAndLine) {
  const auto path = std::filesystem::path(::testing::TempDir()) / fmt::format("keepout_fit_{}.jsonl", ::getpid());
  {
    std::ofstream out(path);
    out << R"({"event": "calibrated", "t": 0})" << "\n"
        << R"({"event": "decision", "trial": 1, "t": 0, "robots": [{"role": "pilot", "pos": [0, 0], "vel": [0, 0]}]})"
        << "\n";
  }
  try {
    (void)read_session_tracks({path.string()});
    ADD_FAILURE() << "a robot of no role was read";
  } catch (const ConfigError& e) {
    EXPECT_THAT(e.what(), HasSubstr(path.string() + ":2: robots[0].role"));
  }
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace keepout
