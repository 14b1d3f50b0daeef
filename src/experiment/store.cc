// the results database (SQLite, WAL, one transaction per finished run)
#include <fcntl.h>
#include <sqlite3.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <map>
#include <memory>
#include <ostream>
#include <span>
#include <tuple>
#include <utility>
#include <vector>

#include <fmt/format.h>

#include "keepout/experiment.h"

#include "git_commit.h"  // generated at build time (cmake/git_commit.cmake)

namespace keepout {

namespace {

constexpr const char* kSchema = R"sql(
CREATE TABLE IF NOT EXISTS experiments(
  id INTEGER PRIMARY KEY, name TEXT NOT NULL, config TEXT NOT NULL, git_commit TEXT NOT NULL,
  started_at TEXT NOT NULL, quick INTEGER NOT NULL, seeds INTEGER NOT NULL, trials INTEGER NOT NULL,
  train_trials INTEGER NOT NULL, eval_trials INTEGER NOT NULL, block INTEGER NOT NULL);
CREATE TABLE IF NOT EXISTS cells(
  experiment INTEGER NOT NULL, cell INTEGER NOT NULL, attacker TEXT NOT NULL, defender TEXT NOT NULL,
  protocol TEXT NOT NULL, grid TEXT NOT NULL, PRIMARY KEY(experiment, cell));
CREATE TABLE IF NOT EXISTS runs(
  experiment INTEGER NOT NULL, run INTEGER NOT NULL, cell INTEGER NOT NULL, seed_index INTEGER NOT NULL,
  seed INTEGER NOT NULL, trials INTEGER NOT NULL, attacker_wins INTEGER NOT NULL, impeded INTEGER NOT NULL,
  timeouts INTEGER NOT NULL, total_seconds REAL NOT NULL, attacker_return REAL NOT NULL,
  defender_return REAL NOT NULL, finished_at TEXT NOT NULL, PRIMARY KEY(experiment, run));
CREATE TABLE IF NOT EXISTS blocks(
  experiment INTEGER NOT NULL, run INTEGER NOT NULL, phase TEXT NOT NULL, block INTEGER NOT NULL,
  first_trial INTEGER NOT NULL, trials INTEGER NOT NULL, attacker_wins INTEGER NOT NULL,
  impeded INTEGER NOT NULL, timeouts INTEGER NOT NULL, total_seconds REAL NOT NULL,
  attacker_return REAL NOT NULL, defender_return REAL NOT NULL, PRIMARY KEY(experiment, run, phase, block));
CREATE TABLE IF NOT EXISTS shards(
  experiment INTEGER PRIMARY KEY, shard INTEGER NOT NULL, shards INTEGER NOT NULL);
)sql";

// a prepared statement, finalized on scope exit
class Stmt {
 public:
  Stmt(sqlite3* db, const char* sql, const std::string& path) : db_(db), path_(path) {
    if (sqlite3_prepare_v2(db, sql, -1, &s_, nullptr) != SQLITE_OK) fail("prepare");
  }
  ~Stmt() { sqlite3_finalize(s_); }
  Stmt& bind(int i, std::int64_t v) { check(sqlite3_bind_int64(s_, i, v)); return *this; }
  Stmt& bind(int i, double v) { check(sqlite3_bind_double(s_, i, v)); return *this; }
  Stmt& bind(int i, const std::string& v) {
    check(sqlite3_bind_text(s_, i, v.c_str(), static_cast<int>(v.size()), SQLITE_TRANSIENT));
    return *this;
  }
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

 private:
  void check(int rc) { if (rc != SQLITE_OK) fail("bind"); }
  [[noreturn]] void fail(const char* what) const {
    throw std::runtime_error(fmt::format("{}: SQLite {} failed: {}", path_, what, sqlite3_errmsg(db_)));
  }
  sqlite3* db_;
  sqlite3_stmt* s_ = nullptr;
  const std::string& path_;
};

void exec(sqlite3* db, const char* sql, const std::string& path) {
  char* err = nullptr;
  if (sqlite3_exec(db, sql, nullptr, nullptr, &err) != SQLITE_OK) {
    const std::string msg = err ? err : "unknown error";
    sqlite3_free(err);
    throw std::runtime_error(fmt::format("{}: SQLite: {}", path, msg));
  }
}

std::string now_utc() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : "; ") + x;
  return s;
}

void put_table(Stmt& st, int first, const WinTable& t) {
  st.bind(first, t.trials).bind(first + 1, t.attacker_wins).bind(first + 2, t.impeded)
      .bind(first + 3, t.timeouts).bind(first + 4, t.total_seconds);
}

WinTable get_table(const Stmt& st, int first) {
  WinTable t;
  t.trials = st.i64(first);
  t.attacker_wins = st.i64(first + 1);
  t.impeded = st.i64(first + 2);
  t.timeouts = st.i64(first + 3);
  t.total_seconds = st.f64(first + 4);
  return t;
}

}  // namespace

