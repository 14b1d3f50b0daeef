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

#include "experiment/store_schema.h"
#include "keepout/experiment.h"

#include "git_commit.h"  // generated at build time (cmake/git_commit.cmake)

namespace keepout {

namespace {

}  // namespace

std::string columns_of(const Table& t) {
  std::string out;
  for (const Column& c : t.columns) out += fmt::format("{}{}", out.empty() ? "" : ", ", c.name);
  return out;
}

std::string schema_sql() {
  std::string out;
  for (const Table* t : kStoreTables) {
    std::string defs;
    for (const Column& c : t->columns) defs += fmt::format("{}{} {}", defs.empty() ? "" : ", ", c.name, c.type);
    if (!t->key.empty()) defs += fmt::format(", {}", t->key);
    out += fmt::format("CREATE TABLE IF NOT EXISTS {}({});\n", t->name, defs);
  }
  return out;
}

std::string insert_sql(const Table& t) {
  std::string marks;
  for (std::size_t i = 0; i < t.columns.size(); ++i) marks += i ? ", ?" : "?";
  return fmt::format("INSERT INTO {}({}) VALUES({})", t.name, columns_of(t), marks);
}

void exec(sqlite3* db, const char* sql, const std::string& path) {
  char* err = nullptr;
  if (sqlite3_exec(db, sql, nullptr, nullptr, &err) != SQLITE_OK) {
    const std::string msg = err ? err : "unknown error";
    sqlite3_free(err);
    throw std::runtime_error(fmt::format("{}: SQLite: {}", path, msg));
  }
}

namespace {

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

// a WinTable's five tallies at the parameters from `first` on (col("trials") + 1)
void put_table(Stmt& st, int first, const WinTable& t) {
  st.bind(first, t.trials).bind(first + 1, t.attacker_wins).bind(first + 2, t.impeded)
      .bind(first + 3, t.timeouts).bind(first + 4, t.total_seconds);
}

// and back, from the columns from `first` on (col("trials"))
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

bool has_table(sqlite3* db, const Table& table, const std::string& path) {
  Stmt q(db, "SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = ?", path);
  q.bind(1, std::string(table.name));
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
    return std::any_of(std::begin(kStoreTables), std::end(kStoreTables), [&](const Table* t) { return n == t->name; });
  };
  const bool only_ours = std::all_of(names.begin(), names.end(), ours);
  for (const Table* table : kStoreTables) {
    const bool present = std::find(names.begin(), names.end(), table->name) != names.end();
    // the shards table is checked where it is: older databases lack it
    if (!present && (table == &kShardsTable || (writing && only_ours))) continue;
    const std::string sql = fmt::format("SELECT {} FROM {} LIMIT 0", columns_of(*table), table->name);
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

ResultStore::ResultStore(const std::string& path, StoreAccess access)
    : path_(path), db_(std::make_unique<Connection>()) {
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
  if (sqlite3_open_v2(name.c_str(), &db_->h, flags, nullptr) != SQLITE_OK) {
    const std::string msg = db_->h ? sqlite3_errmsg(db_->h) : "out of memory";
    throw std::runtime_error(fmt::format("{}: cannot open the results database: {}", path, msg));
  }
  try {
    sqlite3_busy_timeout(db_->h, 10000);
    if (existed) {
      // the first read is where SQLite finds that a file is not a database
      std::string why;
      try {
        why = not_keepout(db_->h, path_, !reading);
      } catch (const std::runtime_error&) {
        why = sqlite3_errmsg(db_->h);
      }
      if (!why.empty())
        throw std::runtime_error(fmt::format("{}: not a keepout results database: {}", path, why));
      if (reading) {
        Stmt check(db_->h, "PRAGMA quick_check(6)", path_);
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
      exec(db_->h, "PRAGMA journal_mode=WAL; PRAGMA synchronous=FULL;", path_);
      // in one transaction: a kill in the middle must not leave half the tables
      // (the soak found it: scripts/soak.sh)
      exec(db_->h, "BEGIN IMMEDIATE", path_);
      exec(db_->h, schema_sql().c_str(), path_);
      exec(db_->h, "COMMIT", path_);
    }
  } catch (...) {
    if (lock_fd_ >= 0) ::close(lock_fd_);
    throw;  // db_ closes the database
  }
}

ResultStore::~ResultStore() {
  db_.reset();  // closed before the lock is let go
  if (lock_fd_ >= 0) ::close(lock_fd_);
}

std::int64_t ResultStore::open_experiment(const Plan& plan, bool resume) {
  {
    Stmt q(db_->h, "SELECT id, config, quick FROM experiments ORDER BY id", path_);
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
  exec(db_->h, "BEGIN IMMEDIATE", path_);
  constexpr const Table& E = kExperimentsTable;
  Stmt e(db_->h, insert_sql(E), path_);
  e.bind_null(col(E, "id") + 1)  // SQLite gives it the next id
      .bind(col(E, "name") + 1, plan.name)
      .bind(col(E, "config") + 1, plan.config_toml)
      .bind(col(E, "git_commit") + 1, std::string(git_commit()))
      .bind(col(E, "started_at") + 1, now_utc())
      .bind(col(E, "quick") + 1, std::int64_t{plan.quick})
      .bind(col(E, "seeds") + 1, std::int64_t{plan.seeds})
      .bind(col(E, "trials") + 1, std::int64_t{plan.trials})
      .bind(col(E, "train_trials") + 1, std::int64_t{plan.train_trials})
      .bind(col(E, "eval_trials") + 1, std::int64_t{plan.eval_trials})
      .bind(col(E, "block") + 1, std::int64_t{plan.block});
  e.run();
  const std::int64_t id = sqlite3_last_insert_rowid(db_->h);
  constexpr const Table& C = kCellsTable;
  Stmt c(db_->h, insert_sql(C), path_);
  for (const Cell& cell : plan.cells) {
    c.bind(col(C, "experiment") + 1, id)
        .bind(col(C, "cell") + 1, std::int64_t{cell.index})
        .bind(col(C, "attacker") + 1, cell.attacker)
        .bind(col(C, "defender") + 1, cell.defender)
        .bind(col(C, "protocol") + 1, std::string(to_string(cell.protocol)))
        .bind(col(C, "grid") + 1, join(cell.grid));
    c.run();
  }
  if (plan.shards > 1) {
    constexpr const Table& S = kShardsTable;
    Stmt sh(db_->h, insert_sql(S), path_);
    sh.bind(col(S, "experiment") + 1, id)
        .bind(col(S, "shard") + 1, std::int64_t{plan.shard})
        .bind(col(S, "shards") + 1, std::int64_t{plan.shards});
    sh.run();
  }
  exec(db_->h, "COMMIT", path_);
  return id;
}

std::pair<int, int> ResultStore::shard_of(std::int64_t experiment) const {
  if (!has_table(db_->h, kShardsTable, path_)) return {0, 1};
  Stmt q(db_->h, "SELECT shard, shards FROM shards WHERE experiment = ?", path_);
  q.bind(1, experiment);
  if (!q.row()) return {0, 1};
  return {static_cast<int>(q.i64(0)), static_cast<int>(q.i64(1))};
}

void ResultStore::save(std::int64_t experiment, const Plan& plan, const RunResult& r) {
  const RunSpec& spec = plan.runs.at(static_cast<std::size_t>(r.run));
  exec(db_->h, "BEGIN IMMEDIATE", path_);
  try {
    constexpr const Table& R = kRunsTable;
    Stmt run(db_->h, insert_sql(R), path_);
    run.bind(col(R, "experiment") + 1, experiment)
        .bind(col(R, "run") + 1, std::int64_t{r.run})
        .bind(col(R, "cell") + 1, std::int64_t{spec.cell})
        .bind(col(R, "seed_index") + 1, std::int64_t{spec.seed_index})
        .bind(col(R, "seed") + 1, static_cast<std::int64_t>(spec.seed));
    put_table(run, col(R, "trials") + 1, r.counted);
    run.bind(col(R, "attacker_return") + 1, r.attacker_return)
        .bind(col(R, "defender_return") + 1, r.defender_return)
        .bind(col(R, "finished_at") + 1, now_utc());
    run.run();
    constexpr const Table& B = kBlocksTable;
    Stmt b(db_->h, insert_sql(B), path_);
    for (const Block& k : r.blocks) {
      b.bind(col(B, "experiment") + 1, experiment)
          .bind(col(B, "run") + 1, std::int64_t{r.run})
          .bind(col(B, "phase") + 1, k.phase)
          .bind(col(B, "block") + 1, std::int64_t{k.index})
          .bind(col(B, "first_trial") + 1, std::int64_t{k.first_trial});
      put_table(b, col(B, "trials") + 1, k.table);
      b.bind(col(B, "attacker_return") + 1, k.attacker_return).bind(col(B, "defender_return") + 1, k.defender_return);
      b.run();
    }
    exec(db_->h, "COMMIT", path_);
  } catch (...) {
    sqlite3_exec(db_->h, "ROLLBACK", nullptr, nullptr, nullptr);
    throw;
  }
}

std::vector<RunResult> ResultStore::finished(std::int64_t experiment) const {
  std::vector<RunResult> out;
  constexpr const Table& R = kRunsTable;
  Stmt q(db_->h, fmt::format("SELECT {} FROM runs WHERE experiment = ? ORDER BY run", columns_of(R)), path_);
  q.bind(1, experiment);
  while (q.row()) {
    RunResult r;
    r.run = static_cast<int>(q.i64(col(R, "run")));
    r.counted = get_table(q, col(R, "trials"));
    r.attacker_return = q.f64(col(R, "attacker_return"));
    r.defender_return = q.f64(col(R, "defender_return"));
    out.push_back(r);
  }
  constexpr const Table& B = kBlocksTable;
  Stmt b(db_->h, fmt::format("SELECT {} FROM blocks WHERE experiment = ? ORDER BY run, rowid", columns_of(B)),
         path_);  // in the order a run played them
  b.bind(1, experiment);
  std::size_t i = 0;
  while (b.row()) {
    const int run = static_cast<int>(b.i64(col(B, "run")));
    while (i < out.size() && out[i].run < run) ++i;
    if (i == out.size() || out[i].run != run) continue;
    Block k;
    k.phase = b.text(col(B, "phase"));
    k.index = static_cast<int>(b.i64(col(B, "block")));
    k.first_trial = static_cast<int>(b.i64(col(B, "first_trial")));
    k.table = get_table(b, col(B, "trials"));
    k.attacker_return = b.f64(col(B, "attacker_return"));
    k.defender_return = b.f64(col(B, "defender_return"));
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
      Stmt q(db_->h, "SELECT id AS experiment, name, git_commit, started_at, quick, seeds, trials, "
                  "train_trials, eval_trials, block FROM experiments ORDER BY id", path_);
      return query_csv(q, out);
    }
    case ExportTable::kCells: {
      Stmt q(db_->h, "SELECT experiment, cell, attacker, defender, protocol, grid FROM cells ORDER BY experiment, cell",
             path_);
      return query_csv(q, out);
    }
    case ExportTable::kRuns: {
      Stmt q(db_->h, "SELECT r.experiment, r.run, r.cell, c.attacker, c.defender, c.protocol, c.grid, "
                  "r.seed_index, r.seed, r.trials, r.attacker_wins, r.impeded, r.timeouts, "
                  "r.total_seconds / r.trials AS mean_trial_seconds, r.attacker_return, r.defender_return, "
                  "r.finished_at FROM runs r JOIN cells c ON c.experiment = r.experiment AND c.cell = r.cell "
                  "ORDER BY r.experiment, r.run", path_);
      return query_csv(q, out);
    }
    case ExportTable::kBlocks: {
      Stmt q(db_->h, "SELECT b.experiment, b.run, r.cell, b.phase, b.block, b.first_trial, b.trials, "
                  "b.attacker_wins, b.impeded, b.timeouts, b.total_seconds / b.trials AS mean_trial_seconds, "
                  "b.attacker_return, b.defender_return FROM blocks b JOIN runs r ON r.experiment = "
                  "b.experiment AND r.run = b.run ORDER BY b.experiment, b.run, b.phase, b.block", path_);
      return query_csv(q, out);
    }
    case ExportTable::kSummary: {
      // in run order, so that the sums are the same however the runs were stored (a resume)
      std::map<std::pair<std::int64_t, std::int64_t>, std::vector<double>> fractions;
      Stmt r(db_->h, "SELECT experiment, cell, attacker_wins, trials FROM runs ORDER BY experiment, run", path_);
      while (r.row())
        fractions[{r.i64(0), r.i64(1)}].push_back(static_cast<double>(r.i64(2)) / static_cast<double>(r.i64(3)));
      // planned_runs: the experiment's seeds; a cell with fewer runs (an unfinished
      // experiment, a shard) is not complete, and one with none has no mean
      out << "experiment,cell,attacker,defender,protocol,grid,runs,planned_runs,complete,attacker_win_mean,ci95_lo,"
             "ci95_hi\n";
      Stmt c(db_->h, "SELECT c.experiment, c.cell, c.attacker, c.defender, c.protocol, c.grid, e.seeds FROM cells c "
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
  Stmt q(db_->h, "SELECT count(*) FROM runs WHERE experiment = ?", path_);
  q.bind(1, experiment);
  return q.row() ? static_cast<int>(q.i64(0)) : 0;
}

std::optional<std::pair<std::int64_t, std::string>> ResultStore::first_experiment() const {
  Stmt q(db_->h, "SELECT id, config FROM experiments ORDER BY id LIMIT 1", path_);
  if (!q.row()) return std::nullopt;
  return std::pair{q.i64(0), q.text(1)};
}

}  // namespace keepout
