// The one observation spec: what a network reads of a game, laid out once.
// An agent's observation vector (its fields' names, order, bounds and
// scales, per role and team size) and its one writer. The Python
// environments (their spaces and normalisation), the deep trainer
// (keepout.deep: a checkpoint's input scales), a deep policy playing in C++
// (MlpAgent's inputs) and the match (a checkpoint's inputs checked against
// the game) all read it from here (docs/PYTHON.md, "Observations").
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "keepout/env.h"
#include "keepout/game.h"
#include "keepout/names.h"

namespace keepout {

// "features": the report's seven, then in a team of two or more the nearest
// team-mate's four (game.h); "raw": the agent's own robot, then the others in
// index order (x, y, vx, vy each), the ball (x, y), the time (s)
enum class ObservationType : std::uint8_t { kFeatures, kRaw };
inline constexpr Name<ObservationType> kObservationTypeNames[] = {{"features", ObservationType::kFeatures},
                                                                  {"raw", ObservationType::kRaw}};

// one number of an observation: the game's values lie in [low, high], and
// value / scale in [-1, 1] (distances by the arena's diagonal, angles by pi,
// speeds by the faster role's top speed; raw positions by the arena's width
// and height, the time by the limit)
struct ObservationField {
  std::string name;  // "attacker_distance", "mate_heading", "self_x", "robot2_vy", "ball_x", "time"
  double low = 0.0, high = 0.0, scale = 1.0;
};

struct ObservationSpec {
  ObservationType type = ObservationType::kFeatures;
  std::vector<ObservationField> fields;  // in the order written
  int width() const { return static_cast<int>(fields.size()); }
};

// the number of values an agent of `role` observes (no allocation)
int observation_width(const GameConfig& game, ObservationType type, Role role);
// the spec of agent `agent` (robot i: the attackers first) in `game`
ObservationSpec observation_spec(const GameConfig& game, ObservationType type, int agent);
// the features of a robot of `role`, with a team-mate's four or without,
// whatever the teams' sizes (a network's inputs: keepout.deep)
ObservationSpec feature_spec(const GameConfig& game, Role role, bool mate);

// The one writer: agent's observation after the Env's last reset or step,
// observation_width values into out (no allocation)
void write_observation(const Env& env, ObservationType type, int agent, std::span<double> out);
// the features part alone, from what an agent is shown: the seven, then as
// many of a team-mate's four as out has room for (7 or 11; zeros beyond)
void write_features(const Observation& obs, std::span<double> out);

}  // namespace keepout