namespace {

// the columns keepout reads of each of its tables
constexpr std::pair<const char*, const char*> kTables[] = {
    {"experiments", "id, name, config, git_commit, started_at, quick, seeds, trials, train_trials, eval_trials, block"},
    {"cells", "experiment, cell, attacker, defender, protocol, grid"},
    {"runs", "experiment, run, cell, seed_index, seed, trials, attacker_wins, impeded, timeouts, total_seconds, "
             "attacker_return, defender_return, finished_at"},
    {"blocks", "experiment, run, phase, block, first_trial, trials, attacker_wins, impeded, timeouts, "
               "total_seconds, attacker_return, defender_return"},
};
// a table of ours that databases written before it lack: an experiment run
// with --shard i/N has its row (none: the whole experiment)
constexpr std::pair<const char*, const char*> kShardsTable = {"shards", "experiment, shard, shards"};

// file:PATH?mode=ro, the path percent-encoded as RFC 3986 asks
std::string sqlite_uri(const std::string& path, bool immutable) {
  std::string uri = "file:";
  for (unsigned char c : path) {
    if (std::isalnum(c) || c == '/' || c == '.' || c == '_' || c == '-' || c == '~')
      uri += static_cast<char>(c);
    else
      uri += fmt::format("%{:02X}", c);
  }
  return uri + (immutable ? "?mode=ro&immutable=1" : "?mode=ro");
}

std::vector<std::string> table_names(sqlite3* db, const std::string& path) {
  std::vector<std::string> names;
  Stmt q(db, "SELECT name FROM sqlite_master WHERE type = 'table' ORDER BY name", path);
  while (q.row()) names.push_back(q.text(0));
  return names;
}

bool has_table(sqlite3* db, const char* table, const std::string& path) {
  Stmt q(db, "SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = ?", path);
  q.bind(1, std::string(table));
  return q.row();
}

std::string shard_name(int shard, int shards) {
  return shards > 1 ? fmt::format("shard {}/{}", shard, shards) : "the whole";
}

// why the open database is not keepout's, or "" when it is. A writer
// (`writing`) also takes an SQLite file without tables (a new store) and one
// that holds some of keepout's tables and nothing else (a store cut short while
// an older keepout created it): it adds the missing ones. Another program's
// database gets nothing added.
std::string not_keepout(sqlite3* db, const std::string& path, bool writing) {
  const std::vector<std::string> names = table_names(db, path);
  if (names.empty()) return writing ? "" : "it holds no tables (no experiment was ever stored in it)";
  const auto ours = [](const std::string& n) {
    return n == kShardsTable.first ||
           std::any_of(std::begin(kTables), std::end(kTables), [&](const auto& t) { return n == t.first; });
  };
  const bool only_ours = std::all_of(names.begin(), names.end(), ours);
  std::vector<std::pair<const char*, const char*>> tables(std::begin(kTables), std::end(kTables));
  if (std::find(names.begin(), names.end(), kShardsTable.first) != names.end()) tables.push_back(kShardsTable);
  for (const auto& [table, columns] : tables) {
    const bool present = std::find(names.begin(), names.end(), table) != names.end();
    if (!present && writing && only_ours) continue;
    const std::string sql = fmt::format("SELECT {} FROM {} LIMIT 0", columns, table);
    sqlite3_stmt* st = nullptr;
    const int rc = sqlite3_prepare_v2(db, sql.c_str(), -1, &st, nullptr);
    sqlite3_finalize(st);
    if (rc != SQLITE_OK) {
      std::string list;
      for (const auto& n : names) list += (list.empty() ? "" : ", ") + n;
      return fmt::format("{} (its tables: {})", sqlite3_errmsg(db), list);
    }
  }
  return "";
}

}  // namespace

const char* git_commit() { return KEEPOUT_GIT_COMMIT; }

