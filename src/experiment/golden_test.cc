// Golden playthroughs: whole matches, learning on, pinned bit for bit in
// tests/golden/playthrough_*.txt. Each line of a file is one trial (its outcome,
// length, returns and end positions as hex floats, and a hash of every tick's
// robots and actions), and the last lines a hash of each learner's
// checkpoint after the last trial: any change of arithmetic, order or
// randomness anywhere in a match shows here, and the first differing trial says
// where. Regenerate them only on purpose (scripts/update_golden.sh) and say why
// in the commit.
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <ostream>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "keepout/experiment.h"

namespace keepout {
namespace {

// FNV-1a 64 (not CRC-32: a checkpoint ends with its own CRC-32, and the CRC of
// a message followed by its CRC is the same for every message)
std::uint64_t fnv1a(const void* p, std::size_t n, std::uint64_t h = 14695981039346656037ull) {
  const auto* b = static_cast<const unsigned char*>(p);
  for (std::size_t i = 0; i < n; ++i) h = (h ^ b[i]) * 1099511628211ull;
  return h;
}

// FNV-1a over the bits of every tick's robots and the agents' actions
class PathHash final : public TrialObserver {
 public:
  void on_start(const Trial& trial) override {
    hash_ = 14695981039346656037ull;
    add(trial);
  }
  void on_tick(const Trial& trial) override { add(trial); }
  void on_end(const Trial& trial) override { add(trial); }
  std::uint64_t value() const { return hash_; }

 private:
  void mix(const void* p, std::size_t n) { hash_ = fnv1a(p, n, hash_); }
  void add(const Trial& trial) {
    for (const Robot& r : trial.world().robots) {
      const double v[] = {r.pos.x, r.pos.y, r.vel.x, r.vel.y, r.heading, r.nav_point.x, r.nav_point.y};
      mix(v, sizeof v);
      mix(&r.impeded, sizeof r.impeded);
    }
    for (int a : trial.actions()) mix(&a, sizeof a);
  }
  std::uint64_t hash_ = 0;
};

struct Playthrough {
  const char* name;  // tests/golden/playthrough_NAME.txt
  const char* config;  // under configs/, or "" for the defaults
  std::vector<std::string> sets;
  const char* attacker;
  const char* defender;
  std::uint64_t seed;
  int trials;
};

// gtest shows a playthrough by its name (not its bytes)
void PrintTo(const Playthrough& p, std::ostream* os) { *os << p.name; }

std::string play(const Playthrough& p) {
  ConfigBuilder b;
  if (*p.config) b.file(fmt::format("{}/configs/{}", KEEPOUT_SOURCE_DIR, p.config));
  for (const auto& s : p.sets) b.set(s);
  const Config cfg = b.build();
  Match m(cfg, p.attacker, p.defender, p.seed, /*learning=*/true);
  std::string out = fmt::format("# {} {} v {}, seed {}, {} trials, learning on{}{}\n", *p.config ? p.config : "defaults",
                                p.attacker, p.defender, p.seed, p.trials, p.sets.empty() ? "" : ", --set ",
                                fmt::join(p.sets, " --set "));
  PathHash hash;
  for (int t = 0; t < p.trials; ++t) {
    const TrialResult& r = m.run(&hash);
    std::string ends;
    for (const Robot& robot : m.trial.world().robots) ends += fmt::format(" ({:a},{:a})", robot.pos.x, robot.pos.y);
    std::string returns;
    for (double v : r.returns) returns += fmt::format(" {:a}", v);
    out += fmt::format("trial {} {} ticks={} decisions={} returns{} end{} path={:016x}\n", t, to_string(r.outcome),
                       r.ticks, r.decisions, returns, ends, hash.value());
  }
  for (std::size_t i = 0; i < m.members.size(); ++i) {
    const std::string bytes = m.members[i]->checkpoint();
    if (bytes.empty()) continue;
    out += fmt::format("agent {} {} checkpoint {} bytes fnv1a={:016x}\n", i, m.members[i]->name(), bytes.size(),
                       fnv1a(bytes.data(), bytes.size()));
  }
  return out;
}

const Playthrough kPlaythroughs[] = {
    // two learners learning from each other in the default game
    {"grawolf_grawolf", "", {}, "grawolf", "grawolf", 5, 40},
    {"pg_sarsa", "", {}, "pg", "sarsa", 6, 30},
    // 2 v 2: attackers sharing sensations, defenders one policy; then shared episodes
    {"team2v2_sensation_policy", "team2v2.toml",
     {"cooperation.attacker=share-sensation", "cooperation.defender=share-policy"}, "grawolf", "grawolf", 7, 20},
    {"team2v2_episodes", "team2v2.toml", {"cooperation.attacker=share-episodes"}, "grawolf", "sarsa", 8, 20},
    // the A* planner round five obstacles
    {"obstacles", "obstacles.toml", {}, "grawolf", "heuristic", 9, 15},
    // the report's game (its arena, speeds and observation errors)
    {"report", "report.toml", {}, "grawolf", "random", 10, 25},
};

class Golden : public ::testing::TestWithParam<Playthrough> {};

TEST_P(Golden, PlaythroughMatchesItsGoldenFile) {
  const Playthrough& p = GetParam();
  const std::filesystem::path file =
      std::filesystem::path(KEEPOUT_SOURCE_DIR) / "tests/golden" / fmt::format("playthrough_{}.txt", p.name);
  const std::string got = play(p);
  if (const char* update = std::getenv("KEEPOUT_UPDATE_GOLDEN"); update && std::strcmp(update, "1") == 0) {
    std::ofstream(file, std::ios::binary) << got;
    GTEST_SKIP() << "rewrote " << file;
  }
  std::ifstream in(file, std::ios::binary);
  ASSERT_TRUE(in) << file << " is missing; scripts/update_golden.sh writes it";
  std::stringstream want;
  want << in.rdbuf();
  // line by line, so that a failure names the first trial that differs
  std::istringstream a(want.str()), b(got);
  std::string wl, gl;
  int line = 0;
  while (true) {
    const bool more_w = static_cast<bool>(std::getline(a, wl)), more_g = static_cast<bool>(std::getline(b, gl));
    ++line;
    if (!more_w && !more_g) break;
    ASSERT_EQ(more_w, more_g) << file << ": the playthrough has " << (more_g ? "more" : "fewer") << " lines";
    ASSERT_EQ(wl, gl) << file << ":" << line << " differs; see scripts/update_golden.sh";
  }
}

INSTANTIATE_TEST_SUITE_P(Playthroughs, Golden, ::testing::ValuesIn(kPlaythroughs),
                         [](const ::testing::TestParamInfo<Playthrough>& i) { return std::string(i.param.name); });

}  // namespace
}  // namespace keepout
