// keepout experiment --slurm: an experiment as a Slurm job array of shards and
// a merge job that waits for it (docs/CLUSTER.md)
#include <sys/stat.h>
#include <sys/wait.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <regex>
#include <string_view>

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

// A value written into a script is either validated to a plain set of
// characters (what #SBATCH lines and comments hold: sbatch reads a directive
// up to white space, and a newline in a comment would start a command) or
// single-quoted (every word the shell runs).
bool plain(std::string_view v, std::string_view extra) {
  return !v.empty() && std::all_of(v.begin(), v.end(), [&](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) != 0 || extra.find(c) != std::string_view::npos;
  });
}

// a value as the error quotes it: at most 60 bytes, control characters escaped
std::string shown(std::string_view v) {
  std::string out;
  for (const char c : v.substr(0, 60)) {
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) out += fmt::format("\\x{:02x}", static_cast<unsigned char>(c));
    else out += c;
  }
  return "\"" + out + (v.size() > 60 ? "...\"" : "\"");
}

// --sbatch-option KEY=VALUE as the #SBATCH line's text (--KEY=VALUE): KEY an
// sbatch option's long name, not one the scripts write themselves; VALUE a
// plain word (no white space, quotes, '#' or '$': sbatch reads the directive
// to the first space, and the line is also shell)
std::string sbatch_option(const std::string& o) {
  static const std::regex kKey(R"([a-z][a-z0-9-]*)");
  static const std::string_view kOwn[] = {"job-name", "array", "cpus-per-task", "ntasks", "output", "error",
                                          "partition", "time", "dependency", "parsable", "wrap"};
  const auto eq = o.find('=');
  const std::string key = o.substr(0, eq);
  if (eq == std::string::npos || !std::regex_match(key, kKey))
    throw std::invalid_argument(fmt::format("--sbatch-option {}: expected KEY=VALUE with KEY an sbatch option's long "
                                            "name without its dashes (account=X, qos=X, mem=8G, constraint=X)",
                                            shown(o)));
  if (std::find(std::begin(kOwn), std::end(kOwn), key) != std::end(kOwn))
    throw std::invalid_argument(fmt::format("--sbatch-option {}: --{} is written by keepout itself{}", shown(o), key,
                                            key == "partition" || key == "time" || key == "cpus-per-task"
                                                ? fmt::format(" (use --{})", key)
                                                : ""));
  const std::string value = o.substr(eq + 1);
  if (!plain(value, "_.-+=,:@/%"))
    throw std::invalid_argument(fmt::format("--sbatch-option {}: the value takes letters, digits and _ . - + = , : @ / "
                                            "% only (it is written into an #SBATCH line)", shown(o)));
  return "--" + key + "=" + value;
}

void check_values(const SlurmArgs& s, const Plan& plan, const std::string& merged) {
  // sbatch's time formats: M, M:S, H:M:S, D-H, D-H:M, D-H:M:S, or UNLIMITED/INFINITE
  static const std::regex kTime(R"(([0-9]+(:[0-9]+){0,2})|([0-9]+-[0-9]+(:[0-9]+){0,2})|UNLIMITED|INFINITE)");
  if (!s.time.empty() && !std::regex_match(s.time, kTime))
    throw std::invalid_argument(fmt::format("--time {}: expected a Slurm time limit (MM, MM:SS, HH:MM:SS, D-HH, "
                                            "D-HH:MM, D-HH:MM:SS or UNLIMITED)", shown(s.time)));
  if (!s.partition.empty() && !plain(s.partition, "_.-,"))
    throw std::invalid_argument(fmt::format("--partition {}: expected a partition name (or a comma-separated list) of "
                                            "letters, digits, '_', '.', '-'", shown(s.partition)));
  if (s.cpus_per_task > kMaxCpusPerTask)
    throw std::invalid_argument(fmt::format("--cpus-per-task {}: at most {} (a task's --threads; more threads than "
                                            "that only hold more runs in memory)", s.cpus_per_task, kMaxCpusPerTask));
  for (const std::string& o : s.sbatch_options) (void)sbatch_option(o);
  if (!plain(plan.name, "_.-+="))
    throw std::invalid_argument(fmt::format("experiment.name {}: a Slurm job's name here takes letters, digits and "
                                            "_ . - + = only (it is written into #SBATCH lines)", shown(plan.name)));
  if (!plain(merged, "_.-+=/,@"))
    throw std::invalid_argument(fmt::format("--db {}: a path for Slurm's scripts takes letters, digits and "
                                            "_ . - + = / , @ only (it is written into #SBATCH --output, which cannot "
                                            "quote white space, quotes or %)", shown(merged)));
}

// a heredoc's end marker that no line of `text` is
std::string end_marker(const std::string& text) {
  for (int i = 0;; ++i) {
    const std::string m = i == 0 ? "KEEPOUT_CONFIG_END" : fmt::format("KEEPOUT_CONFIG_END_{}", i);
    if (("\n" + text).find("\n" + m + "\n") == std::string::npos && !text.starts_with(m + "\n") &&
        !text.ends_with("\n" + m) && text != m)
      return m;
  }
}

// a script written atomically to the file `path` names (a link is followed, as
// every output of keepout's is)
void write_script(const std::string& path, const std::string& text) {
  const OutputTarget target = output_target(path);
  if (target.through)
    throw std::runtime_error(fmt::format("{}: exists and is not a regular file; a Slurm script is written to a file",
                                         path));
  const std::string tmp = temporary_beside(target.path);
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) throw std::runtime_error(fmt::format("{}: cannot write the script: {}", path, std::strerror(errno)));
    f << text;
    if (!f.flush()) throw std::runtime_error(fmt::format("{}: cannot write the script: {}", path, std::strerror(errno)));
  }
  ::chmod(tmp.c_str(), 0755);
  publish(tmp, target.path);
}

