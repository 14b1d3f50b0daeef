// keepout experiment --slurm: an experiment as a Slurm job array of shards and
// a merge job that waits for it (docs/CLUSTER.md)
#include <sys/stat.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>

#include <fmt/format.h>

#include "cli.h"

namespace keepout::cli {

namespace {

// a word as one shell word, single-quoted
std::string sh(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

void write_script(const std::string& path, const std::string& text) {
  const std::string tmp = temporary_beside(path);
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) throw std::runtime_error(fmt::format("{}: cannot write the script: {}", path, std::strerror(errno)));
    f << text;
    if (!f.flush()) throw std::runtime_error(fmt::format("{}: cannot write the script: {}", path, std::strerror(errno)));
  }
  ::chmod(tmp.c_str(), 0755);
  publish(tmp, path);
}

// the job id sbatch --parsable printed ("ID" or "ID;CLUSTER")
std::string run_sbatch(const std::string& args) {
  const std::string cmd = "sbatch --parsable " + args;
  std::unique_ptr<FILE, int (*)(FILE*)> p(::popen(cmd.c_str(), "r"), ::pclose);
  if (!p) throw std::runtime_error(fmt::format("cannot run sbatch: {}", std::strerror(errno)));
  std::string out;
  char buf[256];
  while (std::fgets(buf, sizeof buf, p.get()) != nullptr) out += buf;
  const int status = ::pclose(p.release());
  while (!out.empty() && (out.back() == '\n' || out.back() == '\r')) out.pop_back();
  if (status != 0 || out.empty())
    throw std::runtime_error(fmt::format("{} failed (status {}); is Slurm reachable (sinfo, SLURM_CONF)?", cmd, status));
  return out.substr(0, out.find(';'));
}

}  // namespace

int write_slurm(const SlurmArgs& s, const Plan& plan, const std::string& db, bool quick) {
  namespace fs = std::filesystem;
  const int runs = static_cast<int>(plan.runs.size());
  const int shards = std::min(s.shards, runs);
  const fs::path merged = fs::absolute(db);
  const std::string stem = (merged.parent_path() / merged.stem()).string();
  const std::string array = stem + ".sbatch", merge = stem + ".merge.sbatch";
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (ec) throw std::runtime_error(fmt::format("cannot find the keepout binary (/proc/self/exe): {}", ec.message()));
  const auto shard_db = [&](const std::string& i) { return fmt::format("{}.shard-{}-of-{}.db", stem, i, shards); };

  std::string head = "#!/bin/bash\n";
  const auto directive = [&](std::string& text, const std::string& d) { text += "#SBATCH " + d + "\n"; };
  std::string a = head;
  directive(a, fmt::format("--job-name=keepout-{}", plan.name));
  directive(a, fmt::format("--array=0-{}{}", shards - 1, s.max_parallel > 0 ? fmt::format("%{}", s.max_parallel) : ""));
  directive(a, fmt::format("--cpus-per-task={}", s.cpus_per_task));
  directive(a, "--ntasks=1");
  if (!s.time.empty()) directive(a, "--time=" + s.time);
  if (!s.partition.empty()) directive(a, "--partition=" + s.partition);
  directive(a, fmt::format("--output={}.shard-%a-of-{}.log", stem, shards));
  a += fmt::format(
      "# keepout experiment {}{}: shard $SLURM_ARRAY_TASK_ID of {} ({} runs in all), written by\n"
      "# keepout experiment --slurm. A task that failed is run again alone with\n"
      "#   sbatch --array=I {}\n"
      "# and it goes on from what that shard finished; then run the merge job again.\n"
      "set -euo pipefail\n"
      "keepout={}\n"
      "config=$(mktemp \"${{TMPDIR:-/tmp}}/keepout-{}-XXXXXX.toml\")\n"
      "trap 'rm -f \"$config\"' EXIT\n"
      "# the experiment's whole config, as keepout config --dump writes it\n"
      "cat > \"$config\" <<'KEEPOUT_CONFIG_END'\n{}KEEPOUT_CONFIG_END\n"
      "\"$keepout\" experiment \"$config\"{} --shard \"$SLURM_ARRAY_TASK_ID/{}\" \\\n"
      "    --db {}.shard-\"$SLURM_ARRAY_TASK_ID\"-of-{}.db --resume --threads \"${{SLURM_CPUS_PER_TASK:-1}}\"\n",
      plan.name, quick ? " (--quick)" : "", shards, runs, sh(array), sh(self.string()), plan.name, plan.config_toml,
      quick ? " --quick" : "", shards, sh(stem), shards);
  std::string m = head;
  directive(m, fmt::format("--job-name=keepout-{}-merge", plan.name));
  directive(m, "--cpus-per-task=1");
  directive(m, "--ntasks=1");
  if (!s.partition.empty()) directive(m, "--partition=" + s.partition);
  directive(m, fmt::format("--output={}.merge.log", stem));
  std::string inputs;
  for (int i = 0; i < shards; ++i) inputs += " \\\n    " + sh(shard_db(std::to_string(i)));
  m += fmt::format("# merges the {} shards of {} into {} (run after {})\nset -euo pipefail\n{} merge {}{}\n", shards,
                   plan.name, merged.string(), array, sh(self.string()), sh(merged.string()), inputs);
  fs::create_directories(merged.parent_path());
  write_script(array, a);
  write_script(merge, m);
  fmt::print("keepout experiment {}: {} runs in {} shards as a Slurm job array\n  {}\n  {} (the merge, into {})\n",
             plan.name, runs, shards, array, merge, merged.string());
  if (!s.submit) {
    fmt::print("submit them with\n  id=$(sbatch --parsable {}) && sbatch --dependency=afterok:$id {}\n", sh(array),
               sh(merge));
    return 0;
  }
  const std::string id = run_sbatch(sh(array));
  const std::string merge_id = run_sbatch(fmt::format("--dependency=afterok:{} {}", id, sh(merge)));
  fmt::print("submitted: array job {} ({} tasks), merge job {} (after the array)\n", id, shards, merge_id);
  return 0;
}

}  // namespace keepout::cli