ResultStore::ResultStore(const std::string& path, StoreAccess access) : path_(path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const bool reading = access == StoreAccess::kRead;
  const auto st = fs::status(path, ec);
  if (fs::is_directory(st)) throw std::runtime_error(fmt::format("{}: is a directory, not a results database", path));
  if (reading && !fs::exists(st)) throw std::runtime_error(fmt::format("{}: no such results database", path));
  if (fs::exists(st) && !fs::is_regular_file(st))
    throw std::runtime_error(fmt::format("{}: is not a regular file, so not a results database", path));
  const bool existed = fs::exists(st) && fs::file_size(path, ec) > 0;
  if (reading && !existed)
    throw std::runtime_error(fmt::format("{}: is empty, not a keepout results database", path));
  // A reader of a WAL database would create its -wal and -shm files. When there
  // is no -wal file, no writer is at work (nor was one cut short), and the file
  // is opened as immutable, which writes nothing at all. (A writer that starts
  // during that read is not seen; export it again once it has begun.)
  const bool immutable = reading && !fs::exists(path + "-wal", ec);
  const int flags = reading ? SQLITE_OPEN_READONLY | SQLITE_OPEN_URI : SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE;
  const std::string name = reading ? sqlite_uri(fs::absolute(path).string(), immutable) : path;
  if (sqlite3_open_v2(name.c_str(), &db_, flags, nullptr) != SQLITE_OK) {
    const std::string msg = db_ ? sqlite3_errmsg(db_) : "out of memory";
    sqlite3_close(db_);
    db_ = nullptr;
    throw std::runtime_error(fmt::format("{}: cannot open the results database: {}", path, msg));
  }
  try {
    sqlite3_busy_timeout(db_, 10000);
    if (existed) {
      // the first read is where SQLite finds that a file is not a database
      std::string why;
      try {
        why = not_keepout(db_, path_, !reading);
      } catch (const std::runtime_error&) {
        why = sqlite3_errmsg(db_);
      }
      if (!why.empty())
        throw std::runtime_error(fmt::format("{}: not a keepout results database: {}", path, why));
      if (reading) {
        Stmt check(db_, "PRAGMA quick_check(6)", path_);
        std::string what;
        while (check.row() && check.text(0) != "ok") what += (what.empty() ? "" : "; ") + check.text(0);
        if (!what.empty())
          throw std::runtime_error(fmt::format("{}: the database is damaged (SQLite's quick_check: {}); it cannot be "
                                               "read back, run the experiment again (--resume keeps what is sound "
                                               "only in a sound file)", path, what));
      }
    }
    if (!reading) {
      // one writer: a second experiment on the same file would wait on
      // SQLite's locks and then fail with its message; say who holds it instead
      // (flock is apart from the POSIX locks SQLite takes, on Linux)
      lock_fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
      if (lock_fd_ < 0)
        throw std::runtime_error(fmt::format("{}: cannot open to lock it: {}", path, std::strerror(errno)));
      if (::flock(lock_fd_, LOCK_EX | LOCK_NB) != 0)
        throw std::runtime_error(
            errno == EWOULDBLOCK
                ? fmt::format("{}: another keepout process is writing to this database; wait for it to finish "
                              "or choose another --db", path)
                : fmt::format("{}: cannot lock it: {}", path, std::strerror(errno)));
      exec(db_, "PRAGMA journal_mode=WAL; PRAGMA synchronous=FULL;", path_);
      // in one transaction: a kill in the middle must not leave half the tables
      // (the soak found it: scripts/soak.sh)
      exec(db_, "BEGIN IMMEDIATE", path_);
      exec(db_, kSchema, path_);
      exec(db_, "COMMIT", path_);
    }
  } catch (...) {
    if (lock_fd_ >= 0) ::close(lock_fd_);
    sqlite3_close(db_);
    throw;
  }
}

ResultStore::~ResultStore() {
  sqlite3_close(db_);
  if (lock_fd_ >= 0) ::close(lock_fd_);
}

std::int64_t ResultStore::open_experiment(const Plan& plan, bool resume) {
  {
    Stmt q(db_, "SELECT id, config, quick FROM experiments ORDER BY id", path_);
    if (q.row()) {
      const bool same = q.text(1) == plan.config_toml && (q.i64(2) != 0) == plan.quick;
      if (!same)
        throw std::runtime_error(fmt::format(
            "{}: holds another experiment (a different config{}); choose another --db", path_,
            (q.i64(2) != 0) != plan.quick ? " or --quick" : ""));
      const auto [shard, shards] = shard_of(q.i64(0));
      if (shard != plan.shard || shards != plan.shards)
        throw std::runtime_error(fmt::format(
            "{}: holds {} of this experiment, not {}; choose another --db", path_, shard_name(shard, shards),
            shard_name(plan.shard, plan.shards)));
      if (!resume)
        throw std::runtime_error(fmt::format(
            "{}: already holds this experiment; --resume goes on with it, --db writes elsewhere", path_));
      return q.i64(0);
    }
  }
  exec(db_, "BEGIN IMMEDIATE", path_);
  Stmt e(db_, "INSERT INTO experiments(name, config, git_commit, started_at, quick, seeds, trials, "
              "train_trials, eval_trials, block) VALUES(?,?,?,?,?,?,?,?,?,?)", path_);
  e.bind(1, plan.name).bind(2, plan.config_toml).bind(3, std::string(git_commit()))
      .bind(4, now_utc()).bind(5, std::int64_t{plan.quick}).bind(6, std::int64_t{plan.seeds})
      .bind(7, std::int64_t{plan.trials}).bind(8, std::int64_t{plan.train_trials})
      .bind(9, std::int64_t{plan.eval_trials}).bind(10, std::int64_t{plan.block});
  e.run();
  const std::int64_t id = sqlite3_last_insert_rowid(db_);
  Stmt c(db_, "INSERT INTO cells VALUES(?,?,?,?,?,?)", path_);
  for (const Cell& cell : plan.cells) {
    c.bind(1, id).bind(2, std::int64_t{cell.index}).bind(3, cell.attacker).bind(4, cell.defender)
        .bind(5, std::string(to_string(cell.protocol))).bind(6, join(cell.grid));
    c.run();
  }
  if (plan.shards > 1) {
    Stmt sh(db_, "INSERT INTO shards VALUES(?,?,?)", path_);
    sh.bind(1, id).bind(2, std::int64_t{plan.shard}).bind(3, std::int64_t{plan.shards});
    sh.run();
  }
  exec(db_, "COMMIT", path_);
  return id;
}

