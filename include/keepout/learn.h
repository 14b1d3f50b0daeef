// learn: the agents. Each one owns its seeded generator, so a run is
// reproducible whatever else runs beside it.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>

#include "keepout/game.h"

namespace keepout {

// uniform over the K action points
class RandomAgent final : public Agent {
 public:
  explicit RandomAgent(std::uint64_t seed) : rng_(seed) {}
  std::string_view name() const override { return "random"; }
  int start(const Observation& obs) override { return pick(obs); }
  int step(double, const Observation& obs) override { return pick(obs); }
  void end(double, const Observation&) override {}

 private:
  int pick(const Observation& obs) {
    return static_cast<int>(rng_.below(static_cast<std::uint32_t>(obs.nav_points.size())));
  }
  Rng rng_;
};

// a fixed strategy: the attacker heads straight at the ball (the action point
// nearest T); the defender interposes (the action whose point lies nearest the
// attacker-ball segment). Exact ties go to the lowest index.
class HeuristicAgent final : public Agent {
 public:
  std::string_view name() const override { return "heuristic"; }
  int start(const Observation& obs) override { return choose(obs); }
  int step(double, const Observation& obs) override { return choose(obs); }
  void end(double, const Observation&) override {}

  static int choose(const Observation& obs);
};

// the agent names make_agent knows, for help texts and errors
std::span<const std::string_view> agent_names();

// an agent by name; throws std::invalid_argument listing the known names
std::unique_ptr<Agent> make_agent(std::string_view name, std::uint64_t seed);

}  // namespace keepout
