#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "keepout/render.h"

namespace keepout {

namespace {

Rgba role_color(Role r) { return r == Role::kAttacker ? colors::kAttacker : colors::kDefender; }
Rgba with_alpha(Rgba c, std::uint8_t a) { return {c.r, c.g, c.b, a}; }

}  // namespace

int canvas_width(const SimConfig& sim, const RenderOptions& o) {
  return static_cast<int>(std::lround(sim.arena_width_mm * o.px_per_mm)) + 2 * o.margin_px;
}

int canvas_height(const SimConfig& sim, const RenderOptions& o) {
  return static_cast<int>(std::lround(sim.arena_height_mm * o.px_per_mm)) + 2 * o.margin_px + o.panel_px;
}

Vec2 to_pixels(const SimConfig& sim, const RenderOptions& o, Vec2 mm) {
  return {o.margin_px + mm.x * o.px_per_mm, o.margin_px + (sim.arena_height_mm - mm.y) * o.px_per_mm};
}

void draw(const Scene& scene, const RenderOptions& o, Canvas& cv) {
  const SimConfig& sim = scene.sim;
  const double s = o.px_per_mm;
  auto px = [&](Vec2 p) { return to_pixels(sim, o, p); };
  cv.clear({12, 14, 18});
  const Vec2 lo = px({0, sim.arena_height_mm}), hi = px({sim.arena_width_mm, 0});
  cv.fill_rect(static_cast<int>(lo.x), static_cast<int>(lo.y), static_cast<int>(hi.x - lo.x),
               static_cast<int>(hi.y - lo.y), colors::kField);
  // walls
  cv.line(lo.x, lo.y, hi.x, lo.y, 3, colors::kWall);
  cv.line(lo.x, hi.y, hi.x, hi.y, 3, colors::kWall);
  cv.line(lo.x, lo.y, lo.x, hi.y, 3, colors::kWall);
  cv.line(hi.x, lo.y, hi.x, hi.y, 3, colors::kWall);
  // target zone
  const Vec2 t = px(sim.target());
  cv.fill_circle(t.x, t.y, sim.zone_radius_mm * s, with_alpha(colors::kZone, 40));
  cv.ring(t.x, t.y, sim.zone_radius_mm * s, 2, colors::kZone);
  // obstacles
  const Rgba obstacle{120, 124, 132};
  for (const Obstacle& ob : sim.obstacles) {
    switch (ob.kind) {
      case Obstacle::Kind::kCircle: {
        const Vec2 c = px(ob.a);
        cv.fill_circle(c.x, c.y, ob.size * s, obstacle);
        break;
      }
      case Obstacle::Kind::kRect: {
        const Vec2 a = px({ob.a.x, ob.b.y}), b = px({ob.b.x, ob.a.y});
        cv.fill_rect(static_cast<int>(std::lround(a.x)), static_cast<int>(std::lround(a.y)),
                     static_cast<int>(std::lround(b.x - a.x)), static_cast<int>(std::lround(b.y - a.y)), obstacle);
        break;
      }
      case Obstacle::Kind::kWall: {
        const Vec2 a = px(ob.a), b = px(ob.b);
        cv.line(a.x, a.y, b.x, b.y, std::max(1.0, ob.size * s), obstacle);
        cv.fill_circle(a.x, a.y, 0.5 * ob.size * s, obstacle);  // the capsule's round ends
        cv.fill_circle(b.x, b.y, 0.5 * ob.size * s, obstacle);
        break;
      }
    }
  }

  // in layers, so that no robot's marks hide another's: trails, lines, choices, targets
  for (const Scene::Robot& r : scene.robots) {
    if (!o.trails || r.trail.size() < 2) continue;
    const Rgba c = role_color(r.role);
    for (std::size_t i = 1; i < r.trail.size(); ++i) {
      const Vec2 a = px(r.trail[i - 1]), b = px(r.trail[i]);
      const auto alpha = static_cast<std::uint8_t>(20 + 160 * i / r.trail.size());
      cv.line(a.x, a.y, b.x, b.y, 2, with_alpha(c, alpha));
    }
  }
  if (o.action_lines) {
    for (const Scene::Robot& r : scene.robots) {
      if (r.line.size() < 2) continue;
      const Rgba c = role_color(r.role);
      const Vec2 a = px(r.line.front()), b = px(r.line.back());
      cv.line(a.x, a.y, b.x, b.y, 1, with_alpha(c, 110));
      for (const Vec2& q : r.line) {
        const Vec2 p = px(q);
        cv.fill_circle(p.x, p.y, 3, with_alpha(c, 170));
      }
    }
    for (const Scene::Robot& r : scene.robots)
      if (r.action >= 0 && r.action < static_cast<int>(r.line.size())) {
        const Vec2 p = px(r.line[static_cast<std::size_t>(r.action)]);
        cv.fill_circle(p.x, p.y, 5, colors::kChosen);
      }
  }
  for (const Scene::Robot& r : scene.robots)
    if (r.action >= 0) {  // where it is heading: for a defender the midpoint of P_k and the attacker
      const Vec2 p = px(r.target);
      cv.ring(p.x, p.y, 7, 2, role_color(r.role));
    }
  cv.fill_circle(t.x, t.y, std::max(2.0, sim.ball_radius_mm * s), colors::kBall);
  const bool teams = std::any_of(scene.robots.begin(), scene.robots.end(), [](const Scene::Robot& r) { return r.number > 1; });
  for (const Scene::Robot& r : scene.robots) {
    const Vec2 p = px(r.pos);
    const double rr = sim.robot_radius_mm * s;
    cv.fill_circle(p.x, p.y, rr, r.impeded ? with_alpha(role_color(r.role), 90) : role_color(r.role));
    if (teams) {  // the robot's number in its team
      const std::string label = std::to_string(r.number);
      const int size = std::max(9, static_cast<int>(rr * 0.9));
      cv.text(static_cast<int>(p.x) - size * static_cast<int>(label.size()) / 3, static_cast<int>(p.y) + size / 3, label,
              size, {255, 255, 255});
    }
    const double speed = norm(r.vel);
    if (speed > 1.0) {
      const Vec2 u{r.vel.x / speed, -r.vel.y / speed};  // screen y points down
      cv.line(p.x, p.y, p.x + u.x * rr, p.y + u.y * rr, 2, {255, 255, 255});  // heading
      const double len = speed * 0.25 * s;  // where it would be in a quarter second
      cv.line(p.x + u.x * rr, p.y + u.y * rr, p.x + u.x * (rr + len), p.y + u.y * (rr + len), 1,
              {255, 255, 255, 150});
    }
  }

  if (o.panel_px <= 0) return;
  const int y0 = static_cast<int>(hi.y) + o.margin_px;
  cv.text(o.margin_px, y0 + 14,
          fmt::format("trial {}   t = {:.2f} s   attacker {} : {} defender", scene.trial, scene.time_s,
                      scene.attacker_wins, scene.defender_wins),
          14, colors::kText);
  if (!scene.status.empty()) cv.text(o.margin_px, y0 + 34, scene.status, 12, {180, 180, 180});
  if (!scene.help.empty()) cv.text(o.margin_px, y0 + o.panel_px - 8, scene.help, 11, {150, 150, 150});
  // what the marks are, each beside a small copy of it
  {
    const Rgba grey{170, 170, 170}, c = colors::kAttacker;
    int lx = o.margin_px;
    const int ly = y0 + 64;
    cv.line(lx, ly - 4, lx + 24, ly - 4, 1, with_alpha(c, 110));
    for (int i = 0; i < 3; ++i) cv.fill_circle(lx + 2 + 10 * i, ly - 4, 3, with_alpha(c, 170));
    lx += 30 + cv.text(lx + 30, ly, "action line", 10, grey) + 14;
    cv.fill_circle(lx + 5, ly - 4, 5, colors::kChosen);
    lx += 14 + cv.text(lx + 14, ly, "chosen point", 10, grey);
    const int ly2 = ly + 18;
    lx = o.margin_px;
    cv.ring(lx + 6, ly2 - 4, 7, 2, c);
    lx += 18 + cv.text(lx + 18, ly2, "where it heads", 10, grey);
    const int ly3 = ly2 + 18;
    lx = o.margin_px;
    cv.line(lx, ly3 - 4, lx + 10, ly3 - 4, 2, {255, 255, 255});
    cv.line(lx + 10, ly3 - 4, lx + 24, ly3 - 4, 1, {255, 255, 255, 150});
    cv.text(lx + 30, ly3, "heading, and where it will be in 0.25 s", 10, grey);
  }
  // the policy of each learner, below the text: a bar per action point with
  // its probability over it (".42") and the point's number under it; the
  // chosen action's bar in the chosen colour
  int x = cv.width() - o.margin_px;
  for (auto it = scene.robots.rbegin(); it != scene.robots.rend(); ++it) {
    if (it->probabilities.empty()) continue;
    const int k = static_cast<int>(it->probabilities.size());
    const int bar = kStripBarPx, gap = 5, top = y0 + kStripTopPx, height = kStripHeightPx;
    // in teams, the robot's number too: two strips may both be "attacker grawolf"
    const std::string who =
        teams ? fmt::format("{} {}", to_string(it->role), it->number) : std::string(to_string(it->role));
    const std::string label = fmt::format("{} {}: P(action)", who, it->agent);
    // wide enough for its label too: the font is monospaced, 7 px a character at 11 px
    x -= std::max(k * (bar + gap), static_cast<int>(label.size()) * 7);
    for (int a = 0; a < k; ++a) {
      const double pa = it->probabilities[static_cast<std::size_t>(a)];
      const int h = static_cast<int>(std::lround(pa * height));
      const int bx = x + a * (bar + gap);
      const Rgba c = a == it->action ? colors::kChosen : role_color(it->role);
      cv.fill_rect(bx, top + 12 + height - h, bar, h, c);
      cv.fill_rect(bx, top + 12 + height, bar, 1, {90, 90, 90});
      std::string num = fmt::format("{:.2f}", pa);
      if (num.starts_with("0.")) num.erase(0, 1);  // .42
      cv.text(bx, top + 12 + height - h - 3, num, 10, colors::kText);
      cv.text(bx + bar / 3, top + 12 + height + 12, std::to_string(a), 10, {150, 150, 150});
    }
    cv.text(x, top + 12 + height + 26, label, 11, colors::kText);
    x -= 16;
  }
}

}  // namespace keepout
