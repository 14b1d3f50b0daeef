// learning in Keepout, and checkpoints
#include <filesystem>
#include <fstream>

#include <fmt/format.h>
#include <gmock/gmock.h>
#include <zlib.h>
#include <gtest/gtest.h>

#include "keepout/experiment.h"
#include "keepout/env.h"
#include "keepout/learn.h"

namespace keepout {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

WinTable run(const Config& cfg, Agent& attacker, Agent& defender, int trials, Rng& rng) {
  Agent* agents[] = {&attacker, &defender};
  Trial trial(cfg.game, agents);
  WinTable t;
  for (int i = 0; i < trials; ++i) t.add(trial.run(rng));
  return t;
}

// A GraWoLF attacker trained against the random defender, then frozen, wins
// clearly more often than the random attacker does; likewise a defender.
TEST(KeepoutLearning, TrainedGraWolfBeatsRandomInBothRoles) {
  const Config cfg;
  Rng rng(derive_seed(42, 0));
  RandomAgent random_a(1), random_d(2);
  const WinTable baseline = run(cfg, random_a, random_d, 6000, rng);
  const Interval base = wilson(baseline.attacker_wins, baseline.trials);

  auto attacker = make_agent("grawolf", Role::kAttacker, cfg.learn, 7, 3);
  run(cfg, *attacker, random_d, 20000, rng);
  dynamic_cast<LearningAgent&>(*attacker).learner().set_frozen(true);
  const WinTable a = run(cfg, *attacker, random_d, 6000, rng);
  const Interval ai = wilson(a.attacker_wins, a.trials);
  EXPECT_GT(ai.lo, base.hi) << "trained attacker " << a.fraction(a.attacker_wins) << " vs random "
                            << baseline.fraction(baseline.attacker_wins);

  auto defender = make_agent("grawolf", Role::kDefender, cfg.learn, 7, 4);
  run(cfg, random_a, *defender, 40000, rng);
  dynamic_cast<LearningAgent&>(*defender).learner().set_frozen(true);
  const WinTable d = run(cfg, random_a, *defender, 6000, rng);
  const Interval di = wilson(d.attacker_wins, d.trials);
  EXPECT_LT(di.hi, base.lo) << "random attacker v trained defender " << d.fraction(d.attacker_wins)
                            << " vs random " << baseline.fraction(baseline.attacker_wins);
}

class Checkpoints : public ::testing::Test {
 protected:
  Config cfg;
  std::unique_ptr<Agent> trained(const char* kind, int trials, Rng& rng, RandomAgent& opponent) {
    auto agent = make_agent(kind, Role::kAttacker, cfg.learn, 7, 5);
    run(cfg, *agent, opponent, trials, rng);
    return agent;
  }
  static LearningAgent& la(Agent& a) { return dynamic_cast<LearningAgent&>(a); }
  std::string path(const std::string& name) { return (std::filesystem::path(::testing::TempDir()) / name).string(); }
};

TEST_F(Checkpoints, ResumedLearnerContinuesBitIdentically) {
  for (const char* kind : {"grawolf", "pg", "sarsa"}) {
    for (TileMode mode : {TileMode::kHash, TileMode::kIht}) {
      cfg.learn.tiles.mode = mode;
      Rng rng(7);
      RandomAgent opponent(8);
      auto original = trained(kind, 150, rng, opponent);
      const std::string saved = encode_checkpoint(la(*original));
      Rng rng_copy = rng;
      RandomAgent opponent_copy = opponent;

      run(cfg, *original, opponent, 150, rng);
      Checkpoint c = decode_checkpoint(saved);
      c.agent->learner().set_frozen(false);
      run(cfg, *c.agent, opponent_copy, 150, rng_copy);
      EXPECT_TRUE(encode_checkpoint(la(*original)) == encode_checkpoint(*c.agent))
          << kind << " mode " << static_cast<int>(mode);
      EXPECT_EQ(c.agent->trials(), 300);
    }
  }
}

// every learner setting that differs from its default survives the round trip,
// and the resumed learner still continues bit-identically under those settings
TEST_F(Checkpoints, NonDefaultSettingsRoundTrip) {
  LearnerConfig& l = cfg.learn.attacker;
  l.gamma = 0.7;
  l.lambda = 0.3;
  l.alpha = 0.05;
  l.alpha_scale = 2.0;
  l.alpha_decay_steps = 5000.0;
  l.delta_win = 0.1;
  l.delta_lose = 0.3;
  l.beta = 0.02;
  l.alpha_per_feature = false;
  l.actor_gamma_t = false;
  l.trace_tau = TraceTau::kPrevious;
  l.exploration = Exploration::kEpsilonGreedy;
  l.epsilon = 0.2;
  l.temperature = 0.3;
  cfg.learn.tiles.tilings = 8;
  cfg.learn.tiles.memory_size = 8192;
  cfg.learn.tiles.mode = TileMode::kIht;
  for (const char* kind : {"grawolf", "pg", "sarsa"}) {
    Rng rng(11);
    RandomAgent opponent(12);
    auto original = trained(kind, 100, rng, opponent);
    Checkpoint c = decode_checkpoint(encode_checkpoint(la(*original)));
    const LearnerConfig& r = c.learner;
    EXPECT_EQ(r.gamma, l.gamma) << kind;
    EXPECT_EQ(r.lambda, l.lambda) << kind;
    EXPECT_EQ(r.alpha, l.alpha) << kind;
    EXPECT_EQ(r.alpha_scale, l.alpha_scale) << kind;
    EXPECT_EQ(r.alpha_decay_steps, l.alpha_decay_steps) << kind;
    EXPECT_EQ(r.delta_win, l.delta_win) << kind;
    EXPECT_EQ(r.delta_lose, l.delta_lose) << kind;
    EXPECT_EQ(r.beta, l.beta) << kind;
    EXPECT_EQ(r.alpha_per_feature, l.alpha_per_feature) << kind;
    EXPECT_EQ(r.actor_gamma_t, l.actor_gamma_t) << kind;
    EXPECT_EQ(r.trace_tau, l.trace_tau) << kind;
    EXPECT_EQ(r.exploration, l.exploration) << kind;
    EXPECT_EQ(r.epsilon, l.epsilon) << kind;
    EXPECT_EQ(r.temperature, l.temperature) << kind;
    EXPECT_EQ(c.agent->tiles().config().tilings, 8) << kind;
    EXPECT_EQ(c.agent->tiles().config().memory_size, 8192u) << kind;
    EXPECT_EQ(c.agent->tiles().config().mode, TileMode::kIht) << kind;
    EXPECT_EQ(c.config_hash, learner_config_hash(cfg.learn.tiles, l, 7, la(*original).learner().kind())) << kind;
    // resumed, it learns as the original goes on learning
    Rng rng_copy = rng;
    RandomAgent opponent_copy = opponent;
    c.agent->learner().set_frozen(false);
    run(cfg, *original, opponent, 100, rng);
    run(cfg, *c.agent, opponent_copy, 100, rng_copy);
    EXPECT_TRUE(encode_checkpoint(la(*original)) == encode_checkpoint(*c.agent)) << kind;
  }
}

// a share-sensation learner records its team-mate inputs, and loads only where
// a team-mate's features are there to read
TEST_F(Checkpoints, ShareSensationLearnerNeedsATeamThatSharesSensations) {
  Config team;
  team.game.attackers = 2;
  team.learn.attacker_cooperation = Cooperation::kShareSensation;
  Match m(team, "grawolf", "random", 3);
  for (int i = 0; i < 20; ++i) m.run();
  const std::string file = path("keepout_share_sensation.ckpt");
  save_checkpoint(dynamic_cast<LearningAgent&>(m.attacker(0)), file);
  const Checkpoint c = read_checkpoint(file);
  EXPECT_EQ(c.agent->tiles().mate_features(), kMateFeatures);
  EXPECT_NE(c.config_hash, learner_config_hash(team.learn.tiles, team.learn.attacker, 7, Learner::Kind::kGraWolf));
  // in its own kind of team it plays, and resumes learning
  EXPECT_NO_THROW(load_agent("ckpt:" + file, Role::kAttacker, team, 1, true));
  // in 1 v 1, or in a team that does not share sensations, it is refused by name
  try {
    load_agent("ckpt:" + file, Role::kAttacker, Config{}, 1);
    ADD_FAILURE() << "a share-sensation checkpoint loaded into 1 v 1";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("learned with share-sensation"));
  }
  Config independent = team;
  independent.learn.attacker_cooperation = Cooperation::kIndependent;
  EXPECT_THROW(load_agent("ckpt:" + file, Role::kAttacker, independent, 1), std::runtime_error);
  // and a learner without team-mate inputs is refused where they are expected
  Match solo(Config{}, "grawolf", "random", 3);
  solo.run();
  save_checkpoint(dynamic_cast<LearningAgent&>(solo.attacker(0)), file);
  EXPECT_THROW(load_agent("ckpt:" + file, Role::kAttacker, team, 1), std::runtime_error);
  std::filesystem::remove(file);
}

