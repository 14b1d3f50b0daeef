#include <cmath>
#include <filesystem>
#include <functional>
#include <fstream>

#include <fmt/format.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "keepout/experiment.h"
#include "config/keys.h"

namespace keepout {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "(no error)";
}

std::string from_text(const std::string& toml) {
  return error_of([&] { ConfigBuilder().text(toml, "exp.toml").build(); });
}

TEST(Config, DefaultsAreDesignValues) {
  const Config c = ConfigBuilder().build();
  EXPECT_EQ(c.game.sim.arena_width_mm, 2800.0);
  EXPECT_EQ(c.game.sim.defender.max_speed_mm_s, 1000.0);
  EXPECT_EQ(c.game.actions.count, 7);
  EXPECT_EQ(c.game.reward.kind, RewardKind::kTerminal);
}

TEST(Config, FileValuesAndOverridesApplyInOrder) {
  const Config c = ConfigBuilder()
                       .text("[rules]\ntime_limit_s = 20\n[reward]\nkind = \"shaped\"\n", "a.toml")
                       .set("rules.time_limit_s=30.5")
                       .set("start.angular_separation_deg = [30, 60]")
                       .set("rules.defender_may_enter_zone=true")
                       .build();
  EXPECT_EQ(c.game.sim.time_limit_s, 30.5);
  EXPECT_EQ(c.game.reward.kind, RewardKind::kShaped);
  EXPECT_EQ(c.game.start.angular_separation_deg[1], 60.0);
  EXPECT_TRUE(c.game.sim.defender_may_enter_zone);
  // a bare word is a string
  EXPECT_EQ(ConfigBuilder().set("reward.kind=shaped").build().game.reward.kind,
            RewardKind::kShaped);
}

TEST(Config, DottedKeysAndInlineTablesWorkAsInToml) {
  const Config c = ConfigBuilder().text("arena.width_mm = 3000\nattacker = { max_speed_mm_s = 1200 }\n", "b.toml").build();
  EXPECT_EQ(c.game.sim.arena_width_mm, 3000.0);
  EXPECT_EQ(c.game.sim.attacker.max_speed_mm_s, 1200.0);
}

TEST(Config, UnknownKeyNamesFileLineAndKnownKeys) {
  const std::string e = from_text("[arena]\nwidth_mm = 2800\nwidht_mm = 5\n");
  EXPECT_THAT(e, HasSubstr("exp.toml:3:1"));
  EXPECT_THAT(e, HasSubstr("unknown key 'arena.widht_mm'"));
  EXPECT_THAT(e, HasSubstr("width_mm, height_mm"));
}

TEST(Config, UnknownSectionListsSections) {
  const std::string e = from_text("\n[arean]\nwidth_mm = 5\n");
  EXPECT_THAT(e, HasSubstr("exp.toml:2:"));
  EXPECT_THAT(e, HasSubstr("'arean'"));
  EXPECT_THAT(e, HasSubstr("arena, robots"));
}

TEST(Config, WrongTypesSayWhatWasExpected) {
  EXPECT_THAT(from_text("[arena]\nwidth_mm = \"wide\"\n"),
              HasSubstr("exp.toml:2:12: arena.width_mm: expected a number, got a string \"wide\""));
  EXPECT_THAT(from_text("[actions]\ncount = 7.5\n"),
              HasSubstr("actions.count: expected an integer, got a floating-point number"));
  EXPECT_THAT(from_text("[rules]\ndefender_may_enter_zone = 1\n"),
              HasSubstr("expected true or false"));
  EXPECT_THAT(from_text("[start]\nattacker_distance_mm = [1, 2, 3]\n"),
              HasSubstr("expected [min, max], two numbers"));
  EXPECT_THAT(from_text("[reward]\nkind = \"shapped\"\n"),
              HasSubstr(R"(expected "terminal" or "shaped", got a string "shapped")"));
  EXPECT_THAT(from_text("arena = 3\n"), HasSubstr("arena: expected a table"));
}

TEST(Config, OutOfRangeNamesTheLineOfTheKey) {
  const std::string e = from_text("# comment\n[attacker]\nmax_speed_mm_s = -3\n");
  EXPECT_THAT(e, HasSubstr("exp.toml:3:"));
  EXPECT_THAT(e, HasSubstr("attacker.max_speed_mm_s: must be a positive number (got -3.0)"));
  EXPECT_THAT(from_text("[start]\nangular_separation_deg = [0, 270]\n"),
              HasSubstr("start.angular_separation_deg: must be [min, max] with 0 <= min <= max <= 180"));
  EXPECT_THAT(from_text("[timing]\ndecision_period_s = 0.105\n"),
              HasSubstr("whole number of ticks"));
}

