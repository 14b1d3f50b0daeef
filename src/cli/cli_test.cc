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

using keepout_cli_test::keepout;
using keepout_cli_test::Result;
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

#include <signal.h>
#include <spawn.h>
#include <sqlite3.h>

#include <chrono>
#include <thread>

extern char** environ;

namespace {

const char* kKillConfig = R"(
[experiment]
name = "kill"
seed = 3
seeds = 60
protocols = ["train-eval"]
pairings = ["grawolf:random"]
train_trials = 400
eval_trials = 100
block = 100
)";

std::int64_t count_runs(const std::string& db) {
  sqlite3* h = nullptr;
  std::int64_t n = -1;
  if (sqlite3_open_v2(db.c_str(), &h, SQLITE_OPEN_READONLY, nullptr) == SQLITE_OK) {
    sqlite3_busy_timeout(h, 1000);
    sqlite3_stmt* st = nullptr;
    if (sqlite3_prepare_v2(h, "SELECT count(*) FROM runs", -1, &st, nullptr) == SQLITE_OK && sqlite3_step(st) == SQLITE_ROW)
      n = sqlite3_column_int64(st, 0);
    sqlite3_finalize(st);
  }
  sqlite3_close(h);
  return n;
}

std::string dump_runs(const std::string& db) {
  sqlite3* h = nullptr;
  std::string out;
  sqlite3_open_v2(db.c_str(), &h, SQLITE_OPEN_READONLY, nullptr);
  sqlite3_stmt* st = nullptr;
  sqlite3_prepare_v2(h, "SELECT run, cell, seed, trials, attacker_wins, impeded, timeouts, total_seconds, "
                        "attacker_return FROM runs ORDER BY run", -1, &st, nullptr);
  while (sqlite3_step(st) == SQLITE_ROW) {
    for (int c = 0; c < 9; ++c) out += std::string(reinterpret_cast<const char*>(sqlite3_column_text(st, c))) + ",";
    out += "\n";
  }
  sqlite3_finalize(st);
  sqlite3_prepare_v2(h, "SELECT run, phase, block, attacker_wins, defender_return FROM blocks ORDER BY run, phase, block",
                     -1, &st, nullptr);
  while (sqlite3_step(st) == SQLITE_ROW) {
    for (int c = 0; c < 5; ++c) out += std::string(reinterpret_cast<const char*>(sqlite3_column_text(st, c))) + ",";
    out += "\n";
  }
  sqlite3_finalize(st);
  sqlite3_close(h);
  return out;
}

void remove_db(const fs::path& db) {
  for (const char* s : {"", "-wal", "-shm"}) fs::remove(db.string() + s);
}

// SIGKILL at an arbitrary moment loses only unfinished runs; resumed, the
// results equal an uninterrupted experiment's
TEST(Cli, ExperimentKilledAndResumedEqualsUninterrupted) {
  const fs::path cfg = temp("keepout_kill.toml"), killed = temp("keepout_kill.db"), whole = temp("keepout_whole.db");
  std::ofstream(cfg) << kKillConfig;
  remove_db(killed);
  remove_db(whole);
  const Result w = keepout("experiment " + cfg.string() + " --threads 2 --db " + whole.string());
  ASSERT_EQ(w.code, 0) << w.out;

  const std::string bin = KEEPOUT_CLI, file = cfg.string(), db = killed.string();
  std::vector<std::string> args = {bin, "experiment", file, "--threads", "1", "--db", db};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
  pid_t pid;
  ASSERT_EQ(posix_spawn(&pid, bin.c_str(), &fa, nullptr, argv.data(), environ), 0);
  posix_spawn_file_actions_destroy(&fa);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  std::int64_t done = 0;
  while ((done = count_runs(db)) < 5 && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  // a second writer while the first runs: a clear error, not SQLite's "database is locked"
  const Result second = keepout("experiment " + file + " --resume --db " + db);
  EXPECT_EQ(second.code, 1);
  EXPECT_THAT(second.out, HasSubstr("another keepout process is writing to this database"));
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the experiment finished before it could be killed";
  const std::int64_t at_kill = count_runs(db);
  EXPECT_GE(at_kill, 5);
  EXPECT_LT(at_kill, 60) << "nothing was left to resume";

  const Result again = keepout("experiment " + file + " --db " + db);
  EXPECT_EQ(again.code, 1);
  EXPECT_THAT(again.out, HasSubstr("--resume"));
  // the unfinished database says so wherever it is read: its summary's cells are not complete
  const fs::path csv_part = temp("keepout_kill_part_csv");
  ASSERT_EQ(keepout("export " + db + " --csv " + csv_part.string()).code, 0);
  EXPECT_THAT(slurp(csv_part / "summary.csv"), HasSubstr(",false,"));
  fs::remove_all(csv_part);
  const Result r = keepout("experiment " + file + " --threads 2 --resume --db " + db);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr(fmt::format("--resume: {} of the 60 runs are finished and kept; {} to run", at_kill,
                                           60 - at_kill)));
  EXPECT_EQ(count_runs(db), 60);
  EXPECT_EQ(dump_runs(db), dump_runs(whole.string()));
  // the summary is aggregated in run order: the same bytes however the runs were stored
  const fs::path csv_killed = temp("keepout_kill_csv"), csv_whole = temp("keepout_whole_csv");
  ASSERT_EQ(keepout("export " + db + " --csv " + csv_killed.string()).code, 0);
  ASSERT_EQ(keepout("export " + whole.string() + " --csv " + csv_whole.string()).code, 0);
  EXPECT_EQ(slurp(csv_killed / "summary.csv"), slurp(csv_whole / "summary.csv"));
  EXPECT_EQ(slurp(csv_killed / "cells.csv"), slurp(csv_whole / "cells.csv"));
  fs::remove_all(csv_killed);
  fs::remove_all(csv_whole);
  remove_db(killed);
  remove_db(whole);
  fs::remove(cfg);
}

