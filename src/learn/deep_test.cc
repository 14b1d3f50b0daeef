// deep policies: the forward pass, acting by evaluation.policy, the checkpoint
// and its checks (the comparison with PyTorch is tests/python/test_deep.py)
#include <cmath>
#include <filesystem>
#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "keepout/experiment.h"
#include "keepout/learn.h"

namespace keepout {
namespace {

using ::testing::HasSubstr;

// 7 inputs -> 3 tanh -> 7 outputs, weights a function of their place
MlpPolicy small_policy(MlpOutput output = MlpOutput::kLogits) {
  MlpPolicy p;
  p.role = Role::kAttacker;
  p.actions = 7;
  p.algorithm = output == MlpOutput::kLogits ? "ppo" : "dqn";
  p.output = output;
  p.epsilon = output == MlpOutput::kLogits ? 0.0 : 0.25;
  p.offset.assign(7, 1.0);
  p.scale.assign(7, 2.0);
  MlpLayer h{7, 3, MlpActivation::kTanh, {}, {}};
  for (int o = 0; o < 3; ++o)
    for (int i = 0; i < 7; ++i) h.weight.push_back(0.1 * (o + 1) - 0.05 * i);
  h.bias = {0.1, -0.2, 0.3};
  MlpLayer out{3, 7, MlpActivation::kNone, {}, {}};
  for (int o = 0; o < 7; ++o)
    for (int i = 0; i < 3; ++i) out.weight.push_back(0.3 * (i - 1) + 0.2 * o);
  out.bias.assign(7, 0.0);
  out.bias[2] = 0.5;
  p.layers = {h, out};
  return p;
}

// the same network, written out by hand
std::array<double, 7> by_hand(const MlpPolicy& p, const std::array<double, 7>& x) {
  double hidden[3];
  for (int o = 0; o < 3; ++o) {
    double s = p.layers[0].bias[static_cast<std::size_t>(o)];
    for (int i = 0; i < 7; ++i) s += (0.1 * (o + 1) - 0.05 * i) * (x[static_cast<std::size_t>(i)] - 1.0) / 2.0;
    hidden[o] = std::tanh(s);
  }
  std::array<double, 7> y{};
  for (int o = 0; o < 7; ++o) {
    double s = o == 2 ? 0.5 : 0.0;
    for (int i = 0; i < 3; ++i) s += (0.3 * (i - 1) + 0.2 * o) * hidden[i];
    y[static_cast<std::size_t>(o)] = s;
  }
  return y;
}

Observation observation(const std::array<double, 7>& x) {
  Observation o;
  std::copy(x.begin(), x.end(), o.features.begin());
  return o;
}

TEST(DeepPolicy, ForwardPassIsTheNetworkItStores) {
  const MlpPolicy p = small_policy();
  p.validate();
  const std::array<double, 7> x{900.0, 700.0, 0.5, 300.0, -1.0, 200.0, 2.0};
  std::array<double, 7> out{};
  std::vector<double> scratch(2 * static_cast<std::size_t>(p.widest()));
  p.forward(x, out, scratch);
  const auto want = by_hand(p, x);
  for (std::size_t i = 0; i < 7; ++i) EXPECT_NEAR(out[i], want[i], 1e-12) << i;
  // relu clips at 0
  MlpPolicy r = p;
  r.layers[0].activation = MlpActivation::kRelu;
  r.layers[0].bias = {-1e6, -1e6, -1e6};
  r.forward(x, out, scratch);
  EXPECT_DOUBLE_EQ(out[2], 0.5);
}

TEST(DeepPolicy, ActsByTheEvaluationPolicy) {
  const auto p = std::make_shared<const MlpPolicy>(small_policy());
  const std::array<double, 7> x{900.0, 700.0, 0.5, 300.0, -1.0, 200.0, 2.0};
  const auto y = by_hand(*p, x);
  const int best = static_cast<int>(std::max_element(y.begin(), y.end()) - y.begin());
  MlpAgent agent(p, 7);
  agent.set_evaluation(EvalPolicy::kGreedy);
  for (int i = 0; i < 20; ++i) EXPECT_EQ(agent.step(0.0, observation(x)), best);
  // sampled: the frequencies of the softmax of the logits
  agent.set_evaluation(EvalPolicy::kSample);
  std::array<double, 7> count{};
  const int n = 40000;
  for (int i = 0; i < n; ++i) count[static_cast<std::size_t>(agent.step(0.0, observation(x)))] += 1.0;
  const double top = *std::max_element(y.begin(), y.end());
  double z = 0.0;
  for (double v : y) z += std::exp(v - top);
  std::array<double, 7> probs{};
  ASSERT_TRUE(agent.last_policy(probs));
  for (std::size_t a = 0; a < 7; ++a) {
    const double want = std::exp(y[a] - top) / z;
    EXPECT_NEAR(count[a] / n, want, 4 * std::sqrt(want * (1 - want) / n) + 1e-3) << a;
    EXPECT_NEAR(probs[a], want, 1e-12) << a;
  }
  // action values sampled: epsilon-greedy, epsilon 0.25 of uniform choices
  MlpAgent q(std::make_shared<const MlpPolicy>(small_policy(MlpOutput::kQValues)), 8);
  int greedy = 0;
  for (int i = 0; i < n; ++i) greedy += q.step(0.0, observation(x)) == best ? 1 : 0;
  EXPECT_NEAR(static_cast<double>(greedy) / n, 0.75 + 0.25 / 7, 0.01);
  // a deep policy does not learn here
  EXPECT_TRUE(agent.set_frozen(true));
  EXPECT_FALSE(agent.set_frozen(false));
}

TEST(DeepPolicy, ShapesThatDoNotChainAreRefused) {
  const auto message = [](const MlpPolicy& p) {
    try {
      p.validate();
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  MlpPolicy p = small_policy();
  p.layers[1].inputs = 4;
  EXPECT_THAT(message(p), HasSubstr("layer 1 takes 4 inputs; the layer before gives 3"));
  p = small_policy();
  p.actions = 5;
  EXPECT_THAT(message(p), HasSubstr("the last layer gives 7 outputs for 5 actions"));
  p = small_policy();
  p.scale[3] = 0.0;
  EXPECT_THAT(message(p), HasSubstr("input 3: offset 1 and scale 0"));
  p = small_policy();
  p.layers[0].weight[5] = std::nan("");
  EXPECT_THAT(message(p), HasSubstr("layer 0: a weight or bias is not finite"));
  p = small_policy();
  p.layers[0].bias.pop_back();
  EXPECT_THAT(message(p), HasSubstr("layer 0: 21 weights and 2 biases for 3 x 7"));
}

class DeepCheckpoints : public ::testing::Test {
 protected:
  std::string path(const std::string& name) {
    const auto dir = std::filesystem::path(::testing::TempDir()) / "keepout_deep_test";
    std::filesystem::create_directories(dir);
    return (dir / name).string();
  }
  static std::string error(const std::function<void()>& f) {
    try {
      f();
    } catch (const std::exception& e) {
      return e.what();
    }
    return "(no error)";
  }
};

TEST_F(DeepCheckpoints, RoundTripAndEveryCommandsChecks) {
  const MlpPolicy p = small_policy();
  const std::string bytes = encode_mlp_checkpoint(p, 1234, "[rules]\ntime_limit_s = 20\n");
  // the frame: format 6, as long as it says, a CRC at the end
  EXPECT_EQ(static_cast<unsigned char>(bytes[8]), 6);
  Checkpoint c = decode_checkpoint(bytes);
  ASSERT_TRUE(c.deep);
  EXPECT_FALSE(c.agent);
  EXPECT_EQ(c.kind(), "ppo");
  EXPECT_EQ(c.role(), Role::kAttacker);
  EXPECT_EQ(c.game(), "[rules]\ntime_limit_s = 20\n");
  EXPECT_EQ(c.deep->trials(), 1234);
  EXPECT_EQ(c.deep->checkpoint(), bytes);  // saving it again writes the same bytes
  // every byte flipped is found (CRC, or a check before it)
  for (std::size_t i = 0; i < bytes.size(); i += 7) {
    std::string bad = bytes;
    bad[i] = static_cast<char>(bad[i] ^ 0x5a);
    EXPECT_THROW(decode_checkpoint(bad), std::runtime_error) << "byte " << i;
  }
  EXPECT_THAT(error([&] { decode_checkpoint(bytes.substr(0, bytes.size() - 9)); }), HasSubstr("truncated"));

  const std::string file = path("attacker.ckpt");
  {
    AtomicFile f(file);
    f.stream() << bytes;
    f.commit();
  }
  const Config cfg;
  auto agent = load_agent("ckpt:" + file, Role::kAttacker, cfg, 5);
  EXPECT_EQ(agent->name(), "ppo");
  // it plays frozen where the others learn, and keeps the game it was trained in
  auto learning = load_agent("ckpt:" + file, Role::kAttacker, cfg, 5, true);
  learning->set_game("other");
  EXPECT_EQ(learning->checkpoint(), bytes);
  EXPECT_THAT(error([&] { load_agent("ckpt:" + file, Role::kDefender, cfg, 1); }),
              HasSubstr("the checkpoint is of the attacker; it cannot play the defender"));
  Config fewer = cfg;
  fewer.game.actions.count = 5;
  EXPECT_THAT(error([&] { load_agent("ckpt:" + file, Role::kAttacker, fewer, 1); }),
              HasSubstr("a ppo policy of 7 actions, the config has actions.count = 5"));
  Config team = cfg;
  team.game.attackers = 2;
  EXPECT_THAT(error([&] { load_agent("ckpt:" + file, Role::kAttacker, team, 1); }),
              HasSubstr("a ppo network of 7 inputs; this game gives a attacker 11 (the 7 features and a team-mate's 4, "
                        "teams.attackers = 2)"));
  // a match plays it, as every command builds one
  Match match(cfg, "ckpt:" + file, "random", 3);
  for (int i = 0; i < 5; ++i) EXPECT_NE(match.run().outcome, Outcome::kRunning);
}

TEST_F(DeepCheckpoints, TileCodedLearnersAreStillWrittenAsFormat5) {
  auto g = make_agent("grawolf", 1);
  const std::string bytes = g->checkpoint();
  EXPECT_EQ(static_cast<unsigned char>(bytes[8]), 5);
  EXPECT_EQ(decode_checkpoint(bytes).kind(), "grawolf");
}

}  // namespace
}  // namespace keepout
