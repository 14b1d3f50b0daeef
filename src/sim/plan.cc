#include "keepout/plan.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace keepout {

namespace {

constexpr double kPlanMargin_mm = 0.5;  // planned paths keep this much more than a robot radius

Vec2 closest_on_segment(Vec2 p, Vec2 a, Vec2 b) {
  const Vec2 ab = b - a;
  const double len2 = norm2(ab);
  if (len2 == 0.0) return a;
  const double u = std::clamp(dot(p - a, ab) / len2, 0.0, 1.0);
  return a + ab * u;
}

double point_segment(Vec2 p, Vec2 a, Vec2 b) { return distance(p, closest_on_segment(p, a, b)); }


bool segments_cross(Vec2 p1, Vec2 q1, Vec2 p2, Vec2 q2) {
  const double d1 = cross(q2 - p2, p1 - p2), d2 = cross(q2 - p2, q1 - p2);
  const double d3 = cross(q1 - p1, p2 - p1), d4 = cross(q1 - p1, q2 - p1);
  return ((d1 > 0) != (d2 > 0)) && ((d3 > 0) != (d4 > 0)) && d1 != 0 && d2 != 0 && d3 != 0 && d4 != 0;
}

double segment_segment(Vec2 p1, Vec2 q1, Vec2 p2, Vec2 q2) {
  if (segments_cross(p1, q1, p2, q2)) return 0.0;
  return std::min({point_segment(p1, p2, q2), point_segment(q1, p2, q2), point_segment(p2, p1, q1),
                   point_segment(q2, p1, q1)});
}

bool inside_rect(const Obstacle& o, Vec2 p) { return p.x >= o.a.x && p.x <= o.b.x && p.y >= o.a.y && p.y <= o.b.y; }

// distance from the segment ab to the obstacle's surface (0 when they meet)
double segment_distance(const Obstacle& o, Vec2 a, Vec2 b) {
  switch (o.kind) {
    case Obstacle::Kind::kCircle: return point_segment(o.a, a, b) - o.size;
    case Obstacle::Kind::kWall: return segment_segment(o.a, o.b, a, b) - 0.5 * o.size;
    case Obstacle::Kind::kRect: {
      if (inside_rect(o, a) || inside_rect(o, b)) return 0.0;
      const Vec2 c[4] = {o.a, {o.b.x, o.a.y}, o.b, {o.a.x, o.b.y}};
      double d = std::numeric_limits<double>::infinity();
      for (int i = 0; i < 4; ++i) d = std::min(d, segment_segment(a, b, c[i], c[(i + 1) % 4]));
      return d;
    }
  }
  return 0.0;
}

constexpr int kDx[8] = {1, -1, 0, 0, 1, 1, -1, -1};
constexpr int kDy[8] = {0, 0, 1, -1, 1, -1, 1, -1};

}  // namespace

std::string_view to_string(Obstacle::Kind k) { return name_in(kObstacleKindNames, k); }

double signed_distance(const Obstacle& o, Vec2 p, Vec2* normal) {
  Vec2 n{1.0, 0.0};
  double d = 0.0;
  switch (o.kind) {
    case Obstacle::Kind::kCircle:
      n = unit_or(p - o.a, {1.0, 0.0});
      d = distance(p, o.a) - o.size;
      break;
    case Obstacle::Kind::kWall: {
      const Vec2 q = closest_on_segment(p, o.a, o.b);
      const Vec2 along = unit_or(o.b - o.a, {1.0, 0.0});
      n = unit_or(p - q, {-along.y, along.x});
      d = distance(p, q) - 0.5 * o.size;
      break;
    }
    case Obstacle::Kind::kRect: {
      if (!inside_rect(o, p)) {
        const Vec2 q{std::clamp(p.x, o.a.x, o.b.x), std::clamp(p.y, o.a.y, o.b.y)};
        n = unit_or(p - q, {1.0, 0.0});
        d = distance(p, q);
      } else {
        // inside: out through the nearest face
        const double faces[4] = {p.x - o.a.x, o.b.x - p.x, p.y - o.a.y, o.b.y - p.y};
        const Vec2 normals[4] = {{-1, 0}, {1, 0}, {0, -1}, {0, 1}};
        const int k = static_cast<int>(std::min_element(faces, faces + 4) - faces);
        n = normals[k];
        d = -faces[k];
      }
      break;
    }
  }
  if (normal != nullptr) *normal = n;
  return d;
}

