#include <sqlite3.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <functional>
#include <sstream>

#include <unistd.h>

#include <fmt/format.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "keepout/env_pool.h"
#include "keepout/experiment.h"

namespace keepout {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;

const char* kSmall = R"(
[experiment]
name = "small"
seed = 5
seeds = 3
protocols = ["online", "train-eval"]
pairings = ["grawolf:random", "random:random"]
report_attacker_wins = [0.5, nan]
trials = 40
train_trials = 30
eval_trials = 20
block = 15

[sweep]
"rules.time_limit_s" = [5, 10]
"reward.kind" = ["terminal", "shaped", "terminal"]
)";

ConfigBuilder small() {
  ConfigBuilder b;
  b.text(kSmall, "small.toml");
  return b;
}

TEST(Plan, ExpandsPairingsProtocolsGridAndSeeds) {
  const Plan p = plan_experiment(small(), false);
  // axes in key order: reward.kind (3 values) then rules.time_limit_s (2)
  ASSERT_EQ(p.cells.size(), 3u * 2u * 2u * 2u);
  EXPECT_EQ(p.runs.size(), p.cells.size() * 3);
  EXPECT_EQ(p.cells[0].grid, (std::vector<std::string>{"reward.kind='terminal'", "rules.time_limit_s=5"}));
  EXPECT_EQ(p.cells[4].grid, (std::vector<std::string>{"reward.kind='terminal'", "rules.time_limit_s=10"}));
  EXPECT_EQ(p.cells[0].protocol, Protocol::kOnline);
  EXPECT_EQ(p.cells[2].protocol, Protocol::kTrainEval);
  EXPECT_EQ(p.cells[1].attacker, "random");
  EXPECT_EQ(p.cells[4].config.game.sim.time_limit_s, 10.0);
  EXPECT_EQ(p.cells[8].config.game.reward.kind, RewardKind::kShaped);
  for (const RunSpec& r : p.runs) {
    EXPECT_EQ(r.seed, derive_seed(5, static_cast<std::uint64_t>(r.index)));
    EXPECT_EQ(r.cell, r.index / 3);
  }
  const Plan q = plan_experiment(small(), true);
  EXPECT_EQ(q.seeds, 4);  // the quick_* defaults
  EXPECT_TRUE(q.quick);
}

TEST(Plan, BadGridPointsAndPairingsFailBeforeRunning) {
  ConfigBuilder b = small();
  b.set("experiment.report_attacker_wins=[]");
  // a bad agent name is a config error at the pairings' line, found by name
  // (no learner is built), for an unknown name, fixed:K past actions.count and
  // a checkpoint that cannot be read
  for (const auto& [pairing, says] : {std::pair{"grawolf:nobody", "unknown agent 'nobody'"},
                                      {"fixed:9:random", "fixed:K takes an action index K in [0, 7)"},
                                      {"ckpt:/nonexistent.ckpt:random", "/nonexistent.ckpt: cannot read"}}) {
    ConfigBuilder p = b;
    p.text(fmt::format("[experiment]\npairings = [\"random:random\",\n  \"{}\"]\n", pairing), "pairs.toml");
    EXPECT_THAT(
        [&] {
          try {
            plan_experiment(p, false);
          } catch (const ConfigError& e) {
            return std::string(e.what());
          }
          return std::string();
        }(),
        AllOf(HasSubstr("pairs.toml:2:12: experiment.pairings"), HasSubstr(says)));
  }
  ConfigBuilder c;
  EXPECT_THAT(
      [&] {
        try {
          c.text("[sweep]\n\"timing.tick_s\" = [0.01, 0.03]\n", "s.toml");
        } catch (const ConfigError& e) {
          return std::string(e.what());
        }
        return std::string();
      }(),
      HasSubstr("s.toml:2:"));
}

TEST(Plan, PairingsNameCheckpointsOnEitherSide) {
  using P = std::pair<std::string, std::string>;
  EXPECT_EQ(split_pairing("grawolf:random"), (P{"grawolf", "random"}));
  EXPECT_EQ(split_pairing("ckpt:runs/a:b/attacker.ckpt:random"), (P{"ckpt:runs/a:b/attacker.ckpt", "random"}));
  EXPECT_EQ(split_pairing("random:ckpt:runs/d.ckpt"), (P{"random", "ckpt:runs/d.ckpt"}));
  EXPECT_EQ(split_pairing("ckpt:a.ckpt:ckpt:d.ckpt"), (P{"ckpt:a.ckpt", "ckpt:d.ckpt"}));
  EXPECT_EQ(split_pairing("fixed:3:random"), (P{"fixed:3", "random"}));
  EXPECT_EQ(split_pairing("random:fixed:3"), (P{"random", "fixed:3"}));
  EXPECT_EQ(split_pairing("fixed:3:fixed:4"), (P{"fixed:3", "fixed:4"}));
  for (const char* bad : {"random", ":random", "random:", "ckpt:", "ckpt:a.ckpt", "random:ckpt:"})
    EXPECT_THROW(split_pairing(bad), std::invalid_argument) << bad;
  // a defender checkpoint plays in an experiment
  Match m(Config{}, "random", "grawolf", 1, true);
  for (int i = 0; i < 5; ++i) m.run();
  const std::string file = (std::filesystem::path(::testing::TempDir()) / "keepout_pairing_d.ckpt").string();
  save_checkpoint(dynamic_cast<LearningAgent&>(m.defender()), file);
  ConfigBuilder b = small();
  b.set(fmt::format("experiment.pairings=[\"random:ckpt:{}\"]", file));
  b.set("experiment.report_attacker_wins=[]");
  const Plan p = plan_experiment(b, false);
  EXPECT_EQ(p.cells.front().defender, "ckpt:" + file);
  const auto results = run_experiment(p, 1, nullptr, 0);
  EXPECT_GT(results.front().counted.trials, 0);
  std::filesystem::remove(file);
}

