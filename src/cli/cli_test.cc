// the keepout command, run as a user would
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>
#include <sstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "cli/cli_test_util.h"

namespace {

using keepout_cli_test::has_ffmpeg;
using keepout_cli_test::Result;
using keepout_cli_test::keepout;
using keepout_cli_test::slurp;
using keepout_cli_test::temp;
using ::testing::HasSubstr;
namespace fs = std::filesystem;

TEST(Cli, PlayPrintsWinTable) {
  const Result r = keepout("play --attacker heuristic --defender random --trials 200 --seed 7");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("attacker heuristic v defender random, 200 trials, seed 7"));
  EXPECT_THAT(r.out, HasSubstr("95% interval (Wilson)"));
  EXPECT_THAT(r.out, HasSubstr("attacker wins"));
  EXPECT_THAT(r.out, HasSubstr("by impeding"));
  EXPECT_THAT(r.out, HasSubstr("by time-out"));
  EXPECT_THAT(r.out, HasSubstr("trials/s"));
}

TEST(Cli, PlayJsonIsOneObjectWithTheCounts) {
  const Result r = keepout("play --trials 300 --seed 3 --json");
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["trials"], 300);
  EXPECT_EQ(j["attacker_wins"].get<int>() + j["impeded"].get<int>() + j["timeouts"].get<int>(), 300);
  EXPECT_EQ(j["defender_wins"].get<int>(), j["impeded"].get<int>() + j["timeouts"].get<int>());
  EXPECT_GT(j["mean_trial_seconds"].get<double>(), 0.0);
  EXPECT_GT(j["trials_per_second"].get<double>(), 0.0);
  const auto ci = j["attacker_wins_ci95"];
  EXPECT_LE(ci[0].get<double>(), j["attacker_wins_fraction"].get<double>());
  EXPECT_GE(ci[1].get<double>(), j["attacker_wins_fraction"].get<double>());
  // same seed, same counts
  const auto again = nlohmann::json::parse(keepout("play --trials 300 --seed 3 --json").out);
  EXPECT_EQ(again["attacker_wins"], j["attacker_wins"]);
}

TEST(Cli, BenchJsonCountsInstructionsADecisionOrSaysWhyNot) {
  const Result r = keepout("bench --seconds 0.05 --repeats 1 --threads 1 --json");
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  const std::string how = j.at("instructions");
  ASSERT_EQ(j.at("results").size(), 2u);
  for (const auto& row : j.at("results")) {
    EXPECT_GT(row.at("agent_decisions_per_second").get<double>(), 0.0);
    if (how.starts_with("perf_event")) {
      // a decision is thousands of instructions: learning ones more than random ones
      EXPECT_GT(row.at("instructions_per_decision").get<double>(), 100.0) << row;
      EXPECT_LT(row.at("instructions_per_decision").get<double>(), 1e6) << row;
    } else {
      EXPECT_THAT(how, testing::HasSubstr("unavailable (perf_event_open: "));
      EXPECT_TRUE(row.at("instructions_per_decision").is_null()) << row;
    }
  }
  if (how.starts_with("perf_event")) {
    EXPECT_GT(j["results"][1]["instructions_per_decision"].get<double>(),
              j["results"][0]["instructions_per_decision"].get<double>());
  }
}

