#include "keepout/render.h"

#include <filesystem>
#include <fstream>
#include <sstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "keepout/experiment.h"
#include "keepout/learn.h"

namespace keepout {
namespace {

using ::testing::HasSubstr;

bool near(Rgba a, Rgba b, int tol = 12) {
  return std::abs(a.r - b.r) <= tol && std::abs(a.g - b.g) <= tol && std::abs(a.b - b.b) <= tol;
}

Scene hand_scene() {
  Scene s;
  const Vec2 t = s.sim.target();
  Scene::Robot a, d;
  a.role = Role::kAttacker;
  a.pos = t + Vec2{900.0, 300.0};
  a.action = 5;
  a.line.resize(7);
  action_points(ActionConfig{}, t, a.pos, a.line);
  a.target = a.line[5];
  d.role = Role::kDefender;
  d.pos = t + Vec2{-700.0, -400.0};
  d.action = 1;
  d.line = a.line;
  d.target = defender_point(a.line[1], a.pos);
  s.robots = {a, d};
  return s;
}

// obstacles in grey where they are; in teams each robot carries its number
// (white pixels on its disc), an impeded one is faded
TEST(Render, ObstaclesAndNumberedTeams) {
  Scene s = hand_scene();
  s.sim.obstacles = {{Obstacle::Kind::kCircle, {500, 500}, {}, 150},
                     {Obstacle::Kind::kRect, {2000, 1600}, {2300, 1900}, 0},
                     {Obstacle::Kind::kWall, {300, 1800}, {900, 2000}, 40}};
  Scene::Robot a2 = s.robots[0];
  a2.pos = {2400, 500};
  a2.number = 2;
  a2.impeded = true;
  a2.action = -1;
  s.robots.insert(s.robots.begin() + 1, a2);
  RenderOptions o;
  Canvas c(canvas_width(s.sim, o), canvas_height(s.sim, o));
  draw(s, o, c);
  auto at = [&](Vec2 mm) {
    const Vec2 p = to_pixels(s.sim, o, mm);
    return c.at(static_cast<int>(p.x), static_cast<int>(p.y));
  };
  const Rgba grey{120, 124, 132};
  EXPECT_TRUE(near(at({500, 500}), grey));
  EXPECT_TRUE(near(at({2150, 1750}), grey));
  EXPECT_TRUE(near(at({600, 1900}), grey));
  EXPECT_FALSE(near(at({1200, 500}), grey));
  // white digits on the robots' discs
  auto white_on = [&](Vec2 mm) {
    const Vec2 p = to_pixels(s.sim, o, mm);
    int n = 0;
    for (int y = -15; y <= 15; ++y)
      for (int x = -15; x <= 15; ++x) n += near(c.at(static_cast<int>(p.x) + x, static_cast<int>(p.y) + y), {255, 255, 255}, 40);
    return n;
  };
  EXPECT_GT(white_on(s.robots[0].pos), 5);
  // the impeded attacker is drawn faded: not the full attacker green at its edge
  EXPECT_FALSE(near(at(a2.pos + Vec2{0, 70}), colors::kAttacker));
}

TEST(Render, HandBuiltWorldLandsWhereItShould) {
  const Scene s = hand_scene();
  RenderOptions o;
  Canvas c(canvas_width(s.sim, o), canvas_height(s.sim, o));
  EXPECT_EQ(c.width(), 2800 / 4 + 32);
  EXPECT_EQ(c.height(), 2300 / 4 + 32 + 170);
  draw(s, o, c);
  auto at = [&](Vec2 mm) {
    const Vec2 p = to_pixels(s.sim, o, mm);
    return c.at(static_cast<int>(p.x), static_cast<int>(p.y));
  };
  EXPECT_TRUE(near(at(s.robots[0].pos), colors::kAttacker));  // green attacker
  EXPECT_TRUE(near(at(s.robots[1].pos), colors::kDefender));  // blue defender
  EXPECT_TRUE(near(at(s.sim.target()), colors::kBall));
  // the zone's circle, straight above T on its radius
  EXPECT_TRUE(near(at(s.sim.target() + Vec2{0.0, 300.0}), colors::kZone, 40));
  // the chosen action points are highlighted, the others are not
  EXPECT_TRUE(near(at(s.robots[0].line[5]), colors::kChosen));
  EXPECT_TRUE(near(at(s.robots[0].line[1]), colors::kChosen));  // the defender's choice
  EXPECT_FALSE(near(at(s.robots[0].line[3] + Vec2{0, 0}), colors::kChosen));
  // empty field far from everything
  EXPECT_TRUE(near(at({200.0, 2100.0}), colors::kField, 2));
  // y points up: a robot near the top wall is drawn near the top of the picture
  EXPECT_LT(to_pixels(s.sim, o, {100, 2200}).y, to_pixels(s.sim, o, {100, 100}).y);
}

// a learner's policy under the arena: a bar per action, as tall as its
// probability, the chosen one in the chosen colour
TEST(Render, ActionProbabilityStripShowsThePolicy) {
  Scene s = hand_scene();
  s.robots[0].probabilities = {0.1, 0.1, 0.1, 0.1, 0.1, 0.5, 0.0};  // action 5 chosen
  RenderOptions o;
  Canvas c(canvas_width(s.sim, o), canvas_height(s.sim, o));
  draw(s, o, c);
  const int k = 7, bar = kStripBarPx, gap = 5;
  const int x0 = c.width() - o.margin_px - std::max(k * (bar + gap), 150);
  const int y0 = static_cast<int>(std::lround(s.sim.arena_height_mm * o.px_per_mm)) + 2 * o.margin_px;
  const int base = y0 + kStripTopPx + 12 + kStripHeightPx;  // the bars' foot
  auto column = [&](int a, int dy) { return c.at(x0 + a * (bar + gap) + bar / 2, base - dy); };
  EXPECT_TRUE(near(column(5, 2), colors::kChosen));
  EXPECT_TRUE(near(column(5, kStripHeightPx / 2 - 3), colors::kChosen));  // 0.5 of the height
  EXPECT_FALSE(near(column(5, kStripHeightPx / 2 + 8), colors::kChosen));
  EXPECT_TRUE(near(column(0, 2), colors::kAttacker));
  EXPECT_FALSE(near(column(0, kStripHeightPx / 10 + 14), colors::kAttacker));  // 0.1: short, its number over it
  EXPECT_FALSE(near(column(6, 2), colors::kAttacker));  // 0: no bar
}

// in teams each strip names its robot ("attacker 2 grawolf: P(action)"), and
// the strips are as wide as their labels: the labels neither touch nor run
// off the picture (they did, with two learners on a side)
TEST(Render, TeamStripsNameTheirRobotsAndKeepApart) {
  Scene s = hand_scene();
  s.robots.pop_back();  // only the attackers learn
  s.robots[0].agent = "grawolf";
  s.robots[0].probabilities = {0.1, 0.1, 0.1, 0.1, 0.1, 0.5, 0.0};
  Scene::Robot a2 = s.robots[0];
  a2.number = 2;
  a2.pos = {2400, 500};
  s.robots.push_back(a2);
  RenderOptions o;
  Canvas c(canvas_width(s.sim, o), canvas_height(s.sim, o));
  draw(s, o, c);
  const int y0 = static_cast<int>(std::lround(s.sim.arena_height_mm * o.px_per_mm)) + 2 * o.margin_px;
  const int baseline = y0 + kStripTopPx + 12 + kStripHeightPx + 26;
  auto ink = [&](int x) {  // label text in this column
    for (int y = baseline - 9; y <= baseline + 2; ++y)
      if (near(c.at(x, y), colors::kText, 60)) return true;
    return false;
  };
  // where each strip starts: its first bar, at the bars' foot (bars are 5 px apart)
  const int foot = y0 + kStripTopPx + 12 + kStripHeightPx - 2;
  std::vector<int> starts;
  for (int x = 0, since = 100; x < c.width(); ++x, ++since) {
    const Rgba p = c.at(x, foot);
    if (!near(p, colors::kAttacker) && !near(p, colors::kChosen)) continue;
    if (since > 10) starts.push_back(x);
    since = 0;
  }
  ASSERT_EQ(starts.size(), 2u);
  for (int x = starts[1] - 10; x < starts[1]; ++x) EXPECT_FALSE(ink(x)) << "the left label runs up to the right strip, x " << x;
  int last = -1;
  for (int x = 0; x < c.width(); ++x)
    if (ink(x)) last = x;
  EXPECT_LE(last, c.width() - o.margin_px) << "a label runs into the margin";
  // two labels of 29 characters, about 7 px each: "attacker 1 grawolf: P(action)"
  EXPECT_GE(last - starts[0], 29 * 7 + 16 + 29 * 7 - 14);
}

TEST(Render, PngRoundTripsThroughLibpng) {
  const Scene s = hand_scene();
  RenderOptions o;
  o.px_per_mm = 0.1;
  o.panel_px = 0;
  Canvas c(canvas_width(s.sim, o), canvas_height(s.sim, o));
  draw(s, o, c);
  const auto path = (std::filesystem::path(::testing::TempDir()) / "keepout_render_test.png").string();
  write_png(c, path);
  std::ifstream in(path, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), {});
  ASSERT_GT(bytes.size(), 100u);
  EXPECT_EQ(bytes.substr(1, 3), "PNG");
  auto be32 = [&](std::size_t i) {
    return (static_cast<unsigned char>(bytes[i]) << 24) | (static_cast<unsigned char>(bytes[i + 1]) << 16) |
           (static_cast<unsigned char>(bytes[i + 2]) << 8) | static_cast<unsigned char>(bytes[i + 3]);
  };
  EXPECT_EQ(be32(16), static_cast<unsigned>(c.width()));
  EXPECT_EQ(be32(20), static_cast<unsigned>(c.height()));
  std::filesystem::remove(path);
}

TEST(Render, TextNeedsTheFontAndDrawsSomething) {
  Canvas c(200, 40);
  c.clear({0, 0, 0});
  const int w = c.text(4, 30, "trial 12", 16, colors::kText);
  ASSERT_GT(w, 40) << "DejaVu Sans Mono (fonts-dejavu-core) not found";
  int lit = 0;
  for (int y = 0; y < 40; ++y)
    for (int x = 0; x < 200; ++x) lit += c.at(x, y).r > 100;
  EXPECT_GT(lit, 30);
}

std::string write(const std::string& name, const std::string& text) {
  const auto path = (std::filesystem::path(::testing::TempDir()) / name).string();
  std::ofstream(path) << text;
  return path;
}

std::string recorded(int trials) {
  Match match(Config{}, "random", "heuristic", 3);
  std::ostringstream out;
  ReplayWriter w(out);
  for (int i = 0; i < trials; ++i) match.run(&w);
  return out.str();
}

TEST(ReadReplay, ReadsWhatTheWriterWrote) {
  const std::string text = recorded(2);
  const Replay r = read_replay(write("keepout_rr_ok.jsonl", text));
  ASSERT_EQ(r.trials.size(), 2u);
  EXPECT_TRUE(r.warnings.empty());
  EXPECT_EQ(r.trials[1].frames.front().tick, 0);
  EXPECT_EQ(r.trials[0].frames.front().robots.size(), 2u);
  EXPECT_FALSE(r.trials[0].outcome.empty());
  EXPECT_EQ(r.actions.line_length_factor, 3.0);
  // the score: the trials before it, and on its last tick its own outcome too (as the viewer counts)
  EXPECT_EQ(replay_scene(r, 1, 0).attacker_wins + replay_scene(r, 1, 0).defender_wins, 1);
  EXPECT_EQ(replay_scene(r, 0, r.trials[0].frames.size() - 2).attacker_wins +
                replay_scene(r, 0, r.trials[0].frames.size() - 2).defender_wins, 0);
  const Scene end0 = replay_scene(r, 0, r.trials[0].frames.size() - 1);
  EXPECT_EQ(end0.attacker_wins, r.trials[0].outcome == "attacker_wins" ? 1 : 0);
  EXPECT_EQ(end0.attacker_wins + end0.defender_wins, 1);
  const Scene s = replay_scene(r, 1, r.trials[1].frames.size() - 1);
  EXPECT_EQ(s.attacker_wins + s.defender_wins, 2);
  EXPECT_EQ(s.robots[0].line.size(), 7u);
  EXPECT_THAT(s.status, HasSubstr("outcome"));
}

TEST(ReadReplay, TruncatedLastTrialIsKeptWithAWarning) {
  std::string text = recorded(2);
  text.resize(text.size() - 500);  // cut inside the second trial, mid-line
  const Replay r = read_replay(write("keepout_rr_cut.jsonl", text));
  ASSERT_EQ(r.trials.size(), 2u);
  EXPECT_TRUE(r.trials[1].outcome.empty());
  ASSERT_FALSE(r.warnings.empty());
  EXPECT_THAT(r.warnings.back(), HasSubstr("truncated"));
}

TEST(ReadReplay, MalformedLinesNameTheLine) {
  const std::string good = recorded(1);
  const auto header_end = good.find('\n') + 1;
  auto error = [&](const std::string& text) {
    try {
      read_replay(write("keepout_rr_bad.jsonl", text));
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  EXPECT_THAT(error(good.substr(0, header_end) + "{not json\n" + good.substr(header_end)),
              HasSubstr("keepout_rr_bad.jsonl:2: not JSON"));
  EXPECT_THAT(error("{\"trial\": 0}\n"), HasSubstr(":1: expected the replay header"));
  std::string no_x = good;
  const auto pos = no_x.find("\"x\":", header_end);
  no_x.replace(pos, 4, "\"q\":");
  EXPECT_THAT(error(no_x), HasSubstr(":2: expected a number \"x\""));
  EXPECT_THAT(error(""), HasSubstr("no replay header"));
  EXPECT_THROW(read_replay("/nonexistent/r.jsonl"), std::runtime_error);
}

}  // namespace
}  // namespace keepout

namespace keepout {
namespace {

// a live trial's scene: a learner shows its action probabilities (through the
// Agent interface, no downcast), an agent that does not learn shows none
TEST(Scene, LearnersShowTheirPolicyOthersNone) {
  const GameConfig cfg;
  auto a = make_agent("grawolf", 1, Role::kAttacker);
  auto d = make_agent("random", 2, Role::kDefender);
  Agent* agents[] = {a.get(), d.get()};
  Trial trial(cfg, agents);
  Rng rng(3);
  trial.begin(rng);
  trial.advance();  // the first decision
  const Scene s = trial_scene(trial, agents);
  ASSERT_EQ(s.robots.size(), 2u);
  ASSERT_EQ(s.robots[0].probabilities.size(), static_cast<std::size_t>(cfg.actions.count));
  double sum = 0;
  for (double p : s.robots[0].probabilities) sum += p;
  EXPECT_NEAR(sum, 1.0, 1e-12);
  EXPECT_TRUE(s.robots[1].probabilities.empty());
  EXPECT_EQ(s.robots[0].agent, "grawolf");
  // and the capabilities behind it: only a learner can be frozen
  EXPECT_TRUE(a->set_frozen(true));
  EXPECT_FALSE(d->set_frozen(true));
  EXPECT_TRUE(dynamic_cast<LearningAgent&>(*a).learner().frozen());
}

}  // namespace
}  // namespace keepout
