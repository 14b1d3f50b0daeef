// The results database's schema, defined once (the library's own header, not
// public): each table's columns, from which its CREATE, the column lists of
// its SELECTs and the placeholders of its INSERTs are all made, and whose
// names give the positions binds and reads use (col(), checked at compile
// time). Beside it, the prepared statement and exec that store.cc and
// store_merge.cc share.
#pragma once

#include <sqlite3.h>

#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>

#include <fmt/format.h>

#include "keepout/experiment.h"

namespace keepout {

struct Column {
  std::string_view name, type;  // type: the column's SQL type and constraints
};
struct Table {
  std::string_view name;
  std::span<const Column> columns;
  std::string_view key;  // the table's PRIMARY KEY clause, if not a column's
};

inline constexpr Column kExperimentsColumns[] = {
    {"id", "INTEGER PRIMARY KEY"}, {"name", "TEXT NOT NULL"},       {"config", "TEXT NOT NULL"},
    {"git_commit", "TEXT NOT NULL"}, {"started_at", "TEXT NOT NULL"}, {"quick", "INTEGER NOT NULL"},
    {"seeds", "INTEGER NOT NULL"},   {"trials", "INTEGER NOT NULL"},  {"train_trials", "INTEGER NOT NULL"},
    {"eval_trials", "INTEGER NOT NULL"}, {"block", "INTEGER NOT NULL"}};
inline constexpr Column kCellsColumns[] = {{"experiment", "INTEGER NOT NULL"}, {"cell", "INTEGER NOT NULL"},
                                           {"attacker", "TEXT NOT NULL"},      {"defender", "TEXT NOT NULL"},
                                           {"protocol", "TEXT NOT NULL"},      {"grid", "TEXT NOT NULL"}};
// runs and blocks hold a WinTable's five tallies in a row (trials ..
// total_seconds, put_table/get_table), then the two returns
inline constexpr Column kRunsColumns[] = {
    {"experiment", "INTEGER NOT NULL"}, {"run", "INTEGER NOT NULL"},        {"cell", "INTEGER NOT NULL"},
    {"seed_index", "INTEGER NOT NULL"}, {"seed", "INTEGER NOT NULL"},       {"trials", "INTEGER NOT NULL"},
    {"attacker_wins", "INTEGER NOT NULL"}, {"impeded", "INTEGER NOT NULL"}, {"timeouts", "INTEGER NOT NULL"},
    {"total_seconds", "REAL NOT NULL"}, {"attacker_return", "REAL NOT NULL"}, {"defender_return", "REAL NOT NULL"},
    {"finished_at", "TEXT NOT NULL"}};
inline constexpr Column kBlocksColumns[] = {
    {"experiment", "INTEGER NOT NULL"}, {"run", "INTEGER NOT NULL"},        {"phase", "TEXT NOT NULL"},
    {"block", "INTEGER NOT NULL"},      {"first_trial", "INTEGER NOT NULL"}, {"trials", "INTEGER NOT NULL"},
    {"attacker_wins", "INTEGER NOT NULL"}, {"impeded", "INTEGER NOT NULL"}, {"timeouts", "INTEGER NOT NULL"},
    {"total_seconds", "REAL NOT NULL"}, {"attacker_return", "REAL NOT NULL"}, {"defender_return", "REAL NOT NULL"}};
inline constexpr Column kShardsColumns[] = {
    {"experiment", "INTEGER PRIMARY KEY"}, {"shard", "INTEGER NOT NULL"}, {"shards", "INTEGER NOT NULL"}};

inline constexpr Table kExperimentsTable{"experiments", kExperimentsColumns, ""};
inline constexpr Table kCellsTable{"cells", kCellsColumns, "PRIMARY KEY(experiment, cell)"};
inline constexpr Table kRunsTable{"runs", kRunsColumns, "PRIMARY KEY(experiment, run)"};
inline constexpr Table kBlocksTable{"blocks", kBlocksColumns, "PRIMARY KEY(experiment, run, phase, block)"};
// a table that databases written before it lack: an experiment run with
// --shard i/N has its row (none: the whole experiment)
inline constexpr Table kShardsTable{"shards", kShardsColumns, ""};
// every table, in the order of the CREATEs; kShardsTable last
inline constexpr const Table* kStoreTables[] = {&kExperimentsTable, &kCellsTable, &kRunsTable, &kBlocksTable,
                                                &kShardsTable};

// a column's position in its table (0-based, as sqlite3_column_* reads it; a
// bind's parameter is one more); a name the table lacks does not compile
consteval int col(const Table& t, std::string_view name) {
  for (std::size_t i = 0; i < t.columns.size(); ++i)
    if (t.columns[i].name == name) return static_cast<int>(i);
  throw std::invalid_argument("no such column");
}
static_assert(col(kRunsTable, "trials") == col(kBlocksTable, "trials"), "check_tallies reads both at one place");
static_assert(col(kRunsTable, "total_seconds") == col(kRunsTable, "trials") + 4 &&
              col(kBlocksTable, "total_seconds") == col(kBlocksTable, "trials") + 4 &&
              col(kRunsTable, "defender_return") == col(kRunsTable, "trials") + 6 &&
              col(kBlocksTable, "defender_return") == col(kBlocksTable, "trials") + 6,
              "the tallies and returns follow trials in runs and blocks");

// "a, b, c": every column of the table, for a SELECT
std::string columns_of(const Table& t);
// CREATE TABLE IF NOT EXISTS, every table
std::string schema_sql();
// INSERT INTO t(a, b, c) VALUES(?, ?, ?): every column, bound by col() + 1
std::string insert_sql(const Table& t);

// a prepared statement, finalized on scope exit; errors name the database
class Stmt {
 public:
  Stmt(sqlite3* db, const std::string& sql, const std::string& path) : db_(db), path_(path) {
    if (sqlite3_prepare_v2(db, sql.c_str(), -1, &s_, nullptr) != SQLITE_OK) fail("prepare");
  }
  ~Stmt() { sqlite3_finalize(s_); }
  Stmt(const Stmt&) = delete;
  Stmt& operator=(const Stmt&) = delete;
  Stmt& bind(int i, std::int64_t v) { check(sqlite3_bind_int64(s_, i, v)); return *this; }
  Stmt& bind(int i, double v) { check(sqlite3_bind_double(s_, i, v)); return *this; }
  Stmt& bind(int i, const std::string& v) {
    check(sqlite3_bind_text(s_, i, v.c_str(), static_cast<int>(v.size()), SQLITE_TRANSIENT));
    return *this;
  }
  Stmt& bind_null(int i) { check(sqlite3_bind_null(s_, i)); return *this; }
  bool row() {
    const int rc = sqlite3_step(s_);
    if (rc == SQLITE_ROW) return true;
    if (rc != SQLITE_DONE) fail("step");
    return false;
  }
  void run() {
    row();
    sqlite3_reset(s_);
  }
  std::int64_t i64(int c) const { return sqlite3_column_int64(s_, c); }
  double f64(int c) const { return sqlite3_column_double(s_, c); }
  std::string text(int c) const {
    const auto* t = sqlite3_column_text(s_, c);
    return t ? reinterpret_cast<const char*>(t) : "";
  }
  int columns() const { return sqlite3_column_count(s_); }
  std::string_view name(int c) const { return sqlite3_column_name(s_, c); }
  bool is_integer(int c) const { return sqlite3_column_type(s_, c) == SQLITE_INTEGER; }
  sqlite3_stmt* get() const { return s_; }

 private:
  void check(int rc) { if (rc != SQLITE_OK) fail("bind"); }
  [[noreturn]] void fail(const char* what) const {
    throw std::runtime_error(fmt::format("{}: SQLite {} failed: {}", path_, what, sqlite3_errmsg(db_)));
  }
  sqlite3* db_;
  sqlite3_stmt* s_ = nullptr;
  const std::string& path_;
};

// runs SQL that returns no rows; errors name the database
void exec(sqlite3* db, const char* sql, const std::string& path);

// the open database of a ResultStore, closed with it
struct ResultStore::Connection {
  sqlite3* h = nullptr;
  Connection() = default;
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;
  ~Connection() { sqlite3_close(h); }
};

}  // namespace keepout
