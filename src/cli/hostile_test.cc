// the keepout command given what a careless or hostile user gives it: each
// case ends in a clear error or a correct result (docs/RELIABILITY.md)
#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "cli/cli_test_util.h"

namespace {

using keepout_cli_test::keepout;
using keepout_cli_test::Result;
using keepout_cli_test::slurp;
using keepout_cli_test::temp;
using ::testing::AllOf;
using ::testing::HasSubstr;
using ::testing::Not;
using ::testing::StartsWith;
namespace fs = std::filesystem;

std::set<std::string> names_in(const fs::path& dir) {
  std::set<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) out.insert(e.path().filename().string());
  return out;
}

// a file holding `text`, for a command's standard input
std::string input(const std::string& text) {
  static int n = 0;
  const fs::path p = temp("keepout_hostile_stdin_" + std::to_string(n++));
  std::ofstream(p) << text << "\n";
  return p.string();
}

// a small finished experiment's database, made once
const fs::path& small_db() {
  static const fs::path db = [] {
    const fs::path dir = temp("keepout_hostile_db");
    fs::remove_all(dir);
    fs::create_directories(dir);
    const fs::path cfg = dir / "tiny.toml";
    std::ofstream(cfg) << "[experiment]\nname = \"tiny\"\nseeds = 2\ntrials = 20\nprotocols = [\"online\"]\n"
                          "pairings = [\"random:random\", \"heuristic:random\"]\n";
    const Result r = keepout("experiment " + cfg.string() + " --db " + (dir / "tiny.db").string());
    EXPECT_EQ(r.code, 0) << r.out;
    return dir / "tiny.db";
  }();
  return db;
}

TEST(Hostile, DurationsThatCannotBeSimulatedAreConfigErrors) {
  for (const char* sets : {"--set timing.latency_s=0 --set timing.decision_period_s=1e-9",
                           "--set timing.latency_s=0 --set timing.tick_s=1e9", "--set rules.time_limit_s=1e-9",
                           "--set timing.latency_s=0 --set timing.decision_period_s=1e-9 --set timing.tick_s=1e-9"}) {
    const Result r = keepout(std::string("play --trials 2 ") + sets);
    EXPECT_EQ(r.code, 2) << sets << "\n" << r.out;
    EXPECT_THAT(r.out, HasSubstr("keepout: config error: --set")) << sets;
  }
}

TEST(Hostile, OutputsThatAreDevicesOrLinksAreWrittenThroughNotReplaced) {
  // a device: written through, still a device
  ASSERT_EQ(keepout("play --trials 2 --record /dev/null").code, 0);
  EXPECT_TRUE(fs::is_character_file("/dev/null"));
  const Result full = keepout("play --trials 2 --record /dev/full");
  EXPECT_EQ(full.code, 1);
  EXPECT_THAT(full.out, HasSubstr("/dev/full: write failed: No space left on device"));
  EXPECT_TRUE(fs::is_character_file("/dev/full"));
  // a link: followed, still a link
  const fs::path dir = temp("keepout_hostile_links");
  fs::remove_all(dir);
  fs::create_directories(dir);
  fs::create_symlink("real.jsonl", dir / "link.jsonl");
  ASSERT_EQ(keepout("play --trials 2 --record " + (dir / "link.jsonl").string()).code, 0);
  EXPECT_TRUE(fs::is_symlink(fs::symlink_status(dir / "link.jsonl")));
  EXPECT_THAT(slurp(dir / "real.jsonl"), HasSubstr("keepout_replay"));
  // a directory is refused, and the reason for a file that cannot be opened is given
  const Result d = keepout("play --trials 2 --record " + dir.string());
  EXPECT_EQ(d.code, 1);
  EXPECT_THAT(d.out, HasSubstr("is a directory, not a file to write"));
  const Result missing = keepout("play --trials 2 --record " + (dir / "no/such/x.jsonl").string());
  EXPECT_THAT(missing.out, HasSubstr("no/such/x.jsonl: the folder " + (dir / "no/such").string() + " does not exist"));
  fs::remove_all(dir);
}

