// experiment's results database (SQLite, WAL, one transaction per finished
// run): the experiment, its cells, runs and blocks, export to CSV and the
// merge of shards. SQLite itself stays behind the library (src/experiment/store_schema.h).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <ostream>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "keepout/runner.h"

namespace keepout {

// the SQLite results database: experiment metadata, one row per run and per block
// kWrite: an experiment's store; a new file gets keepout's tables, an
// existing one must be keepout's (or an empty SQLite file), and one writer at
// a time holds it (a second gets a clear error, not SQLite's). kRead: export
// and plot; opened read-only, never written, refused unless it is a keepout
// database that SQLite finds sound.
enum class StoreAccess { kWrite, kRead };

// the commit this build is of (git rev-parse --short=12, "-dirty" when the
// tracked files differed, "unknown" outside a checkout): stored with every
// experiment, printed by keepout --version
const char* git_commit();

// the CSV files of `keepout export` (and what `keepout plot` reads): the
// experiments, their cells, their runs and blocks (each with its cell), and a
// summary per cell (the mean of the runs' attacker win fractions, its t interval)
enum class ExportTable : std::uint8_t { kExperiments, kCells, kRuns, kBlocks, kSummary };
inline constexpr Name<ExportTable> kExportTableNames[] = {{"experiments", ExportTable::kExperiments},
                                                          {"cells", ExportTable::kCells},
                                                          {"runs", ExportTable::kRuns},
                                                          {"blocks", ExportTable::kBlocks},
                                                          {"summary", ExportTable::kSummary}};

// Owns its SQLite connection (and, writing, the file's lock); one thread a
// store (run_experiment uses it on the calling thread only).
class ResultStore {
 public:
  explicit ResultStore(const std::string& path, StoreAccess access = StoreAccess::kWrite);
  ~ResultStore();
  ResultStore(const ResultStore&) = delete;
  ResultStore& operator=(const ResultStore&) = delete;

  // the experiment's id. A new database gets the plan; an existing one must
  // hold the same experiment and then only `resume` may go on with it
  std::int64_t open_experiment(const Plan& plan, bool resume);
  std::vector<RunResult> finished(std::int64_t experiment) const;
  int finished_count(std::int64_t experiment) const;  // without reading them
  void save(std::int64_t experiment, const Plan& plan, const RunResult& result);  // one transaction
  const std::string& path() const { return path_; }

  // the tables `keepout export` writes, as CSV with a header of column names
  // (configs/README.md lists the columns); every experiment of the database
  void export_csv(ExportTable table, std::ostream& out) const;
  // the first experiment's id and config (the TOML that made it), if any
  std::optional<std::pair<std::int64_t, std::string>> first_experiment() const;

  // Combines the databases of an experiment's shards (experiment --shard i/N)
  // into `out`, a new database that export, plot and the summary read as they
  // read the experiment run on one machine. Refuses inputs of another
  // experiment, config, commit or shard count, a run recorded twice with
  // different results, and (naming them) missing runs; the same run twice
  // with the same results is taken once. Nothing is written unless it
  // succeeds (the database is built beside `out` and renamed into place).
  struct MergeReport {
    int runs = 0;        // in the merged database: every run of the plan
    int duplicates = 0;  // runs found in more than one input, with the same results
    int shards = 0;
  };
  static MergeReport merge(const std::string& out, std::span<const std::string> inputs);
  // (shard, shards) of an experiment: (0, 1) for one run whole
  std::pair<int, int> shard_of(std::int64_t experiment) const;

 private:
  std::string path_;
  struct Connection;  // the open SQLite database (src/experiment/store_schema.h)
  std::unique_ptr<Connection> db_;
  int lock_fd_ = -1;  // kWrite: the file, flock()ed while this store is open
};

}  // namespace keepout