std::vector<RunResult> run_small(int threads) {
  const Plan p = plan_experiment(small(), false);
  return run_experiment(p, threads, nullptr, 0);
}

void expect_same(const std::vector<RunResult>& a, const std::vector<RunResult>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].run, b[i].run);
    EXPECT_EQ(a[i].counted.attacker_wins, b[i].counted.attacker_wins) << i;
    EXPECT_EQ(a[i].counted.impeded, b[i].counted.impeded) << i;
    EXPECT_EQ(a[i].counted.total_seconds, b[i].counted.total_seconds) << i;
    EXPECT_EQ(a[i].attacker_return, b[i].attacker_return) << i;
    ASSERT_EQ(a[i].blocks.size(), b[i].blocks.size()) << i;
    for (std::size_t k = 0; k < a[i].blocks.size(); ++k) {
      EXPECT_EQ(a[i].blocks[k].phase, b[i].blocks[k].phase);
      EXPECT_EQ(a[i].blocks[k].table.attacker_wins, b[i].blocks[k].table.attacker_wins);
      EXPECT_EQ(a[i].blocks[k].defender_return, b[i].blocks[k].defender_return);
    }
  }
}

TEST(RunExperiment, SameResultsWhateverTheThreadCount) {
  const auto one = run_small(1);
  expect_same(one, run_small(2));
  expect_same(one, run_small(3));
  // blocks: online 40 trials in blocks of 15 -> 15, 15, 10; train-eval 30 + 20 + 20 -> 15, 15 | 15, 5 | 15, 5
  // (the last two: the same frozen learners under the other evaluation policy)
  ASSERT_EQ(one[0].blocks.size(), 3u);
  EXPECT_EQ(one[0].blocks[2].table.trials, 10);
  EXPECT_EQ(one[0].counted.trials, 40);
  const RunResult& te = one[6];  // cell 2: train-eval
  ASSERT_EQ(te.blocks.size(), 6u);
  EXPECT_EQ(te.blocks[1].phase, "train");
  EXPECT_EQ(te.blocks[2].phase, "eval");
  EXPECT_EQ(te.blocks[2].first_trial, 0);
  EXPECT_EQ(te.blocks[4].phase, "eval-greedy");
  EXPECT_EQ(te.blocks[4].first_trial, 0);
  EXPECT_EQ(te.blocks[5].table.trials, 5);
  EXPECT_EQ(te.counted.trials, 20);
}

// every train-eval cell with a learner is also played under the other
// evaluation policy; the summary carries it beside the counted one
TEST(Summary, TrainEvalCellsReportBothEvaluations) {
  for (const char* policy : {"sample", "greedy"}) {
    ConfigBuilder b;
    b.text(R"(
[experiment]
name = "both"
seed = 5
seeds = 3
protocols = ["online", "train-eval"]
pairings = ["grawolf:random", "random:random"]
trials = 40
train_trials = 3000
eval_trials = 300
block = 100
)", "both.toml");
    b.set(std::string("evaluation.policy=") + policy);
    const Plan p = plan_experiment(b, false);
    const auto results = run_experiment(p, 2, nullptr, 0);
    const auto summary = summarize(p, results);
    const std::string other = std::string("eval-") + (policy == std::string("sample") ? "greedy" : "sample");
    int with_other = 0;
    for (const CellSummary& s : summary) {
      const bool learner = s.cell->attacker == "grawolf";
      if (s.cell->protocol == Protocol::kTrainEval && learner) {
        EXPECT_EQ(s.other_evaluation.n, 3) << s.cell->index;
        ++with_other;
      } else {
        EXPECT_EQ(s.other_evaluation.n, 0) << s.cell->index;  // online, or no learner: nothing else to play
      }
    }
    EXPECT_EQ(with_other, 1);
    for (const RunResult& r : results) {
      const Cell& c = p.cells[static_cast<std::size_t>(p.runs[static_cast<std::size_t>(r.run)].cell)];
      const bool has = std::any_of(r.blocks.begin(), r.blocks.end(), [&](const Block& k) { return k.phase == other; });
      EXPECT_EQ(has, c.protocol == Protocol::kTrainEval && c.attacker == "grawolf") << r.run;
    }
    // greedy play of a GraWoLF attacker trained 3000 trials beats its sampled play
    for (const CellSummary& s : summary)
      if (s.other_evaluation.n > 0) {
        const double greedy = policy == std::string("greedy") ? s.attacker.mean : s.other_evaluation.mean;
        const double sampled = policy == std::string("greedy") ? s.other_evaluation.mean : s.attacker.mean;
        EXPECT_GT(greedy, sampled) << s.cell->index << " " << policy;
      }
  }
}

