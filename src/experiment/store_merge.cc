// keepout merge: the databases of an experiment's shards into one
// (ResultStore::merge), every value copied as SQLite holds it
#include <sqlite3.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <memory>
#include <span>
#include <tuple>
#include <vector>

#include <fmt/format.h>

#include "experiment/store_schema.h"
#include "keepout/experiment.h"

namespace keepout {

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
  Inserter(sqlite3* db, const Table& table, std::int64_t experiment, const std::string& path)
      : db_(db), experiment_(experiment), path_(path) {
    const std::string sql = insert_sql(table);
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

constexpr const Table& R = kRunsTable;
constexpr const Table& B = kBlocksTable;
static_assert(col(R, "experiment") == 0 && col(B, "experiment") == 0 && col(kExperimentsTable, "id") == 0 &&
              col(kCellsTable, "experiment") == 0, "Inserter sets the first column to the experiment");
static_assert(col(R, "finished_at") == static_cast<int>(std::size(kRunsColumns)) - 1,
              "a run's results are all its columns but the experiment and finished_at");

// one run's blocks, in the order it played them, without their experiment id
std::vector<Row> blocks_of(sqlite3* db, std::int64_t experiment, std::int64_t run, const std::string& path) {
  std::vector<Row> b = rows_of(db, fmt::format("SELECT {} FROM blocks WHERE experiment = ?1 AND run = {} ORDER BY "
                                               "rowid", columns_of(B), run), experiment, path);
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
// total_seconds, attacker_return, defender_return in a row from col("trials")) checked as
// the runner writes it: counts are integers, none negative, the outcomes add
// up to the trials; the seconds and returns finite, the seconds not negative,
// each return within the trials. A shard whose numbers were edited is refused.
void check_tallies(const Row& r, const std::string& path, const std::string& what) {
  constexpr int t0 = col(R, "trials");
  const auto name = [](int c) { return kRunsColumns[static_cast<std::size_t>(c)].name; };
  for (int c = t0; c <= t0 + 3; ++c)
    if (r[static_cast<std::size_t>(c)].type != SQLITE_INTEGER || r[static_cast<std::size_t>(c)].i < 0)
      throw std::runtime_error(fmt::format("{}: {}: {} is not a count (an integer, 0 or more); the file was not "
                                           "written by keepout experiment", path, what, name(c)));
  const std::int64_t trials = r[t0].i, wins = r[t0 + 1].i, impeded = r[t0 + 2].i, timeouts = r[t0 + 3].i;
  if (trials == 0 || wins > trials || impeded > trials || timeouts > trials || wins + impeded + timeouts != trials)
    throw std::runtime_error(fmt::format("{}: {}: {} attacker wins, {} impeded and {} time-outs do not add up to its "
                                         "{} trials; the file was not written by keepout experiment", path, what, wins,
                                         impeded, timeouts, trials));
  for (int c = t0 + 4; c <= t0 + 6; ++c) {
    const Value& v = r[static_cast<std::size_t>(c)];
    const double x = v.type == SQLITE_FLOAT ? v.d : v.type == SQLITE_INTEGER ? static_cast<double>(v.i) : NAN;
    const bool seconds = c == t0 + 4;
    const bool ok = std::isfinite(x) && (seconds ? x >= 0 : std::abs(x) <= 1e6 * static_cast<double>(trials));
    if (!ok)
      throw std::runtime_error(fmt::format("{}: {}: {} is not a finite number{}; the file was not written by keepout "
                                           "experiment", path, what, name(c), seconds ? ", 0 or more" : ""));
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
    Stmt q(x.store->db_->h, "SELECT id, config, git_commit, quick FROM experiments ORDER BY id", path);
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
    const std::vector<Row> cells = rows_of(in[k].store->db_->h, "SELECT cell, attacker, defender, protocol FROM cells "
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
      exec(o.db_->h, "PRAGMA journal_mode=DELETE", tmp);
      exec(o.db_->h, "BEGIN IMMEDIATE", tmp);
      {
        Inserter experiments(o.db_->h, kExperimentsTable, 1, tmp), cells(o.db_->h, kCellsTable, 1, tmp);
        for (const Row& r : rows_of(first.store->db_->h, fmt::format("SELECT {} FROM experiments WHERE id = ?",
                                                                     columns_of(kExperimentsTable)),
                                    first.id, inputs.front()))
          experiments.insert(r);
        for (const Row& r : rows_of(first.store->db_->h, fmt::format("SELECT {} FROM cells WHERE experiment = ? "
                                                                     "ORDER BY cell", columns_of(kCellsTable)),
                                    first.id, inputs.front()))
          cells.insert(r);
      }
      Inserter runs(o.db_->h, R, 1, tmp), blocks(o.db_->h, B, 1, tmp);
      std::map<std::int64_t, std::size_t> from;  // run -> the input it was taken from
      for (std::size_t k = 0; k < in.size(); ++k) {
        const std::string& path = inputs[k];
        for (Row& r : rows_of(in[k].store->db_->h, fmt::format("SELECT {} FROM runs WHERE experiment = ? ORDER BY run",
                                                            columns_of(R)), in[k].id, path)) {
          const std::int64_t run = r[col(R, "run")].i;
          if (run < 0 || run >= static_cast<std::int64_t>(plan.runs.size()))
            throw std::runtime_error(fmt::format("{}: run {} is not in the experiment's plan of {} runs", path, run,
                                                 plan.runs.size()));
          const RunSpec& spec = plan.runs[static_cast<std::size_t>(run)];
          const Value &cell = r[col(R, "cell")], &seed_index = r[col(R, "seed_index")], &seed = r[col(R, "seed")];
          if (cell.type != SQLITE_INTEGER || cell.i != spec.cell || seed_index.type != SQLITE_INTEGER ||
              seed_index.i != spec.seed_index || seed.type != SQLITE_INTEGER ||
              static_cast<std::uint64_t>(seed.i) != spec.seed)
            throw std::runtime_error(fmt::format("{}: run {} is not the plan's run {} (cell {}, seed {} of the cell, "
                                                 "seed {}); the shard was not run by this experiment", path, run, run,
                                                 spec.cell, spec.seed_index, spec.seed));
          check_tallies(r, path, fmt::format("run {}", run));
          const std::vector<Row> b = blocks_of(in[k].store->db_->h, in[k].id, run, path);
          for (const Row& x : b) check_tallies(x, path, fmt::format("run {}'s block {}", run, x[col(B, "block")].i));
          if (const auto it = from.find(run); it != from.end()) {
            // the same run again: its results (all but the experiment id and finished_at) must be the same
            const Input& was = in[it->second];
            const std::vector<Row> before = rows_of(was.store->db_->h, fmt::format("SELECT {} FROM runs WHERE "
                                                    "experiment = ?1 AND run = {}", columns_of(R), run), was.id,
                                                    inputs[it->second]);
            const bool same = before.size() == 1 && std::equal(r.begin() + 1, r.end() - 1, before[0].begin() + 1) &&
                              blocks_of(was.store->db_->h, was.id, run, inputs[it->second]) == b;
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
      exec(o.db_->h, "COMMIT", tmp);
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
