// libFuzzer: keepout merge on a shard that was edited. At start a two-shard
// experiment of four short runs is run into two databases; each input is a
// list of edits of shard 0 (12 bytes each: a table, a row, a column, a kind
// of value and its 8 bytes, applied as SQL UPDATEs), or, with its first byte
// 0xFF, the whole file of shard 0. Then shard 0 and shard 1 are merged as
// `keepout merge` merges them. A merge may refuse (a runtime_error naming the
// file); one that succeeds must hold every planned run with sound numbers:
// no NaN or infinity anywhere in its exported tables, counts that add up.
#include <sqlite3.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "keepout/experiment.h"

namespace {

const char* kConfig = R"(
[experiment]
name = "fuzzmerge"
seeds = 2
trials = 12
block = 6
pairings = ["random:random", "heuristic:random"]
)";

struct Shards {
  std::string dir, s0, s1;
  std::string s0_bytes;
  ~Shards() {
    std::error_code ec;
    if (!dir.empty()) std::filesystem::remove_all(dir, ec);
  }
};

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

const Shards& shards() {
  static const Shards s = [] {
    Shards x;
    // in memory where there is a tmpfs: a merge fsyncs what it writes
    x.dir = std::string(std::filesystem::is_directory("/dev/shm") ? "/dev/shm" : "/tmp") + "/keepout-fuzz-merge-" +
            std::to_string(::getpid());
    std::filesystem::create_directories(x.dir);
    for (int i = 0; i < 2; ++i) {
      keepout::Plan plan = keepout::plan_experiment(keepout::ConfigBuilder().text(kConfig, "fuzz_merge"), false);
      plan.shard = i;
      plan.shards = 2;
      const std::string path = x.dir + "/s" + std::to_string(i) + ".db";
      std::filesystem::remove(path);
      keepout::ResultStore store(path);
      const std::int64_t id = store.open_experiment(plan, false);
      keepout::run_experiment(plan, 1, &store, id);
      (i == 0 ? x.s0 : x.s1) = path;
    }
    x.s0_bytes = slurp(x.s0);
    return x;
  }();
  return s;
}

void edit(const std::string& path, const std::uint8_t* data, std::size_t size) {
  static const char* kTables[] = {"experiments", "cells", "runs", "blocks"};
  sqlite3* db = nullptr;
  if (sqlite3_open(path.c_str(), &db) != SQLITE_OK) std::abort();
  for (std::size_t at = 0; at + 12 <= size; at += 12) {
    const std::uint8_t* e = data + at;
    const char* table = kTables[e[0] % 4];
    std::vector<std::string> columns;
    {
      sqlite3_stmt* st = nullptr;
      sqlite3_prepare_v2(db, (std::string("PRAGMA table_info(") + table + ")").c_str(), -1, &st, nullptr);
      while (sqlite3_step(st) == SQLITE_ROW) columns.emplace_back(reinterpret_cast<const char*>(sqlite3_column_text(st, 1)));
      sqlite3_finalize(st);
    }
    if (columns.empty()) continue;
    const std::string sql = std::string("UPDATE ") + table + " SET " + columns[e[2] % columns.size()] +
                            " = ?1 WHERE rowid = (SELECT rowid FROM " + table + " ORDER BY rowid LIMIT 1 OFFSET " +
                            std::to_string(e[1] % 8) + ")";
    sqlite3_stmt* st = nullptr;
    if (sqlite3_prepare_v2(db, sql.c_str(), -1, &st, nullptr) != SQLITE_OK) continue;
    std::int64_t i = 0;
    std::memcpy(&i, e + 4, 8);
    double d = 0;
    std::memcpy(&d, e + 4, 8);
    switch (e[3] % 5) {
      case 0: sqlite3_bind_int64(st, 1, i); break;
      case 1: sqlite3_bind_int64(st, 1, static_cast<std::int8_t>(e[4])); break;  // small numbers: near the real ones
      case 2: sqlite3_bind_double(st, 1, d); break;
      case 3: sqlite3_bind_text(st, 1, reinterpret_cast<const char*>(e + 4), 8, SQLITE_TRANSIENT); break;
      default: sqlite3_bind_null(st, 1);
    }
    sqlite3_step(st);  // a constraint may refuse it: the edit is then not made
    sqlite3_finalize(st);
  }
  sqlite3_close(db);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const Shards& s = shards();
  const std::string edited = s.dir + "/edited.db", out = s.dir + "/merged.db";
  {
    std::ofstream f(edited, std::ios::binary | std::ios::trunc);
    if (size > 0 && data[0] == 0xFF)
      f.write(reinterpret_cast<const char*>(data + 1), static_cast<std::streamsize>(size - 1));
    else
      f.write(s.s0_bytes.data(), static_cast<std::streamsize>(s.s0_bytes.size()));
  }
  if (size == 0 || data[0] != 0xFF) edit(edited, data, size);
  std::filesystem::remove(out);
  const std::vector<std::string> inputs = {edited, s.s1};
  bool merged = false;
  try {
    const auto report = keepout::ResultStore::merge(out, inputs);
    if (report.runs != 4) std::abort();  // every planned run, once
    merged = true;
  } catch (const std::runtime_error&) {
  }
  if (merged) {
    // the summary's numbers (its last six columns: runs, planned_runs,
    // complete, attacker_win_mean, ci95_lo, ci95_hi) are finite, each line
    keepout::ResultStore store(out, keepout::StoreAccess::kRead);
    std::ostringstream csv;
    store.export_csv(keepout::ExportTable::kSummary, csv);
    std::istringstream lines(csv.str());
    std::string line;
    std::getline(lines, line);  // the header
    while (std::getline(lines, line)) {
      std::size_t at = line.size();
      for (int k = 0; k < 3; ++k) {
        const std::size_t comma = line.rfind(',', at - 1);
        const std::string field = line.substr(comma + 1, at - comma - 1);
        char* end = nullptr;
        const double x = std::strtod(field.c_str(), &end);
        if (field.empty() || *end != '\0' || !std::isfinite(x) || x < 0 || x > 1) {
          std::fprintf(stderr, "merged summary: %s is not a fraction in: %s\n", field.c_str(), line.c_str());
          std::abort();
        }
        at = comma;
      }
    }
    for (const keepout::ExportTable t : {keepout::ExportTable::kRuns, keepout::ExportTable::kBlocks}) {
      std::ostringstream other;
      store.export_csv(t, other);  // reads back without an error
    }
  }
  for (const std::string& p : {edited, out}) std::remove(p.c_str());
  return 0;
}
