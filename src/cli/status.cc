// keepout experiment CONFIG --status: how far an experiment has got, in its
// database or across the databases of its shards (a Slurm job array's), read
// only (docs/CLUSTER.md)
#include <sys/file.h>
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <map>
#include <regex>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "cli.h"
#include "keepout/store.h"

namespace keepout::cli {

namespace {

struct DbState {
  bool exists = false, running = false, other = false;
  int finished = 0;
  std::string error;
};

// a writer holds an exclusive flock on the database while it runs
// (ResultStore): a shared one that cannot be had means it is running now
bool being_written(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return false;
  const bool busy = ::flock(fd, LOCK_SH | LOCK_NB) != 0 && errno == EWOULDBLOCK;
  ::close(fd);
  return busy;
}

DbState read_state(const std::string& path, const Plan& plan) {
  DbState s;
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return s;
  s.exists = true;
  s.running = being_written(path);
  try {
    const ResultStore store(path, StoreAccess::kRead);
    const auto first = store.first_experiment();
    if (!first) return s;  // created, nothing recorded yet
    if (first->second != plan.config_toml) {
      s.other = true;
      return s;
    }
    s.finished = store.finished_count(first->first);
  } catch (const std::exception& e) {
    s.error = e.what();
  }
  return s;
}

std::string state_text(const DbState& s, int runs) {
  if (!s.exists) return "missing (no database: not started)";
  if (!s.error.empty()) return "unreadable: " + s.error;
  if (s.other) return "holds another experiment (another config)";
  const std::string where = s.running ? "running" : s.finished == runs ? "finished" : s.finished == 0 ? "started, no run finished" : "stopped";
  return fmt::format("{} of {} runs, {}", s.finished, runs, where);
}

}  // namespace

int experiment_status(const Plan& plan, const std::string& db, bool json) {
  namespace fs = std::filesystem;
  const int runs = static_cast<int>(plan.runs.size());
  const fs::path merged = db;
  const std::string stem = merged.stem().string();
  const fs::path dir = merged.parent_path().empty() ? fs::path(".") : merged.parent_path();
  // the shards' databases beside it: STEM.shard-I-of-N.db, by N
  std::map<int, std::map<int, std::string>> by_count;
  std::error_code ec;
  if (fs::is_directory(dir, ec)) {
    const std::regex kShard(R"(\.shard-([0-9]{1,6})-of-([0-9]{1,6})\.db)");
    for (const auto& e : fs::directory_iterator(dir, ec)) {
      const std::string name = e.path().filename().string();
      std::smatch m;
      if (!name.starts_with(stem) || !std::regex_match(name.cbegin() + static_cast<std::ptrdiff_t>(stem.size()),
                                                       name.cend(), m, kShard))
        continue;
      const int i = std::stoi(m[1].str()), n = std::stoi(m[2].str());
      if (n >= 1 && i < n) by_count[n][i] = e.path().string();
    }
  }
  const DbState whole = read_state(merged.string(), plan);
  nlohmann::ordered_json out = {{"experiment", plan.name}, {"runs", runs}};
  out["database"] = {{"path", merged.string()}, {"exists", whole.exists}, {"finished", whole.finished},
                     {"running", whole.running}, {"other_experiment", whole.other}};
  if (!whole.error.empty()) out["database"]["error"] = whole.error;
  std::string text = fmt::format("keepout experiment {}: {} runs\n  {}: {}\n", plan.name, runs, merged.string(),
                                 state_text(whole, runs));
  out["shardings"] = nlohmann::ordered_json::array();
  for (const auto& [n, found] : by_count) {
    // the runs of each shard, in one pass over the plan (n comes from file names)
    std::vector<int> in_shard(static_cast<std::size_t>(n), 0);
    for (const RunSpec& r : plan.runs) ++in_shard[static_cast<std::size_t>(r.index % n)];
    int done = 0, running = 0, missing = 0;
    nlohmann::ordered_json shards = nlohmann::ordered_json::array();
    text += fmt::format("  in {} shards ({} of them found):\n", n, found.size());
    for (int i = 0; i < n; ++i) {
      const int in = in_shard[static_cast<std::size_t>(i)];
      const auto it = found.find(i);
      const DbState s = it == found.end() ? DbState{} : read_state(it->second, plan);
      done += s.other ? 0 : s.finished;
      running += s.running ? 1 : 0;
      missing += s.exists ? 0 : 1;
      const std::string path = it == found.end() ? fmt::format("{}/{}.shard-{}-of-{}.db", dir.string(), stem, i, n)
                                                 : it->second;
      text += fmt::format("    shard {}/{}: {}\n", i, n, state_text(s, in));
      shards.push_back({{"shard", i}, {"path", path}, {"runs", in}, {"exists", s.exists}, {"finished", s.finished},
                        {"running", s.running}, {"other_experiment", s.other}});
    }
    text += fmt::format("    in all: {} of {} runs finished; {} shards running, {} missing{}\n", done, runs, running,
                        missing, done == runs ? fmt::format("; merge them into {} (keepout merge)", merged.string())
                                               : "");
    out["shardings"].push_back({{"shards", n}, {"finished", done}, {"running", running}, {"missing", missing},
                                {"shard", shards}});
  }
  if (by_count.empty()) text += "  no shard databases beside it\n";
  if (json)
    fmt::print("{}\n", out.dump());
  else
    fmt::print("{}", text);
  return 0;
}

}  // namespace keepout::cli
