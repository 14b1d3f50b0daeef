// plan: paths round static obstacles. A robot's centre must stay a robot
// radius away from every obstacle; the planner searches an occupancy grid of
// cell centres (A*, 8-connected, octile distance), whose edges are checked
// exactly against the obstacles once, then shortens the path by line of sight.
// Part of the sim module.
#pragma once

#include <cstdint>
#include <vector>

#include "keepout/geom.h"
#include "keepout/sim.h"

namespace keepout {

// the planner's working memory, reused from plan to plan (step keeps one per thread)
struct PlanScratch {
  std::vector<double> g;
  std::vector<std::int32_t> parent;
  std::vector<std::uint32_t> seen;  // generation stamps
  std::vector<std::pair<double, std::int32_t>> heap;
  std::vector<std::int32_t> cells, start_cells;  // the goal's and the start's anchor cells
  std::vector<double> goal_cost;
  std::vector<Vec2> raw;  // the path before smoothing
  std::uint32_t generation = 0;
};

// The obstacles' occupancy grid of one SimConfig, built once and immutable
// after: shared by the copies of an Env and safe to read from many threads
// (each brings its own PlanScratch).
class Planner {
 public:
  explicit Planner(const SimConfig& cfg);

  // a robot centred at p overlaps no obstacle and stays inside the walls
  bool free(Vec2 p) const;
  // a robot can go straight from a to b keeping the planner's margin (half a
  // millimetre) from every obstacle
  bool line_free(Vec2 a, Vec2 b) const;
  // ... without touching one (no margin): whether a planned path still holds
  bool line_clear(Vec2 a, Vec2 b) const;
  // p moved to the nearest point a robot can stand on: out of obstacles, inside the walls
  Vec2 nearest_free(Vec2 p) const;

  // waypoints from `from` to `to` (to projected by nearest_free), ending at the
  // goal, not including `from`; false (path empty) when no path exists
  bool plan(Vec2 from, Vec2 to, PlanScratch& scratch, std::vector<Vec2>& path) const;

  int columns() const { return cols_; }
  int rows() const { return rows_; }

 private:
  std::size_t index(int col, int row) const { return static_cast<std::size_t>(row) * static_cast<std::size_t>(cols_) + static_cast<std::size_t>(col); }
  Vec2 centre(int col, int row) const { return {origin_.x + col * cell_, origin_.y + row * cell_}; }
  bool clear(Vec2 p, double clearance) const;
  bool segment_clear(Vec2 a, Vec2 b, double clearance) const;
  // grid cells near p from which a robot can go straight to p
  void anchors(Vec2 p, std::vector<std::int32_t>& out) const;

  SimConfig cfg_;
  double clearance_;
  double cell_;
  Vec2 origin_;
  int cols_ = 0, rows_ = 0;
  std::vector<std::uint8_t> open_;   // cell centre free
  std::vector<std::uint8_t> edges_;  // bit k: the move to neighbour k is free
};

}  // namespace keepout