std::pair<int, int> ResultStore::shard_of(std::int64_t experiment) const {
  if (!has_table(db_, kShardsTable.first, path_)) return {0, 1};
  Stmt q(db_, "SELECT shard, shards FROM shards WHERE experiment = ?", path_);
  q.bind(1, experiment);
  if (!q.row()) return {0, 1};
  return {static_cast<int>(q.i64(0)), static_cast<int>(q.i64(1))};
}

void ResultStore::save(std::int64_t experiment, const Plan& plan, const RunResult& r) {
  const RunSpec& spec = plan.runs.at(static_cast<std::size_t>(r.run));
  exec(db_, "BEGIN IMMEDIATE", path_);
  try {
    Stmt run(db_, "INSERT INTO runs VALUES(?,?,?,?,?,?,?,?,?,?,?,?,?)", path_);
    run.bind(1, experiment).bind(2, std::int64_t{r.run}).bind(3, std::int64_t{spec.cell})
        .bind(4, std::int64_t{spec.seed_index}).bind(5, static_cast<std::int64_t>(spec.seed));
    put_table(run, 6, r.counted);
    run.bind(11, r.attacker_return).bind(12, r.defender_return).bind(13, now_utc());
    run.run();
    Stmt b(db_, "INSERT INTO blocks VALUES(?,?,?,?,?,?,?,?,?,?,?,?)", path_);
    for (const Block& k : r.blocks) {
      b.bind(1, experiment).bind(2, std::int64_t{r.run}).bind(3, k.phase).bind(4, std::int64_t{k.index})
          .bind(5, std::int64_t{k.first_trial});
      put_table(b, 6, k.table);
      b.bind(11, k.attacker_return).bind(12, k.defender_return);
      b.run();
    }
    exec(db_, "COMMIT", path_);
  } catch (...) {
    sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr);
    throw;
  }
}

std::vector<RunResult> ResultStore::finished(std::int64_t experiment) const {
  std::vector<RunResult> out;
  Stmt q(db_, "SELECT run, trials, attacker_wins, impeded, timeouts, total_seconds, attacker_return, "
              "defender_return FROM runs WHERE experiment = ? ORDER BY run", path_);
  q.bind(1, experiment);
  while (q.row()) {
    RunResult r;
    r.run = static_cast<int>(q.i64(0));
    r.counted = get_table(q, 1);
    r.attacker_return = q.f64(6);
    r.defender_return = q.f64(7);
    out.push_back(r);
  }
  Stmt b(db_, "SELECT run, phase, block, first_trial, trials, attacker_wins, impeded, timeouts, "
              "total_seconds, attacker_return, defender_return FROM blocks WHERE experiment = ? "
              "ORDER BY run, rowid", path_);  // in the order a run played them
  b.bind(1, experiment);
  std::size_t i = 0;
  while (b.row()) {
    const int run = static_cast<int>(b.i64(0));
    while (i < out.size() && out[i].run < run) ++i;
    if (i == out.size() || out[i].run != run) continue;
    Block k;
    k.phase = b.text(1);
    k.index = static_cast<int>(b.i64(2));
    k.first_trial = static_cast<int>(b.i64(3));
    k.table = get_table(b, 4);
    k.attacker_return = b.f64(9);
    k.defender_return = b.f64(10);
    out[i].blocks.push_back(k);
  }
  return out;
}