TEST(Config, SetErrorsNameTheOverride) {
  EXPECT_THAT(error_of([] { ConfigBuilder().set("arena.widht_mm=3").build(); }),
              HasSubstr("--set arena.widht_mm=3: unknown key 'arena.widht_mm'; keys in [arena]"));
  EXPECT_THAT(error_of([] { ConfigBuilder().set("nothing").build(); }), HasSubstr("key=value"));
  EXPECT_THAT(error_of([] { ConfigBuilder().set("teams.attackers=0").build(); }),
              HasSubstr("--set teams.attackers=0: teams.attackers: must be in [1, 8]"));
  EXPECT_THAT(error_of([] { ConfigBuilder().set("actions.count=many").build(); }),
              HasSubstr("expected an integer, got a string \"many\""));
}

// a check of several keys blames the one that was set, with its file:line:col,
// not "(default value)" of the key the check is written against
TEST(Config, ChecksOfSeveralKeysBlameTheOneSet) {
  EXPECT_THAT(from_text("[timing]\ntick_s = 0.3\n"),
              HasSubstr("exp.toml:2:10: timing.latency_s: must be a whole number of ticks of timing.tick_s = 0.3 s"));
  EXPECT_THAT(from_text("[robots]\nradius_mm = 700\n"),
              HasSubstr("exp.toml:2:13: arena.zone_radius_mm: a defender must fit"));
  EXPECT_THAT(from_text("[timing]\ntick_s = 1e9\n"), HasSubstr("exp.toml:2:10: timing.latency_s: must be at least 1 tick"));
}

// a check of one obstacle names the line of that obstacle, or of its key;
// obstacles set again by --set forget the file's places
TEST(Config, ObstacleChecksNameTheirLine) {
  const std::string arena =
      "[arena]\nobstacles = [\n"
      "  {kind = \"circle\", center_mm = [700, 600], radius_mm = 150},\n"
      "  {kind = \"circle\", center_mm = [1400, 1150], radius_mm = 100},\n"
      "  {kind = \"circle\", center_mm = [300, 300], radius_mm = -5},\n]\n";
  EXPECT_THAT(from_text(arena), HasSubstr("exp.toml:4:3: arena.obstacles[1]: must leave the target zone free"));
  std::string bad_radius = arena;
  bad_radius.replace(bad_radius.find("[1400, 1150]"), 12, "[1400, 2000]");
  EXPECT_THAT(from_text(bad_radius), HasSubstr("exp.toml:5:57: arena.obstacles[2].radius_mm: must be positive"));
  EXPECT_THAT(error_of([&] {
                ConfigBuilder()
                    .text(arena, "exp.toml")
                    .set(R"(arena.obstacles=[{kind="wall", from_mm=[1,1], to_mm=[1,1], thickness_mm=3}])")
                    .build();
              }),
              HasSubstr(R"(--set arena.obstacles=[{kind="wall", from_mm=[1,1], to_mm=[1,1], thickness_mm=3}]: )"
                        "arena.obstacles[0]: from_mm and to_mm must differ"));
}

// each enum's names live in one table: the config takes every name there,
// to_string and --dump give it back, and an unknown name lists them all
TEST(Config, EnumNamesComeFromTheirOneTable) {
  for (const auto& [name, value] : kCooperationNames) {
    const Config c = ConfigBuilder().set(fmt::format("cooperation.attacker={}", name)).build();
    EXPECT_EQ(c.learn.attacker_cooperation, value);
    EXPECT_EQ(to_string(value), name);
    EXPECT_THAT(dump_config(c), HasSubstr(fmt::format("attacker = \"{}\"", name)));
    EXPECT_EQ(value_in(kCooperationNames, name), value);
  }
  for (const auto& [name, value] : kOutcomeNames) EXPECT_EQ(to_string(value), name);
  for (const auto& [name, value] : kObstacleKindNames) EXPECT_EQ(to_string(value), name);
  for (const auto& [name, value] : kTileModeNames) EXPECT_EQ(ConfigBuilder().set(fmt::format("tiles.mode={}", name)).build().learn.tiles.mode, value);
  EXPECT_EQ(value_in(kEvalPolicyNames, "greedyish"), std::nullopt);
  EXPECT_THAT(error_of([] { ConfigBuilder().set("evaluation.policy=greedyish").build(); }),
              AllOf(HasSubstr("sample"), HasSubstr("greedy")));
  // an array of an enum: the experiment's protocols, each element checked where it stands
  const Config both = ConfigBuilder().set("experiment.protocols=[\"train-eval\", \"online\"]").build();
  EXPECT_EQ(both.experiment.protocols, (std::vector<Protocol>{Protocol::kTrainEval, Protocol::kOnline}));
  EXPECT_THAT(dump_config(both), HasSubstr("protocols = ['train-eval', 'online']"));
  for (const auto& [name, value] : kProtocolNames) EXPECT_EQ(to_string(value), name);
  EXPECT_THAT(error_of([] { ConfigBuilder().text("[experiment]\nprotocols = [\"online\", \"batch\"]\n", "e.toml"); }),
              HasSubstr("e.toml:2:24: experiment.protocols: expected one of \"online\", \"train-eval\", got a string \"batch\""));
}

