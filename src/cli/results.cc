// keepout export and keepout plot: what a results database holds, as CSV files and PNG plots
#include <fcntl.h>
#include <spawn.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <map>
#include <memory>

#include <fmt/format.h>

#include "cli.h"
#include "plot_script.h"

extern char** environ;

namespace keepout::cli {

namespace {

std::string csv_field(std::string_view s) {
  if (s.find_first_of(",\"\n") == std::string_view::npos) return std::string(s);
  std::string out = "\"";
  for (char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

// every row of a query as CSV, with its column names as the header, into a
// file that is prepared (written and synced) but not yet renamed into place.
// A column named seed is SQLite's signed 64 bits holding the unsigned seed
// that --seed takes: it is written as that unsigned number.
void query_to_csv(sqlite3* db, const std::string& sql, AtomicFile& f) {
  sqlite3_stmt* st = nullptr;
  if (sqlite3_prepare_v2(db, sql.c_str(), -1, &st, nullptr) != SQLITE_OK)
    throw std::runtime_error(fmt::format("export: {}", sqlite3_errmsg(db)));
  std::unique_ptr<sqlite3_stmt, decltype(&sqlite3_finalize)> guard(st, sqlite3_finalize);
  const int n = sqlite3_column_count(st);
  std::vector<bool> seed(static_cast<std::size_t>(n));
  for (int c = 0; c < n; ++c) {
    seed[static_cast<std::size_t>(c)] = std::string_view(sqlite3_column_name(st, c)) == "seed";
    f.stream() << (c ? "," : "") << csv_field(sqlite3_column_name(st, c));
  }
  f.stream() << "\n";
  int rc;
  while ((rc = sqlite3_step(st)) == SQLITE_ROW) {
    for (int c = 0; c < n; ++c) {
      f.stream() << (c ? "," : "");
      if (seed[static_cast<std::size_t>(c)] && sqlite3_column_type(st, c) == SQLITE_INTEGER) {
        f.stream() << static_cast<std::uint64_t>(sqlite3_column_int64(st, c));
        continue;
      }
      const auto* t = sqlite3_column_text(st, c);
      f.stream() << csv_field(t ? reinterpret_cast<const char*>(t) : "");
    }
    f.stream() << "\n";
  }
  if (rc != SQLITE_DONE) throw std::runtime_error(fmt::format("export: {}", sqlite3_errmsg(db)));
  f.prepare();
}

int export_csv(const std::string& db_path, const std::string& dir) {
  ResultStore store(db_path, StoreAccess::kRead);
  sqlite3* db = store.handle();
  if (std::filesystem::exists(dir) && !std::filesystem::is_directory(dir))
    throw std::runtime_error(fmt::format("{}: exists and is not a folder for the CSV files", dir));
  std::filesystem::create_directories(dir);
  // all five files are written beside their names and renamed only when every
  // one is complete: a failed export leaves the folder as it was
  std::vector<std::unique_ptr<AtomicFile>> files;
  const auto in = [&](const char* name) -> AtomicFile& {
    files.push_back(std::make_unique<AtomicFile>((std::filesystem::path(dir) / name).string()));
    return *files.back();
  };
  query_to_csv(db, "SELECT id AS experiment, name, git_commit, started_at, quick, seeds, trials, "
                   "train_trials, eval_trials, block FROM experiments ORDER BY id", in("experiments.csv"));
  query_to_csv(db, "SELECT * FROM cells ORDER BY experiment, cell", in("cells.csv"));
  query_to_csv(db, "SELECT r.experiment, r.run, r.cell, c.attacker, c.defender, c.protocol, c.grid, "
                   "r.seed_index, r.seed, r.trials, r.attacker_wins, r.impeded, r.timeouts, "
                   "r.total_seconds / r.trials AS mean_trial_seconds, r.attacker_return, r.defender_return, "
                   "r.finished_at FROM runs r JOIN cells c ON c.experiment = r.experiment AND c.cell = r.cell "
                   "ORDER BY r.experiment, r.run", in("runs.csv"));
  query_to_csv(db, "SELECT b.experiment, b.run, r.cell, b.phase, b.block, b.first_trial, b.trials, "
                   "b.attacker_wins, b.impeded, b.timeouts, b.total_seconds / b.trials AS mean_trial_seconds, "
                   "b.attacker_return, b.defender_return FROM blocks b JOIN runs r ON r.experiment = "
                   "b.experiment AND r.run = b.run ORDER BY b.experiment, b.run, b.phase, b.block",
               in("blocks.csv"));
  // one row per cell: the mean of the runs' fractions with its t interval
  std::map<std::pair<std::int64_t, std::int64_t>, std::vector<double>> fractions;
  {
    sqlite3_stmt* st = nullptr;
    // in run order, so that the sums are the same however the runs were stored (a resume)
    if (sqlite3_prepare_v2(db, "SELECT experiment, cell, attacker_wins, trials FROM runs ORDER BY experiment, run",
                           -1, &st, nullptr) != SQLITE_OK)
      throw std::runtime_error(fmt::format("export: {}", sqlite3_errmsg(db)));
    while (sqlite3_step(st) == SQLITE_ROW)
      fractions[{sqlite3_column_int64(st, 0), sqlite3_column_int64(st, 1)}].push_back(
          static_cast<double>(sqlite3_column_int64(st, 2)) / static_cast<double>(sqlite3_column_int64(st, 3)));
    sqlite3_finalize(st);
  }
  AtomicFile& f = in("summary.csv");
  f.stream() << "experiment,cell,attacker,defender,protocol,grid,runs,attacker_win_mean,ci95_lo,ci95_hi\n";
  sqlite3_stmt* st = nullptr;
  sqlite3_prepare_v2(db, "SELECT experiment, cell, attacker, defender, protocol, grid FROM cells ORDER BY experiment, cell",
                     -1, &st, nullptr);
  while (sqlite3_step(st) == SQLITE_ROW) {
    const auto key = std::pair{sqlite3_column_int64(st, 0), sqlite3_column_int64(st, 1)};
    const MeanInterval m = mean_interval(fractions[key]);
    const Interval ci = bounds(m);
    auto text = [&](int c) { return csv_field(reinterpret_cast<const char*>(sqlite3_column_text(st, c))); };
    f.stream() << fmt::format("{},{},{},{},{},{},{},{},{},{}\n", key.first, key.second, text(2), text(3),
                              text(4), text(5), m.n, m.mean, ci.lo, ci.hi);
  }
  sqlite3_finalize(st);
  f.prepare();
  for (auto& file : files) file->commit();
  fmt::print("wrote experiments.csv, cells.csv, runs.csv, blocks.csv and summary.csv to {}\n", dir);
  return 0;
}

int run_python(const std::vector<std::string>& args) {
  std::vector<char*> argv;
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  pid_t pid;
  if (posix_spawn(&pid, argv[0], nullptr, nullptr, argv.data(), environ) != 0)
    throw std::runtime_error(fmt::format("cannot run {}", args[0]));
  int status = 0;
  waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 1;
}

// Debian's interpreter, where python3-matplotlib puts matplotlib
constexpr const char* kPython = "/usr/bin/python3";

int plot(const std::string& db, const std::string& out, int width, int height) {
  ResultStore(db, StoreAccess::kRead);  // a clear error here, not a Python traceback
  const OutputTarget target = output_target(out);
  if (access(kPython, X_OK) != 0 ||
      run_python({kPython, "-c", "import matplotlib, tomllib"}) != 0)
    throw std::runtime_error(
        "keepout plot needs Debian's python3 with matplotlib: apt-get install python3-matplotlib "
        "(scripts/setup.sh installs it)");
  char tmpl[] = "/tmp/keepout-plot-XXXXXX.py";
  const int fd = mkstemps(tmpl, 3);
  if (fd < 0)
    throw std::runtime_error(fmt::format("cannot create a temporary file for the plot script: {}", std::strerror(errno)));
  const std::string script = kPlotScript;
  const bool written = write(fd, script.data(), script.size()) == static_cast<ssize_t>(script.size());
  close(fd);
  // the script draws into a temporary beside the output, renamed only when it succeeds
  const std::string png = target.through ? target.path : temporary_beside(target.path, ".png");
  const int rc = written ? run_python({kPython, tmpl, db, png, std::to_string(width), std::to_string(height)}) : 1;
  unlink(tmpl);
  if (rc != 0) {
    if (!target.through) std::filesystem::remove(png);
    throw std::runtime_error(fmt::format("the plot script failed for {} (exit {})", db, rc));
  }
  if (!target.through) publish(png, target.path);
  fmt::print("wrote {}\n", out);
  return 0;
}

}  // namespace

Action add_export(CLI::App& app) {
  auto* sub = app.add_subcommand("export", "write a results database as tidy CSV files");
  auto db = std::make_shared<std::string>();
  auto dir = std::make_shared<std::string>();
  sub->add_option("db", *db, "results database, e.g. results/table1.db")->required();
  sub->add_option("--csv", *dir, "folder for the CSV files")->required();
  return [sub, db, dir]() { return sub->parsed() ? export_csv(*db, *dir) : -1; };
}

Action add_plot(CLI::App& app) {
  auto* sub = app.add_subcommand("plot", "plot a results database to PNG (matplotlib)");
  auto db = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  auto size = std::make_shared<std::pair<int, int>>(1200, 500);
  sub->add_option("db", *db, "results database")->required();
  sub->add_option("-o,--output", *out, "PNG file to write")->required();
  sub->add_option("--width", size->first, "pixels")->check(CLI::Range(200, 8000))->capture_default_str();
  sub->add_option("--height", size->second, "pixels")->check(CLI::Range(200, 8000))->capture_default_str();
  return [sub, db, out, size]() { return sub->parsed() ? plot(*db, *out, size->first, size->second) : -1; };
}

}  // namespace keepout::cli
