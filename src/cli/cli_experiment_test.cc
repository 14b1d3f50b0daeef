// the keepout command, run as a user would: experiments (killed and resumed,
// export, plot), the oracle and challenge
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
#include "keepout/store.h"


namespace {

using keepout_cli_test::has_ffmpeg;
using keepout_cli_test::Result;
using keepout_cli_test::keepout;
using keepout_cli_test::slurp;
using keepout_cli_test::temp;
using ::testing::HasSubstr;
namespace fs = std::filesystem;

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
  // wait for five saved runs (the bound only against a hang), then freeze the
  // experiment with SIGSTOP at once: what follows (a second process, the kill)
  // takes what time it takes on a loaded machine, and the experiment cannot
  // finish its 55 other runs meanwhile. The race left is between two
  // statements here against 55 runs' work there
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(300);
  while (count_runs(db) < 5 && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  kill(pid, SIGSTOP);
  // a second writer while the first holds the file: a clear error, not SQLite's "database is locked"
  const Result second = keepout("experiment " + file + " --resume --db " + db);
  EXPECT_EQ(second.code, 1);
  EXPECT_THAT(second.out, HasSubstr("another keepout process is writing to this database"));
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the experiment finished before it could be stopped";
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

// --status reads a database and its shards' without writing, and says what is
// finished, missing and being written
TEST(Cli, ExperimentStatusCountsRunsAcrossShards) {
  const fs::path dir = temp("keepout_status");
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path cfg = dir / "s.toml", db = dir / "s.db";
  std::ofstream(cfg) << "[experiment]\nname = \"s\"\nseeds = 3\npairings = [\"heuristic:random\", \"random:random\"]\n"
                        "trials = 20\nblock = 10\n";
  const std::string base = "experiment " + cfg.string() + " --db " + db.string();
  const Result none = keepout(base + " --status");
  ASSERT_EQ(none.code, 0) << none.out;
  EXPECT_THAT(none.out, HasSubstr("keepout experiment s: 6 runs"));
  EXPECT_THAT(none.out, HasSubstr("s.db: missing (no database: not started)"));
  EXPECT_FALSE(fs::exists(db)) << "--status wrote the database";
  // shard 0 of 3 finished (runs 0 and 3), shard 2 not started, shard 1 being written
  ASSERT_EQ(keepout("experiment " + cfg.string() + " --shard 0/3 --db " + (dir / "s.shard-0-of-3.db").string()).code, 0);
  ASSERT_EQ(keepout("experiment " + cfg.string() + " --shard 1/3 --db " + (dir / "s.shard-1-of-3.db").string()).code, 0);
  // a writer holds the shard's lock as the runner does (ResultStore)
  {
    keepout::ResultStore writer((dir / "s.shard-1-of-3.db").string());
    const Result r = keepout(base + " --status");
    ASSERT_EQ(r.code, 0) << r.out;
    EXPECT_THAT(r.out, HasSubstr("in 3 shards (2 of them found)"));
    EXPECT_THAT(r.out, HasSubstr("shard 0/3: 2 of 2 runs, finished"));
    EXPECT_THAT(r.out, HasSubstr("shard 1/3: 2 of 2 runs, running"));
    EXPECT_THAT(r.out, HasSubstr("shard 2/3: missing"));
    EXPECT_THAT(r.out, HasSubstr("in all: 4 of 6 runs finished; 1 shards running, 1 missing"));
    const Result j = keepout(base + " --status --json", false);
    ASSERT_EQ(j.code, 0) << j.out;
    const auto js = nlohmann::json::parse(j.out);
    EXPECT_EQ(js["runs"], 6);
    EXPECT_EQ(js["shardings"][0]["finished"], 4);
    EXPECT_EQ(js["shardings"][0]["shard"][1]["running"], true);
    EXPECT_EQ(js["shardings"][0]["shard"][2]["exists"], false);
  }
  // another experiment's shard is named as such, not counted
  std::ofstream(dir / "other.toml") << "[experiment]\nname = \"s\"\nseeds = 3\npairings = [\"random:random\"]\n"
                                       "trials = 20\nblock = 10\n";
  ASSERT_EQ(keepout("experiment " + (dir / "other.toml").string() + " --shard 2/3 --db " +
                    (dir / "s.shard-2-of-3.db").string()).code, 0);
  const Result o = keepout(base + " --status");
  EXPECT_THAT(o.out, HasSubstr("shard 2/3: holds another experiment"));
  EXPECT_THAT(o.out, HasSubstr("in all: 4 of 6 runs finished; 0 shards running, 0 missing"));
  fs::remove_all(dir);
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