// validate() throws the key and the message as data, for callers that build configs in code
TEST(Config, ChecksCarryTheirKeyAndMessage) {
  SimConfig s;
  s.arena_width_mm = -1;
  try {
    validate(s);
    FAIL() << "a negative width passed";
  } catch (const InvalidConfig& e) {
    EXPECT_EQ(e.key(), "arena.width_mm");
    EXPECT_EQ(e.message(), "must be a positive number of mm, at most 1000000 (a kilometre)");
    EXPECT_STREQ(e.what(), "arena.width_mm: must be a positive number of mm, at most 1000000 (a kilometre)");
  }
  LearnerConfig l;
  l.lambda = 2;
  try {
    validate(l, "learner.defender");
    FAIL() << "lambda 2 passed";
  } catch (const InvalidConfig& e) {
    EXPECT_EQ(e.key(), "learner.defender.lambda");
  }
}

// what would set another key, or be overridden, is refused
TEST(Config, SetTakesOneValueOnOneLine) {
  EXPECT_THAT(error_of([] { ConfigBuilder().set("rules.time_limit_s=10\ntiming.tick_s=0.5").build(); }),
              HasSubstr("--set rules.time_limit_s: the value must be one line"));
  EXPECT_THAT(error_of([] { ConfigBuilder().set("rules.time_limit_s=10\rtiming.tick_s=0.5").build(); }),
              HasSubstr("must be one line"));
  const Config c = ConfigBuilder().set("rules.time_limit_s = 12  ").build();
  EXPECT_EQ(c.game.sim.time_limit_s, 12.0);
  EXPECT_THAT(error_of([] { ConfigBuilder().set("experiment.seed=99999999999999999999").build(); }),
              HasSubstr("experiment.seed"));
}

TEST(Config, SweptKeySetOnTheCommandLineIsRefused) {
  ConfigBuilder b;
  b.text("[experiment]\nname = \"x\"\n[sweep]\n\"arena.zone_radius_mm\" = [200, 300]\n", "exp.toml");
  EXPECT_NO_THROW(plan_experiment(b, true));
  b.set("arena.zone_radius_mm=250");
  EXPECT_THAT(error_of([&] { plan_experiment(b, true); }),
              HasSubstr("--set arena.zone_radius_mm=250: arena.zone_radius_mm is swept by the experiment's [sweep]"));
}

TEST(Config, SyntaxErrorsAndMissingFiles) {
  EXPECT_THAT(from_text("[arena\n"), HasSubstr("exp.toml:1:"));
  EXPECT_THAT(from_text("[arena\n"), HasSubstr("TOML syntax error"));
  EXPECT_THAT(error_of([] { ConfigBuilder().file("/nonexistent/x.toml"); }),
              HasSubstr("/nonexistent/x.toml: cannot read config file: No such file or directory"));
  // a directory opens as a stream on Linux and reads as empty: refused by name
  EXPECT_THAT(error_of([] { ConfigBuilder().file(::testing::TempDir()); }),
              HasSubstr("is a directory, not a config file"));
}

TEST(Config, DumpListsEveryKeyAndReadsBackToTheSameConfig) {
  const Config c = ConfigBuilder()
                       .set("reward.kind=shaped")
                       .set("arena.width_mm=3001.25")
                       .set("start.attacker_distance_mm=[800, 1200]")
                       .build();
  const std::string dump = dump_config(c);
  for (const std::string& key : config_keys()) {
    const std::string leaf = key.substr(key.rfind('.') + 1);
    EXPECT_THAT(dump, HasSubstr("\n" + leaf + " = ")) << key;
  }
  const Config back = ConfigBuilder().text(dump, "dump.toml").build();
  EXPECT_EQ(dump_config(back), dump);
  EXPECT_EQ(back.game.sim.arena_width_mm, 3001.25);
  EXPECT_EQ(back.game.start.attacker_distance_mm[1], 1200.0);
  EXPECT_THAT(dump_config(ConfigBuilder().build()), HasSubstr("defender_distance_mm = [0.0, inf]"));
}

