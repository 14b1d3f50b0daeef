// keepout completion: a bash completion script written from the command tree
// itself, so that it names every command and option there is (CLI11 has no
// generator of its own)
#include <cstdio>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "cli.h"

namespace keepout::cli {

namespace {

std::map<const CLI::Option*, std::vector<std::string>>& choice_table() {
  static std::map<const CLI::Option*, std::vector<std::string>> table;
  return table;
}

// the words of CLI11's IsMember descriptions, "{attacker,defender}", in the type name
std::vector<std::string> member_words(const CLI::Option& opt) {
  std::vector<std::string> words;
  const std::string type = opt.get_type_name();
  const auto open = type.find('{'), close = type.find('}', open);
  if (open == std::string::npos || close == std::string::npos) return words;
  std::string word;
  for (char c : type.substr(open + 1, close - open - 1)) {
    if (c == ',') {
      if (!word.empty()) words.push_back(word);
      word.clear();
    } else if (c != ' ') {
      word += c;
    }
  }
  if (!word.empty()) words.push_back(word);
  return words;
}

std::string quoted(const std::string& s) { return "\"" + s + "\""; }

std::string joined(const std::vector<std::string>& words) { return fmt::format("{}", fmt::join(words, " ")); }

}  // namespace

CLI::Option* complete_with(CLI::Option* opt, std::vector<std::string> words) {
  choice_table()[opt] = std::move(words);
  return opt;
}

std::string completion_table(const CLI::App& app, const std::string& path) {
  std::vector<std::string> subs, opts, valued;
  std::string out;
  for (const CLI::App* sub : app.get_subcommands({})) {
    if (sub->get_name().empty()) continue;
    subs.push_back(sub->get_name());
    out += completion_table(*sub, path + " " + sub->get_name());
  }
  bool positional = false;
  for (const CLI::Option* opt : app.get_options({})) {
    if (opt->get_positional() && !opt->nonpositional()) {
      positional = true;
      continue;
    }
    for (const auto& name : opt->get_lnames()) opts.push_back("--" + name);
    for (const auto& name : opt->get_snames()) opts.push_back("-" + name);
    if (opt->get_items_expected_max() == 0) continue;  // a flag
    std::vector<std::string> words = member_words(*opt);
    if (const auto it = choice_table().find(opt); it != choice_table().end()) words = it->second;
    for (const auto& name : opt->get_lnames()) {
      valued.push_back("--" + name);
      if (!words.empty()) out += fmt::format("_keepout_choices[{}]={}\n", quoted(path + " --" + name), quoted(joined(words)));
    }
  }
  out += fmt::format("_keepout_subs[{}]={}\n_keepout_opts[{}]={}\n_keepout_valued[{}]={}\n", quoted(path),
                     quoted(joined(subs)), quoted(path), quoted(joined(opts)), quoted(path), quoted(joined(valued)));
  if (positional) out += fmt::format("_keepout_files[{}]=1\n", quoted(path));
  return out;
}

namespace {

// how a command line is completed, from the tables above: the words before the
// cursor choose the command; after an option that takes a value come its
// choices or file names; else the command's options (after -) or its
// subcommands, and file names where it takes a file
constexpr const char* kCompleteFunction = R"(
_keepout() {
  local cur=${COMP_WORDS[COMP_CWORD]} prev=${COMP_WORDS[COMP_CWORD-1]} path=keepout i w
  for ((i = 1; i < COMP_CWORD; i++)); do
    w=${COMP_WORDS[i]}
    if [[ " ${_keepout_valued[$path]} " == *" $w "* ]]; then
      ((i++))
    elif [[ " ${_keepout_subs[$path]} " == *" $w "* ]]; then
      path="$path $w"
    fi
  done
  COMPREPLY=()
  if [[ " ${_keepout_valued[$path]} " == *" $prev "* ]]; then
    if [[ -n ${_keepout_choices["$path $prev"]} ]]; then
      mapfile -t COMPREPLY < <(compgen -W "${_keepout_choices["$path $prev"]}" -- "$cur")
    else
      compopt -o filenames 2>/dev/null
      mapfile -t COMPREPLY < <(compgen -f -- "$cur")
    fi
  elif [[ $cur == -* ]]; then
    mapfile -t COMPREPLY < <(compgen -W "${_keepout_opts[$path]}" -- "$cur")
  else
    mapfile -t COMPREPLY < <(compgen -W "${_keepout_subs[$path]}" -- "$cur")
    if [[ -n ${_keepout_files[$path]} ]]; then
      compopt -o filenames 2>/dev/null
      mapfile -t -O "${#COMPREPLY[@]}" COMPREPLY < <(compgen -f -- "$cur")
    fi
  fi
}
complete -F _keepout keepout
)";

}  // namespace

Action add_completion(CLI::App& app) {
  auto* sub = app.add_subcommand(
      "completion", "print the bash completion script: source <(keepout completion), or save it in "
                    "~/.local/share/bash-completion/completions/keepout");
  CLI::App* root = &app;
  return [sub, root]() {
    if (!sub->parsed()) return -1;
    std::string table = completion_table(*root, "keepout");
    // keepout track and keepout robot are keepout-robot's: it prints their part
    std::error_code ec;
    const auto self = std::filesystem::read_symlink("/proc/self/exe", ec);
    const auto tool = self.parent_path() / "keepout-robot";
    if (!ec && std::filesystem::exists(tool, ec)) {
      if (FILE* p = ::popen((quoted(tool.string()) + " completion-table").c_str(), "r")) {
        char buf[4096];
        while (std::size_t n = std::fread(buf, 1, sizeof buf, p)) table.append(buf, n);
        ::pclose(p);
      }
    }
    fmt::print("# bash completion for keepout, written by `keepout completion` from its commands\n"
               "declare -gA _keepout_subs _keepout_opts _keepout_valued _keepout_choices _keepout_files\n{}{}",
               table, kCompleteFunction);
    return 0;
  };
}

}  // namespace keepout::cli