TEST(Cli, BadConfigFailsNamingFileLineAndKey) {
  const fs::path bad = temp("keepout_cli_bad.toml");
  std::ofstream(bad) << "[arena]\nwidth_mm = 2800\n\n[defender]\nmax_speed_mm_s = 0\n";
  const Result r = keepout("play --trials 5 --config " + bad.string());
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.out, HasSubstr(bad.string() + ":5:"));
  EXPECT_THAT(r.out, HasSubstr("defender.max_speed_mm_s: must be a positive number"));

  std::ofstream(bad) << "[timing]\ntick_ms = 10\n";
  const Result u = keepout("config --config " + bad.string());
  EXPECT_EQ(u.code, 2);
  EXPECT_THAT(u.out, HasSubstr(bad.string() + ":2:1: unknown key 'timing.tick_ms'"));
  fs::remove(bad);

  const Result s = keepout("play --set rules.time_limit_s=soon");
  EXPECT_EQ(s.code, 2);
  EXPECT_THAT(s.out, HasSubstr("--set rules.time_limit_s=soon: rules.time_limit_s: expected a number"));

  const Result agent = keepout("play --attacker nobody");
  EXPECT_EQ(agent.code, 2);  // a bad value given, as a bad config value
  EXPECT_THAT(agent.out, HasSubstr("unknown agent 'nobody'; known agents: random, still, fixed:K, heuristic"));
}

TEST(Cli, ConfigDumpReadsBack) {
  const Result d = keepout("config --dump --set reward.kind=shaped --set rules.time_limit_s=12");
  ASSERT_EQ(d.code, 0) << d.out;
  EXPECT_THAT(d.out, HasSubstr("kind = \"shaped\""));
  EXPECT_THAT(d.out, HasSubstr("time_limit_s = 12.0"));
  const fs::path dumped = temp("keepout_cli_dump.toml");
  std::ofstream(dumped) << d.out;
  const Result back = keepout("config --dump --config " + dumped.string());
  EXPECT_EQ(back.out, d.out);
  // every section a file may hold: [experiment], and [sweep] (as a note when there is none)
  EXPECT_THAT(d.out, HasSubstr("\n[experiment]\n"));
  EXPECT_THAT(d.out, HasSubstr("\n# [sweep]\n"));
  // the grid's axes in alphabetical order, as configs/README.md says
  std::ofstream(dumped) << "[sweep]\n\"rules.time_limit_s\" = [5, 10]\n\"reward.kind\" = [\"terminal\", \"shaped\"]\n";
  const Result swept = keepout("config --dump --config " + dumped.string());
  EXPECT_THAT(swept.out, HasSubstr("\n[sweep]\n\"reward.kind\" = ['terminal', 'shaped']\n\"rules.time_limit_s\" = [5, 10]\n"));
  EXPECT_THAT(swept.out, ::testing::Not(HasSubstr("# [sweep]")));
  fs::remove(dumped);
}

TEST(Cli, HelpOnEverySubcommand) {
  for (const char* sub : {"", "play ", "train ", "matrix ", "tiles ", "config "}) {
    const Result r = keepout(std::string(sub) + "--help");
    EXPECT_EQ(r.code, 0) << sub;
    EXPECT_THAT(r.out, HasSubstr("--")) << sub;
  }
  EXPECT_THAT(keepout("play --help").out, HasSubstr("--record"));
}

TEST(Cli, HelpVersionAndUsageErrors) {
  // bare keepout and keepout help print the help; keepout help CMD is CMD --help
  const Result bare = keepout("", false);
  EXPECT_EQ(bare.code, 0);
  EXPECT_THAT(bare.out, HasSubstr("Subcommands:"));
  EXPECT_THAT(bare.out, HasSubstr("Exit status: 0 done; 2 a usage or config error"));
  const Result help = keepout("help", false);
  EXPECT_EQ(help.code, 0);
  EXPECT_EQ(help.out, bare.out);
  const Result help_play = keepout("help play", false);
  EXPECT_EQ(help_play.code, 0);
  EXPECT_EQ(help_play.out, keepout("play --help", false).out);
  EXPECT_THAT(help_play.out, HasSubstr("--record"));
  EXPECT_THAT(help_play.out, HasSubstr("Exit status:"));  // every command's help ends with it
  EXPECT_THAT(keepout("nxt encode --help").out, HasSubstr("Exit status:"));
  // the version and the commit it was built from
  const Result v = keepout("--version", false);
  EXPECT_EQ(v.code, 0);
  EXPECT_THAT(v.out, ::testing::MatchesRegex("keepout [0-9]+\\.[0-9]+\\.[0-9]+ \\(commit ([0-9a-f]+(-dirty)?|unknown)\\)\n"));
  EXPECT_EQ(keepout("version", false).out, v.out);
  // a parser error is a usage error: exit 2, keepout: first, where to look
  for (const std::string args : {"play --bogus", "play --trials", "nxt", "play --trials many", "config --dump x"}) {
    const Result r = keepout(args);
    EXPECT_EQ(r.code, 2) << args << "\n" << r.out;
    EXPECT_THAT(r.out, ::testing::StartsWith("keepout: ")) << args;
    EXPECT_THAT(r.out, HasSubstr(args.substr(0, args.find(' ') == std::string::npos ? args.size() : args.find(' ')) +
                                 " --help lists what it takes")) << args;
    EXPECT_THAT(r.out, ::testing::Not(HasSubstr("Run with --help"))) << args;
  }
  // an error while running is 1
  EXPECT_EQ(keepout("render /nonexistent/replay.jsonl -o x.png").code, 1);
}