TEST(Cli, ExperimentJsonExportAndPlot) {
  const fs::path cfg = temp("keepout_e2e.toml"), db = temp("keepout_e2e.db"), csv = temp("keepout_e2e_csv"),
                 png = temp("keepout_e2e.png");
  std::ofstream(cfg) << "[experiment]\nname = \"e2e\"\nseeds = 3\npairings = [\"heuristic:random\", \"random:random\"]\n"
                        "report_attacker_wins = [0.8, 0.6]\ntrials = 60\nblock = 20\n";
  remove_db(db);
  const Result r = keepout("experiment " + cfg.string() + " --json --db " + db.string(), false);
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["cells"].size(), 2u);
  EXPECT_EQ(j["cells"][0]["attacker"], "heuristic");
  EXPECT_EQ(j["cells"][0]["runs"], 3);
  EXPECT_EQ(j["cells"][0]["trials"], 180);
  EXPECT_GT(j["cells"][0]["attacker_win_mean"].get<double>(), j["cells"][1]["attacker_win_mean"].get<double>());
  EXPECT_TRUE(j["cells"][0].contains("z"));

  const Result text = keepout("experiment " + cfg.string() + " --resume --db " + db.string());
  ASSERT_EQ(text.code, 0) << text.out;
  EXPECT_THAT(text.out, HasSubstr("heuristic"));
  EXPECT_THAT(text.out, HasSubstr("0.80"));
  EXPECT_THAT(text.out, HasSubstr("--resume: 6 of the 6 runs are finished and kept; 0 to run"));
  EXPECT_THAT(text.out, ::testing::Not(HasSubstr("NOT COMPLETE")));
  // --resume of a database that is not there says it starts from the beginning
  const fs::path fresh = temp("keepout_e2e_fresh.db");
  remove_db(fresh);
  const Result f = keepout("experiment " + cfg.string() + " --resume --db " + fresh.string());
  ASSERT_EQ(f.code, 0) << f.out;
  EXPECT_THAT(f.out, HasSubstr("did not exist: the experiment starts from the beginning"));
  remove_db(fresh);
  // one shard of it: each cell has some of its runs, and the table says so
  const Result sh = keepout("experiment " + cfg.string() + " --shard 0/2 --db " + fresh.string());
  ASSERT_EQ(sh.code, 0) << sh.out;
  EXPECT_THAT(sh.out, HasSubstr("NOT COMPLETE"));
  EXPECT_THAT(sh.out, HasSubstr("2 of 3"));  // cell 0 holds runs 0 and 2 of shard 0/2
  EXPECT_THAT(sh.out, HasSubstr("1 of 3"));  // cell 1 holds run 4
  const fs::path csv_shard = temp("keepout_e2e_shard_csv");
  ASSERT_EQ(keepout("export " + fresh.string() + " --csv " + csv_shard.string()).code, 0);
  const std::string shard_summary = slurp(csv_shard / "summary.csv");
  EXPECT_THAT(shard_summary, HasSubstr(",heuristic,random,online,,2,3,false,"));
  EXPECT_THAT(shard_summary, HasSubstr(",random,random,online,,1,3,false,"));
  fs::remove_all(csv_shard);
  remove_db(fresh);

  fs::remove_all(csv);
  const Result e = keepout("export " + db.string() + " --csv " + csv.string());
  ASSERT_EQ(e.code, 0) << e.out;
  auto lines = [](const fs::path& p) {
    int n = 0;
    std::ifstream in(p);
    for (std::string l; std::getline(in, l);) ++n;
    return n;
  };
  EXPECT_EQ(lines(csv / "runs.csv"), 1 + 6);
  EXPECT_EQ(lines(csv / "blocks.csv"), 1 + 6 * 3);
  EXPECT_EQ(lines(csv / "summary.csv"), 1 + 2);
  EXPECT_THAT(slurp(csv / "summary.csv"),
              HasSubstr("experiment,cell,attacker,defender,protocol,grid,runs,planned_runs,complete,attacker_win_mean,"));
  EXPECT_THAT(slurp(csv / "summary.csv"), HasSubstr(",heuristic,random,online,,3,3,true,"));
  EXPECT_THAT(slurp(csv / "runs.csv"), HasSubstr("experiment,run,cell,attacker,defender"));

  fs::remove(png);
  const Result p = keepout("plot " + db.string() + " -o " + png.string() + " --width 900 --height 400");
  ASSERT_EQ(p.code, 0) << p.out;
  const std::string bytes = slurp(png);
  ASSERT_GT(bytes.size(), 1000u);
  ASSERT_EQ(bytes.substr(1, 3), "PNG");
  auto be32 = [&](std::size_t at) {
    return (static_cast<unsigned char>(bytes[at]) << 24) | (static_cast<unsigned char>(bytes[at + 1]) << 16) |
           (static_cast<unsigned char>(bytes[at + 2]) << 8) | static_cast<unsigned char>(bytes[at + 3]);
  };
  EXPECT_EQ(be32(16), 900u);  // IHDR width
  EXPECT_EQ(be32(20), 400u);  // IHDR height
  EXPECT_NE(keepout("plot /nonexistent.db -o x.png").code, 0);
  // figures for a paper: the format is the extension
  const fs::path svg = temp("keepout_e2e.svg"), pdf = temp("keepout_e2e.pdf");
  ASSERT_EQ(keepout("plot " + db.string() + " -o " + svg.string()).code, 0);
  EXPECT_THAT(slurp(svg).substr(0, 200), HasSubstr("<svg"));
  ASSERT_EQ(keepout("plot " + db.string() + " -o " + pdf.string()).code, 0);
  EXPECT_EQ(slurp(pdf).substr(0, 5), "%PDF-");
  EXPECT_THAT(keepout("plot " + db.string() + " -o x.jpg").out, HasSubstr("write .png, .svg or .pdf"));
  fs::remove(svg);
  fs::remove(pdf);
  remove_db(db);
  fs::remove_all(csv);
  fs::remove(png);
  fs::remove(cfg);
}