TEST(Hostile, ExportAndPlotOnlyReadAndRefuseWhatIsNotKeepouts) {
  const fs::path dir = temp("keepout_hostile_export");
  fs::remove_all(dir);
  fs::create_directories(dir);
  // a finished database: exported and plotted without a byte or a file added beside it
  const fs::path db = dir / "copy.db";
  fs::copy_file(small_db(), db);
  const std::string before = slurp(db);
  ASSERT_EQ(keepout("export " + db.string() + " --csv " + (dir / "csv").string()).code, 0);
  EXPECT_EQ(slurp(db), before);
  EXPECT_EQ(names_in(dir), (std::set<std::string>{"copy.db", "csv"}));
  // refused: a foreign SQLite file, an empty file, junk, a directory; each left as it was
  ASSERT_EQ(keepout("config --dump --set experiment.name=x > /dev/null").code, 0);
  std::ofstream(dir / "empty.db").flush();
  std::ofstream(dir / "junk.db") << std::string(4096, 'j');
  const std::string foreign = (dir / "foreign.db").string();
  ASSERT_EQ(std::system(("/usr/bin/python3 -c \"import sqlite3; c = sqlite3.connect('" + foreign +
                         "'); c.execute('create table x(a)'); c.commit()\"").c_str()), 0);
  const std::string foreign_bytes = slurp(foreign);
  for (const auto& [file, says] : std::vector<std::pair<std::string, std::string>>{
           {"empty.db", "is empty, not a keepout results database"},
           {"junk.db", "not a keepout results database: file is not a database"},
           {"foreign.db", "not a keepout results database: no such table: experiments (its tables: x)"},
           {"csv", "is a directory, not a results database"}}) {
    const std::string path = (dir / file).string();
    for (const std::string& cmd : {"export " + path + " --csv " + (dir / "out").string(),
                                   "plot " + path + " -o " + (dir / "out.png").string()}) {
      const Result r = keepout(cmd);
      EXPECT_EQ(r.code, 1) << cmd << "\n" << r.out;
      EXPECT_THAT(r.out, HasSubstr(says)) << cmd;
      EXPECT_THAT(r.out, Not(HasSubstr("Traceback"))) << cmd;
    }
  }
  EXPECT_EQ(slurp(foreign), foreign_bytes);
  EXPECT_FALSE(fs::exists(dir / "out.png"));
  // an experiment does not add its tables to a foreign database either
  const Result r = keepout("experiment " + std::string(KEEPOUT_SOURCE_DIR) + "/configs/table1.toml --quick --db " + foreign);
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.out, HasSubstr("not a keepout results database"));
  EXPECT_EQ(slurp(foreign), foreign_bytes);
  fs::remove_all(dir);
}

TEST(Hostile, FailedOutputsLeaveNothingHalfDone) {
  const fs::path dir = temp("keepout_hostile_half");
  fs::remove_all(dir);
  fs::create_directories(dir / "csv");
  // an earlier export's files, and summary.csv made impossible to write (a directory)
  ASSERT_EQ(keepout("export " + small_db().string() + " --csv " + (dir / "csv").string()).code, 0);
  std::ofstream(dir / "csv" / "runs.csv") << "old\n";
  fs::remove(dir / "csv" / "summary.csv");
  fs::create_directory(dir / "csv" / "summary.csv");
  const Result r = keepout("export " + small_db().string() + " --csv " + (dir / "csv").string());
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_EQ(slurp(dir / "csv" / "runs.csv"), "old\n");  // not replaced: the export failed as a whole
  EXPECT_EQ(names_in(dir / "csv"),
            (std::set<std::string>{"experiments.csv", "cells.csv", "runs.csv", "blocks.csv", "summary.csv"}));
  // plot -o a directory: an error before drawing, nothing beside it
  const Result p = keepout("plot " + small_db().string() + " -o " + (dir / "csv").string());
  EXPECT_EQ(p.code, 1);
  EXPECT_THAT(p.out, HasSubstr("is a directory, not a file to write"));
  EXPECT_EQ(names_in(dir), (std::set<std::string>{"csv"}));
  // frames rendered again into the same folder replace the earlier frames, extra ones included
  const fs::path replay = dir / "r.jsonl", frames = dir / "frames";
  ASSERT_EQ(keepout("play --trials 1 --seed 3 --record " + replay.string()).code, 0);
  fs::create_directories(frames);
  std::ofstream(frames / "frame_99999.png") << "stale";
  std::ofstream(frames / "notes.txt") << "mine";
  ASSERT_EQ(keepout("render " + replay.string() + " -o " + frames.string() + " --fps 2").code, 0);
  EXPECT_FALSE(fs::exists(frames / "frame_99999.png"));
  EXPECT_TRUE(fs::exists(frames / "frame_00000.png"));
  EXPECT_EQ(slurp(frames / "notes.txt"), "mine");
  EXPECT_EQ(names_in(dir), (std::set<std::string>{"csv", "frames", "r.jsonl"}));
  // "frames/" with its slash is the same folder, and nothing is left beside or inside it
  std::ofstream(frames / "frame_88888.png") << "stale";
  ASSERT_EQ(keepout("render " + replay.string() + " -o " + frames.string() + "/ --fps 2").code, 0);
  EXPECT_FALSE(fs::exists(frames / "frame_88888.png"));
  EXPECT_EQ(names_in(dir), (std::set<std::string>{"csv", "frames", "r.jsonl"}));
  for (const auto& name : names_in(frames))
    EXPECT_TRUE(name == "notes.txt" || name.starts_with("frame_")) << name;
  fs::remove_all(dir);
}

