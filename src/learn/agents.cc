#include <algorithm>
#include <array>
#include <limits>
#include <stdexcept>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "keepout/learn.h"

namespace keepout {

namespace {

double distance_to_segment(Vec2 p, Vec2 a, Vec2 b) {
  const Vec2 ab = b - a;
  const double len2 = norm2(ab);
  const double s = len2 > 0.0 ? std::clamp(dot(p - a, ab) / len2, 0.0, 1.0) : 0.0;
  return distance(p, a + ab * s);
}

constexpr std::array<std::string_view, 2> kAgentNames = {"random", "heuristic"};

}  // namespace

int HeuristicAgent::choose(const Observation& obs) {
  int best = 0;
  double best_cost = std::numeric_limits<double>::infinity();
  for (std::size_t k = 0; k < obs.nav_points.size(); ++k) {
    const Vec2 p = obs.nav_points[k];
    const double cost = obs.role == Role::kAttacker
                            ? distance(p, obs.target)
                            : distance_to_segment(p, obs.attacker, obs.target);
    if (cost < best_cost) {
      best_cost = cost;
      best = static_cast<int>(k);
    }
  }
  return best;
}

std::span<const std::string_view> agent_names() { return kAgentNames; }

std::unique_ptr<Agent> make_agent(std::string_view name, std::uint64_t seed) {
  if (name == "random") return std::make_unique<RandomAgent>(seed);
  if (name == "heuristic") return std::make_unique<HeuristicAgent>();
  throw std::invalid_argument(
      fmt::format("unknown agent '{}'; known agents: {}", name, fmt::join(kAgentNames, ", ")));
}

}  // namespace keepout