TEST(Cli, ExperimentInTheReportsGame) {
  const fs::path db = temp("keepout_cli_report_game.db");
  remove_db(db.string());
  const Result r = keepout(fmt::format("experiment {0}/configs/table1.toml --config {0}/configs/report.toml --quick "
                                       "--set experiment.quick_seeds=2 --set experiment.quick_train_trials=300 "
                                       "--set experiment.quick_eval_trials=100 --set experiment.quick_trials=50 "
                                       "--db {1} --json",
                                       KEEPOUT_SOURCE_DIR, db.string()), false);
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  int both = 0;
  for (const auto& c : j["cells"])
    if (c["protocol"] == "train-eval" && (c["attacker"] == "grawolf" || c["defender"] == "grawolf")) {
      EXPECT_EQ(c["evaluation"], "sample");
      EXPECT_EQ(c["other_evaluation"]["policy"], "greedy");
      ++both;
    } else {
      EXPECT_FALSE(c.contains("other_evaluation"));  // online, or no learner to evaluate
    }
  EXPECT_EQ(both, 6);  // L v L, L v R and R v L at two grid points
  // without --db, the database is named after the experiment and the game config
  const fs::path named = fs::path("results") / "keepout_cli_named.report.quick.db";
  remove_db(named.string());
  const Result n = keepout(fmt::format("experiment {0}/configs/table1.toml --config {0}/configs/report.toml --quick "
                                       "--set experiment.name=keepout_cli_named --set experiment.quick_seeds=1 "
                                       "--set experiment.quick_train_trials=50 --set experiment.quick_eval_trials=20 "
                                       "--set experiment.quick_trials=20 --set experiment.pairings=[\\\"random:random\\\"] "
                                       "--set experiment.report_attacker_wins=[]",
                                       KEEPOUT_SOURCE_DIR), false);
  ASSERT_EQ(n.code, 0) << n.out;
  EXPECT_THAT(n.out, HasSubstr("in the game of " + std::string(KEEPOUT_SOURCE_DIR) + "/configs/report.toml"));
  EXPECT_THAT(n.out, HasSubstr("results: results/keepout_cli_named.report.quick.db"));
  EXPECT_TRUE(fs::exists(named));
  remove_db(named.string());
  const Result t = keepout(fmt::format("config --config {0}/configs/report.toml --dump", KEEPOUT_SOURCE_DIR));
  EXPECT_THAT(t.out, HasSubstr("angular_separation_deg = [0.0, 10.0]"));
  EXPECT_THAT(t.out, HasSubstr("radius_mm = 60.0"));
  remove_db(db.string());
}

TEST(Cli, OracleReportsTheBestRouteOfEachStart) {
  const Result r = keepout("oracle --role defender --opponent heuristic --trials 100 --grid 8 --seed 2 --json");
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["routes"], 65);
  EXPECT_GE(j["oracle_wins"].get<int>(), j["direct_wins"].get<int>());
  const Result bad = keepout("oracle --opponent sarsa --trials 10");
  EXPECT_EQ(bad.code, 2);
  EXPECT_THAT(bad.out, HasSubstr("the opponent must not learn"));
}

TEST(Cli, ChallengeExploitsAFrozenPolicy) {
  const fs::path dir = temp("keepout_challenge");
  fs::remove_all(dir);
  ASSERT_EQ(keepout("train --attacker random --defender grawolf --trials 300 --save " + dir.string()).code, 0);
  // the challenger learns to beat the frozen defender: clearly more often than
  // a random attacker does against it (measured: 0.77 [0.76, 0.79] v 0.57 [0.56, 0.59])
  const Result r = keepout("challenge --policy ckpt:" + (dir / "defender.ckpt").string() +
                           " --challenger sarsa --trials 20000 --eval 4000 --json");
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["policy_role"], "defender");
  EXPECT_EQ(j["eval_trials"], 4000);
  EXPECT_DOUBLE_EQ(j["challenger_wins_fraction"].get<double>(), j["challenger_wins"].get<double>() / 4000.0);
  const Result base = keepout("play --attacker random --defender ckpt:" + (dir / "defender.ckpt").string() +
                              " --trials 4000 --seed 5 --json");
  ASSERT_EQ(base.code, 0) << base.out;
  const double random_hi = nlohmann::json::parse(base.out)["attacker_wins_ci95"][1].get<double>();
  EXPECT_GT(j["challenger_wins_ci95"][0].get<double>(), random_hi) << r.out << base.out;
  EXPECT_EQ(j["policy_evaluation"], "sample");
  EXPECT_EQ(j["challenger_evaluation"], "sample");
  const Result g = keepout("challenge --policy ckpt:" + (dir / "defender.ckpt").string() +
                           " --challenger sarsa --trials 500 --eval 300 --json --challenger-evaluation greedy");
  ASSERT_EQ(g.code, 0) << g.out;
  EXPECT_EQ(nlohmann::json::parse(g.out)["challenger_evaluation"], "greedy");
  EXPECT_EQ(keepout("challenge --policy random").code, 2);
  EXPECT_EQ(keepout("challenge --policy ckpt:" + (dir / "defender.ckpt").string() + " --challenger still").code, 2);
  fs::remove_all(dir);
}

}  // namespace