TEST(Hostile, DirectoriesAreNotInputFiles) {
  const std::string dir = ::testing::TempDir();
  const Result c = keepout("config --config " + dir);
  EXPECT_EQ(c.code, 2);
  EXPECT_THAT(c.out, HasSubstr("is a directory, not a config file"));
  const Result e = keepout("experiment " + dir);
  EXPECT_EQ(e.code, 2);
  EXPECT_THAT(e.out, HasSubstr("is a directory, not a config file"));
  EXPECT_THAT(keepout("render " + dir + " -o x.gif").out, HasSubstr("is a directory, not a replay"));
  EXPECT_THAT(keepout("play --attacker ckpt:" + dir).out, HasSubstr("is a directory, not a checkpoint"));
}

TEST(Hostile, NumbersAreReadStrictly) {
  for (const char* seed : {"-1", "0x10", "1.5", "99999999999999999999", "1e3", "''"}) {
    const Result r = keepout(std::string("play --trials 1 --seed ") + seed);
    EXPECT_EQ(r.code, 2) << seed << "\n" << r.out;  // a usage error
    EXPECT_THAT(r.out, HasSubstr("--seed")) << seed;
    EXPECT_THAT(r.out, StartsWith("keepout: ")) << seed;
  }
  // 010 is ten, not octal eight, also where the option has a bound (--trials
  // was read as 8); the largest seed is accepted and printed as given
  EXPECT_THAT(keepout("play --trials 1 --json --seed 010").out, HasSubstr("\"seed\":10,"));
  EXPECT_THAT(keepout("play --trials 010 --json").out, HasSubstr("\"trials\":10,"));
  EXPECT_THAT(keepout("play --trials 09 --json").out, HasSubstr("\"trials\":9,"));
  EXPECT_THAT(keepout("play --trials 1 --json --seed 18446744073709551615").out,
              HasSubstr("\"seed\":18446744073709551615,"));
  // bounds print as integers, not as the largest double
  const Result t = keepout("play --trials 0");
  EXPECT_THAT(t.out, HasSubstr("must be at least 1, got 0"));
  EXPECT_LT(t.out.size(), 200u);
  // tiles takes integers as integers
  EXPECT_EQ(keepout("tiles < " + input("{\"floats\": [0.5], \"ints\": [1.5]}")).code, 2);
  EXPECT_THAT(keepout("tiles < " + input("{\"floats\": [0.5], \"ints\": [18446744073709551615]}")).out,
              HasSubstr("is not an integer of 64 bits"));
  EXPECT_EQ(keepout("tiles < " + input("{\"floats\": [0.5], \"ints\": [3]}")).code, 0);
  // digits past 64 bits are such a number, not a word
  EXPECT_THAT(keepout("config --dump --set experiment.seeds=18446744073709551616").out,
              HasSubstr("experiment.seeds: 18446744073709551616 is an integer past 64 bits"));
  // bench measures a speed-up on at most the machine's cores
  const Result b = keepout("bench --threads 1000 --seconds 0.05 --repeats 1");
  EXPECT_EQ(b.code, 2);
  EXPECT_THAT(b.out, HasSubstr("--threads 1000: this machine has"));
}