TEST(Cli, BashCompletionFollowsTheCommandTree) {
  const fs::path script = temp("keepout_completion.bash"), cases = temp("keepout_completion_cases.bash");
  const Result r = keepout("completion > " + script.string());
  ASSERT_EQ(r.code, 0) << r.out;
  std::ofstream(cases) << "source " << script.string() << "\n"
                       << "c() { COMP_WORDS=(\"$@\"); COMP_CWORD=$((${#COMP_WORDS[@]} - 1)); _keepout; "
                          "echo \"${COMPREPLY[*]}\"; }\n"
                          "c keepout pl\n"
                          "c keepout nxt ''\n"
                          "c keepout play --att\n"
                          "c keepout play --attacker ''\n"
                          "c keepout play --trials 5 --attacker gr\n"
                          "c keepout oracle --role ''\n"
                          "c keepout matrix --game r\n"
                          "c keepout play --json --se\n"
                          "c keepout ssl decode --h\n"
                          "c keepout ''\n";
  const Result c = keepout_cli_test::run("bash " + cases.string() + " 2>&1");
  ASSERT_EQ(c.code, 0) << c.out;
  std::istringstream lines(c.out);
  std::vector<std::string> got;
  for (std::string line; std::getline(lines, line);) got.push_back(line);
  ASSERT_EQ(got.size(), 10u) << c.out;
  EXPECT_EQ(got[0], "plot play");
  EXPECT_EQ(got[1], "encode decode");
  EXPECT_EQ(got[2], "--attacker");
  EXPECT_EQ(got[3], "random still heuristic grawolf pg sarsa");
  EXPECT_EQ(got[4], "grawolf");
  EXPECT_EQ(got[5], "attacker defender");
  EXPECT_EQ(got[6], "rps");
  EXPECT_EQ(got[7], "--set --seed");
  EXPECT_EQ(got[8], "--help");
  // every command of keepout --help, and no other
  std::istringstream help(keepout("--help", false).out);
  std::set<std::string> listed;
  bool in_list = false;
  for (std::string line; std::getline(help, line);) {
    if (line == "Subcommands:") in_list = true;
    else if (in_list && line.starts_with("  ")) listed.insert(line.substr(2, line.find(' ', 2) - 2));
    else if (in_list) break;
  }
  std::istringstream words(got[9]);
  const std::set<std::string> offered{std::istream_iterator<std::string>(words), {}};
  EXPECT_EQ(offered, listed);
  EXPECT_GT(listed.size(), 15u);
  fs::remove(script);
  fs::remove(cases);
}

