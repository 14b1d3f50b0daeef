// deep policies (deep.h): the forward pass, the agent, the checkpoint's body
#include "keepout/deep.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

#include "keepout/observation.h"

#include "bytes.h"
#include "checkpoint_frame.h"

namespace keepout {

namespace {

// bounds a checkpoint is read against (a corrupted count never allocates much);
// an observation has at most the seven features and a team-mate's four
constexpr int kMaxMlpInputs = kNumFeatures + kMateFeatures;
constexpr int kMaxMlpWidth = 4096;
constexpr std::size_t kMaxMlpLayers = 16;

double activate(MlpActivation a, double v) {
  switch (a) {
    case MlpActivation::kTanh: return std::tanh(v);
    case MlpActivation::kRelu: return v > 0.0 ? v : 0.0;
    case MlpActivation::kNone: break;
  }
  return v;
}

int argmax(std::span<const double> v) {
  return static_cast<int>(std::max_element(v.begin(), v.end()) - v.begin());  // the first of equals
}

// the softmax of logits into p (stable: shifted by the largest)
void softmax(std::span<const double> logits, std::span<double> p) {
  const double top = *std::max_element(logits.begin(), logits.end());
  double sum = 0.0;
  for (std::size_t i = 0; i < logits.size(); ++i) sum += p[i] = std::exp(logits[i] - top);
  for (double& x : p) x /= sum;
}

}  // namespace

int MlpPolicy::widest() const {
  int w = inputs();
  for (const MlpLayer& l : layers) w = std::max(w, l.outputs);
  return w;
}

void MlpPolicy::validate() const {
  const auto fail = [](const std::string& m) { throw std::runtime_error("deep policy: " + m); };
  if (algorithm.empty() || algorithm.size() > 32)
    fail(fmt::format("algorithm \"{}\": expected a name of 1 to 32 characters", algorithm));
  if (actions < 1 || actions > 64) fail(fmt::format("{} actions; expected 1 to 64", actions));
  if (inputs() < 1 || inputs() > kMaxMlpInputs)
    fail(fmt::format("{} inputs; expected 1 to {} (the {} features, and a team-mate's {})", inputs(), kMaxMlpInputs,
                     kNumFeatures, kMateFeatures));
  if (scale.size() != offset.size()) fail(fmt::format("{} scales for {} inputs", scale.size(), offset.size()));
  for (std::size_t i = 0; i < offset.size(); ++i)
    if (!std::isfinite(offset[i]) || !std::isfinite(scale[i]) || !(scale[i] > 0.0))
      fail(fmt::format("input {}: offset {} and scale {}; expected finite numbers, the scale > 0", i, offset[i], scale[i]));
  if (layers.empty() || layers.size() > kMaxMlpLayers)
    fail(fmt::format("{} layers; expected 1 to {}", layers.size(), kMaxMlpLayers));
  int width = inputs();
  for (std::size_t k = 0; k < layers.size(); ++k) {
    const MlpLayer& l = layers[k];
    if (l.inputs != width)
      fail(fmt::format("layer {} takes {} inputs; the {} gives {}", k, l.inputs, k == 0 ? "observation" : "layer before", width));
    if (l.outputs < 1 || l.outputs > kMaxMlpWidth) fail(fmt::format("layer {}: {} outputs; expected 1 to {}", k, l.outputs, kMaxMlpWidth));
    if (l.weight.size() != static_cast<std::size_t>(l.inputs) * static_cast<std::size_t>(l.outputs) ||
        l.bias.size() != static_cast<std::size_t>(l.outputs))
      fail(fmt::format("layer {}: {} weights and {} biases for {} x {}", k, l.weight.size(), l.bias.size(), l.outputs, l.inputs));
    if (!std::all_of(l.weight.begin(), l.weight.end(), [](double v) { return std::isfinite(v); }) ||
        !std::all_of(l.bias.begin(), l.bias.end(), [](double v) { return std::isfinite(v); }))
      fail(fmt::format("layer {}: a weight or bias is not finite", k));
    width = l.outputs;
  }
  if (width != actions) fail(fmt::format("the last layer gives {} outputs for {} actions", width, actions));
  if (!(epsilon >= 0.0 && epsilon <= 1.0)) fail(fmt::format("epsilon {}; expected [0, 1]", epsilon));
}

void MlpPolicy::forward(std::span<const double> observation, std::span<double> out, std::span<double> scratch) const {
  const std::size_t w = static_cast<std::size_t>(widest());
  double* a = scratch.data();
  double* b = scratch.data() + w;
  for (std::size_t i = 0; i < offset.size(); ++i) a[i] = (observation[i] - offset[i]) / scale[i];
  for (std::size_t k = 0; k < layers.size(); ++k) {
    const MlpLayer& l = layers[k];
    double* y = k + 1 == layers.size() ? out.data() : b;
    for (int o = 0; o < l.outputs; ++o) {
      const double* row = l.weight.data() + static_cast<std::size_t>(o) * static_cast<std::size_t>(l.inputs);
      double s = l.bias[static_cast<std::size_t>(o)];
      for (int i = 0; i < l.inputs; ++i) s += row[i] * a[i];
      y[o] = activate(l.activation, s);
    }
    std::swap(a, b);
  }
}

MlpAgent::MlpAgent(std::shared_ptr<const MlpPolicy> policy, std::uint64_t seed)
    : policy_(std::move(policy)), rng_(seed) {
  const auto w = static_cast<std::size_t>(policy_->widest());
  input_.resize(static_cast<std::size_t>(policy_->inputs()));
  out_.resize(static_cast<std::size_t>(policy_->actions));
  prob_.resize(out_.size());
  scratch_.resize(2 * w);
}

std::span<const double> MlpAgent::outputs(const Observation& obs) {
  // the observation as keepout.vector_env writes it (observation.h's writer):
  // the features, then a team-mate's
  write_features(obs, input_);
  policy_->forward(input_, out_, scratch_);
  return out_;
}

int MlpAgent::choose(const Observation& obs) {
  outputs(obs);
  const auto k = static_cast<std::uint32_t>(out_.size());
  if (evaluation_ == EvalPolicy::kGreedy) return argmax(out_);
  if (policy_->output == MlpOutput::kQValues)
    return rng_.uniform() < policy_->epsilon ? static_cast<int>(rng_.below(k)) : argmax(out_);
  // a draw from the softmax, by the inverse of its cumulative sum
  softmax(out_, prob_);
  double u = rng_.uniform();
  for (std::uint32_t a = 0; a < k; ++a) {
    u -= prob_[a];
    if (u < 0.0) return static_cast<int>(a);
  }
  return static_cast<int>(k - 1);
}

bool MlpAgent::last_policy(std::span<double> out) const {
  // the probabilities of its action in the last observed state, from its outputs there
  const std::span<const double> y = out_;
  if (evaluation_ == EvalPolicy::kGreedy || policy_->output == MlpOutput::kQValues) {
    const double eps = evaluation_ == EvalPolicy::kGreedy ? 0.0 : policy_->epsilon;
    const int best = argmax(y);
    for (std::size_t a = 0; a < out.size(); ++a)
      out[a] = eps / static_cast<double>(out.size()) + (static_cast<int>(a) == best ? 1.0 - eps : 0.0);
    return true;
  }
  softmax(y, out);
  return true;
}

std::string MlpAgent::checkpoint() const { return encode_mlp_checkpoint(*policy_, trials_, game_); }

// --- the checkpoint ----------------------------------------------------------
//
// after the frame's header: kind 3 (u8), role (u8), actions (u32), algorithm
// (u8 length, bytes), output (u8), epsilon (f64), inputs (u32), offsets and
// scales (f64 each), layers (u8), each: inputs, outputs (u32), activation (u8),
// weights (f64, row-major), biases (f64); trials (u64); the game (u32 length, TOML)

std::string encode_mlp_checkpoint(const MlpPolicy& p, std::int64_t trials, std::string_view game) {
  p.validate();
  std::string out = frame::begin(frame::kMlpVersion);
  bytes::put_u8(out, frame::kMlpKind);
  bytes::put_u8(out, static_cast<std::uint8_t>(p.role));
  bytes::put_u32(out, static_cast<std::uint32_t>(p.actions));
  bytes::put_u8(out, static_cast<std::uint8_t>(p.algorithm.size()));
  out += p.algorithm;
  bytes::put_u8(out, static_cast<std::uint8_t>(p.output));
  bytes::put_f64(out, p.epsilon);
  bytes::put_u32(out, static_cast<std::uint32_t>(p.inputs()));
  for (double v : p.offset) bytes::put_f64(out, v);
  for (double v : p.scale) bytes::put_f64(out, v);
  bytes::put_u8(out, static_cast<std::uint8_t>(p.layers.size()));
  for (const MlpLayer& l : p.layers) {
    bytes::put_u32(out, static_cast<std::uint32_t>(l.inputs));
    bytes::put_u32(out, static_cast<std::uint32_t>(l.outputs));
    bytes::put_u8(out, static_cast<std::uint8_t>(l.activation));
    for (double v : l.weight) bytes::put_f64(out, v);
    for (double v : l.bias) bytes::put_f64(out, v);
  }
  bytes::put_u64(out, static_cast<std::uint64_t>(trials));
  bytes::put_u32(out, static_cast<std::uint32_t>(game.size()));
  out += game;
  frame::finish(out);
  return out;
}

namespace frame {

Checkpoint decode_mlp(std::string_view in) {
  auto p = std::make_shared<MlpPolicy>();
  const auto role = bytes::get_u8(in, "role");
  if (role > 1) throw std::runtime_error(fmt::format("corrupted: role {}", role));
  p->role = static_cast<Role>(role);
  p->actions = static_cast<int>(bytes::get_u32(in, "actions"));
  const auto name = bytes::get_u8(in, "algorithm");
  if (in.size() < name) throw std::runtime_error("truncated: ends inside the algorithm's name");
  p->algorithm = std::string(in.substr(0, name));
  in.remove_prefix(name);
  const auto output = bytes::get_u8(in, "output");
  if (output >= std::size(kMlpOutputNames)) throw std::runtime_error(fmt::format("corrupted: network output {}", output));
  p->output = static_cast<MlpOutput>(output);
  p->epsilon = bytes::get_f64(in, "epsilon");
  const auto inputs = bytes::get_u32(in, "inputs");
  if (inputs < 1 || inputs > static_cast<std::uint32_t>(kMaxMlpInputs))
    throw std::runtime_error(fmt::format("corrupted: {} inputs (1 to {})", inputs, kMaxMlpInputs));
  p->offset.resize(inputs);
  p->scale.resize(inputs);
  for (double& v : p->offset) v = bytes::get_f64(in, "input offsets");
  for (double& v : p->scale) v = bytes::get_f64(in, "input scales");
  const auto layers = bytes::get_u8(in, "layers");
  if (layers < 1 || layers > kMaxMlpLayers) throw std::runtime_error(fmt::format("corrupted: {} layers", layers));
  p->layers.resize(layers);
  for (MlpLayer& l : p->layers) {
    const auto ni = bytes::get_u32(in, "a layer's shape"), no = bytes::get_u32(in, "a layer's shape");
    if (ni < 1 || no < 1 || ni > static_cast<std::uint32_t>(kMaxMlpWidth) || no > static_cast<std::uint32_t>(kMaxMlpWidth))
      throw std::runtime_error(fmt::format("corrupted: a layer of {} x {}", no, ni));
    l.inputs = static_cast<int>(ni);
    l.outputs = static_cast<int>(no);
    const auto act = bytes::get_u8(in, "activation");
    if (act >= std::size(kMlpActivationNames)) throw std::runtime_error(fmt::format("corrupted: activation {}", act));
    l.activation = static_cast<MlpActivation>(act);
    const std::size_t n = static_cast<std::size_t>(ni) * no;
    if (in.size() < 8 * (n + no)) throw std::runtime_error("truncated: ends inside a layer's weights");
    l.weight.resize(n);
    l.bias.resize(no);
    for (double& v : l.weight) v = bytes::get_f64(in, "weights");
    for (double& v : l.bias) v = bytes::get_f64(in, "biases");
  }
  const auto trials = bytes::get_u64(in, "trial count");
  const auto n = bytes::get_u32(in, "game");
  if (n > in.size()) throw std::runtime_error(fmt::format("truncated: a game of {} bytes, {} left", n, in.size()));
  std::string game(in.substr(0, n));
  in.remove_prefix(n);
  if (!in.empty()) throw std::runtime_error(fmt::format("corrupted: {} unread bytes", in.size()));
  try {
    p->validate();
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(fmt::format("corrupted: {}", e.what()));
  }
  Checkpoint c;
  c.deep = std::make_unique<MlpAgent>(std::move(p), 0);
  c.deep->trained_in(std::move(game));
  c.deep->set_trials(static_cast<std::int64_t>(trials));
  return c;
}

}  // namespace frame

// --- Checkpoint's accessors, whichever agent it holds ---------------------------

Role Checkpoint::role() const { return deep ? deep->policy().role : agent->role(); }
const std::string& Checkpoint::game() const { return deep ? deep->game() : agent->game(); }
std::string_view Checkpoint::kind() const { return deep ? deep->name() : agent->name(); }
std::unique_ptr<Agent> Checkpoint::take() {
  if (deep) return std::move(deep);
  return std::move(agent);
}

}  // namespace keepout