#include <png.h>

#include "keepout/experiment.h"
#include "keepout/render.h"

namespace {

bool has_ffmpeg() { return std::system("command -v ffmpeg >/dev/null 2>&1 && command -v ffprobe >/dev/null 2>&1") == 0; }

fs::path record_replay(const std::string& name, int trials) {
  const fs::path p = temp(name);
  const Result r = keepout(fmt::format("play --attacker grawolf --defender heuristic --trials {} --seed 4 --record {}",
                                       trials, p.string()));
  EXPECT_EQ(r.code, 0) << r.out;
  return p;
}

// keepout bench: every case on 1 thread and on 2, as JSON and CSV, with rates
// that are positive and a 2-thread row whose decisions are not 1-thread ones
TEST(Cli, BenchReportsEveryCaseAndThreadCount) {
  const Result j = keepout("bench --seconds 0.05 --repeats 1 --threads 2 --json", false);
  ASSERT_EQ(j.code, 0) << j.out;
  const auto v = nlohmann::json::parse(j.out);
  ASSERT_EQ(v["results"].size(), 4u) << j.out;
  std::set<std::pair<std::string, int>> seen;
  for (const auto& r : v["results"]) {
    seen.insert({r["case"].get<std::string>(), r["threads"].get<int>()});
    EXPECT_GT(r["agent_decisions_per_second"].get<double>(), 1000.0) << r;
    EXPECT_GT(r["env_steps_per_second"].get<double>(), r["agent_decisions_per_second"].get<double>()) << r;
    EXPECT_GT(r["speedup"].get<double>(), 0.0) << r;
  }
  EXPECT_EQ(seen, (std::set<std::pair<std::string, int>>{
                      {"random_v_random", 1}, {"random_v_random", 2}, {"grawolf_v_grawolf", 1}, {"grawolf_v_grawolf", 2}}));
  const Result c = keepout("bench --seconds 0.05 --repeats 1 --threads 2 --csv", false);
  ASSERT_EQ(c.code, 0) << c.out;
  EXPECT_THAT(c.out, ::testing::StartsWith("case,threads,env_steps_per_second,agent_decisions_per_second,trials_per_second,speedup\n"));
  EXPECT_EQ(std::count(c.out.begin(), c.out.end(), '\n'), 5);
  EXPECT_NE(keepout("bench --seconds 0").code, 0);
}

// teams and obstacles from the command line; a bad obstacle is named with its file position
TEST(Cli, TeamsAndObstaclesPlayRecordAndRender) {
  const fs::path replay = temp("maze.jsonl"), png = temp("maze.png");
  const Result r = keepout(fmt::format("play --config {}/configs/obstacles.toml --set teams.attackers=2 "
                                       "--set teams.defenders=2 --trials 30 --record {} --json",
                                       KEEPOUT_SOURCE_DIR, replay.string()), false);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(nlohmann::json::parse(r.out)["trials"], 30);
  EXPECT_THAT(slurp(replay), HasSubstr(R"("obstacles":[{"kind":"circle")"));
  const Result img = keepout("render " + replay.string() + " -o " + png.string());
  ASSERT_EQ(img.code, 0) << img.out;
  EXPECT_GT(fs::file_size(png), 1000u);
  const fs::path bad = temp("bad_obstacle.toml");
  std::ofstream(bad) << "[arena]\nobstacles = [{kind = \"blob\", center_mm = [1, 2]}]\n";
  const Result e = keepout("play --config " + bad.string());
  EXPECT_NE(e.code, 0);
  EXPECT_THAT(e.out, HasSubstr("arena.obstacles[0].kind"));
  EXPECT_THAT(e.out, HasSubstr(bad.string() + ":2:"));
  fs::remove(replay);
  fs::remove(png);
  fs::remove(bad);
}

TEST(Cli, RenderGifHasOneFramePerFourTicks) {
  if (!has_ffmpeg()) GTEST_SKIP() << "ffmpeg is not installed (scripts/setup.sh installs it)";
  const fs::path replay = record_replay("keepout_render.jsonl", 2), gif = temp("keepout_render.gif");
  const keepout::Replay r = keepout::read_replay(replay.string());
  int expected = 0;
  // 25 fps of 10 ms ticks: every fourth tick, and the last of each trial (its outcome)
  for (const auto& t : r.trials) expected += static_cast<int>((t.frames.size() + 3) / 4 + ((t.frames.size() - 1) % 4 != 0));
  const Result out = keepout("render " + replay.string() + " -o " + gif.string());
  ASSERT_EQ(out.code, 0) << out.out;
  FILE* p = popen(("ffprobe -v error -count_frames -select_streams v:0 -show_entries stream=nb_read_frames "
                   "-of csv=p=0 " + gif.string()).c_str(), "r");
  char buf[64] = {};
  ASSERT_NE(fgets(buf, sizeof buf, p), nullptr);
  pclose(p);
  EXPECT_EQ(std::atoi(buf), expected);
  fs::remove(gif);
  fs::remove(replay);
}

TEST(Cli, RenderPngFramesAndErrors) {
  const fs::path replay = record_replay("keepout_render2.jsonl", 2), dir = temp("keepout_frames"), png = temp("keepout_one.png");
  fs::remove_all(dir);
  const keepout::Replay r = keepout::read_replay(replay.string());
  ASSERT_EQ(keepout("render " + replay.string() + " -o " + dir.string() + " --fps 10").code, 0);
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir)) n += e.path().extension() == ".png";
  // every tenth tick and the last tick of each trial, where its outcome shows
  int expected = 0;
  for (const auto& t : r.trials) expected += static_cast<int>((t.frames.size() + 9) / 10 + ((t.frames.size() - 1) % 10 != 0));
  EXPECT_EQ(n, expected);
  ASSERT_EQ(keepout("render " + replay.string() + " -o " + png.string()).code, 0);
  EXPECT_EQ(slurp(png).substr(1, 3), "PNG");
  // the .png is the last frame of the whole replay: the folder's last frame
  EXPECT_TRUE(slurp(png) == slurp(dir / fmt::format("frame_{:05}.png", n - 1)));
  // a damaged replay names its line
  std::string text = slurp(replay);
  const auto second = text.find('\n') + 1;
  text.insert(second, "{\"trial\": 0, \"tick\": \"zero\"}\n");
  const fs::path bad = temp("keepout_render_bad.jsonl");
  std::ofstream(bad) << text;
  const Result e = keepout("render " + bad.string() + " -o " + png.string());
  EXPECT_EQ(e.code, 1);
  EXPECT_THAT(e.out, HasSubstr(bad.string() + ":2:"));
  // cut short: rendered with a warning
  std::ofstream(bad) << slurp(replay).substr(0, slurp(replay).size() / 2);
  const Result w = keepout("render " + bad.string() + " -o " + png.string());
  EXPECT_EQ(w.code, 0) << w.out;
  EXPECT_THAT(w.out, HasSubstr("warning"));
  EXPECT_THAT(keepout("render " + replay.string() + " -o x.bmp").out, HasSubstr(".gif, .mp4, .png or a folder"));
  fs::remove_all(dir);
  fs::remove(png);
  fs::remove(bad);
  fs::remove(replay);
}

