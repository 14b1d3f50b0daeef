#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "keepout/experiment.h"
#include "keepout/learn.h"

namespace keepout {
namespace {

using nlohmann::json;

TEST(ReplayWriter, HeaderTicksAndOutcomePerTrial) {
  Match match(Config{}, "random", "heuristic", 8);
  std::ostringstream out;
  ReplayWriter writer(out);
  std::vector<TrialResult> results;
  for (int i = 0; i < 3; ++i) results.push_back(match.run(&writer));
  const World final_world = match.trial.world();

  std::istringstream in(out.str());
  std::string line;
  ASSERT_TRUE(std::getline(in, line));
  const json header = json::parse(line);
  EXPECT_EQ(header["keepout_replay"], 1);
  EXPECT_EQ(header["arena"]["width_mm"], 2800.0);
  EXPECT_EQ(header["actions"], 7);

  for (int t = 0; t < 3; ++t) {
    // a line at tick 0 and one after every tick
    for (std::int64_t tick = 0; tick <= results[t].ticks; ++tick) {
      ASSERT_TRUE(std::getline(in, line));
      const json j = json::parse(line);
      ASSERT_EQ(j["trial"], t);
      ASSERT_EQ(j["tick"], tick);
      ASSERT_DOUBLE_EQ(j["t"].get<double>(), tick * 0.01);
      ASSERT_EQ(j["robots"].size(), 2u);
      ASSERT_EQ(j["robots"][0]["role"], "attacker");
      ASSERT_EQ(j["robots"][1]["role"], "defender");
      if (tick > 0) {
        ASSERT_GE(j["robots"][0]["action"].get<int>(), 0);
      }
      if (t == 2 && tick == results[t].ticks) {
        // positions are written exactly: shortest round-trip form
        EXPECT_EQ(j["robots"][0]["x"].get<double>(), final_world.robots[0].pos.x);
        EXPECT_EQ(j["robots"][1]["vy"].get<double>(), final_world.robots[1].vel.y);
      }
    }
    ASSERT_TRUE(std::getline(in, line));
    const json end = json::parse(line);
    EXPECT_EQ(end["trial"], t);
    EXPECT_EQ(end["outcome"], std::string(to_string(results[t].outcome)));
    EXPECT_EQ(end["ticks"], results[t].ticks);
    EXPECT_EQ(end["returns"][0].get<double>(), results[t].returns[0]);
  }
  EXPECT_FALSE(std::getline(in, line));
}

TEST(AtomicFile, AppearsOnlyWhenCommitted) {
  const auto dir = std::filesystem::path(::testing::TempDir());
  const auto path = dir / "keepout_atomic_test.txt";
  std::filesystem::remove(path);
  {
    AtomicFile f(path.string());
    f.stream() << "half";
    EXPECT_FALSE(std::filesystem::exists(path));
  }  // abandoned: nothing under the name, no temporary left
  EXPECT_FALSE(std::filesystem::exists(path));
  EXPECT_FALSE(std::filesystem::exists(path.string() + ".partial"));
  {
    AtomicFile f(path.string());
    f.stream() << "whole";
    f.commit();
  }
  std::ifstream in(path);
  std::string s;
  in >> s;
  EXPECT_EQ(s, "whole");
  std::filesystem::remove(path);
  EXPECT_THROW(AtomicFile("/nonexistent-dir/x.jsonl"), std::runtime_error);
}

}  // namespace
}  // namespace keepout