// a string with a line break was dumped as a multi-line literal, whose first
// line break a reader drops ("\n" read back as "")
TEST(Config, DumpedStringsReadBackExactly) {
  for (const std::string s : {"\n", "a\nb", "\r\n'''x", "'\"\\\t\x01\x7f", "", "plain", "it's"}) {
    const Config c = ConfigBuilder().set("experiment.report_grid=" + keys::basic_toml_string(s)).build();
    EXPECT_EQ(c.experiment.report_grid, s);
    const std::string dump = dump_config(c);
    EXPECT_EQ(ConfigBuilder().text(dump, "dump.toml").build().experiment.report_grid, s) << dump;
  }
  // what has no line break is written as before (experiments compare the dump's text on --resume)
  EXPECT_THAT(dump_config(ConfigBuilder().build()), HasSubstr("pairings = ['random:random']"));
}

TEST(Config, EvaluationPolicyAndLearnerOptions) {
  const Config d = ConfigBuilder().build();
  EXPECT_EQ(d.learn.evaluation, EvalPolicy::kSample);
  EXPECT_TRUE(d.learn.attacker.actor_gamma_t);
  EXPECT_EQ(d.learn.defender.trace_tau, TraceTau::kCurrent);
  EXPECT_TRUE(std::isnan(d.learn.attacker.gamma_per_s));
  const Config c = ConfigBuilder()
                       .set("evaluation.policy=greedy")
                       .set("learner.attacker.actor_gamma_t=false")
                       .set("learner.defender.trace_tau=previous")
                       .build();
  EXPECT_EQ(c.learn.evaluation, EvalPolicy::kGreedy);
  EXPECT_FALSE(c.learn.attacker.actor_gamma_t);
  EXPECT_EQ(c.learn.defender.trace_tau, TraceTau::kPrevious);
  const std::string dump = dump_config(c);
  EXPECT_THAT(dump, HasSubstr("[evaluation]\npolicy = \"greedy\""));
  EXPECT_EQ(dump_config(ConfigBuilder().text(dump, "dump.toml").build()), dump);
  EXPECT_THAT(error_of([] { ConfigBuilder().set("evaluation.policy=best").build(); }),
              HasSubstr("evaluation.policy: expected \"sample\" or \"greedy\", got a string \"best\""));
}

// a discount per second of game time: gamma = gamma_per_s ^ decision period
TEST(Config, GammaPerSecondSetsTheDiscountPerDecision) {
  const Config c = ConfigBuilder()
                       .set("learner.defender.gamma_per_s=0.5")
                       .set("timing.decision_period_s=0.2")
                       .build();
  EXPECT_EQ(c.learn.defender.gamma, std::pow(0.5, 0.2));
  EXPECT_EQ(c.learn.attacker.gamma, 0.8);  // the other role keeps its own
  // the dump carries both, and reads back to the same
  const std::string dump = dump_config(c);
  EXPECT_EQ(ConfigBuilder().text(dump, "dump.toml").build().learn.defender.gamma, std::pow(0.5, 0.2));
  // both set, and they disagree: an error naming both
  EXPECT_THAT(error_of([] {
                ConfigBuilder().set("learner.attacker.gamma=0.9").set("learner.attacker.gamma_per_s=0.5").build();
              }),
              HasSubstr("--set learner.attacker.gamma=0.9: learner.attacker.gamma = 0.9 and "
                        "learner.attacker.gamma_per_s = 0.5 disagree"));
  EXPECT_THAT(error_of([] { ConfigBuilder().set("learner.attacker.gamma_per_s=1.5").build(); }),
              HasSubstr("learner.attacker.gamma_per_s: must be in [0, 1] (nan: unset)"));
}

TEST(Config, ReadsFiles) {
  const auto path = std::filesystem::path(::testing::TempDir()) / "keepout_config_reads.toml";
  std::ofstream(path) << "[defender]\nmax_speed_mm_s = 1200\n";
  EXPECT_EQ(ConfigBuilder().file(path.string()).build().game.sim.defender.max_speed_mm_s, 1200.0);
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace keepout
