// teams, obstacles and the path planner, on hand-built scenes
#include "keepout/plan.h"

#include <gtest/gtest.h>

#include "keepout/game.h"
#include "keepout/sim.h"

namespace keepout {
namespace {

Obstacle wall(Vec2 a, Vec2 b, double thickness = 40.0) { return {Obstacle::Kind::kWall, a, b, thickness}; }
Obstacle rect(Vec2 lo, Vec2 hi) { return {Obstacle::Kind::kRect, lo, hi, 0.0}; }
Obstacle circle(Vec2 c, double r) { return {Obstacle::Kind::kCircle, c, {}, r}; }

World scene(const SimConfig& cfg, std::vector<Role> roles, std::vector<Vec2> at) { return make_world(cfg, roles, at); }

TEST(Teams, AnImpededAttackerLeavesPlayAndTheLastOneEndsTheTrial) {
  SimConfig cfg;
  cfg.latency_s = 0.0;
  // attacker 0 is touched by the defender; attacker 1 is far away
  World w = scene(cfg, {Role::kAttacker, Role::kAttacker, Role::kDefender},
                  {{600, 600}, {2300, 1900}, {600 + 170, 600}});
  const std::array<Command, 1> go = {Command{0, {1400, 1150}}};
  EXPECT_EQ(step(cfg, w, go), Outcome::kRunning);
  EXPECT_TRUE(w.robots[0].impeded);
  EXPECT_FALSE(w.robots[1].impeded);
  // it no longer moves, whatever it is told, and no longer counts
  const Vec2 held = w.robots[0].pos;
  for (int i = 0; i < 20; ++i) EXPECT_EQ(step(cfg, w, go), Outcome::kRunning);
  EXPECT_EQ(w.robots[0].pos, held);
  EXPECT_EQ(norm(w.robots[0].vel), 0.0);
  // the defender goes for the last attacker; touching it ends the trial
  w.robots[2].pos = w.robots[1].pos + Vec2{175, 0};
  EXPECT_EQ(step(cfg, w), Outcome::kImpeded);
}

TEST(Teams, AnyAttackerAtTheBallWinsAndImpededOnesCannot) {
  SimConfig cfg;
  const Vec2 t = cfg.target();
  World w = scene(cfg, {Role::kAttacker, Role::kAttacker, Role::kDefender},
                  {t + Vec2{100, 0}, {400, 400}, {2400, 400}});
  w.robots[0].impeded = true;  // left play at the ball: does not win
  EXPECT_EQ(judge(cfg, w), Outcome::kRunning);
  w.robots[1].pos = t + Vec2{0, -105};
  EXPECT_EQ(judge(cfg, w), Outcome::kAttackerWins);
}

TEST(Teams, TeamMatesDoNotPassThroughEachOther) {
  SimConfig cfg;
  cfg.latency_s = 0.0;
  World w = scene(cfg, {Role::kAttacker, Role::kAttacker, Role::kDefender},
                  {{500, 1150}, {1000, 1150}, {2600, 2100}});
  const std::array<Command, 2> swap = {Command{0, {1000, 1150}}, Command{1, {500, 1150}}};
  step(cfg, w, swap);
  double closest = 1e9;
  for (int i = 0; i < 200; ++i) {
    step(cfg, w);
    closest = std::min(closest, distance(w.robots[0].pos, w.robots[1].pos));
  }
  EXPECT_GE(closest, 2 * cfg.robot_radius_mm - 1e-3);
  EXPECT_LT(closest, 2 * cfg.robot_radius_mm + 1.0);  // they did meet
  EXPECT_LT(w.robots[0].pos.x, w.robots[1].pos.x);    // and did not swap through
}

TEST(Obstacles, SignedDistanceOfEachKind) {
  Vec2 n;
  EXPECT_NEAR(signed_distance(circle({0, 0}, 10), {13, 0}, &n), 3.0, 1e-12);
  EXPECT_NEAR(n.x, 1.0, 1e-12);
  EXPECT_NEAR(signed_distance(rect({0, 0}, {10, 20}), {15, 5}, &n), 5.0, 1e-12);
  EXPECT_NEAR(signed_distance(rect({0, 0}, {10, 20}), {9, 5}, &n), -1.0, 1e-12);
  EXPECT_NEAR(n.x, 1.0, 1e-12);
  EXPECT_NEAR(signed_distance(wall({0, 0}, {100, 0}, 10), {50, 25}, &n), 20.0, 1e-12);
  EXPECT_NEAR(n.y, 1.0, 1e-12);
  EXPECT_NEAR(signed_distance(wall({0, 0}, {100, 0}, 10), {-30, 40}), 45.0, 1e-12);
}

TEST(Obstacles, ARobotDrivenIntoAWallStopsAtItAndSlides) {
  SimConfig cfg;
  cfg.latency_s = 0.0;
  cfg.obstacles = {wall({1000, 200}, {1000, 2100})};
  World w = make_world(cfg, std::vector<Role>{Role::kAttacker}, std::vector<Vec2>{{600, 1150}});
  w.planner.reset();  // no planning: drive straight into it
  const std::array<Command, 1> c = {Command{0, {1500, 1300}}};
  step(cfg, w, c);
  for (int i = 0; i < 300; ++i) {
    step(cfg, w);
    ASSERT_GE(signed_distance(cfg.obstacles[0], w.robots[0].pos), cfg.robot_radius_mm - 1e-9) << i;
  }
  EXPECT_NEAR(w.robots[0].pos.x, 1000 - 20 - cfg.robot_radius_mm, 1e-6);
  EXPECT_GT(w.robots[0].pos.y, 1250.0);  // slid along toward the point's height
}

TEST(Planner, FindsAWayRoundAWallAndFollowsIt) {
  SimConfig cfg;
  // a wall from the top wall down to 600 mm: the way round is under its end
  // (and clear of the ball, which would end the drive)
  cfg.obstacles = {wall({1000, 2300}, {1000, 600})};
  const Planner planner(cfg);
  PlanScratch scratch;
  std::vector<Vec2> path;
  const Vec2 from{500, 1900}, to{1500, 1900};
  EXPECT_FALSE(planner.line_free(from, to));
  ASSERT_TRUE(planner.plan(from, to, scratch, path));
  ASSERT_GE(path.size(), 2u);
  EXPECT_EQ(path.back(), to);
  Vec2 at = from;
  for (Vec2 p : path) {
    EXPECT_TRUE(planner.line_free(at, p)) << p.x << " " << p.y;
    at = p;
  }
  // and the robot, given the point, drives there round the wall
  cfg.latency_s = 0.0;
  World w = make_world(cfg, std::vector<Role>{Role::kAttacker}, std::vector<Vec2>{from});
  const std::array<Command, 1> c = {Command{0, to}};
  step(cfg, w, c);
  for (int i = 0; i < 600; ++i) {
    step(cfg, w);
    ASSERT_GE(signed_distance(cfg.obstacles[0], w.robots[0].pos), cfg.robot_radius_mm - 1e-9) << i;
  }
  EXPECT_EQ(w.outcome, Outcome::kRunning);
  EXPECT_LT(distance(w.robots[0].pos, to), 1.0);
}

TEST(Planner, ReportsNoneWhenTheGoalIsWalledIn) {
  SimConfig cfg;
  // a closed box round (400, 400)
  cfg.obstacles = {wall({150, 150}, {650, 150}), wall({650, 150}, {650, 650}), wall({650, 650}, {150, 650}),
                   wall({150, 650}, {150, 150})};
  const Planner planner(cfg);
  PlanScratch scratch;
  std::vector<Vec2> path;
  EXPECT_FALSE(planner.plan({2000, 1500}, {400, 400}, scratch, path));
  EXPECT_TRUE(path.empty());
  // inside the box, the way to its middle is straight
  EXPECT_TRUE(planner.plan({330, 330}, {400, 420}, scratch, path));
}

TEST(Planner, APointInsideAnObstacleGoesToTheNearestFreePoint) {
  SimConfig cfg;
  cfg.obstacles = {circle({700, 700}, 200)};
  const Planner planner(cfg);
  const Vec2 p = planner.nearest_free({720, 700});
  EXPECT_TRUE(planner.free(p));
  EXPECT_NEAR(distance(p, {700, 700}), 200 + cfg.robot_radius_mm, 1.0);
  EXPECT_GT(p.x, 700.0);
}

TEST(Obstacles, ValidateNamesTheObstacle) {
  SimConfig cfg;
  cfg.obstacles = {circle({400, 400}, 100), rect({1500, 1000}, {1300, 1300})};
  try {
    validate(cfg);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("arena.obstacles[1]"), std::string::npos) << e.what();
  }
  cfg.obstacles = {circle(cfg.target() + Vec2{250, 0}, 100)};
  EXPECT_THROW(validate(cfg), std::invalid_argument);  // over the zone
}

}  // namespace
}  // namespace keepout