bool hits_obstacle(const SimConfig& cfg, Vec2 p, double radius) {
  for (const Obstacle& o : cfg.obstacles)
    if (signed_distance(o, p) < radius) return true;
  return false;
}

Planner::Planner(const SimConfig& cfg)
    : cfg_(cfg), clearance_(cfg.robot_radius_mm + kPlanMargin_mm), cell_(cfg.plan_cell_mm) {
  const double r = clearance_;
  origin_ = {r, r};
  cols_ = std::max(1, static_cast<int>(std::floor((cfg.arena_width_mm - 2 * r) / cell_)) + 1);
  rows_ = std::max(1, static_cast<int>(std::floor((cfg.arena_height_mm - 2 * r) / cell_)) + 1);
  open_.assign(static_cast<std::size_t>(cols_) * static_cast<std::size_t>(rows_), 0);
  edges_.assign(open_.size(), 0);
  for (int y = 0; y < rows_; ++y)
    for (int x = 0; x < cols_; ++x) open_[index(x, y)] = free(centre(x, y)) ? 1 : 0;
  for (int y = 0; y < rows_; ++y)
    for (int x = 0; x < cols_; ++x) {
      if (!open_[index(x, y)]) continue;
      std::uint8_t m = 0;
      for (int k = 0; k < 8; ++k) {
        const int nx = x + kDx[k], ny = y + kDy[k];
        if (nx < 0 || ny < 0 || nx >= cols_ || ny >= rows_ || !open_[index(nx, ny)]) continue;
        if (line_free(centre(x, y), centre(nx, ny))) m |= static_cast<std::uint8_t>(1u << k);
      }
      edges_[index(x, y)] = m;
    }
}

bool Planner::clear(Vec2 p, double clearance) const {
  const double r = cfg_.robot_radius_mm;
  if (p.x < r || p.y < r || p.x > cfg_.arena_width_mm - r || p.y > cfg_.arena_height_mm - r) return false;
  return !hits_obstacle(cfg_, p, clearance);
}

bool Planner::segment_clear(Vec2 a, Vec2 b, double clearance) const {
  if (!clear(a, clearance) || !clear(b, clearance)) return false;  // the arena is convex: the ends decide the walls
  for (const Obstacle& o : cfg_.obstacles)
    if (segment_distance(o, a, b) < clearance) return false;
  return true;
}

bool Planner::free(Vec2 p) const { return clear(p, clearance_); }
bool Planner::line_free(Vec2 a, Vec2 b) const { return segment_clear(a, b, clearance_); }
bool Planner::line_clear(Vec2 a, Vec2 b) const { return segment_clear(a, b, cfg_.robot_radius_mm - 1e-6); }

Vec2 Planner::nearest_free(Vec2 p) const {
  const double lo = clearance_ + 1e-6;
  auto clamp_in = [&](Vec2 q) {
    return Vec2{std::clamp(q.x, lo, cfg_.arena_width_mm - lo), std::clamp(q.y, lo, cfg_.arena_height_mm - lo)};
  };
  p = clamp_in(p);
  for (int pass = 0; pass < 4 && !free(p); ++pass) {
    for (const Obstacle& o : cfg_.obstacles) {
      Vec2 n;
      const double d = signed_distance(o, p, &n);
      if (d < clearance_) p += n * (clearance_ - d + 1e-6);
    }
    p = clamp_in(p);
  }
  if (free(p)) return p;
  // wedged between obstacles: the nearest free cell centre
  double best = std::numeric_limits<double>::infinity();
  Vec2 out = p;
  for (int y = 0; y < rows_; ++y)
    for (int x = 0; x < cols_; ++x)
      if (open_[index(x, y)] && distance(centre(x, y), p) < best) {
        best = distance(centre(x, y), p);
        out = centre(x, y);
      }
  return out;
}

void Planner::anchors(Vec2 p, std::vector<std::int32_t>& out) const {
  out.clear();
  const int cx = static_cast<int>(std::floor((p.x - origin_.x) / cell_));
  const int cy = static_cast<int>(std::floor((p.y - origin_.y) / cell_));
  for (int reach = 1; reach <= 3 && out.empty(); ++reach)
    for (int y = cy - reach + 1; y <= cy + reach; ++y)
      for (int x = cx - reach + 1; x <= cx + reach; ++x)
        if (x >= 0 && y >= 0 && x < cols_ && y < rows_ && open_[index(x, y)] && line_free(p, centre(x, y)))
          out.push_back(static_cast<std::int32_t>(index(x, y)));
}