// The golden replay: any change of behaviour shows here. Regenerate it only on
// purpose, with scripts/update_golden.sh, and say why in the commit.
TEST(Cli, RecordedReplayMatchesGoldenFile) {
  const fs::path out = temp("keepout_cli_golden.jsonl");
  const Result r = keepout("play --attacker random --defender heuristic --trials 3 --seed 1 --record " +
                        out.string());
  ASSERT_EQ(r.code, 0) << r.out;
  const std::string golden = slurp(fs::path(KEEPOUT_SOURCE_DIR) / "tests/golden/replay_random_heuristic_seed1.jsonl");
  ASSERT_FALSE(golden.empty());
  EXPECT_TRUE(slurp(out) == golden) << "replay differs from tests/golden; see scripts/update_golden.sh";
  EXPECT_FALSE(fs::exists(out.string() + ".partial"));
  fs::remove(out);
}

TEST(Cli, SameSeedSameReplayBytes) {
  const fs::path a = temp("keepout_cli_det_a.jsonl"), b = temp("keepout_cli_det_b.jsonl");
  keepout("play --trials 5 --seed 99 --record " + a.string());
  keepout("play --trials 5 --seed 99 --record " + b.string());
  const std::string sa = slurp(a);
  EXPECT_FALSE(sa.empty());
  EXPECT_TRUE(sa == slurp(b));
  fs::remove(a);
  fs::remove(b);
}

}  // namespace

namespace {

TEST(Cli, TilesReproducesTiles3OnStdin) {
  std::ifstream in(std::string(KEEPOUT_SOURCE_DIR) + "/tests/data/tiles3_vectors.json");
  ASSERT_TRUE(in) << "tests/data/tiles3_vectors.json not found in the checkout";
  const auto v = nlohmann::json::parse(in);
  for (const char* name : {"random_8til_2f_1i", "walk_16til_7f_1i_wrap"}) {
    const auto& set = v["sets"][name];
    const fs::path input = temp(std::string("keepout_tiles_") + name + ".jsonl");
    {
      std::ofstream f(input);
      for (const auto& vec : set["vectors"])
        f << nlohmann::json{{"floats", vec["floats"]}, {"ints", vec["ints"]}}.dump() << "\n";
    }
    std::string args = fmt::format("tiles --tilings {} --iht {}", set["numtilings"].get<int>(),
                                   set["iht_size"].get<int>());
    if (set.contains("wrapwidths")) {
      std::string w;
      for (const auto& x : set["wrapwidths"]) w += (w.empty() ? "" : ",") + std::to_string(x.get<int>());
      args += " --wrap-widths " + w;
    }
    const Result r = keepout(args + " < " + input.string());
    ASSERT_EQ(r.code, 0) << r.out;
    std::istringstream lines(r.out);
    std::string line;
    for (const auto& vec : set["vectors"]) {
      ASSERT_TRUE(std::getline(lines, line));
      EXPECT_EQ(nlohmann::json::parse(line), vec["tiles"]) << name;
    }
    fs::remove(input);
  }
  const fs::path bad = temp("keepout_tiles_bad.jsonl");
  std::ofstream(bad) << "{\"floats\": [1, 2]}\n{\"floats\": \"x\"}\n";
  const Result r = keepout("tiles --tilings 4 < " + bad.string());
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.out, HasSubstr("stdin:2:"));
  fs::remove(bad);
}