class Store : public ::testing::Test {
 protected:
  std::string path;
  void SetUp() override {
    path = (std::filesystem::path(::testing::TempDir()) /
            (std::string("keepout_store_") + ::testing::UnitTest::GetInstance()->current_test_info()->name() + ".db"))
               .string();
    for (const char* s : {"", "-wal", "-shm"}) std::filesystem::remove(path + s);
  }
};

TEST_F(Store, ResumeRunsOnlyWhatIsMissingAndEndsWithTheSameResults) {
  const Plan p = plan_experiment(small(), false);
  const auto full = run_experiment(p, 2, nullptr, 0);
  {
    ResultStore store(path);
    const auto id = store.open_experiment(p, false);
    for (std::size_t i = 0; i < full.size(); i += 3) store.save(id, p, full[i]);  // an interrupted run
  }
  ResultStore store(path);
  EXPECT_THAT([&] {
    try {
      store.open_experiment(p, false);
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string();
  }(), HasSubstr("--resume"));
  const auto id = store.open_experiment(p, true);
  EXPECT_EQ(store.finished(id).size(), (full.size() + 2) / 3);
  int fresh = 0;
  const int kept = static_cast<int>((full.size() + 2) / 3);
  std::int64_t kept_work = 0, all_work = 0;
  for (const RunSpec& r : p.runs) {
    all_work += planned_trials(p, r);
    if (r.index % 3 == 0) kept_work += planned_trials(p, r);
  }
  Progress last;
  const auto resumed = run_experiment(p, 2, &store, id, [&](const Progress& g) {
    EXPECT_EQ(g.kept, kept);
    EXPECT_EQ(g.work_kept, kept_work);
    EXPECT_EQ(g.work_total, all_work);
    EXPECT_GT(g.work_done, last.work_done);
    last = g;
    ++fresh;
  });
  EXPECT_EQ(fresh, static_cast<int>(full.size()) - kept);
  EXPECT_EQ(last.work_done, all_work);
  EXPECT_EQ(last.eta_seconds(), 0.0);
  expect_same(full, resumed);
  expect_same(full, store.finished(id));  // and the database holds them all
}

// A failure on the main thread (the store's save; the progress callback)
// stops the workers at once: run_experiment throws after the runs under way,
// not after computing the whole plan. Judged by what the workers did, counted
// by the runner (RunCounts), not by time: no run starts after the failure is
// seen, at most the two in hand (one a worker) finish after it, and every run
// that started either finished or was cancelled. Without the stop every run of
// the 120 starts (the workers are left to take them all)
TEST_F(Store, AFailingStoreOrProgressStopsTheWorkers) {
  ConfigBuilder b;
  b.text(R"([experiment]
name = "cancel"
seed = 3
seeds = 120
protocols = ["online"]
pairings = ["grawolf:random"]
trials = 60
block = 60
)", "cancel.toml");
  const Plan p = plan_experiment(b, false);
  ASSERT_EQ(p.runs.size(), 120u);
  constexpr int kThreads = 2;
  for (const bool store_fails : {true, false}) {
    SCOPED_TRACE(store_fails ? "the store fails" : "the progress callback fails");
    for (const char* s : {"", "-wal", "-shm"}) std::filesystem::remove(path + s);
    ResultStore store(path);
    const auto id = store.open_experiment(p, false);
    int calls = 0;
    RunCounts n;
    try {
      run_experiment(p, kThreads, &store, id, [&](const Progress&) {
        ++calls;
        if (!store_fails) throw std::runtime_error("progress failed");
        // another connection takes the runs table away: the next save fails, as on a full disk
        sqlite3* db = nullptr;
        ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
        ASSERT_EQ(sqlite3_exec(db, "DROP TABLE blocks; DROP TABLE runs;", nullptr, nullptr, nullptr), SQLITE_OK)
            << sqlite3_errmsg(db);
        sqlite3_close(db);
      }, &n);
      ADD_FAILURE() << "run_experiment did not fail";
    } catch (const std::exception& e) {
      SCOPED_TRACE(e.what());
    }
    EXPECT_EQ(calls, 1);
    ASSERT_GE(n.started_at_failure, 1) << "no failure was recorded";
    EXPECT_GE(n.finished_at_failure, store_fails ? 2 : 1);  // the run saved, and (store) the one that failed to save
    EXPECT_EQ(n.started, n.started_at_failure) << "runs started after the failure: " << n.started << " of "
                                                << p.runs.size() << ", " << n.started_at_failure << " before it";
    EXPECT_LE(n.finished - n.finished_at_failure, kThreads) << "more than the runs in hand finished after it";
    EXPECT_EQ(n.failed, 0);  // the failure was the main thread's
    EXPECT_EQ(n.finished + n.cancelled, n.started) << "a started run neither finished nor was cancelled";
    // the runs saved before the failure stay saved
    if (!store_fails) {
      EXPECT_EQ(store.finished(id).size(), 1u);
    }
  }
}

// a run that fails (here: its defender's checkpoint is gone by the time it
// plays) stops the others in the same way: no run starts after it, and the
// exception that leaves is the run's own
TEST(Runner, AFailingRunStopsTheWorkers) {
  Match m(Config{}, "random", "grawolf", 1, true);
  const std::string file = (std::filesystem::path(::testing::TempDir()) / "keepout_vanishing_d.ckpt").string();
  ASSERT_TRUE(save_checkpoint(dynamic_cast<LearningAgent&>(m.defender()), file));
  ConfigBuilder b = small();
  b.set(fmt::format("experiment.pairings=[\"random:ckpt:{}\"]", file));
  b.set("experiment.report_attacker_wins=[]");
  b.set("experiment.seeds=60");
  const Plan p = plan_experiment(b, false);  // the plan reads the checkpoint: it is there
  ASSERT_GE(p.runs.size(), 60u);
  std::filesystem::remove(file);
  constexpr int kThreads = 2;
  RunCounts n;
  try {
    run_experiment(p, kThreads, nullptr, 0, {}, &n);
    ADD_FAILURE() << "run_experiment did not fail";
  } catch (const std::exception& e) {
    EXPECT_THAT(e.what(), HasSubstr(file));
  }
  ASSERT_GE(n.started_at_failure, 1);
  EXPECT_EQ(n.started, n.started_at_failure) << "runs started after the failure: " << n.started << " of "
                                              << p.runs.size();
  EXPECT_LE(n.started, kThreads);  // each worker's first run fails: none finishes to make way for another
  EXPECT_EQ(n.finished, 0);
  EXPECT_GE(n.failed, 1);
  EXPECT_EQ(n.failed + n.cancelled, n.started);
}

// the ETA is of the trials of work left: one train-eval run left after many
// online ones is most of the time to go, not a run's share of it
TEST(Progress, EtaComesFromTheTrialsLeft) {
  const Plan p = plan_experiment(small(), false);  // online runs of 40 trials, train-eval runs of 30 + 2 x 20
  EXPECT_EQ(planned_trials(p, p.runs[0]), 40);
  EXPECT_EQ(p.cells[p.runs[6].cell].protocol, Protocol::kTrainEval);
  EXPECT_EQ(planned_trials(p, p.runs[6]), 30 + 2 * 20);
  Progress g;
  g.work_total = 1000;
  g.work_kept = 200;    // kept from before: took no time of this start
  g.work_done = 400;    // 200 done since the start ...
  g.seconds = 10.0;     // ... in 10 s
  EXPECT_DOUBLE_EQ(g.eta_seconds(), 10.0 / 200 * 600);
  g.work_done = g.work_kept;
  EXPECT_EQ(g.eta_seconds(), 0.0);  // nothing measured yet
}

TEST_F(Store, RefusesAnotherExperiment) {
  const Plan p = plan_experiment(small(), false);
  ResultStore(path).open_experiment(p, false);
  ConfigBuilder b = small();
  b.set("experiment.seeds=4");
  const Plan other = plan_experiment(b, false);
  ResultStore store(path);
  EXPECT_THROW(store.open_experiment(other, true), std::runtime_error);
}

TEST(Summary, MeansIntervalsAndTheReportComparison) {
  const double xs[] = {0.4, 0.5, 0.6};
  const MeanInterval m = mean_interval(xs);
  EXPECT_DOUBLE_EQ(m.mean, 0.5);
  EXPECT_NEAR(m.half_width, 4.303 * 0.1 / std::sqrt(3.0), 1e-12);
  EXPECT_EQ(mean_interval(std::span<const double>(xs, 1)).half_width, 0.0);
  EXPECT_NEAR(t_quantile_975(60), 2.000, 0.002);
  EXPECT_NEAR(t_quantile_975(120), 1.980, 0.002);

  const Plan p = plan_experiment(small(), false);
  const auto results = run_experiment(p, 2, nullptr, 0);
  const auto s = summarize(p, results);
  ASSERT_EQ(s.size(), p.cells.size());
  EXPECT_EQ(s[0].total.trials, 3 * 40);
  EXPECT_EQ(s[0].report, 0.5);  // grawolf:random
  EXPECT_TRUE(std::isnan(s[1].report));
  const double se = std::sqrt(std::pow(s[0].attacker.half_width / 4.303, 2) + 0.25 / 150);
  EXPECT_NEAR(s[0].z, (s[0].attacker.mean - 0.5) / se, 1e-12);
}


std::string export_of(const std::string& db, ExportTable t) {
  std::ostringstream out;
  ResultStore(db, StoreAccess::kRead).export_csv(t, out);
  return out.str();
}
// a CSV without its last column (a timestamp)
std::string without_last_column(const std::string& csv) {
  std::istringstream in(csv);
  std::string line, out;
  while (std::getline(in, line)) out += line.substr(0, line.rfind(',')) + "\n";
  return out;
}
std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

TEST(Plan, ShardsSplitTheRunsByTheirIndex) {
  EXPECT_EQ(parse_shard("0/1"), (std::pair{0, 1}));
  EXPECT_EQ(parse_shard("2/3"), (std::pair{2, 3}));
  for (const char* bad : {"3/3", "a/b", "1/0", "-1/2", "1", "1/2/3", " 1/2", ""})
    EXPECT_THROW(parse_shard(bad), std::invalid_argument) << bad;
}

TEST_F(Store, ShardsMergeIntoTheWholeExperiment) {
  const Plan whole = plan_experiment(small(), false);
  {
    ResultStore s(path);
    run_experiment(whole, 2, &s, s.open_experiment(whole, false));
  }
  std::vector<std::string> shards;
  for (int i = 0; i < 3; ++i) {
    Plan p = whole;
    std::tie(p.shard, p.shards) = std::pair{i, 3};
    shards.push_back(path + fmt::format(".shard{}", i));
    for (const char* s : {"", "-wal", "-shm"}) std::filesystem::remove(shards.back() + s);
    ResultStore s(shards.back());
    const auto id = s.open_experiment(p, false);
    run_experiment(p, 1, &s, id);
    const auto done = s.finished(id);
    EXPECT_EQ(done.size(), (whole.runs.size() + 2 - static_cast<std::size_t>(i)) / 3);
    for (const RunResult& r : done) EXPECT_EQ(r.run % 3, i);
    // a shard resumes as itself only
    Plan other = p;
    other.shard = (i + 1) % 3;
    EXPECT_THAT(error_of([&] { s.open_experiment(other, true); }),
                HasSubstr(fmt::format("holds shard {}/3 of this experiment, not shard {}/3", i, other.shard)));
    EXPECT_THAT(error_of([&] { s.open_experiment(whole, true); }), HasSubstr("not the whole"));
  }
  const std::string out = path + ".merged";
  for (const char* s : {"", ".2", ".3"}) std::filesystem::remove(out + s);
  const auto report = ResultStore::merge(out, shards);
  EXPECT_EQ(report.runs, static_cast<int>(whole.runs.size()));
  EXPECT_EQ(report.duplicates, 0);
  // export reads it as it reads the experiment run whole: all but the timestamps are equal
  for (ExportTable t : {ExportTable::kCells, ExportTable::kBlocks, ExportTable::kSummary})
    EXPECT_EQ(export_of(out, t), export_of(path, t));
  EXPECT_EQ(without_last_column(export_of(out, ExportTable::kRuns)), without_last_column(export_of(path, ExportTable::kRuns)));
  EXPECT_NE(export_of(out, ExportTable::kRuns).find("finished_at"), std::string::npos);

  // the same shard twice is taken once
  std::vector<std::string> twice = shards;
  twice.push_back(shards[1]);
  EXPECT_EQ(ResultStore::merge(out + ".2", twice).duplicates, static_cast<int>((whole.runs.size() + 1) / 3));
  // a shard missing, or unfinished: which runs, which shards, and nothing written
  EXPECT_THAT(error_of([&] { ResultStore::merge(out + ".3", std::vector{shards[0], shards[1]}); }),
              AllOf(HasSubstr(fmt::format("{} of the experiment's {} runs are missing (2, 5, 8", whole.runs.size() / 3,
                                          whole.runs.size())),
                    HasSubstr("the shards of 3 not among the inputs: 2")));
  EXPECT_FALSE(std::filesystem::exists(out + ".3"));
  const std::string partial = path + ".partial";
  for (const char* s : {"", "-wal", "-shm"}) std::filesystem::remove(partial + s);
  const auto results = run_experiment(whole, 2, nullptr, 0);
  {
    Plan p = whole;
    std::tie(p.shard, p.shards) = std::pair{2, 3};
    ResultStore s(partial);
    const auto id = s.open_experiment(p, false);
    s.save(id, p, results[2]);
  }
  EXPECT_THAT(error_of([&] { ResultStore::merge(out + ".3", std::vector{shards[0], shards[1], partial}); }),
              AllOf(HasSubstr("(5, 8, 11"), HasSubstr("the shards not finished: 2 (")));
  // a run recorded twice with other results
  const std::string forged = path + ".forged";
  for (const char* s : {"", "-wal", "-shm"}) std::filesystem::remove(forged + s);
  {
    Plan p = whole;
    std::tie(p.shard, p.shards) = std::pair{2, 3};
    ResultStore s(forged);
    const auto id = s.open_experiment(p, false);
    RunResult r = results[5];
    r.counted.total_seconds += 1.0;  // the counts still add up: only the comparison can tell
    s.save(id, p, r);
  }
  EXPECT_THAT(error_of([&] { ResultStore::merge(out + ".3", std::vector{shards[0], shards[1], shards[2], forged}); }),
              HasSubstr("run 5 is recorded twice with different results"));
  // another experiment, shard count, a whole experiment, an existing output
  const std::string other = path + ".other";
  for (const char* s : {"", "-wal", "-shm"}) std::filesystem::remove(other + s);
  {
    ConfigBuilder b = small();
    b.set("experiment.seeds=4");
    Plan p = plan_experiment(b, false);
    std::tie(p.shard, p.shards) = std::pair{0, 3};
    ResultStore(other).open_experiment(p, false);
  }
  EXPECT_THAT(error_of([&] { ResultStore::merge(out + ".3", std::vector{shards[0], other}); }),
              HasSubstr("holds another experiment than"));
  const std::string halves = path + ".halves";
  for (const char* s : {"", "-wal", "-shm"}) std::filesystem::remove(halves + s);
  {
    Plan p = whole;
    std::tie(p.shard, p.shards) = std::pair{0, 2};
    ResultStore(halves).open_experiment(p, false);
  }
  EXPECT_THAT(error_of([&] { ResultStore::merge(out + ".3", std::vector{shards[0], halves}); }),
              HasSubstr("is shard 0/2"));
  const std::string rebuilt = path + ".rebuilt";  // shard 1, run by another build
  std::filesystem::copy_file(shards[1], rebuilt, std::filesystem::copy_options::overwrite_existing);
  {
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open(rebuilt.c_str(), &db), SQLITE_OK);
    EXPECT_EQ(sqlite3_exec(db, "UPDATE experiments SET git_commit = 'abc123'", nullptr, nullptr, nullptr), SQLITE_OK);
    sqlite3_close(db);
  }
  EXPECT_THAT(error_of([&] { ResultStore::merge(out + ".3", std::vector{shards[0], rebuilt, shards[2]}); }),
              HasSubstr("was run by keepout abc123"));
  EXPECT_THAT(error_of([&] { ResultStore::merge(out + ".3", std::vector{shards[0], path}); }),
              HasSubstr("holds a whole experiment, not a shard"));
  EXPECT_THAT(error_of([&] { ResultStore::merge(out, shards); }), HasSubstr("already exists"));
  EXPECT_FALSE(std::filesystem::exists(out + ".3"));
}

}  // namespace
}  // namespace keepout

