// A program built against an installed keepout (docs/INSTALL.md): a GraWoLF
// attacker learns against the heuristic defender for a few hundred trials,
// through the library's public API only.
//
//   cmake -S examples/cpp -B build/example -DCMAKE_PREFIX_PATH=PREFIX
//   cmake --build build/example && build/example/keepout_example [TRIALS] [SEED]
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>

#include <keepout/config.h>
#include <keepout/match.h>

int main(int argc, char** argv) {
  try {
    const int trials = argc > 1 ? std::atoi(argv[1]) : 200;
    const std::uint64_t seed = argc > 2 ? std::strtoull(argv[2], nullptr, 10) : 1;
    const keepout::Config cfg = keepout::ConfigBuilder{}.set("rules.time_limit_s=10").build();
    keepout::Match match(cfg, "grawolf", "heuristic", seed, /*learning=*/true);
    int wins = 0;
    for (int t = 0; t < trials; ++t)
      if (match.run().outcome == keepout::Outcome::kAttackerWins) ++wins;
    std::printf("grawolf v heuristic: %d trials, attacker won %d (seed %llu)\n", trials, wins,
                static_cast<unsigned long long>(seed));
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "keepout_example: %s\n", e.what());
    return 1;
  }
}
