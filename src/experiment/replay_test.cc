#include <sys/stat.h>

#include <thread>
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
  for (const auto& e : std::filesystem::directory_iterator(dir))
    EXPECT_FALSE(e.path().filename().string().starts_with("keepout_atomic_test.txt.partial")) << e.path();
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

std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

// a link given as the output stays a link; the file it names gets the data
TEST(AtomicFile, FollowsSymbolicLinks) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::path(::testing::TempDir()) / "keepout_atomic_links";
  fs::remove_all(dir);
  fs::create_directories(dir / "sub");
  fs::create_symlink("sub/target.txt", dir / "link.txt");  // dangling: names a new file
  fs::create_symlink("link.txt", dir / "link2.txt");       // a chain
  {
    AtomicFile f((dir / "link2.txt").string());
    f.stream() << "through the links";
    f.commit();
  }
  EXPECT_TRUE(fs::is_symlink(fs::symlink_status(dir / "link.txt")));
  EXPECT_TRUE(fs::is_symlink(fs::symlink_status(dir / "link2.txt")));
  EXPECT_EQ(slurp(dir / "sub" / "target.txt"), "through the links");
  fs::create_symlink("loop-b", dir / "loop-a");
  fs::create_symlink("loop-a", dir / "loop-b");
  EXPECT_THROW(AtomicFile((dir / "loop-a").string()), std::runtime_error);
  EXPECT_THROW(AtomicFile((dir / "sub").string()), std::runtime_error);  // a directory
  fs::remove_all(dir);
}

// a device or a FIFO is written through, not replaced by a regular file
TEST(AtomicFile, WritesThroughSpecialFiles) {
  namespace fs = std::filesystem;
  {
    AtomicFile f("/dev/null");
    f.stream() << "nothing";
    f.commit();
  }
  EXPECT_TRUE(fs::is_character_file("/dev/null"));
  const fs::path fifo = fs::path(::testing::TempDir()) / "keepout_atomic_fifo";
  fs::remove(fifo);
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  std::string got;
  std::thread reader([&] { got = slurp(fifo); });
  {
    AtomicFile f(fifo.string());
    f.stream() << "down the pipe";
    f.commit();
  }
  reader.join();
  EXPECT_EQ(got, "down the pipe");
  EXPECT_TRUE(fs::is_fifo(fifo));
  fs::remove(fifo);
  // a write that fails says so at commit, naming the device
  try {
    AtomicFile f("/dev/full");
    f.stream() << std::string(1 << 16, 'x');
    f.commit();
    ADD_FAILURE() << "writing to /dev/full succeeded";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/dev/full"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::is_character_file("/dev/full"));
}

// writers of the same output at once do not share a temporary
TEST(AtomicFile, ConcurrentWritersHaveTheirOwnTemporaries) {
  const auto path = std::filesystem::path(::testing::TempDir()) / "keepout_atomic_concurrent.txt";
  AtomicFile a(path.string()), b(path.string());
  a.stream() << "aaaa";
  b.stream() << "bb";
  a.commit();
  b.commit();
  EXPECT_EQ(slurp(path), "bb");
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace keepout