#ifdef KEEPOUT_HAVE_SDL2
// with no display and no driver asked for, the viewer says so instead of
// running on a driver that shows nothing
TEST(Cli, ViewerWithNoDisplaySaysSo) {
  const Result r = keepout_cli_test::run("env -u DISPLAY -u WAYLAND_DISPLAY -u SDL_VIDEODRIVER " +
                                         std::string(KEEPOUT_CLI) + " view --exit-after 5 2>&1");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_THAT(r.out, HasSubstr("keepout: error: view: no display to show it on"));
  EXPECT_THAT(r.out, HasSubstr("SDL_VIDEODRIVER=offscreen"));
}

// the SDL viewer on SDL's offscreen driver: it plays the replay to its end and
// saves a screenshot showing the robots where the replay's last tick has them
TEST(Cli, ViewerShowsTheReplayedRobots) {
  const fs::path replay = record_replay("keepout_view.jsonl", 1), shot = temp("keepout_view.png");
  fs::remove(shot);
  setenv("SDL_VIDEODRIVER", "offscreen", 1);
  // SDL's video back ends, loaded with dlopen, keep allocations LeakSanitizer
  // cannot attribute; leak checks stay on for every other process
  setenv("LSAN_OPTIONS", "detect_leaks=0", 1);
  const Result run = keepout("view " + replay.string() + " --speed max --exit-after 2 --scale 0.3 --screenshot " +
                             shot.string());
  unsetenv("LSAN_OPTIONS");
  ASSERT_EQ(run.code, 0) << run.out;
  const keepout::Replay r = keepout::read_replay(replay.string());
  const auto& last = r.trials.back().frames.back();
  // decode the screenshot with the same library that wrote it
  png_image img{};
  img.version = PNG_IMAGE_VERSION;
  ASSERT_TRUE(png_image_begin_read_from_file(&img, shot.string().c_str()));
  img.format = PNG_FORMAT_RGBA;
  std::vector<unsigned char> px(PNG_IMAGE_SIZE(img));
  ASSERT_TRUE(png_image_finish_read(&img, nullptr, px.data(), 0, nullptr));
  keepout::RenderOptions o;
  o.px_per_mm = 0.3;
  EXPECT_EQ(static_cast<int>(img.width), keepout::canvas_width(r.sim, o));
  for (std::size_t i = 0; i < last.robots.size(); ++i) {
    const auto& rb = last.robots[i];
    const keepout::Rgba want = rb.role == keepout::Role::kAttacker ? keepout::colors::kAttacker : keepout::colors::kDefender;
    bool found = false;
    for (int k = 0; k < 16 && !found; ++k) {  // a point inside this disc, outside the other
      const keepout::Vec2 probe = rb.pos + keepout::polar(0.6 * r.sim.robot_radius_mm, k * keepout::kPi / 8);
      const auto& other = last.robots[1 - i];
      if (keepout::distance(probe, other.pos) < r.sim.robot_radius_mm + 10) continue;
      const keepout::Vec2 p = keepout::to_pixels(r.sim, o, probe);
      const std::size_t at = (static_cast<std::size_t>(p.y) * img.width + static_cast<std::size_t>(p.x)) * 4;
      found = std::abs(px[at] - want.r) < 16 && std::abs(px[at + 1] - want.g) < 16 && std::abs(px[at + 2] - want.b) < 16;
    }
    EXPECT_TRUE(found) << "robot " << i << " not drawn at (" << rb.pos.x << ", " << rb.pos.y << ")";
  }
  fs::remove(shot);
  fs::remove(replay);
}
#endif

}  // namespace