namespace {

std::string csv_field(std::string_view s) {
  if (s.find_first_of(",\"\n\r") == std::string_view::npos) return std::string(s);
  std::string out = "\"";
  for (char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

// every row of a query as CSV, its column names as the header. A column named
// seed is SQLite's signed 64 bits holding the unsigned seed that --seed takes:
// it is written as that unsigned number
void query_csv(Stmt& q, std::ostream& out) {
  const int n = q.columns();
  for (int c = 0; c < n; ++c) out << (c ? "," : "") << csv_field(q.name(c));
  out << "\n";
  while (q.row()) {
    for (int c = 0; c < n; ++c) {
      out << (c ? "," : "");
      if (q.name(c) == "seed" && q.is_integer(c))
        out << static_cast<std::uint64_t>(q.i64(c));
      else
        out << csv_field(q.text(c));
    }
    out << "\n";
  }
}

}  // namespace

void ResultStore::export_csv(ExportTable table, std::ostream& out) const {
  switch (table) {
    case ExportTable::kExperiments: {
      Stmt q(db_, "SELECT id AS experiment, name, git_commit, started_at, quick, seeds, trials, "
                  "train_trials, eval_trials, block FROM experiments ORDER BY id", path_);
      return query_csv(q, out);
    }
    case ExportTable::kCells: {
      Stmt q(db_, "SELECT experiment, cell, attacker, defender, protocol, grid FROM cells ORDER BY experiment, cell",
             path_);
      return query_csv(q, out);
    }
    case ExportTable::kRuns: {
      Stmt q(db_, "SELECT r.experiment, r.run, r.cell, c.attacker, c.defender, c.protocol, c.grid, "
                  "r.seed_index, r.seed, r.trials, r.attacker_wins, r.impeded, r.timeouts, "
                  "r.total_seconds / r.trials AS mean_trial_seconds, r.attacker_return, r.defender_return, "
                  "r.finished_at FROM runs r JOIN cells c ON c.experiment = r.experiment AND c.cell = r.cell "
                  "ORDER BY r.experiment, r.run", path_);
      return query_csv(q, out);
    }
    case ExportTable::kBlocks: {
      Stmt q(db_, "SELECT b.experiment, b.run, r.cell, b.phase, b.block, b.first_trial, b.trials, "
                  "b.attacker_wins, b.impeded, b.timeouts, b.total_seconds / b.trials AS mean_trial_seconds, "
                  "b.attacker_return, b.defender_return FROM blocks b JOIN runs r ON r.experiment = "
                  "b.experiment AND r.run = b.run ORDER BY b.experiment, b.run, b.phase, b.block", path_);
      return query_csv(q, out);
    }
    case ExportTable::kSummary: {
      // in run order, so that the sums are the same however the runs were stored (a resume)
      std::map<std::pair<std::int64_t, std::int64_t>, std::vector<double>> fractions;
      Stmt r(db_, "SELECT experiment, cell, attacker_wins, trials FROM runs ORDER BY experiment, run", path_);
      while (r.row())
        fractions[{r.i64(0), r.i64(1)}].push_back(static_cast<double>(r.i64(2)) / static_cast<double>(r.i64(3)));
      // planned_runs: the experiment's seeds; a cell with fewer runs (an unfinished
      // experiment, a shard) is not complete, and one with none has no mean
      out << "experiment,cell,attacker,defender,protocol,grid,runs,planned_runs,complete,attacker_win_mean,ci95_lo,"
             "ci95_hi\n";
      Stmt c(db_, "SELECT c.experiment, c.cell, c.attacker, c.defender, c.protocol, c.grid, e.seeds FROM cells c "
                  "JOIN experiments e ON e.id = c.experiment ORDER BY c.experiment, c.cell", path_);
      while (c.row()) {
        const MeanInterval m = mean_interval(fractions[{c.i64(0), c.i64(1)}]);
        const Interval ci = bounds(m);
        const std::int64_t planned = c.i64(6);
        out << fmt::format("{},{},{},{},{},{},{},{},{},", c.i64(0), c.i64(1), csv_field(c.text(2)),
                           csv_field(c.text(3)), csv_field(c.text(4)), csv_field(c.text(5)), m.n, planned,
                           m.n >= planned ? "true" : "false");
        out << (m.n > 0 ? fmt::format("{},{},{}\n", m.mean, ci.lo, ci.hi) : std::string(",,\n"));
      }
      return;
    }
  }
}

int ResultStore::finished_count(std::int64_t experiment) const {
  Stmt q(db_, "SELECT count(*) FROM runs WHERE experiment = ?", path_);
  q.bind(1, experiment);
  return q.row() ? static_cast<int>(q.i64(0)) : 0;
}

std::optional<std::pair<std::int64_t, std::string>> ResultStore::first_experiment() const {
  Stmt q(db_, "SELECT id, config FROM experiments ORDER BY id LIMIT 1", path_);
  if (!q.row()) return std::nullopt;
  return std::pair{q.i64(0), q.text(1)};
}

namespace {

// one column's value, as SQLite holds it (so that nothing is rounded on the way)
struct Value {
  int type = SQLITE_NULL;
  std::int64_t i = 0;
  double d = 0.0;
  std::string t;
  bool operator==(const Value&) const = default;
};
using Row = std::vector<Value>;

Row read_row(sqlite3_stmt* st) {
  Row r(static_cast<std::size_t>(sqlite3_column_count(st)));
  for (int c = 0; c < static_cast<int>(r.size()); ++c) {
    Value& v = r[static_cast<std::size_t>(c)];
    v.type = sqlite3_column_type(st, c);
    if (v.type == SQLITE_INTEGER) v.i = sqlite3_column_int64(st, c);
    if (v.type == SQLITE_FLOAT) v.d = sqlite3_column_double(st, c);
    if (v.type == SQLITE_TEXT || v.type == SQLITE_BLOB) {
      const auto* p = static_cast<const char*>(sqlite3_column_blob(st, c));
      v.t.assign(p ? p : "", static_cast<std::size_t>(sqlite3_column_bytes(st, c)));
    }
  }
  return r;
}

// every row of a query
std::vector<Row> rows_of(sqlite3* db, const std::string& sql, std::int64_t experiment, const std::string& path) {
  sqlite3_stmt* st = nullptr;
  if (sqlite3_prepare_v2(db, sql.c_str(), -1, &st, nullptr) != SQLITE_OK)
    throw std::runtime_error(fmt::format("{}: SQLite: {}", path, sqlite3_errmsg(db)));
  sqlite3_bind_int64(st, 1, experiment);
  std::vector<Row> out;
  int rc;
  while ((rc = sqlite3_step(st)) == SQLITE_ROW) out.push_back(read_row(st));
  const std::string err = sqlite3_errmsg(db);
  sqlite3_finalize(st);
  if (rc != SQLITE_DONE) throw std::runtime_error(fmt::format("{}: SQLite: {}", path, err));
  return out;
}

// INSERT INTO a table, prepared once; a row's first column (the experiment) is
// set to `experiment`
class Inserter {
 public:
  Inserter(sqlite3* db, const char* table, int columns, std::int64_t experiment, const std::string& path)
      : db_(db), experiment_(experiment), path_(path) {
    std::string marks;
    for (int c = 0; c < columns; ++c) marks += c ? ",?" : "?";
    const std::string sql = fmt::format("INSERT INTO {} VALUES({})", table, marks);
    if (sqlite3_prepare_v2(db, sql.c_str(), -1, &st_, nullptr) != SQLITE_OK)
      throw std::runtime_error(fmt::format("{}: SQLite: {}", path, sqlite3_errmsg(db)));
  }
  ~Inserter() { sqlite3_finalize(st_); }
  Inserter(const Inserter&) = delete;
  Inserter& operator=(const Inserter&) = delete;
  void insert(const Row& r) {
    sqlite3_reset(st_);
    for (int c = 0; c < static_cast<int>(r.size()); ++c) {
      const Value& v = r[static_cast<std::size_t>(c)];
      if (c == 0)
        sqlite3_bind_int64(st_, 1, experiment_);
      else if (v.type == SQLITE_INTEGER)
        sqlite3_bind_int64(st_, c + 1, v.i);
      else if (v.type == SQLITE_FLOAT)
        sqlite3_bind_double(st_, c + 1, v.d);
      else if (v.type == SQLITE_TEXT)
        sqlite3_bind_text(st_, c + 1, v.t.data(), static_cast<int>(v.t.size()), SQLITE_TRANSIENT);
      else if (v.type == SQLITE_BLOB)
        sqlite3_bind_blob(st_, c + 1, v.t.data(), static_cast<int>(v.t.size()), SQLITE_TRANSIENT);
      else
        sqlite3_bind_null(st_, c + 1);
    }
    if (sqlite3_step(st_) != SQLITE_DONE) throw std::runtime_error(fmt::format("{}: SQLite: {}", path_, sqlite3_errmsg(db_)));
  }

 private:
  sqlite3* db_;
  sqlite3_stmt* st_ = nullptr;
  std::int64_t experiment_;
  const std::string& path_;
};

constexpr const char* kRunColumns =
    "experiment, run, cell, seed_index, seed, trials, attacker_wins, impeded, timeouts, total_seconds, "
    "attacker_return, defender_return, finished_at";
constexpr const char* kBlockColumns =
    "experiment, run, phase, block, first_trial, trials, attacker_wins, impeded, timeouts, total_seconds, "
    "attacker_return, defender_return";

// one run's blocks, in the order it played them, without their experiment id
std::vector<Row> blocks_of(sqlite3* db, std::int64_t experiment, std::int64_t run, const std::string& path) {
  std::vector<Row> b = rows_of(db, fmt::format("SELECT {} FROM blocks WHERE experiment = ?1 AND run = {} ORDER BY "
                                               "rowid", kBlockColumns, run), experiment, path);
  for (Row& x : b) x[0] = Value{};
  return b;
}

// a short list of numbers for a message: "3, 7, 11 and 9 more"
std::string some_of(const std::vector<int>& v) {
  std::string s;
  for (std::size_t i = 0; i < v.size() && i < 12; ++i) s += (i ? ", " : "") + std::to_string(v[i]);
  if (v.size() > 12) s += fmt::format(" and {} more", v.size() - 12);
  return s;
}

// A row of runs or blocks (both hold trials, attacker_wins, impeded, timeouts,
// total_seconds, attacker_return, defender_return at columns 5..11) checked as
// the runner writes it: counts are integers, none negative, the outcomes add
// up to the trials; the seconds and returns finite, the seconds not negative,
// each return within the trials. A shard whose numbers were edited is refused.
void check_tallies(const Row& r, const std::string& path, const std::string& what) {
  static constexpr const char* kNames[] = {"trials", "attacker_wins", "impeded", "timeouts", "total_seconds",
                                           "attacker_return", "defender_return"};
  for (int c = 5; c <= 8; ++c)
    if (r[static_cast<std::size_t>(c)].type != SQLITE_INTEGER || r[static_cast<std::size_t>(c)].i < 0)
      throw std::runtime_error(fmt::format("{}: {}: {} is not a count (an integer, 0 or more); the file was not "
                                           "written by keepout experiment", path, what, kNames[c - 5]));
  const std::int64_t trials = r[5].i, wins = r[6].i, impeded = r[7].i, timeouts = r[8].i;
  if (trials == 0 || wins > trials || impeded > trials || timeouts > trials || wins + impeded + timeouts != trials)
    throw std::runtime_error(fmt::format("{}: {}: {} attacker wins, {} impeded and {} time-outs do not add up to its "
                                         "{} trials; the file was not written by keepout experiment", path, what, wins,
                                         impeded, timeouts, trials));
  for (int c = 9; c <= 11; ++c) {
    const Value& v = r[static_cast<std::size_t>(c)];
    const double x = v.type == SQLITE_FLOAT ? v.d : v.type == SQLITE_INTEGER ? static_cast<double>(v.i) : NAN;
    const bool ok = std::isfinite(x) && (c == 9 ? x >= 0 : std::abs(x) <= 1e6 * static_cast<double>(trials));
    if (!ok)
      throw std::runtime_error(fmt::format("{}: {}: {} is not a finite number{}; the file was not written by keepout "
                                           "experiment", path, what, kNames[c - 5], c == 9 ? ", 0 or more" : ""));
  }
}

}  // namespace

ResultStore::MergeReport ResultStore::merge(const std::string& out, std::span<const std::string> inputs) {
  namespace fs = std::filesystem;
  if (inputs.empty()) throw std::runtime_error("merge: no shard databases given");
  std::error_code ec;
  if (const fs::path dir = fs::path(out).parent_path(); !dir.empty() && !fs::is_directory(dir, ec))
    throw std::runtime_error(fmt::format("{}: the folder {} does not exist (merge makes no folders)", out, dir.string()));
  if (fs::exists(fs::symlink_status(out, ec)))
    throw std::runtime_error(fmt::format("{}: already exists; merge writes a new database (name another, or remove it)",
                                         out));
  struct Input {
    std::unique_ptr<ResultStore> store;
    std::int64_t id = 0;
    std::string config, commit;
    bool quick = false;
    int shard = 0, shards = 1;
  };
  std::vector<Input> in;
  for (const std::string& path : inputs) {
    Input x;
    x.store = std::make_unique<ResultStore>(path, StoreAccess::kRead);
    Stmt q(x.store->db_, "SELECT id, config, git_commit, quick FROM experiments ORDER BY id", path);
    if (!q.row()) throw std::runtime_error(fmt::format("{}: holds no experiment", path));
    x.id = q.i64(0);
    x.config = q.text(1);
    x.commit = q.text(2);
    x.quick = q.i64(3) != 0;
    if (q.row())
      throw std::runtime_error(fmt::format("{}: holds more than one experiment; merge takes the databases of one "
                                           "experiment's shards", path));
    std::tie(x.shard, x.shards) = x.store->shard_of(x.id);
    if (x.shards == 1)
      throw std::runtime_error(fmt::format("{}: holds a whole experiment, not a shard of one (experiment --shard "
                                           "i/N writes shards)", path));
    const Input& first = in.empty() ? x : in.front();
    const std::string& first_path = inputs.front();
    if (x.config != first.config || x.quick != first.quick)
      throw std::runtime_error(fmt::format("{}: holds another experiment than {} (a different config{})", path,
                                           first_path, x.quick != first.quick ? " or --quick" : ""));
    if (x.commit != first.commit)
      throw std::runtime_error(fmt::format("{}: was run by keepout {}, {} by keepout {}; the shards of one "
                                           "experiment must come from one build", path, x.commit, first_path,
                                           first.commit));
    if (x.shards != first.shards)
      throw std::runtime_error(fmt::format("{}: is shard {}/{}, {} is shard {}/{}; the shards of one experiment "
                                           "share their count", path, x.shard, x.shards, first_path, first.shard,
                                           first.shards));
    in.push_back(std::move(x));
  }
  const Input& first = in.front();
  const Plan plan = plan_experiment(ConfigBuilder().text(first.config, inputs.front() + " (its config)"), first.quick);
  // the planned cells, in every input
  for (std::size_t k = 0; k < in.size(); ++k) {
    const std::vector<Row> cells = rows_of(in[k].store->db_, "SELECT cell, attacker, defender, protocol FROM cells "
                                           "WHERE experiment = ? ORDER BY cell", in[k].id, inputs[k]);
    bool same = cells.size() == plan.cells.size();
    for (std::size_t c = 0; same && c < cells.size(); ++c) {
      const Cell& want = plan.cells[c];
      same = cells[c][0].type == SQLITE_INTEGER && cells[c][0].i == want.index && cells[c][1].t == want.attacker &&
             cells[c][2].t == want.defender && cells[c][3].t == to_string(want.protocol);
    }
    if (!same)
      throw std::runtime_error(fmt::format("{}: its cells are not the {} its config plans (attacker, defender and "
                                           "protocol of each); the file was not written by keepout experiment",
                                           inputs[k], plan.cells.size()));
  }

  // every run once, streamed run by run; the same run in two inputs must have
  // the same results (all but finished_at, the last column of runs)
  MergeReport report;
  report.shards = first.shards;
  const std::string tmp = fmt::format("{}.merging-{}", out, ::getpid());
  const auto remove_tmp = [&] {
    for (const char* suffix : {"", "-wal", "-shm"}) fs::remove(tmp + suffix, ec);
  };
  remove_tmp();
  try {
    {
      ResultStore o(tmp, StoreAccess::kWrite);
      // one transaction, with a rollback journal (small: the file starts empty);
      // a merge cut short leaves only the temporary, which the next one removes
      exec(o.db_, "PRAGMA journal_mode=DELETE", tmp);
      exec(o.db_, "BEGIN IMMEDIATE", tmp);
      {
        Inserter experiments(o.db_, "experiments", 11, 1, tmp), cells(o.db_, "cells", 6, 1, tmp);
        for (const Row& r : rows_of(first.store->db_, "SELECT id, name, config, git_commit, started_at, quick, "
                                    "seeds, trials, train_trials, eval_trials, block FROM experiments WHERE id = ?",
                                    first.id, inputs.front()))
          experiments.insert(r);
        for (const Row& r : rows_of(first.store->db_, "SELECT experiment, cell, attacker, defender, protocol, grid "
                                    "FROM cells WHERE experiment = ? ORDER BY cell", first.id, inputs.front()))
          cells.insert(r);
      }
      Inserter runs(o.db_, "runs", 13, 1, tmp), blocks(o.db_, "blocks", 12, 1, tmp);
      std::map<std::int64_t, std::size_t> from;  // run -> the input it was taken from
      for (std::size_t k = 0; k < in.size(); ++k) {
        const std::string& path = inputs[k];
        for (Row& r : rows_of(in[k].store->db_, fmt::format("SELECT {} FROM runs WHERE experiment = ? ORDER BY run",
                                                            kRunColumns), in[k].id, path)) {
          const std::int64_t run = r[1].i;
          if (run < 0 || run >= static_cast<std::int64_t>(plan.runs.size()))
            throw std::runtime_error(fmt::format("{}: run {} is not in the experiment's plan of {} runs", path, run,
                                                 plan.runs.size()));
          const RunSpec& spec = plan.runs[static_cast<std::size_t>(run)];
          if (r[2].type != SQLITE_INTEGER || r[2].i != spec.cell || r[3].type != SQLITE_INTEGER ||
              r[3].i != spec.seed_index || r[4].type != SQLITE_INTEGER ||
              static_cast<std::uint64_t>(r[4].i) != spec.seed)
            throw std::runtime_error(fmt::format("{}: run {} is not the plan's run {} (cell {}, seed {} of the cell, "
                                                 "seed {}); the shard was not run by this experiment", path, run, run,
                                                 spec.cell, spec.seed_index, spec.seed));
          check_tallies(r, path, fmt::format("run {}", run));
          const std::vector<Row> b = blocks_of(in[k].store->db_, in[k].id, run, path);
          for (const Row& x : b) check_tallies(x, path, fmt::format("run {}'s block {}", run, x[3].i));
          if (const auto it = from.find(run); it != from.end()) {
            // the same run again: its results (all but the experiment id and finished_at) must be the same
            const Input& was = in[it->second];
            const std::vector<Row> before = rows_of(was.store->db_, fmt::format("SELECT {} FROM runs WHERE "
                                                    "experiment = ?1 AND run = {}", kRunColumns, run), was.id,
                                                    inputs[it->second]);
            const bool same = before.size() == 1 && std::equal(r.begin() + 1, r.end() - 1, before[0].begin() + 1) &&
                              blocks_of(was.store->db_, was.id, run, inputs[it->second]) == b;
            if (!same)
              throw std::runtime_error(fmt::format("run {} is recorded twice with different results: in {} and in "
                                                   "{}; the shards were not run by the same experiment", run,
                                                   inputs[it->second], path));
            ++report.duplicates;
            continue;
          }
          from.emplace(run, k);
          runs.insert(r);
          for (const Row& x : b) blocks.insert(x);
        }
      }
      std::vector<int> missing;
      for (const RunSpec& r : plan.runs)
        if (!from.contains(r.index)) missing.push_back(r.index);
      if (!missing.empty()) {
        std::vector<int> absent, unfinished;
        for (int s = 0; s < first.shards; ++s) {
          const bool given = std::any_of(in.begin(), in.end(), [&](const Input& x) { return x.shard == s; });
          const bool short_of = std::any_of(missing.begin(), missing.end(), [&](int r) { return r % first.shards == s; });
          if (short_of) (given ? unfinished : absent).push_back(s);
        }
        std::string why;
        if (!absent.empty())
          why += fmt::format("the shards of {} not among the inputs: {}", first.shards, some_of(absent));
        if (!unfinished.empty())
          why += fmt::format("{}the shards not finished: {} (experiment --shard i/N --resume goes on with them)",
                             why.empty() ? "" : "; ", some_of(unfinished));
        throw std::runtime_error(fmt::format("{}: {} of the experiment's {} runs are missing ({}): {}", out,
                                             missing.size(), plan.runs.size(), some_of(missing), why));
      }
      exec(o.db_, "COMMIT", tmp);
      report.runs = static_cast<int>(from.size());
    }
    publish(tmp, out);
  } catch (...) {
    remove_tmp();
    throw;
  }
  return report;
}

}  // namespace keepout