TEST(Hostile, OneBadJsonLineIsThatLinesError) {
  // a number beyond a double is one line's error; the lines after it are still decoded
  const Result r = keepout(
      "nxt decode < " + input("{\"command\": \"GETBATTERYLEVEL\", \"reply_hex\": 1e400}\n"
                              "{\"command\": \"GETBATTERYLEVEL\", \"reply_hex\": \"05000213001f1c\"}\n"),
      false);
  EXPECT_EQ(r.code, 2);
  std::istringstream lines(r.out);
  std::string first, second;
  std::getline(lines, first);
  std::getline(lines, second);
  EXPECT_THAT(first, HasSubstr("\"error\""));
  EXPECT_THAT(second, Not(HasSubstr("bad input")));
}

TEST(Hostile, SeedsAreExportedAsTheUnsignedNumbersTheyAre) {
  const fs::path dir = temp("keepout_hostile_seeds");
  fs::remove_all(dir);
  ASSERT_EQ(keepout("export " + small_db().string() + " --csv " + dir.string()).code, 0);
  const std::string runs = slurp(dir / "runs.csv");
  std::istringstream in(runs);
  std::string line;
  std::getline(in, line);
  ASSERT_THAT(line, HasSubstr(",seed_index,seed,"));
  // the seed is the ninth column; the plan's seeds are spread over all 64 bits
  int rows = 0, high = 0;
  while (std::getline(in, line)) {
    ++rows;
    std::istringstream cols(line);
    std::string seed;
    for (int c = 0; c < 9; ++c) std::getline(cols, seed, ',');
    EXPECT_EQ(seed.find('-'), std::string::npos) << line;
    EXPECT_EQ(std::to_string(std::stoull(seed)), seed) << line;
    high += std::stoull(seed) >= (std::uint64_t{1} << 63);
  }
  EXPECT_EQ(rows, 4);
  // at least one seed past 2^63, or the check above of how they are written proves nothing
  EXPECT_GT(high, 0);
  fs::remove_all(dir);
}

TEST(Hostile, MessagesNameTheProblem) {
  const Result u = keepout("flay");
  EXPECT_EQ(u.code, 2);
  EXPECT_THAT(u.out, HasSubstr("keepout: unknown command 'flay'; the commands: experiment, export"));
  // a --save that cannot be written fails before the training, not after
  const Result s = keepout("train --trials 100000000 --save /dev/null/x");
  EXPECT_EQ(s.code, 1);
  EXPECT_THAT(s.out, HasSubstr("--save /dev/null/x: cannot create the folder"));
  EXPECT_THAT(s.out, Not(HasSubstr("trials")));
  // a --set of a key the experiment sweeps
  const Result w = keepout("experiment " + std::string(KEEPOUT_SOURCE_DIR) +
                           "/configs/fig6_alpha.toml --quick --db " + temp("keepout_hostile_swept.db").string() +
                           " --set learner.attacker.alpha=2");
  EXPECT_EQ(w.code, 2) << w.out;
  EXPECT_THAT(w.out, HasSubstr("is swept by the experiment's [sweep]"));
}

}  // namespace

// --- the surfaces of issue 30 ------------------------------------------------

TEST(Hostile, JsonLinesNestedDeepOrTooLongAreThatLinesError) {
  // 100,000 brackets: refused before parsing (this crashed both commands)
  const std::string deep = input(std::string(100000, '[') + std::string(100000, ']'));
  const Result t = keepout("tiles < " + deep);
  EXPECT_EQ(t.code, 2) << t.out;
  EXPECT_THAT(t.out, HasSubstr("nested 100000 levels deep; expected at most 64"));
  const Result s = keepout("ssl encode < " + deep);
  EXPECT_EQ(s.code, 2) << s.out;
  EXPECT_THAT(s.out, HasSubstr("keepout: ssl encode: stdin:1: nested 100000 levels deep"));
  // a line past 16 MiB is answered with its error and the stream goes on
  const fs::path big = temp("keepout_hostile_long_line");
  {
    std::ofstream f(big);
    f << "{\"message\": \"" << std::string((16u << 20) + 10, 'x') << "\"}\n";
    f << R"({"message": "grSim_Packet", "fields": {"replacement": {"ball": {"x": 0, "y": 0}}}})" << "\n";
  }
  const Result l = keepout("ssl encode < " + big.string());
  EXPECT_EQ(l.code, 2);
  EXPECT_THAT(l.out, HasSubstr("stdin:1: longer than 16777216 bytes; skipped"));
  EXPECT_THAT(l.out, HasSubstr(R"({"error":"bad input","line":1)"));
  EXPECT_THAT(l.out, Not(HasSubstr(R"({"error":"bad input","line":2)")));  // line 2 was encoded
  fs::remove(big);
  // a bad value is quoted cut short, not whole
  const Result q = keepout("ssl decode < " + input("{\"message\": \"grSim_Packet\", \"hex\": [\"" +
                                                  std::string(100000, 'y') + "\"]}"));
  EXPECT_THAT(q.out, HasSubstr("hex: [\"yyyy"));
  EXPECT_THAT(q.out, HasSubstr("... is not a string; expected the datagram's bytes as a hex string"));
  EXPECT_LT(q.out.size(), 1000u);
}