namespace {

// keepout nxt encode/decode on the vectors file's own lines: the same
// telegrams, the same decoded fields and errors, and bad lines named
TEST(Cli, NxtEncodeAndDecodeTheVectors) {
  std::ifstream in(std::string(KEEPOUT_SOURCE_DIR) + "/tests/data/robot_protocol_vectors.json");
  ASSERT_TRUE(in) << "tests/data/robot_protocol_vectors.json not found in the checkout";
  const auto vectors = nlohmann::json::parse(in)["nxt"]["vectors"];
  const fs::path enc = temp("keepout_nxt_encode.jsonl"), dec = temp("keepout_nxt_decode.jsonl");
  std::vector<nlohmann::json> sent, replied;
  {
    std::ofstream e(enc), d(dec);
    for (const auto& v : vectors) {
      if (v["telegram_hex"].is_null()) continue;
      e << nlohmann::json{{"command", v["command"]}, {"args", v["args"]}, {"reply", v["reply_requested"]}}.dump() << "\n";
      sent.push_back(v);
      if (!v.contains("reply_hex")) continue;
      d << nlohmann::json{{"command", v["command"]}, {"reply_hex", v["reply_hex"]}}.dump() << "\n";
      replied.push_back(v);
    }
  }
  const Result re = keepout("nxt encode < " + enc.string(), false);
  ASSERT_EQ(re.code, 0) << re.out;
  std::istringstream el(re.out);
  std::string line;
  for (const auto& v : sent) {
    ASSERT_TRUE(std::getline(el, line));
    EXPECT_EQ(line, v["telegram_hex"].get<std::string>()) << v["id"];
  }
  const Result rd = keepout("nxt decode < " + dec.string(), false);
  ASSERT_EQ(rd.code, 0) << rd.out;
  std::istringstream dl(rd.out);
  for (const auto& v : replied) {
    ASSERT_TRUE(std::getline(dl, line));
    const auto got = nlohmann::json::parse(line);
    if (v.contains("decoded")) {
      nlohmann::json want = nlohmann::json::object();
      for (const auto& [k, x] : v["decoded"].items())
        want[k] = x.is_object() ? (x.contains("value") ? x["value"] : x["hex"]) : x;
      EXPECT_EQ(got, want) << v["id"];
    } else {
      EXPECT_EQ(got["error"], v["raises"]["type"]) << v["id"];
    }
  }
  fs::remove(enc);
  fs::remove(dec);
  const fs::path bad = temp("keepout_nxt_bad.jsonl");
  std::ofstream(bad) << R"({"command": "PLAYTONE", "args": {"frequency_hz": 440, "duration_ms": 500}})" "\n"
                     << R"({"command": "PLAYTONE", "args": {"frequency_hz": 440, "duration_ms": -1}})" "\n";
  const Result rb = keepout("nxt encode < " + bad.string());
  EXPECT_EQ(rb.code, 2);
  EXPECT_THAT(rb.out, HasSubstr("06008003b801f401"));
  EXPECT_THAT(rb.out, HasSubstr("stdin:2: args.duration_ms: ushort format requires 0 <= number <= 65535"));
  fs::remove(bad);
}

}  // namespace