namespace keepout {
namespace {

// the match builder's rules, checked by name before anything is built
TEST(MatchAgents, CheckedByNameAndWhatCannotBeHonouredRefused) {
  ConfigBuilder b;
  b.set("teams.attackers=2");
  b.set("teams.defenders=2");
  b.set("cooperation.attacker=\"share-policy\"");
  const Config cfg = b.build();
  auto error_of = [&](std::vector<std::string> names, bool learning) {
    try {
      check_match_agents(cfg, names, learning);
    } catch (const MatchError& e) {
      return fmt::format("robot {}: {}", e.robot(), e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(error_of({"grawolf", "grawolf", "random", "heuristic"}, true), "no error");  // defenders independent
  EXPECT_THAT(error_of({"grawolf", "pg", "random", "random"}, true),
              HasSubstr("robot 1: 'pg', but the first attacker plays 'grawolf': a team that cooperates"));
  EXPECT_THAT(error_of({"ckpt:a.ckpt", "ckpt:a.ckpt", "random", "random"}, true),
              HasSubstr("robot 0: 'ckpt:a.ckpt': a checkpoint goes on learning alone"));
  EXPECT_EQ(error_of({"ckpt:a.ckpt", "ckpt:a.ckpt", "random", "random"}, false), "no error");  // frozen: as trained
  EXPECT_THAT(error_of({"grawolf", "grawolf", "random", "fixed:7"}, true), HasSubstr("robot 3: agent 'fixed:7'"));
  EXPECT_THAT(error_of({"grawolf", "grawolf", "random"}, true), HasSubstr("robot -1: 3 agent names for 4 robots"));
  // a team of two names that learns independently: each member built alone, seeded as in a team
  const auto agents = make_match_agents(cfg, std::vector<std::string>{"grawolf", "grawolf", "sarsa", "heuristic"}, 9, true);
  ASSERT_EQ(agents.size(), 4u);
  EXPECT_EQ(agents[2]->name(), "sarsa");
  EXPECT_EQ(agents[3]->name(), "heuristic");
  // share-policy: the two attackers are one learner (one state, one generator), the
  // defenders' two differently seeded ones not
  EXPECT_EQ(agents[0]->checkpoint(), agents[1]->checkpoint());
  const auto independent = make_match_agents(cfg, std::vector<std::string>{"grawolf", "grawolf", "sarsa", "sarsa"}, 9, true);
  EXPECT_NE(independent[2]->checkpoint(), independent[3]->checkpoint());
}

// an agent of the embedding program (Python's keepout.experiment): what it was
// made with and what it was asked, counted
struct Made {
  Role role;
  int member;
  std::uint64_t seed;
  std::int64_t trials;
};
class CountingAgent final : public Agent {
 public:
  explicit CountingAgent(std::vector<std::pair<bool, EvalPolicy>>* seen) : seen_(seen) {}
  std::string_view name() const override { return "mine"; }
  int start(const Observation&) override { return note(); }
  int step(double, const Observation&) override { return note(); }
  void end(double, const Observation&) override {}
  bool set_frozen(bool f) override {
    frozen_ = f;
    return true;
  }
  bool frozen() const override { return frozen_; }
  void set_evaluation(EvalPolicy p) override { evaluation_ = p; }
  EvalPolicy evaluation() const override { return evaluation_; }

 private:
  int note() {
    seen_->push_back({frozen_, evaluation_});
    return 0;
  }
  std::vector<std::pair<bool, EvalPolicy>>* seen_;
  bool frozen_ = false;
  EvalPolicy evaluation_ = EvalPolicy::kSample;
};

TEST(ExternalAgents, NamedInPairingsBesideKeepoutsOwnAndPlayedAsTheyAre) {
  const char* text = R"(
[experiment]
name = "external"
seed = 3
seeds = 2
protocols = ["online", "train-eval"]
pairings = ["mine:random", "random:mine"]
trials = 12
train_trials = 10
eval_trials = 6
block = 5
)";
  ConfigBuilder plain;
  plain.text(text, "external.toml");
  EXPECT_THROW(plain.build(), ConfigError);  // without the program's names, 'mine' is unknown
  ConfigBuilder b = plain;
  b.external_agents({"mine"});
  std::vector<Made> made;
  std::vector<std::pair<bool, EvalPolicy>> seen;
  auto external = std::make_shared<ExternalAgents>();
  (*external)["mine"].make = [&](const Config&, Role role, int member, std::uint64_t seed, std::int64_t trials) {
    made.push_back({role, member, seed, trials});
    return std::make_unique<CountingAgent>(&seen);
  };
  const Plan plan = plan_experiment(b, false, external);
  ASSERT_EQ(plan.cells.size(), 4u);
  // an online run: the attacker made with its seed as keepout's own agents are seeded, learning all along
  const RunSpec& online = plan.runs[0];
  execute_run(plan, online);
  ASSERT_EQ(made.size(), 1u);
  EXPECT_EQ(made[0].role, Role::kAttacker);
  EXPECT_EQ(made[0].member, 0);
  EXPECT_EQ(made[0].seed, match_agent_seed(online.seed, Role::kAttacker, 0));
  EXPECT_EQ(made[0].trials, 12);
  EXPECT_TRUE(std::none_of(seen.begin(), seen.end(), [](const auto& s) { return s.first; }));
  // a train-eval run of "random:mine": the defender, frozen in the evaluation by the config's policy, then the other
  seen.clear();
  const RunSpec& te = plan.runs[3 * 2];  // cell 3: train-eval random:mine
  ASSERT_EQ(plan.cells[static_cast<std::size_t>(te.cell)].defender, "mine");
  const RunResult r = execute_run(plan, te);
  EXPECT_EQ(made.back().role, Role::kDefender);
  EXPECT_EQ(made.back().trials, 10);
  EXPECT_EQ(r.counted.trials, 6);
  const auto frozen_by = [&](EvalPolicy p) {
    return std::count(seen.begin(), seen.end(), std::pair{true, p});
  };
  EXPECT_GT(frozen_by(EvalPolicy::kSample), 0);
  EXPECT_GT(frozen_by(EvalPolicy::kGreedy), 0);  // the other evaluation was played too: it counts as a learner
  EXPECT_EQ(r.blocks.back().phase, "eval-greedy");

  // names that cannot be the program's
  EXPECT_NO_THROW(check_external_name("my-agent_2"));
  for (const char* bad : {"grawolf", "heuristic", "fixed:3", "ckpt", "a:b", "", "sp ace"})
    EXPECT_THROW(check_external_name(bad), std::invalid_argument) << bad;
  auto own = std::make_shared<ExternalAgents>();
  (*own)["random"].make = (*external)["mine"].make;
  EXPECT_THROW(plan_experiment(b, false, own), std::invalid_argument);
  // a team that cooperates cannot be joined by an agent built member by member
  ConfigBuilder teams = b;
  teams.set("teams.attackers=2");
  teams.set("cooperation.attacker=\"share-policy\"");
  try {
    plan_experiment(teams, false, external);
    ADD_FAILURE() << "a cooperating team of external agents was planned";
  } catch (const ConfigError& e) {
    EXPECT_THAT(e.what(), HasSubstr("only keepout's own learners can join"));
  }
}

// the one frozen evaluation: nothing learns while it plays (a fresh learner
// included, in a team of two too), each agent acts by the policy asked for, and
// afterwards every agent is as it was: learning if it was, by its own policy
// a learner's parameters (its weights), for comparing before and after
std::vector<double> weights_of(const Agent& a) {
  const auto* l = dynamic_cast<const LearningAgent*>(&a);
  if (l == nullptr) return {};
  std::vector<double> w;
  for (std::uint32_t i = 0; i < l->learner().params(); ++i) w.push_back(l->learner().w(i));
  return w;
}

TEST(FrozenPlay, NothingLearnsWhileItPlaysAndEveryAgentIsPutBack) {
  ConfigBuilder b;
  b.set("teams.attackers=2");
  b.set("evaluation.policy=\"sample\"");
  const Config cfg = b.build();
  Match m(cfg, std::vector<std::string>{"grawolf", "grawolf", "sarsa"}, 3, true);
  for (int i = 0; i < 20; ++i) m.run();  // learn a little first
  std::vector<std::vector<double>> before;
  for (Agent* a : m.agents) before.push_back(weights_of(*a));
  const WinTable t = evaluate_frozen(m, EvalPolicy::kGreedy, 30);
  EXPECT_EQ(t.trials, 30);
  for (std::size_t i = 0; i < m.agents.size(); ++i) {
    ASSERT_FALSE(before[i].empty());
    EXPECT_TRUE(weights_of(*m.agents[i]) == before[i]) << "agent " << i << " learned while frozen";
    EXPECT_FALSE(m.agents[i]->frozen()) << "agent " << i << " not put back to learning";
    EXPECT_EQ(m.agents[i]->evaluation(), EvalPolicy::kSample) << "agent " << i;
  }
  {
    FrozenPlay frozen(m.agents, EvalPolicy::kGreedy);
    EXPECT_TRUE(frozen.learners());
    for (Agent* a : m.agents) EXPECT_TRUE(a->frozen() && a->evaluation() == EvalPolicy::kGreedy);
    frozen.set_policy(EvalPolicy::kSample);
    for (Agent* a : m.agents) EXPECT_EQ(a->evaluation(), EvalPolicy::kSample);
  }
  for (int i = 0; i < 5; ++i) m.run();  // learning again
  EXPECT_FALSE(weights_of(*m.agents[2]) == before[2]) << "the defender did not learn after the evaluation";
  // an agent frozen before stays frozen after; agents that do not learn are not learners
  m.agents[0]->set_frozen(true);
  { const FrozenPlay frozen(m.agents); }
  EXPECT_TRUE(m.agents[0]->frozen());
  Match still(cfg, std::vector<std::string>{"random", "heuristic", "still"}, 3);
  EXPECT_FALSE(FrozenPlay(still.agents).learners());
  // team-mates that share one learner (share-policy): learning again afterwards, both
  b.set("cooperation.attacker=\"share-policy\"");
  const Config shared = b.build();
  Match team(shared, std::vector<std::string>{"grawolf", "grawolf", "random"}, 3, true);
  (void)evaluate_frozen(team, EvalPolicy::kGreedy, 3);
  EXPECT_FALSE(team.agents[0]->frozen());
  EXPECT_FALSE(team.agents[1]->frozen()) << "the shared learner left frozen";
  const std::vector<double> w0 = weights_of(*team.agents[0]);
  for (int i = 0; i < 5; ++i) team.run();
  EXPECT_FALSE(weights_of(*team.agents[0]) == w0) << "the shared learner does not learn after an evaluation";
}

// a vector env's opponents: a checkpoint read once, then made from memory at
// every seeded reset (the file may go); a bad checkpoint refused when read
TEST(AgentRecipe, ACheckpointIsReadOnceAndMadeFromMemory) {
  const Config cfg = ConfigBuilder().build();
  const auto path = std::filesystem::path(::testing::TempDir()) / fmt::format("keepout_recipe_{}.ckpt", ::getpid());
  Match m(cfg, "grawolf", "random", 3, true);
  for (int i = 0; i < 5; ++i) m.run();
  ASSERT_TRUE(save_checkpoint(m.attacker(), path.string()));
  const AgentRecipe recipe("ckpt:" + path.string(), Role::kAttacker, cfg);
  std::filesystem::remove(path);
  const auto a = recipe.make(7), b = recipe.make(7);
  EXPECT_EQ(a->checkpoint(), b->checkpoint());
  EXPECT_EQ(a->checkpoint(), m.attacker().checkpoint()) << "the saved learner, as it was";
  EXPECT_THROW(AgentRecipe("ckpt:" + path.string(), Role::kAttacker, cfg), std::runtime_error);  // gone: no bytes
  // read once, checked at every make: an attacker's checkpoint cannot play the defender
  ASSERT_TRUE(save_checkpoint(m.attacker(), path.string()));
  const AgentRecipe wrong_role("ckpt:" + path.string(), Role::kDefender, cfg);
  std::filesystem::remove(path);
  EXPECT_THROW((void)wrong_role.make(1), std::runtime_error);
}

// EnvPool (the vector env's batched core): game e is the Env reset from
// derive_seed(seed, e), stepped alike; an opponent is played for the caller
TEST(EnvPool, GameEIsTheEnvOfItsSeedAndOpponentsArePlayed) {
  const Config cfg = ConfigBuilder().build();
  EnvPool pool(cfg, 3, ObservationType::kFeatures, 0, {"", "heuristic"}, false);
  ASSERT_EQ(pool.width(), kNumFeatures);
  std::vector<double> obs(3 * 2 * kNumFeatures), rewards(3 * 2);
  bool terminated[3], truncated[3];
  pool.reset(9, obs);
  Env single(cfg.game);
  Rng rng(derive_seed(derive_seed(9, 1), 0));
  single.reset(rng);
  auto heuristic = make_agent("heuristic", Role::kDefender, cfg.learn, cfg.game.actions.count,
                              match_agent_seed(derive_seed(9, 1), Role::kDefender, 0));
  std::vector<double> one(kNumFeatures);
  for (int step = 0; step < 5 && !single.over(); ++step) {
    write_observation(single, ObservationType::kFeatures, 0, one);
    for (int j = 0; j < kNumFeatures; ++j) ASSERT_EQ(obs[2 * kNumFeatures + static_cast<std::size_t>(j)], one[static_cast<std::size_t>(j)]);
    const std::vector<std::int32_t> actions = {3, 0, 3, 0, 3, 0};  // the defenders' entries are the opponent's
    const Action d = Trial::decide(*heuristic, single, 1, step == 0);
    single.step({Action::discrete(3), d});
    pool.step(actions, obs, rewards, terminated, truncated);
    ASSERT_EQ(rewards[2], single.reward(0));
  }
  const std::vector<std::int32_t> bad = {7, 0, 0, 0, 0, 0};
  EXPECT_THROW(pool.step(bad, obs, rewards, terminated, truncated), std::invalid_argument);  // 7 of 7 actions
  EXPECT_THROW(EnvPool(cfg, 2, ObservationType::kFeatures, 0, {"", "grawolf"}, false), std::invalid_argument);
}

}  // namespace
}  // namespace keepout