// the job id sbatch --parsable printed ("ID" or "ID;CLUSTER"); only a number
// is taken (it goes into the next sbatch's --dependency)
std::string run_sbatch(const std::string& sbatch, const std::string& args) {
  const std::string cmd = sh(sbatch) + " --parsable " + args;
  std::unique_ptr<FILE, int (*)(FILE*)> p(::popen((cmd + " 2>&1").c_str(), "r"), ::pclose);
  if (!p) throw std::runtime_error(fmt::format("cannot run {}: {}", sbatch, std::strerror(errno)));
  std::string out;
  char buf[256];
  // read to the end (a writer left blocked on a full pipe would never exit), keeping the last 64 KiB or
  // more: the job id is the last line
  while (std::fgets(buf, sizeof buf, p.get()) != nullptr) {
    out += buf;
    if (out.size() > 128 * 1024) out.erase(0, out.size() - 64 * 1024);
  }
  const int status = ::pclose(p.release());
  while (!out.empty() && (out.back() == '\n' || out.back() == '\r')) out.pop_back();
  const std::string said = out.empty() ? "it printed nothing" : "it printed:\n" + out;
  if (status == -1 || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    const std::string how = status == -1          ? "could not be waited for"
                            : WIFSIGNALED(status) ? fmt::format("was killed by signal {}", WTERMSIG(status))
                            : WEXITSTATUS(status) == 127
                                ? fmt::format("exited with code 127 ({} not found: is Slurm installed here?)", sbatch)
                                : fmt::format("exited with code {}", WEXITSTATUS(status));
    throw std::runtime_error(fmt::format("{} {}; {}\n(is Slurm reachable: sinfo, SLURM_CONF?)", cmd, how, said));
  }
  static const std::regex kId(R"(([0-9]+)(;[A-Za-z0-9_.-]+)?)");
  std::smatch m;
  const std::string last = out.substr(out.find_last_of('\n') == std::string::npos ? 0 : out.find_last_of('\n') + 1);
  if (!std::regex_match(last, m, kId))
    throw std::runtime_error(fmt::format("{}: expected a job id (a number, or NUMBER;CLUSTER) on its last line; {}",
                                         cmd, said));
  return m[1].str();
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
  check_values(s, plan, merged.string());
  const std::string eof = end_marker(plan.config_toml);

  std::string head = "#!/bin/bash\n";
  const auto directive = [&](std::string& text, const std::string& d) { text += "#SBATCH " + d + "\n"; };
  std::string a = head;
  directive(a, fmt::format("--job-name=keepout-{}", plan.name));
  directive(a, fmt::format("--array=0-{}{}", shards - 1, s.max_parallel > 0 ? fmt::format("%{}", s.max_parallel) : ""));
  directive(a, fmt::format("--cpus-per-task={}", s.cpus_per_task));
  directive(a, "--ntasks=1");
  if (!s.time.empty()) directive(a, "--time=" + s.time);
  if (!s.partition.empty()) directive(a, "--partition=" + s.partition);
  for (const std::string& o : s.sbatch_options) directive(a, sbatch_option(o));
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
      "cat > \"$config\" <<'{}'\n{}{}\n"
      "\"$keepout\" experiment \"$config\"{} --shard \"$SLURM_ARRAY_TASK_ID/{}\" \\\n"
      "    --db {}.shard-\"$SLURM_ARRAY_TASK_ID\"-of-{}.db --resume --threads \"${{SLURM_CPUS_PER_TASK:-1}}\"\n",
      plan.name, quick ? " (--quick)" : "", shards, runs, sh(array), sh(self.string()), plan.name, eof,
      plan.config_toml, eof, quick ? " --quick" : "", shards, sh(stem), shards);
  std::string m = head;
  directive(m, fmt::format("--job-name=keepout-{}-merge", plan.name));
  directive(m, "--cpus-per-task=1");
  directive(m, "--ntasks=1");
  if (!s.partition.empty()) directive(m, "--partition=" + s.partition);
  for (const std::string& o : s.sbatch_options) directive(m, sbatch_option(o));
  directive(m, fmt::format("--output={}.merge.log", stem));
  std::string inputs;
  for (int i = 0; i < shards; ++i) inputs += " \\\n    " + sh(shard_db(std::to_string(i)));
  m += fmt::format("# merges the {} shards of {} into {} (run after {})\nset -euo pipefail\n{} merge {}{}\n", shards,
                   plan.name, merged.string(), array, sh(self.string()), sh(merged.string()), inputs);
  fs::create_directories(merged.parent_path());
  if (!s.force)  // both checked before either is written
    for (const std::string& p : {array, merge})
      if (fs::exists(output_target(p).path))
        throw std::invalid_argument(fmt::format("{}: exists; --force replaces it (the shards' databases are kept, and "
                                                "--resume goes on from them)", p));
  write_script(array, a);
  write_script(merge, m);
  fmt::print("keepout experiment {}: {} runs in {} shards as a Slurm job array\n  {}\n  {} (the merge, into {})\n",
             plan.name, runs, shards, array, merge, merged.string());
  if (!s.submit) {
    fmt::print("submit them with\n  id=$(sbatch --parsable {}) && sbatch --dependency=afterok:$id {}\n", sh(array),
               sh(merge));
    return 0;
  }
  const std::string id = run_sbatch("sbatch", sh(array));
  const std::string merge_id = run_sbatch("sbatch", fmt::format("--dependency=afterok:{} {}", id, sh(merge)));
  fmt::print("submitted: array job {} ({} tasks), merge job {} (after the array)\n", id, shards, merge_id);
  return 0;
}

}  // namespace keepout::cli