namespace {

// keepout ssl encode/decode on the vectors file's own lines (extra keys such
// as id and note are ignored): the same bytes, the same fields, and a bad
// line is that line's error, the stream going on
TEST(Cli, SslEncodeAndDecodeTheVectors) {
  std::ifstream in(std::string(KEEPOUT_SOURCE_DIR) + "/tests/data/robot_protocol_vectors.json");
  ASSERT_TRUE(in) << "tests/data/robot_protocol_vectors.json not found in the checkout";
  const auto all = nlohmann::ordered_json::parse(in);
  const fs::path lines = temp("keepout_ssl_vectors.jsonl");
  std::vector<nlohmann::ordered_json> vs;
  {
    std::ofstream out(lines);
    for (const char* group : {"ssl_vision", "grsim"})
      for (const auto& v : all[group]["vectors"]) {
        out << v.dump() << "\n";
        vs.push_back(v);
      }
    out << R"({"message": "grSim_Packet", "hex": "0a00"})" "\n"
        << R"({"message": "SSL_WrapperPacket", "fields": {"detection": {"frame_number": -1}}})" "\n";
  }
  ASSERT_EQ(vs.size(), 26u);
  const Result re = keepout("ssl encode < " + lines.string(), false);
  EXPECT_EQ(re.code, 2);  // the two bad lines
  std::istringstream el(re.out);
  std::string line;
  for (const auto& v : vs) {
    ASSERT_TRUE(std::getline(el, line));
    EXPECT_EQ(line, v["hex"].get<std::string>()) << v["id"];
  }
  EXPECT_THAT(re.out, HasSubstr(R"({"error":"bad input","line":27,"field":"fields","message":"missing; expected the message's fields as an object"})"));
  EXPECT_THAT(re.out, HasSubstr(R"("line":28,"field":"fields.detection.frame_number","message":"-1 is out of the field's range [0, 4294967295]")"));
  const Result rd = keepout("ssl decode < " + lines.string(), false);
  EXPECT_EQ(rd.code, 2);
  std::istringstream dl(rd.out);
  for (const auto& v : vs) {
    ASSERT_TRUE(std::getline(dl, line));
    EXPECT_EQ(line, nlohmann::ordered_json({{"fields", v["fields"]}}).dump()) << v["id"];
  }
  EXPECT_THAT(rd.out, HasSubstr(R"("line":27,"field":"hex","message":"grSim_Packet: required fields missing: commands.timestamp, commands.isteamyellow")"));
  EXPECT_THAT(rd.out, HasSubstr(R"("line":28,"field":"hex","message":"missing; expected the datagram's bytes as a hex string")"));
  // and on standard error, where a person reads them
  EXPECT_THAT(keepout("ssl decode < " + lines.string()).out,
              HasSubstr("keepout: ssl decode: stdin:28: hex: missing; expected the datagram's bytes as a hex string"));
  fs::remove(lines);
}

}  // namespace

#ifdef KEEPOUT_HAVE_OPENCV
namespace {

// keepout track on a synthetic sequence written by keepout track itself
TEST(Cli, TrackFollowsASyntheticSequence) {
  const fs::path dir = temp("keepout_track_frames");
  fs::remove_all(dir);
  const Result m = keepout("track --make-synthetic " + dir.string() + " --seconds 2");
  ASSERT_EQ(m.code, 0) << m.out;
  EXPECT_TRUE(fs::exists(dir / "truth.jsonl"));
  const Result r = keepout("track --source " + dir.string() + " --json", false);
  ASSERT_EQ(r.code, 0) << r.out;
  std::istringstream lines(r.out), truth(slurp(dir / "truth.jsonl"));
  std::string line, want;
  int tracked = 0, n = 0;
  double worst = 0;
  while (std::getline(lines, line) && std::getline(truth, want)) {
    const auto j = nlohmann::json::parse(line), w = nlohmann::json::parse(want);
    ++n;
    if (!j.contains("robots")) continue;
    for (std::size_t i = 0; i < 2; ++i) {
      if (j["robots"][i]["status"] != "tracking") continue;
      ++tracked;
      worst = std::max(worst, std::hypot(j["robots"][i]["x"].get<double>() - w["robots"][i]["x"].get<double>(),
                                         j["robots"][i]["y"].get<double>() - w["robots"][i]["y"].get<double>()));
    }
  }
  EXPECT_EQ(n, 51);
  EXPECT_GT(tracked, 90);
  EXPECT_LT(worst, 30.0);
  // the same frames as a video file
  if (has_ffmpeg()) {
    const fs::path video = temp("keepout_track.mp4");
    ASSERT_EQ(std::system(("ffmpeg -loglevel error -y -framerate 25 -i " + (dir / "frame_%05d.png").string() +
                           " -c:v libx264 -pix_fmt yuv420p -crf 18 " + video.string())
                              .c_str()),
              0);
    const Result v = keepout("track --source " + video.string());
    ASSERT_EQ(v.code, 0) << v.out;
    EXPECT_THAT(v.out, HasSubstr("51 frames from " + video.string()));
    EXPECT_THAT(v.out, HasSubstr("      10     100.0%            0"));
    fs::remove(video);
  }
  const Result bad = keepout("track --source " + (dir / "nothing_here").string());
  EXPECT_NE(bad.code, 0);
  EXPECT_THAT(bad.out, HasSubstr("nothing_here: no such file, folder or camera index"));
  fs::remove_all(dir);
}

TEST(Cli, RobotRehearsalRunsTrialsOnSimulatedBricks) {
  const Result r = keepout("robot --config " + std::string(KEEPOUT_SOURCE_DIR) + "/configs/robots_sim.toml --trials 1");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("of 1 finished trials (0 aborted)"));
  const fs::path bad = temp("keepout_bad_robots.toml");
  std::ofstream(bad) << "[[robot]]\nrole = \"attacker\"\nmarker = 99\n";
  const Result b = keepout("robot --config " + bad.string());
  EXPECT_EQ(b.code, 2);
  EXPECT_THAT(b.out, HasSubstr(":3:10: robot[0].marker: expected a marker id of the 4x4 dictionary, 0..49"));
  fs::remove(bad);
}

// --dump and --set as the game config has them, exit 2 for a config error
TEST(Cli, RobotConfigDumpsAndSetsLikeTheGameConfig) {
  const std::string sim = std::string(KEEPOUT_SOURCE_DIR) + "/configs/robots_sim.toml";
  const Result d = keepout("robot --config " + sim + " --set session.trials=4 --dump");
  ASSERT_EQ(d.code, 0) << d.out;
  EXPECT_THAT(d.out, HasSubstr("[session]\ntrials = 4 "));
  EXPECT_THAT(d.out, HasSubstr("pace_ms = 1 "));
  EXPECT_THAT(d.out, Not(HasSubstr("finished trials")));  // it ran nothing
  const Result b = keepout("robot --config " + sim + " --set drive.min_power=101");
  EXPECT_EQ(b.code, 2) << b.out;
  EXPECT_THAT(b.out, HasSubstr("--set drive.min_power=101: drive.min_power: must be in [0, 100] (got 101)"));
  const Result g = keepout("robot --config " + sim + " --set rules.time_limit_s=0 --dump");
  EXPECT_EQ(g.code, 2) << g.out;
  EXPECT_THAT(g.out, HasSubstr("rules.time_limit_s"));
}

// keepout transfer: the pairing on the rig and in the simulator, one JSON
// object; keepout fit reads the rig's log it wrote; a checkpoint of another
// game is a warning, and with --strict an error
TEST(Cli, TransferComparesTheRigWithTheSimulatorAndFitReadsItsLog) {
  const std::string ssl = std::string(KEEPOUT_SOURCE_DIR) + "/configs/robots_ssl.toml";
  const fs::path log = temp("keepout_transfer_log.jsonl");
  fs::remove(log);
  const Result r = keepout("transfer --config " + ssl + " --attacker heuristic --defender heuristic --trials 4 "
                           "--set ssl_sim.time_scale=8 --set session.learn=false --json --log " + log.string(), false);
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["sim"]["trials"], 40);  // ten times the rig's
  const int robot_trials = j["robot"]["trials"];
  EXPECT_GE(robot_trials, 3);
  EXPECT_LE(robot_trials, 4);
  EXPECT_NEAR(j["gap"].get<double>(),
              j["robot"]["attacker_wins_fraction"].get<double>() - j["sim"]["attacker_wins_fraction"].get<double>(),
              1e-12);
  EXPECT_EQ(j["paired"]["trials"], robot_trials);
  EXPECT_LT(j["robot"]["tracking_rmse_mm"].get<double>(), 30.0);
  std::ifstream in(log);
  std::string line;
  std::getline(in, line);
  while (line.find("\"event\":\"decision\"") == std::string::npos && std::getline(in, line)) {
  }
  EXPECT_THAT(line, HasSubstr("\"role\":\"attacker\""));
  EXPECT_THAT(line, HasSubstr("\"ref\":["));
  EXPECT_THAT(line, HasSubstr("\"heading\":"));

  const Result f = keepout("fit " + log.string());
  ASSERT_EQ(f.code, 0) << f.out;
  EXPECT_THAT(f.out, HasSubstr("[attacker]"));
  EXPECT_THAT(f.out, HasSubstr("[defender]"));
  EXPECT_THAT(f.out, HasSubstr("velocity_noise_mm_s = "));
  const auto fj = nlohmann::json::parse(keepout("fit --json " + log.string(), false).out);
  // the heuristic attacker drives at the game's 1,500 mm/s, and up to drive.catch_up (1.25) times it to catch
  // its reference up (1,875 mm/s: a loaded machine, as under ASan, measured 1,871), give or take the tracks' noise
  EXPECT_GT(fj["attacker"]["max_speed_mm_s"]["value"].get<double>(), 1300.0);
  EXPECT_LT(fj["attacker"]["max_speed_mm_s"]["value"].get<double>(), 1.25 * 1500.0 + 100.0);
  // the SSL robots turn to face the ball: their turn rate, from the logged headings
  ASSERT_TRUE(fj["attacker"].contains("max_turn_rate_rad_s")) << fj.dump();
  EXPECT_GT(fj["attacker"]["max_turn_rate_rad_s"]["value"].get<double>(), 0.0);
  const fs::path bad = temp("keepout_bad_log.jsonl");
  std::ofstream(bad) << "{\"event\": \"decision\", \"trial\": 1, \"t\": 0, \"robots\": [{\"pos\": [1, 2]}]}\n"
                     << std::string(5000, '[') << "\n";
  const Result b = keepout("fit " + bad.string());
  EXPECT_EQ(b.code, 2) << b.out;
  EXPECT_THAT(b.out, HasSubstr(bad.string() + ":1: robots[0].role: expected"));
  std::ofstream(bad) << std::string(100000, '[') << "\n";
  const Result deep = keepout("fit " + bad.string());
  EXPECT_EQ(deep.code, 2) << deep.out;
  EXPECT_THAT(deep.out, HasSubstr(":1: nested deeper than 16 levels"));
  fs::remove(bad);
  fs::remove(log);

  // a checkpoint trained in the open game, played on the SSL rig's
  const fs::path dir = temp("keepout_transfer_ckpt");
  fs::remove_all(dir);
  ASSERT_EQ(keepout("train --attacker grawolf --defender heuristic --trials 200 --save " + dir.string()).code, 0);
  const std::string play = "robot --config " + ssl + " --trials 1 --set ssl_sim.time_scale=8 --set "
                           "'robot=[{role=\"attacker\",agent=\"ckpt:" + (dir / "attacker.ckpt").string() +
                           "\",team=\"yellow\",id=0},{role=\"defender\",agent=\"heuristic\",team=\"blue\",id=0}]'";
  const Result warn = keepout(play + " --set session.learn=false");
  EXPECT_EQ(warn.code, 0) << warn.out;
  EXPECT_THAT(warn.out, HasSubstr("warning: " + (dir / "attacker.ckpt").string() + ": trained in another game"));
  EXPECT_THAT(warn.out, HasSubstr("observation.velocity_noise_mm_s = 150.0 here, 0.0 in training"));
  const Result strict = keepout(play + " --set session.learn=false --strict");
  EXPECT_EQ(strict.code, 2) << strict.out;
  EXPECT_THAT(strict.out, HasSubstr("(--strict)"));
  fs::remove_all(dir);
}

TEST(Cli, RobotStopsEveryMotorOnASignal) {
  const Result r = keepout("robot --config " + std::string(KEEPOUT_SOURCE_DIR) +
                           "/configs/robots_sim.toml --trials 1000 & p=$!; sleep 3; kill -INT $p; wait $p");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("stopped by a signal: every motor was stopped"));
}

// the SSL back end: the simulated world, SIGINT, zero velocity to every robot
TEST(Cli, SslRobotSessionRunsAndStopsOnASignal) {
  const std::string ssl = std::string(KEEPOUT_SOURCE_DIR) + "/configs/robots_ssl.toml";
  const Result r = keepout("robot --config " + ssl + " --set ssl_sim.time_scale=8");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("of 3 finished trials"));
  EXPECT_THAT(r.out, HasSubstr("grSim packets sent"));
  EXPECT_THAT(r.out, HasSubstr("on the simulated world: tracking error"));
  const Result s = keepout("robot --config " + ssl + " --trials 100000 & p=$!; sleep 3; kill -INT $p; wait $p");
  EXPECT_EQ(s.code, 0) << s.out;
  EXPECT_THAT(s.out, HasSubstr("stopped by a signal: every motor was stopped"));
}

}  // namespace
#endif