TEST_F(Checkpoints, FrozenCheckpointPlaysTheSamePolicy) {
  Rng rng(3);
  RandomAgent opponent(4);
  auto agent = trained("grawolf", 300, rng, opponent);
  Checkpoint c = decode_checkpoint(encode_checkpoint(la(*agent)));
  EXPECT_TRUE(c.agent->learner().frozen());
  Observation obs;
  obs.features = {900, 500, 0.7, 300, -0.2, 100, 1.5};
  std::vector<std::uint32_t> phi(7 * 16);
  la(*agent).tiles().encode(obs.features, phi);
  std::array<double, 7> p1, p2;
  la(*agent).learner().policy(phi, p1);
  c.agent->learner().policy(phi, p2);
  EXPECT_EQ(p1, p2);
}

// a checkpoint of format 1 (before actor_gamma_t, trace_tau and the team-mate inputs) still loads,
// with the defaults those settings had
std::string data_file(const std::string& name) {
  std::ifstream in(std::string(KEEPOUT_SOURCE_DIR) + "/tests/data/checkpoints/" + name, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// a checkpoint's bytes with its length and CRC-32 made right again
std::string resealed(std::string b) {
  b.resize(b.size() - 4);
  const std::uint64_t total = b.size() + 4;
  for (int i = 0; i < 8; ++i) b[12 + static_cast<std::size_t>(i)] = static_cast<char>((total >> (8 * i)) & 0xff);
  const auto crc = static_cast<std::uint32_t>(crc32(0L, reinterpret_cast<const Bytef*>(b.data()), static_cast<uInt>(b.size())));
  for (int i = 0; i < 4; ++i) b.push_back(static_cast<char>((crc >> (8 * i)) & 0xff));
  return b;
}

// checkpoints written by keepout before format 4 (tests/data/checkpoints/README.md
// says how they were made): formats 3 and 1 load with their settings, their
// hash is the one a config of those settings has now, and written again (as
// format 4) and read back they hold exactly the same learner
TEST_F(Checkpoints, EarlierFormatsStillLoad) {
  const std::string v3a = data_file("v3_grawolf_attacker.ckpt"), v3d = data_file("v3_sarsa_defender.ckpt"),
                    v1d = data_file("v1_sarsa_defender.ckpt");
  ASSERT_FALSE(v3a.empty() || v3d.empty() || v1d.empty()) << "tests/data/checkpoints not found";
  ASSERT_EQ(v3a[8], 3);
  ASSERT_EQ(v1d[8], 1);
  const Checkpoint a = decode_checkpoint(v3a), d = decode_checkpoint(v3d), d1 = decode_checkpoint(v1d);
  EXPECT_EQ(a.learner.delta_win, 0.3);
  EXPECT_EQ(a.learner.trace_tau, TraceTau::kPrevious);
  EXPECT_EQ(d.learner.exploration, Exploration::kEpsilonGreedy);
  EXPECT_EQ(d1.learner.exploration, Exploration::kEpsilonGreedy);
  EXPECT_TRUE(d1.learner.actor_gamma_t);  // format 1 had the defaults of what came later
  EXPECT_EQ(d1.learner.trace_tau, TraceTau::kCurrent);
  TileConfig tiles;
  tiles.memory_size = 1024;
  EXPECT_EQ(a.config_hash, learner_config_hash(tiles, a.learner, 7, Learner::Kind::kGraWolf));
  EXPECT_EQ(d.config_hash, learner_config_hash(tiles, d.learner, 7, Learner::Kind::kSarsa));
  // format 4: the same learner as format 3's, without the game it was trained in
  const std::string v4a = data_file("v4_grawolf_attacker.ckpt");
  ASSERT_EQ(v4a[8], 4);
  const Checkpoint a4 = decode_checkpoint(v4a);
  EXPECT_EQ(a4.agent->game(), "");
  EXPECT_EQ(a4.config_hash, a.config_hash);
  for (const Checkpoint* c : {&a, &d, &d1, &a4}) {
    const std::string v5 = encode_checkpoint(*c->agent);
    ASSERT_EQ(v5[8], 5);
    const Checkpoint again = decode_checkpoint(v5);
    EXPECT_EQ(encode_checkpoint(*again.agent), v5);
    EXPECT_EQ(again.config_hash, c->config_hash);
  }
  EXPECT_EQ(encode_checkpoint(*a4.agent), encode_checkpoint(*a.agent));  // formats 3 and 4 hold the same learner
  EXPECT_EQ(encode_checkpoint(*d1.agent), encode_checkpoint(*d.agent));  // the same learner, formats 1 and 3
  EXPECT_GT(d.agent->trials(), 0);
}

// format 4 stores each setting by name: one it lacks takes its default, one it
// does not know is refused, and a non-default setting is part of the hash
TEST_F(Checkpoints, SettingsAreStoredByName) {
  Rng rng(3);
  RandomAgent opponent(4);
  auto agent = trained("grawolf", 20, rng, opponent);
  const std::string good = encode_checkpoint(la(*agent));
  // header 20, kind, role, actions 6, tiles 33, hash 8: the settings' count at 67
  constexpr std::size_t kSettings = 67;
  std::size_t count = 0;
  const LearnerConfig defaults;
  visit_learner_settings(defaults, [&](const auto&, const auto&) { ++count; });
  ASSERT_EQ(static_cast<std::size_t>(static_cast<unsigned char>(good[kSettings])), count);
  ASSERT_EQ(good.substr(kSettings + 1, 6), std::string("\x05gamma"));
  std::string unknown = good;
  unknown[kSettings + 6] = 'x';  // gammx
  EXPECT_THROW(
      {
        try {
          decode_checkpoint(resealed(unknown));
        } catch (const std::runtime_error& e) {
          EXPECT_THAT(e.what(), HasSubstr("unknown learner setting 'gammx'"));
          throw;
        }
      },
      std::runtime_error);
  // the first setting, gamma (0.8, the default), left out: read as its default
  std::string fewer = good;
  fewer.erase(kSettings + 1, 1 + 5 + 1 + 8);
  fewer[kSettings] = static_cast<char>(count - 1);
  const Checkpoint c = decode_checkpoint(resealed(fewer));
  EXPECT_EQ(c.learner.gamma, LearnerConfig{}.gamma);
  EXPECT_EQ(encode_checkpoint(*c.agent), good);
  LearnerConfig other;
  other.temperature = 0.2;
  EXPECT_NE(learner_config_hash(TileConfig{}, other, 7, Learner::Kind::kGraWolf),
            learner_config_hash(TileConfig{}, LearnerConfig{}, 7, Learner::Kind::kGraWolf));
}

// what callers need of a learner comes through Agent, without a downcast: its
// checkpoint, its WoLF judgements, learning on and off
TEST_F(Checkpoints, AgentsSayWhatTheyLearnedWithoutADowncast) {
  Rng rng(3);
  RandomAgent opponent(4);
  auto grawolf = trained("grawolf", 20, rng, opponent);
  auto sarsa = trained("sarsa", 20, rng, opponent);
  const Agent& g = *grawolf;
  EXPECT_EQ(g.checkpoint(), encode_checkpoint(la(*grawolf)));
  EXPECT_GT(g.wolf_steps().judged, 0);
  EXPECT_LE(g.wolf_steps().winning, g.wolf_steps().judged);
  EXPECT_EQ(sarsa->wolf_steps().judged, 0);  // SARSA has no WoLF
  EXPECT_TRUE(opponent.checkpoint().empty());
  EXPECT_EQ(opponent.wolf_steps().judged, 0);
  EXPECT_FALSE(opponent.set_frozen(true));
  EXPECT_TRUE(sarsa->set_frozen(true));
  const std::string file = path("keepout_capability.ckpt");
  EXPECT_FALSE(save_checkpoint(opponent, file));
  EXPECT_FALSE(std::filesystem::exists(file));
  EXPECT_TRUE(save_checkpoint(g, file));
  EXPECT_EQ(read_checkpoint(file).agent->checkpoint(), g.checkpoint());
  std::filesystem::remove(file);
}

TEST_F(Checkpoints, DamagedFilesFailClearly) {
  Rng rng(3);
  RandomAgent opponent(4);
  auto agent = trained("grawolf", 50, rng, opponent);
  const std::string good = encode_checkpoint(la(*agent));
  auto error = [](const std::string& bytes) {
    try {
      decode_checkpoint(bytes);
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  EXPECT_THAT(error(good.substr(0, good.size() - 10)), HasSubstr("truncated"));
  EXPECT_THAT(error(good.substr(0, 12)), HasSubstr("truncated"));
  std::string flipped = good;
  flipped[flipped.size() / 2] ^= 0x40;
  EXPECT_THAT(error(flipped), HasSubstr("corrupted: CRC-32"));
  std::string version = good;
  version[8] = static_cast<char>(kCheckpointVersion + 1);
  EXPECT_THAT(error(version), HasSubstr(fmt::format("format version {}; this keepout reads versions 1 to {}",
                                                    kCheckpointVersion + 1, kCheckpointVersion)));
  std::string magic = good;
  magic[0] = 'X';
  EXPECT_THAT(error(magic), HasSubstr("not a keepout checkpoint"));
  EXPECT_THAT(error(good + "x"), HasSubstr("1 bytes after the end"));
  EXPECT_THAT(error(""), HasSubstr("truncated"));
  EXPECT_NO_THROW(decode_checkpoint(good));
}

// a checkpoint records the game it was trained in (format 5), and a player
// can say which of its keys differ from the game it is played in
TEST_F(Checkpoints, KnowTheGameTheyWereTrainedIn) {
  const Config game = ConfigBuilder().set("attacker.max_speed_mm_s=400").set("observation.velocity_noise_mm_s=150").build();
  Match train(game, "grawolf", "heuristic", 1, true);
  for (int i = 0; i < 20; ++i) train.run();
  const Checkpoint c = decode_checkpoint(train.attacker().checkpoint());
  EXPECT_EQ(c.agent->game(), game_text(game));
  EXPECT_THAT(c.agent->game(), HasSubstr("[attacker]\nmax_accel_mm_s2 = 3000.0\nmax_speed_mm_s = 400.0\n"));
  EXPECT_THAT(c.agent->game(), Not(HasSubstr("learner")));  // the game, not how it learned
  EXPECT_TRUE(game_differences(c.agent->game(), game).empty());
  const Config here = ConfigBuilder().set("attacker.max_speed_mm_s=400").set("rules.time_limit_s=20").build();
  const std::vector<std::string> diff = game_differences(c.agent->game(), here);
  ASSERT_EQ(diff.size(), 2u);
  EXPECT_EQ(diff[0], "observation.velocity_noise_mm_s = 0.0 here, 150.0 in training");
  EXPECT_EQ(diff[1], "rules.time_limit_s = 20.0 here, 10.0 in training");
  // a checkpoint from before a key was added played its default: no
  // difference where the key has it, one where it has not
  std::string older = c.agent->game();
  const auto drop = older.find("drive = \"holonomic\"\n");
  ASSERT_NE(drop, std::string::npos) << older;
  older.erase(drop, std::string("drive = \"holonomic\"\n").size());
  EXPECT_TRUE(game_differences(older, game).empty());
  const Config cars = ConfigBuilder().set("attacker.max_speed_mm_s=400").set("observation.velocity_noise_mm_s=150")
                          .set("robots.drive=\"differential\"").set("defender.max_speed_mm_s=400").build();
  const std::vector<std::string> car_diff = game_differences(older, cars);
  ASSERT_EQ(car_diff.size(), 2u);
  EXPECT_EQ(car_diff[1], "robots.drive = \"differential\" here; the game it was trained in is older than the key, "
                         "and played \"holonomic\"");
  // learner settings are not the game
  Config other = game;
  other.learn.attacker.gamma = 0.5;
  EXPECT_TRUE(game_differences(c.agent->game(), other).empty());
  // a frozen checkpoint keeps the game it was trained in wherever it plays
  const std::string file = path("keepout_game_test.ckpt");
  ASSERT_TRUE(save_checkpoint(train.attacker(), file));
  Match play(here, "ckpt:" + file, "heuristic", 2);
  EXPECT_EQ(decode_checkpoint(play.attacker().checkpoint()).agent->game(), game_text(game));
  std::filesystem::remove(file);
}

TEST_F(Checkpoints, FilesRoundTripAndMismatchesAreRefused) {
  Rng rng(3);
  RandomAgent opponent(4);
  auto agent = trained("pg", 50, rng, opponent);
  const std::string file = path("keepout_ckpt_test.ckpt");
  save_checkpoint(la(*agent), file);
  EXPECT_FALSE(std::filesystem::exists(file + ".partial"));
  auto loaded = load_agent("ckpt:" + file, Role::kAttacker, cfg, 1);
  EXPECT_EQ(loaded->name(), "pg");
  auto error = [&](auto&& f) {
    try {
      f();
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  EXPECT_THAT(error([&] { load_agent("ckpt:" + file, Role::kDefender, cfg, 1); }),
              HasSubstr("the checkpoint is of the attacker; it cannot play the defender"));
  Config other = cfg;
  other.learn.attacker.gamma = 0.9;
  EXPECT_NO_THROW(load_agent("ckpt:" + file, Role::kAttacker, other, 1));  // frozen: settings do not matter
  EXPECT_THAT(error([&] { load_agent("ckpt:" + file, Role::kAttacker, other, 1, true); }),
              HasSubstr("saved with other [tiles] or [learner.attacker] settings"));
  Config fewer = cfg;
  fewer.game.actions.count = 5;
  EXPECT_THAT(error([&] { load_agent("ckpt:" + file, Role::kAttacker, fewer, 1); }),
              HasSubstr("learned with 7 actions"));
  EXPECT_THAT(error([&] { load_agent("ckpt:/nonexistent/a.ckpt", Role::kAttacker, cfg, 1); }),
              HasSubstr("/nonexistent/a.ckpt: cannot read checkpoint"));
  std::filesystem::resize_file(file, 100);
  EXPECT_THAT(error([&] { load_agent("ckpt:" + file, Role::kAttacker, cfg, 1); }),
              HasSubstr(file + ": truncated"));
  std::filesystem::remove(file);
}

}  // namespace
}  // namespace keepout
