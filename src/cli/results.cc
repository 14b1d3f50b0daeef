// keepout export and keepout plot: what a results database holds, as CSV files and PNG plots
#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <optional>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>

#include <fmt/format.h>

#include "cli.h"
#include "plot_script.h"

extern char** environ;

namespace keepout::cli {

namespace {

// the five tables into dir/NAME.csv: all are written beside their names and
// renamed only when every one is complete, so a failed export leaves the
// folder as it was
void write_tables(const ResultStore& store, const std::string& dir) {
  std::vector<std::unique_ptr<AtomicFile>> files;
  for (const auto& [name, table] : kExportTableNames) {
    files.push_back(std::make_unique<AtomicFile>((std::filesystem::path(dir) / fmt::format("{}.csv", name)).string()));
    store.export_csv(table, files.back()->stream());
    files.back()->prepare();
  }
  for (auto& file : files) file->commit();
}

int export_csv(const std::string& db_path, const std::string& dir) {
  const ResultStore store(db_path, StoreAccess::kRead);
  if (std::filesystem::exists(dir) && !std::filesystem::is_directory(dir))
    throw std::runtime_error(fmt::format("{}: exists and is not a folder for the CSV files", dir));
  std::filesystem::create_directories(dir);
  write_tables(store, dir);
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

// a temporary folder, removed with everything in it when this goes
struct TemporaryFolder {
  TemporaryFolder() {
    char tmpl[] = "/tmp/keepout-plot-XXXXXX";
    if (!mkdtemp(tmpl))
      throw std::runtime_error(fmt::format("cannot create a temporary folder for the plot: {}", std::strerror(errno)));
    path = tmpl;
  }
  ~TemporaryFolder() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
  TemporaryFolder(const TemporaryFolder&) = delete;
  TemporaryFolder& operator=(const TemporaryFolder&) = delete;
  std::string path;
};

// the plot script reads what export writes (the CSVs, into a temporary folder)
// and the first experiment's config: the database's schema is known to the
// store alone
// A learning curve instead (DB ending .csv): the curve.csv of train --save or keepout.deep
int plot(const std::string& db, const std::string& out, int width, int height) {
  std::string in_ext = std::filesystem::path(db).extension().string();
  std::transform(in_ext.begin(), in_ext.end(), in_ext.begin(), [](unsigned char c) { return std::tolower(c); });
  const bool curve = in_ext == ".csv";
  std::optional<ResultStore> store;
  std::optional<std::pair<std::int64_t, std::string>> first;
  if (curve) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(db, ec))
      throw std::invalid_argument(fmt::format("plot: {}: not a file (expected a learning curve, the curve.csv of "
                                              "keepout train --save)", db));
  } else {
    store.emplace(db, StoreAccess::kRead);
    first = store->first_experiment();
    if (!first) throw std::runtime_error(fmt::format("{}: no experiment in this database", db));
  }
  const OutputTarget target = output_target(out);
  // the format is the output's extension: a picture (.png) or a figure for a paper (.svg, .pdf)
  std::string ext = std::filesystem::path(out).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  if (ext != ".png" && ext != ".svg" && ext != ".pdf")
    throw std::invalid_argument(fmt::format("plot: {}: write .png, .svg or .pdf (the extension is the format)", out));
  if (access(kPython, X_OK) != 0 ||
      run_python({kPython, "-c", "import matplotlib, tomllib"}) != 0)
    throw std::runtime_error(
        "keepout plot needs Debian's python3 with matplotlib: apt-get install python3-matplotlib "
        "(scripts/setup.sh installs it)");
  const TemporaryFolder tmp;
  const std::string config = (std::filesystem::path(tmp.path) / "config.toml").string();
  const std::string script = (std::filesystem::path(tmp.path) / "plot.py").string();
  std::vector<std::pair<std::string, std::string>> inputs = {{script, std::string(kPlotScript)}};
  if (!curve) {
    write_tables(*store, tmp.path);
    inputs.emplace_back(config, first->second);
  }
  for (const auto& [path, text] : inputs) {
    std::ofstream f(path, std::ios::binary);
    f << text;
    if (!f.flush()) throw std::runtime_error(fmt::format("{}: cannot write the plot's inputs", path));
  }
  // the script draws into a temporary beside the output, renamed only when it succeeds
  const std::string png = target.through ? target.path : temporary_beside(target.path, ext);
  const int rc = curve ? run_python({kPython, script, "--curve", db, png, std::to_string(width),
                                     std::to_string(height), ext.substr(1)})
                       : run_python({kPython, script, tmp.path, db, png, std::to_string(width),
                                     std::to_string(height), ext.substr(1)});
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
  auto* sub = app.add_subcommand("plot", "plot a results database, or a learning curve (DIR/curve.csv of train "
                                         "--save), to PNG, SVG or PDF (matplotlib)");
  auto db = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  auto size = std::make_shared<std::pair<int, int>>(1200, 500);
  sub->add_option("db", *db, "results database, or a learning curve: DIR/curve.csv of keepout train --save or "
                             "keepout.deep")->required();
  sub->add_option("-o,--output", *out, "the figure to write: .png, .svg or .pdf")->required();
  sub->add_option("--width", size->first, "pixels")->check(CLI::Range(200, 8000))->capture_default_str();
  sub->add_option("--height", size->second, "pixels")->check(CLI::Range(200, 8000))->capture_default_str();
  return [sub, db, out, size]() { return sub->parsed() ? plot(*db, *out, size->first, size->second) : -1; };
}

}  // namespace keepout::cli
