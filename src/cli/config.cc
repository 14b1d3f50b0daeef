// keepout config, and ConfigArgs: the --config and --set options every
// command that plays a game shares (cli.h)
#include <fmt/format.h>

#include "cli.h"

namespace keepout::cli {

void ConfigArgs::add_to(CLI::App& app) {
  app.add_option("--config", file, "TOML config file (see keepout config --dump)");
  app.add_option("--set", sets, "override one key, e.g. --set rules.time_limit_s=20 (repeatable)")
      ->type_name("KEY=VALUE")
      ->allow_extra_args(false);
}

Config ConfigArgs::build() const {
  ConfigBuilder b;
  if (!file.empty()) b.file(file);
  for (const auto& s : sets) b.set(s);
  return b.build();
}

Action add_config(CLI::App& app) {
  auto* sub = app.add_subcommand("config", "check a config, or print the full effective config");
  auto args = std::make_shared<ConfigArgs>();
  auto dump = std::make_shared<bool>(false);
  args->add_to(*sub);
  sub->add_flag("--dump", *dump, "print the effective config as TOML, every default included");
  return [sub, args, dump]() {
    if (!sub->parsed()) return -1;
    const Config cfg = args->build();
    // an experiment's config text is dump_config's: the [sweep] note is only printed,
    // so that --dump names every section a file may hold
    if (*dump)
      fmt::print("{}{}", dump_config(cfg),
                 cfg.sweep.empty()
                     ? "\n# [sweep]: an experiment's grid, \"dotted.key\" = [values] an axis (configs/README.md); the\n"
                       "# axes in alphabetical order of their keys, the last fastest. For example:\n"
                       "# [sweep]\n# \"reward.kind\" = [\"terminal\", \"shaped\"]\n# \"rules.time_limit_s\" = [5, 10]\n"
                     : "");
    else
      fmt::print("config ok{}\n", args->file.empty() ? "" : ": " + args->file);
    return 0;
  };
}

}  // namespace keepout::cli
