// libFuzzer: a TOML config file followed by --set overrides. The input is the
// file's text, then, after a line "#--set", one KEY=VALUE a line. Any outcome
// but a crash, a hang or a sanitizer report is correct: a config is built, or
// a ConfigError says what is wrong. (Planning an experiment is left out: it
// builds every cell's learners, a second a config under the sanitizers.)
#include <cstdint>
#include <string_view>

#include "keepout/experiment.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view all(reinterpret_cast<const char*>(data), size);
  const auto split = all.find("\n#--set\n");
  const std::string_view file = all.substr(0, split);
  try {
    keepout::ConfigBuilder b;
    b.text(file, "fuzz.toml");
    if (split != std::string_view::npos) {
      std::string_view sets = all.substr(split + 8);
      while (!sets.empty()) {
        const auto nl = sets.find('\n');
        b.set(sets.substr(0, nl));
        sets = nl == std::string_view::npos ? std::string_view() : sets.substr(nl + 1);
      }
    }
    const keepout::Config c = b.build();
    (void)keepout::dump_config(c);
  } catch (const keepout::ConfigError&) {
  }
  return 0;
}
