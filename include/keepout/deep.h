// learn's deep policies: a multilayer perceptron that keepout.deep (Python,
// PyTorch; docs/PYTHON.md, "Deep RL") trained, evaluated here without PyTorch
// by a small forward pass, and played by every command as an Agent (ckpt:PATH).
// It plays frozen everywhere: it learns only in keepout.deep.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "keepout/geom.h"
#include "keepout/game.h"

namespace keepout {

enum class MlpActivation : std::uint8_t { kNone, kTanh, kRelu };
inline constexpr Name<MlpActivation> kMlpActivationNames[] = {
    {"none", MlpActivation::kNone}, {"tanh", MlpActivation::kTanh}, {"relu", MlpActivation::kRelu}};

// what the last layer gives: logits of a Gibbs policy (PPO's actor), or
// action values (DQN's Q network)
enum class MlpOutput : std::uint8_t { kLogits, kQValues };
inline constexpr Name<MlpOutput> kMlpOutputNames[] = {{"logits", MlpOutput::kLogits}, {"q-values", MlpOutput::kQValues}};

// one affine layer and its activation: y = act(W x + b), W row-major
// (outputs x inputs), as torch.nn.Linear stores its weight
struct MlpLayer {
  int inputs = 0;
  int outputs = 0;
  MlpActivation activation = MlpActivation::kNone;
  std::vector<double> weight;
  std::vector<double> bias;
};

// A network and what it needs to be played. Its input is the agent's
// observation as keepout.vector_env gives it (the report's seven features,
// and in a team the nearest team-mate's four), each scaled as
// (x - offset) / scale. Immutable once built; an MlpAgent holds it shared.
struct MlpPolicy {
  Role role = Role::kAttacker;
  int actions = 0;
  std::string algorithm;  // "ppo" or "dqn": what trained it (shown, not used)
  MlpOutput output = MlpOutput::kLogits;
  double epsilon = 0.0;   // q-values: the chance of a uniform action when sampling
  std::vector<double> offset, scale;
  std::vector<MlpLayer> layers;

  int inputs() const { return static_cast<int>(offset.size()); }
  int widest() const;  // the widest layer, for a forward pass's scratch
  // throws std::runtime_error saying what does not fit: the layers' shapes
  // chained from inputs() to actions, finite weights, scales > 0
  void validate() const;
  // the network's outputs (actions of them) for one observation; scratch holds
  // 2 * widest() doubles. Allocates nothing.
  void forward(std::span<const double> observation, std::span<double> out, std::span<double> scratch) const;
};

// A deep policy as an Agent: acts by evaluation.policy (sample: a draw from
// the softmax of the logits, or epsilon-greedy over the action values;
// greedy: the best output, ties to the lowest index). Not thread-safe: it
// writes its scratch and its generator.
class MlpAgent final : public Agent {
 public:
  MlpAgent(std::shared_ptr<const MlpPolicy> policy, std::uint64_t seed);
  std::string_view name() const override { return policy_->algorithm; }
  int start(const Observation& obs) override { return choose(obs); }
  int step(double, const Observation& obs) override { return choose(obs); }
  void end(double, const Observation&) override {}
  // it does not learn here: frozen it is, and unfreezing is refused (false)
  bool set_frozen(bool frozen) override { return frozen; }
  void set_evaluation(EvalPolicy policy) override { evaluation_ = policy; }
  EvalPolicy evaluation() const override { return evaluation_; }
  bool last_policy(std::span<double> out) const override;
  // frozen always, it keeps the game it was trained in (trained_in): a match's set_game is ignored
  void set_game(std::string) override {}
  void trained_in(std::string toml) { game_ = std::move(toml); }
  std::string checkpoint() const override;

  const MlpPolicy& policy() const { return *policy_; }
  const std::string& game() const { return game_; }
  std::int64_t trials() const { return trials_; }
  void set_trials(std::int64_t n) { trials_ = n; }
  void seed(std::uint64_t s) { rng_ = Rng(s); }
  // the network's outputs for an observation as the agent sees it
  std::span<const double> outputs(const Observation& obs);

 private:
  int choose(const Observation& obs);

  std::shared_ptr<const MlpPolicy> policy_;
  Rng rng_;
  EvalPolicy evaluation_ = EvalPolicy::kSample;
  std::vector<double> input_, out_, prob_, scratch_;
  std::string game_;
  std::int64_t trials_ = 0;
};

// the checkpoint of a deep policy (kind "mlp", format 6; docs/ALGORITHMS.md):
// keepout's frame (magic, version, length, CRC-32) around the network
std::string encode_mlp_checkpoint(const MlpPolicy& policy, std::int64_t trials, std::string_view game);

}  // namespace keepout