TEST(Hostile, SpecialFilesAreNotReadAsConfigsOrCheckpoints) {
  const Result zero = keepout("play --trials 1 --attacker ckpt:/dev/zero");
  EXPECT_NE(zero.code, 0);
  EXPECT_THAT(zero.out, HasSubstr("/dev/zero: is a character device; a checkpoint is read from a regular file"));
  const fs::path fifo = temp("keepout_hostile_fifo");
  fs::remove(fifo);
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  // with no writer, reading it would block forever: timeout says if it does (120 s, for a command that
  // takes milliseconds: a bound only against the hang, not a loaded machine)
  const Result f = keepout_cli_test::run("timeout 120 " + std::string(KEEPOUT_CLI) + " config --dump --config " +
                                         fifo.string() + " 2>&1");
  EXPECT_EQ(f.code, 2) << f.out;
  EXPECT_THAT(f.out, HasSubstr("is a FIFO; a config file is read from a regular file"));
  fs::remove(fifo);
  // a pipe the shell hands over, as <(...) does, is still read
  const Result p = keepout_cli_test::run("bash -c '" + std::string(KEEPOUT_CLI) +
                                         " config --dump --config <(echo \"[rules]\"; echo \"time_limit_s = 7\")'");
  EXPECT_EQ(p.code, 0) << p.out;
  EXPECT_THAT(p.out, HasSubstr("time_limit_s = 7"));
}

TEST(Hostile, SizesThatCannotFitAreRefusedUpFront) {
  const Result iht = keepout("tiles --iht 2000000000 < " + input(R"({"floats": [0.5]})"));
  EXPECT_EQ(iht.code, 2) << iht.out;
  EXPECT_THAT(iht.out, AllOf(HasSubstr("--iht 2000000000 would need "), HasSubstr(" GiB of memory; this machine has ")));
  const Result threads = keepout("experiment " KEEPOUT_SOURCE_DIR "/configs/table1.toml --quick --threads 10000 --db /nonexistent/x.db");
  EXPECT_EQ(threads.code, 2) << threads.out;
  EXPECT_THAT(threads.out, HasSubstr("--threads: Value 10000 not in range"));
}

TEST(Hostile, SlurmScriptsHoldNoCommandsOfTheirValues) {
  const fs::path dir = temp("keepout_hostile_slurm");
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string db = (dir / "t.db").string();
  const std::string base = "experiment " KEEPOUT_SOURCE_DIR "/configs/table1.toml --quick --slurm --shards 2 --db ";
  const fs::path marker = dir / "ran";
  // a newline would make a line of the script; a space or quote breaks an #SBATCH line
  for (const std::string& bad : {"--time $'1:00:00\\ntouch " + marker.string() + "'", std::string("--time '1:00 :00'"),
                                 "--partition $'gpu\\ntouch " + marker.string() + "'", std::string("--partition 'a b'")}) {
    const Result r = keepout(base + db + " " + bad);
    EXPECT_EQ(r.code, 2) << bad << "\n" << r.out;
    EXPECT_THAT(r.out, HasSubstr(bad.starts_with("--time") ? "expected a Slurm time limit" : "expected a partition name"));
    EXPECT_FALSE(fs::exists(dir / "t.sbatch")) << bad;
  }
  const Result spaced = keepout(base + "'" + (dir / "a b.db").string() + "'");
  EXPECT_EQ(spaced.code, 2);
  EXPECT_THAT(spaced.out, HasSubstr("a path for Slurm's scripts takes letters, digits"));
  // written once; not replaced without --force; a link is written through, not replaced
  ASSERT_EQ(keepout(base + db + " --time 2-00:30:00 --partition batch").code, 0);
  const std::string script = slurp(dir / "t.sbatch");
  EXPECT_THAT(script, HasSubstr("#SBATCH --time=2-00:30:00\n"));
  const Result again = keepout(base + db);
  EXPECT_EQ(again.code, 2);
  EXPECT_THAT(again.out, HasSubstr("t.sbatch: exists; --force replaces it"));
  fs::rename(dir / "t.sbatch", dir / "real.sbatch");
  fs::create_symlink("real.sbatch", dir / "t.sbatch");
  ASSERT_EQ(keepout(base + db + " --force").code, 0);
  EXPECT_TRUE(fs::is_symlink(dir / "t.sbatch"));
  EXPECT_THAT(slurp(dir / "real.sbatch"), Not(HasSubstr("--time=")));  // the new script, through the link
  fs::remove_all(dir);
}