bool Planner::plan(Vec2 from, Vec2 to, PlanScratch& s, std::vector<Vec2>& path) const {
  path.clear();
  const Vec2 goal = nearest_free(to);
  // a robot resting against an obstacle is inside the planner's margin: plan from just outside it
  if (!free(from)) from = nearest_free(from);
  if (line_free(from, goal) || distance(from, goal) < 1e-9) {
    path.push_back(goal);
    return true;
  }
  const std::size_t n = open_.size();
  if (s.g.size() != n) {
    s.g.assign(n, 0.0);
    s.parent.assign(n, -1);
    s.seen.assign(n, 0);
    s.generation = 0;
  }
  // a new generation per plan: no clearing of g and parent
  if (++s.generation == 0) {
    std::fill(s.seen.begin(), s.seen.end(), 0);
    s.generation = 1;
  }
  const std::uint32_t open_gen = s.generation;
  auto cell_of = [&](std::int32_t c) {
    return centre(static_cast<int>(c % cols_), static_cast<int>(c / cols_));
  };
  // goal anchors, remembered in cells with their cost to the goal
  std::vector<std::int32_t>& goal_cells = s.cells;
  anchors(goal, goal_cells);
  if (goal_cells.empty()) return false;
  std::vector<std::int32_t>& start_cells = s.start_cells;
  anchors(from, start_cells);
  if (start_cells.empty()) return false;
  std::vector<double>& goal_cost = s.goal_cost;
  goal_cost.resize(goal_cells.size());
  for (std::size_t i = 0; i < goal_cells.size(); ++i) goal_cost[i] = distance(cell_of(goal_cells[i]), goal);

  auto& heap = s.heap;
  heap.clear();
  auto push = [&](double f, std::int32_t c) {
    heap.emplace_back(-f, c);
    std::push_heap(heap.begin(), heap.end());
  };
  for (std::int32_t c : start_cells) {
    const double g = distance(from, cell_of(c));
    if (s.seen[static_cast<std::size_t>(c)] == open_gen && s.g[static_cast<std::size_t>(c)] <= g) continue;
    s.seen[static_cast<std::size_t>(c)] = open_gen;
    s.g[static_cast<std::size_t>(c)] = g;
    s.parent[static_cast<std::size_t>(c)] = -1;
    push(g + distance(cell_of(c), goal), c);
  }
  double best = std::numeric_limits<double>::infinity();
  std::int32_t best_cell = -1;
  while (!heap.empty()) {
    std::pop_heap(heap.begin(), heap.end());
    const auto [neg_f, c] = heap.back();
    heap.pop_back();
    if (-neg_f >= best) break;
    const auto uc = static_cast<std::size_t>(c);
    const double g = s.g[uc];
    if (-neg_f > g + distance(cell_of(c), goal) + 1e-9) continue;  // a stale entry
    for (std::size_t i = 0; i < goal_cells.size(); ++i)
      if (goal_cells[i] == c && g + goal_cost[i] < best) {
        best = g + goal_cost[i];
        best_cell = c;
      }
    const int x = static_cast<int>(c % cols_), y = static_cast<int>(c / cols_);
    const std::uint8_t m = edges_[uc];
    for (int k = 0; k < 8; ++k) {
      if (!(m & (1u << k))) continue;
      const auto nc = static_cast<std::int32_t>(index(x + kDx[k], y + kDy[k]));
      const auto un = static_cast<std::size_t>(nc);
      const double ng = g + (k < 4 ? cell_ : cell_ * std::sqrt(2.0));
      if (s.seen[un] == open_gen && s.g[un] <= ng) continue;
      s.seen[un] = open_gen;
      s.g[un] = ng;
      s.parent[un] = c;
      push(ng + distance(cell_of(nc), goal), nc);
    }
  }
  if (best_cell < 0) return false;
  // from, the cells, the goal; then the longest straight hops that stay free
  std::vector<Vec2>& raw = s.raw;
  raw.assign(1, goal);
  for (std::int32_t c = best_cell; c >= 0; c = s.parent[static_cast<std::size_t>(c)]) raw.push_back(cell_of(c));
  raw.push_back(from);
  std::reverse(raw.begin(), raw.end());
  std::size_t i = 0;
  while (i + 1 < raw.size()) {
    std::size_t j = i + 1;
    while (j + 1 < raw.size() && line_free(raw[i], raw[j + 1])) ++j;
    path.push_back(raw[j]);
    i = j;
  }
  return true;
}

}  // namespace keepout