TEST(Cli, TrainSavesCheckpointsThatPlayFrozen) {
  const fs::path dir = temp("keepout_cli_train");
  fs::remove_all(dir);
  const Result t = keepout("train --attacker grawolf --defender sarsa --trials 400 --block 200 --seed 2 --json --save " +
                           dir.string());
  ASSERT_EQ(t.code, 0) << t.out;
  const auto j = nlohmann::json::parse(t.out);
  EXPECT_EQ(j["curve"].size(), 2u);
  EXPECT_EQ(j["curve"][1]["trials"], 400);
  EXPECT_EQ(j["saved"].size(), 2u);
  ASSERT_TRUE(fs::exists(dir / "attacker.ckpt"));
  ASSERT_TRUE(fs::exists(dir / "defender.ckpt"));
  const Result p = keepout("play --trials 100 --json --attacker ckpt:" + (dir / "attacker.ckpt").string() +
                           " --defender ckpt:" + (dir / "defender.ckpt").string());
  ASSERT_EQ(p.code, 0) << p.out;
  EXPECT_EQ(nlohmann::json::parse(p.out)["trials"], 100);
  // training goes on from a checkpoint, with the same settings only
  EXPECT_EQ(keepout("train --trials 10 --attacker ckpt:" + (dir / "attacker.ckpt").string()).code, 0);
  const Result mismatch = keepout("train --trials 10 --set learner.attacker.gamma=0.9 --attacker ckpt:" +
                                  (dir / "attacker.ckpt").string());
  EXPECT_EQ(mismatch.code, 1);
  EXPECT_THAT(mismatch.out, HasSubstr("saved with other"));
  const Result wrong = keepout("play --trials 5 --defender ckpt:" + (dir / "attacker.ckpt").string());
  EXPECT_EQ(wrong.code, 1);
  EXPECT_THAT(wrong.out, HasSubstr("the checkpoint is of the attacker; it cannot play the defender"));
  fs::remove_all(dir);
}

// evaluation.policy reaches checkpoints played frozen: a GraWoLF attacker
// trained long enough wins more when it acts greedily than when it samples
TEST(Cli, PlayedCheckpointsHonourTheEvaluationPolicy) {
  const fs::path dir = temp("keepout_cli_eval");
  fs::remove_all(dir);
  const Result t = keepout("train --attacker grawolf --defender random --trials 6000 --block 3000 --eval 500 --seed 4 "
                           "--json --save " + dir.string());
  ASSERT_EQ(t.code, 0) << t.out;
  const auto curve = nlohmann::json::parse(t.out)["curve"];
  ASSERT_EQ(curve.size(), 2u);
  for (const auto& point : curve) {
    EXPECT_TRUE(point.contains("frozen_sample"));
    EXPECT_TRUE(point.contains("frozen_greedy"));
    EXPECT_GT(point["winning_steps"][0].get<double>(), 0.0);  // the attacker is GraWoLF: its steps are judged
    EXPECT_LT(point["winning_steps"][0].get<double>(), 1.0);
    EXPECT_TRUE(point["winning_steps"][1].is_null());  // the random defender has none
  }
  auto wins = [&](const std::string& policy) {
    const Result p = keepout("play --trials 3000 --seed 9 --json --set evaluation.policy=" + policy +
                             " --attacker ckpt:" + (dir / "attacker.ckpt").string());
    EXPECT_EQ(p.code, 0) << p.out;
    return nlohmann::json::parse(p.out)["attacker_wins_ci95"];
  };
  const auto sample = wins("sample"), greedy = wins("greedy");
  EXPECT_GT(greedy[0].get<double>(), sample[1].get<double>()) << "greedy " << greedy << ", sample " << sample;
  EXPECT_EQ(wins("greedy"), greedy);  // and a seed repeats it
  fs::remove_all(dir);
}

TEST(Cli, MatrixPrintsDistancesAndJson) {
  const Result r = keepout("matrix --game matching-pennies --row wolf-phc --col wolf-phc --steps 200000 --seed 3 --json");
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_LT(j["row_distance"].get<double>(), 0.1);
  EXPECT_EQ(j["row_policy"].size(), 2u);
  EXPECT_TRUE(j.contains("col_distance"));
  const fs::path csv = temp("keepout_matrix.csv");
  const Result t = keepout("matrix --game rps --steps 10000 --every 1000 --csv " + csv.string());
  ASSERT_EQ(t.code, 0) << t.out;
  EXPECT_THAT(t.out, HasSubstr("final distance from the equilibrium"));
  int rows = 0;
  std::ifstream in(csv);
  for (std::string line; std::getline(in, line);) ++rows;
  EXPECT_EQ(rows, 11);  // header and ten samples
  fs::remove(csv);
  EXPECT_NE(keepout("matrix --game chess").code, 0);
}

}  // namespace