// extra #SBATCH lines are checked as the others; sbatch's output is trusted only
// as far as a job id that is a number, and its failures are reported whole
TEST(Hostile, SlurmSubmissionTakesOnlyAJobIdFromSbatch) {
  const fs::path dir = temp("keepout_hostile_sbatch");
  fs::remove_all(dir);
  fs::create_directories(dir / "bin");
  const std::string db = (dir / "t.db").string();
  const std::string base = "experiment " KEEPOUT_SOURCE_DIR "/configs/table1.toml --quick --slurm --shards 2 --force --db ";
  for (const auto& [bad, says] : std::vector<std::pair<std::string, std::string>>{
           {"--sbatch-option 'account=a b'", "the value takes letters, digits"},
           {"--sbatch-option 'qos=x\ntouch /tmp/x'", "the value takes letters, digits"},  // a newline, quoted
           {"--sbatch-option account", "expected KEY=VALUE"},
           {"--sbatch-option 'Account=x'", "expected KEY=VALUE"},
           {"--sbatch-option array=0-3", "--array is written by keepout itself"},
           {"--sbatch-option time=1:00", "--time is written by keepout itself (use --time)"},
           {"--cpus-per-task 100000", "--cpus-per-task 100000: at most 256"}}) {
    const Result r = keepout(base + db + " " + bad);
    EXPECT_EQ(r.code, 2) << bad << "\n" << r.out;
    EXPECT_THAT(r.out, HasSubstr(says)) << bad;
    EXPECT_FALSE(fs::exists(dir / "t.sbatch")) << bad;
  }
  ASSERT_EQ(keepout(base + db + " --sbatch-option account=proj-7 --sbatch-option mem=8G --sbatch-option "
                    "constraint=avx2").code, 0);
  for (const char* f : {"t.sbatch", "t.merge.sbatch"})
    EXPECT_THAT(slurp(dir / f), AllOf(HasSubstr("#SBATCH --account=proj-7\n"), HasSubstr("#SBATCH --mem=8G\n"),
                                      HasSubstr("#SBATCH --constraint=avx2\n"))) << f;
  // a stand-in sbatch first on the PATH
  const auto with_sbatch = [&](const std::string& body) {
    std::ofstream(dir / "bin" / "sbatch") << "#!/bin/sh\n" << body << "\n";
    fs::permissions(dir / "bin" / "sbatch", fs::perms::owner_all);
    return keepout_cli_test::run("PATH=" + (dir / "bin").string() + ":$PATH " + std::string(KEEPOUT_CLI) + " " +
                                 base + db + " --submit 2>&1");
  };
  const fs::path marker = dir / "ran";
  const Result forged = with_sbatch("echo '1 && touch " + marker.string() + "'");
  EXPECT_EQ(forged.code, 1) << forged.out;
  EXPECT_THAT(forged.out, HasSubstr("expected a job id (a number, or NUMBER;CLUSTER) on its last line"));
  EXPECT_THAT(forged.out, HasSubstr("1 && touch"));
  EXPECT_FALSE(fs::exists(marker)) << "sbatch's output was run as a command";
  const Result failed = with_sbatch("echo 'sbatch: error: invalid account or account/partition combination' >&2; exit 3");
  EXPECT_EQ(failed.code, 1) << failed.out;
  EXPECT_THAT(failed.out, AllOf(HasSubstr("exited with code 3"),
                                HasSubstr("sbatch: error: invalid account or account/partition combination")));
  EXPECT_THAT(failed.out, Not(HasSubstr("status 768")));
  // a sbatch that says a lot (300 kB) before its id: read to the end, never left blocked on the pipe
  const Result noisy = with_sbatch("yes 'sbatch: warning: a long story' | head -c 300000 >&2; echo; echo 7");
  EXPECT_EQ(noisy.code, 0) << noisy.out.substr(0, 300);
  EXPECT_THAT(noisy.out, HasSubstr("submitted: array job 7 (2 tasks), merge job 7"));
  const Result ok = with_sbatch("echo \"sbatch: a warning\" >&2; echo '41;cluster-a'");
  EXPECT_EQ(ok.code, 0) << ok.out;
  EXPECT_THAT(ok.out, HasSubstr("submitted: array job 41 (2 tasks), merge job 41"));
  fs::remove_all(dir);
}

TEST(Hostile, MergeNamesTheMissingFolder) {
  const Result r = keepout("merge /nonexistent-folder/x.db " + small_db().string());
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.out, HasSubstr("/nonexistent-folder/x.db: the folder /nonexistent-folder does not exist"));
  EXPECT_THAT(r.out, Not(HasSubstr("merging")));
  // every output: the folder named, before any work (plot gave a 30-line traceback)
  const Result plot = keepout("plot " + small_db().string() + " -o /nonexistent-folder/x.png");
  EXPECT_EQ(plot.code, 1);
  EXPECT_THAT(plot.out, HasSubstr("/nonexistent-folder/x.png: the folder /nonexistent-folder does not exist"));
  EXPECT_THAT(plot.out, Not(HasSubstr("Traceback")));
}

TEST(Hostile, ReplaysWithADamagedLastLineOrAWrongTypedRoleAreErrors) {
  const fs::path dir = temp("keepout_hostile_replays");
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path good = dir / "r.jsonl";
  ASSERT_EQ(keepout("play --trials 2 --seed 1 --record " + good.string()).code, 0);
  const std::string text = slurp(good);
  const auto render = [&](const std::string& body) {
    const fs::path p = dir / "x.jsonl";
    std::ofstream(p, std::ios::binary) << body;
    return keepout("render " + p.string() + " -o " + (dir / "x.png").string());
  };
  // cut off mid-write (no newline, JSON that ends early): a truncated replay, read up to there
  const Result cut = render(text + R"({"trial":1,"tick":5,"t":0.05,"robots":[{"role":"atta)");
  EXPECT_EQ(cut.code, 0) << cut.out;
  EXPECT_THAT(cut.out, HasSubstr("the last line is cut off; ignored"));
  // a whole last line that is not JSON is damage, not a cut
  const Result bad = render(text + "this is not JSON\n");
  EXPECT_NE(bad.code, 0);
  EXPECT_THAT(bad.out, HasSubstr("not JSON"));
  const Result bad2 = render(text + "{\"trial\": 1, ]");
  EXPECT_NE(bad2.code, 0);
  EXPECT_THAT(bad2.out, HasSubstr("not JSON"));
  // a role that is not a string is named as what it is
  std::string numbered = text;
  numbered.replace(numbered.find("\"role\":\"attacker\""), 17, "\"role\":5");
  const Result role = render(numbered);
  EXPECT_NE(role.code, 0);
  EXPECT_THAT(role.out, HasSubstr("robot role 5 is not a string; expected \"attacker\" or \"defender\""));
  fs::remove_all(dir);
}

TEST(Hostile, ConfigErrorsQuoteABadValueCutShort) {
  const Result r = keepout("config --dump --set 'rules.time_limit_s=\"" + std::string(100000, 'z') + "\"'");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.out, HasSubstr("(100000 bytes)"));
  // an arena no robot could cross is refused where it is set, not later at the start positions
  const Result arena = keepout("config --dump --set arena.width_mm=1e308");
  EXPECT_EQ(arena.code, 2);
  EXPECT_THAT(arena.out, HasSubstr("arena.width_mm: must be a positive number of mm, at most 1000000"));
  EXPECT_LT(r.out.size(), 1000u);
}
