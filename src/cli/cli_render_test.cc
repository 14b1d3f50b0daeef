// the keepout command, run as a user would: bench, render, the viewer, and
// the nxt and ssl protocol tools on their test vectors
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>
#include <sstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "cli/cli_test_util.h"


namespace {

using keepout_cli_test::has_ffmpeg;
using keepout_cli_test::Result;
using keepout_cli_test::keepout;
using keepout_cli_test::slurp;
using keepout_cli_test::temp;
using ::testing::HasSubstr;
namespace fs = std::filesystem;

}  // namespace

#include <png.h>

#include "keepout/experiment.h"
#include "keepout/render.h"

namespace {

fs::path record_replay(const std::string& name, int trials) {
  const fs::path p = temp(name);
  const Result r = keepout(fmt::format("play --attacker grawolf --defender heuristic --trials {} --seed 4 --record {}",
                                       trials, p.string()));
  EXPECT_EQ(r.code, 0) << r.out;
  return p;
}

// keepout bench: every case on 1 thread and on 2, as JSON and CSV, with rates
// that are positive and a 2-thread row whose decisions are not 1-thread ones
TEST(Cli, BenchReportsEveryCaseAndThreadCount) {
  const Result j = keepout("bench --seconds 0.05 --repeats 1 --threads 2 --json", false);
  ASSERT_EQ(j.code, 0) << j.out;
  const auto v = nlohmann::json::parse(j.out);
  ASSERT_EQ(v["results"].size(), 4u) << j.out;
  std::set<std::pair<std::string, int>> seen;
  for (const auto& r : v["results"]) {
    seen.insert({r["case"].get<std::string>(), r["threads"].get<int>()});
    EXPECT_GT(r["agent_decisions_per_second"].get<double>(), 1000.0) << r;
    EXPECT_GT(r["env_steps_per_second"].get<double>(), r["agent_decisions_per_second"].get<double>()) << r;
    EXPECT_GT(r["speedup"].get<double>(), 0.0) << r;
  }
  EXPECT_EQ(seen, (std::set<std::pair<std::string, int>>{
                      {"random_v_random", 1}, {"random_v_random", 2}, {"grawolf_v_grawolf", 1}, {"grawolf_v_grawolf", 2}}));
  const Result c = keepout("bench --seconds 0.05 --repeats 1 --threads 2 --csv", false);
  ASSERT_EQ(c.code, 0) << c.out;
  EXPECT_THAT(c.out, ::testing::StartsWith("case,threads,env_steps_per_second,agent_decisions_per_second,trials_per_second,speedup,"
                                               "instructions_per_decision\n"));
  EXPECT_EQ(std::count(c.out.begin(), c.out.end(), '\n'), 5);
  EXPECT_NE(keepout("bench --seconds 0").code, 0);
}

// teams and obstacles from the command line; a bad obstacle is named with its file position
TEST(Cli, TeamsAndObstaclesPlayRecordAndRender) {
  const fs::path replay = temp("maze.jsonl"), png = temp("maze.png");
  const Result r = keepout(fmt::format("play --config {}/configs/obstacles.toml --set teams.attackers=2 "
                                       "--set teams.defenders=2 --trials 30 --record {} --json",
                                       KEEPOUT_SOURCE_DIR, replay.string()), false);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(nlohmann::json::parse(r.out)["trials"], 30);
  EXPECT_THAT(slurp(replay), HasSubstr(R"("obstacles":[{"kind":"circle")"));
  const Result img = keepout("render " + replay.string() + " -o " + png.string());
  ASSERT_EQ(img.code, 0) << img.out;
  EXPECT_GT(fs::file_size(png), 1000u);
  const fs::path bad = temp("bad_obstacle.toml");
  std::ofstream(bad) << "[arena]\nobstacles = [{kind = \"blob\", center_mm = [1, 2]}]\n";
  const Result e = keepout("play --config " + bad.string());
  EXPECT_NE(e.code, 0);
  EXPECT_THAT(e.out, HasSubstr("arena.obstacles[0].kind"));
  EXPECT_THAT(e.out, HasSubstr(bad.string() + ":2:"));
  fs::remove(replay);
  fs::remove(png);
  fs::remove(bad);
}

TEST(Cli, RenderGifHasOneFramePerFourTicks) {
  if (!has_ffmpeg()) GTEST_SKIP() << "ffmpeg is not installed (scripts/setup.sh installs it)";
  const fs::path replay = record_replay("keepout_render.jsonl", 2), gif = temp("keepout_render.gif");
  const keepout::Replay r = keepout::read_replay(replay.string());
  int expected = 0;
  // 25 fps of 10 ms ticks: every fourth tick, and the last of each trial (its outcome)
  for (const auto& t : r.trials) expected += static_cast<int>((t.frames.size() + 3) / 4 + ((t.frames.size() - 1) % 4 != 0));
  const Result out = keepout("render " + replay.string() + " -o " + gif.string());
  ASSERT_EQ(out.code, 0) << out.out;
  FILE* p = popen(("ffprobe -v error -count_frames -select_streams v:0 -show_entries stream=nb_read_frames "
                   "-of csv=p=0 " + gif.string()).c_str(), "r");
  char buf[64] = {};
  ASSERT_NE(fgets(buf, sizeof buf, p), nullptr);
  pclose(p);
  EXPECT_EQ(std::atoi(buf), expected);
  fs::remove(gif);
  fs::remove(replay);
}

TEST(Cli, RenderPngFramesAndErrors) {
  const fs::path replay = record_replay("keepout_render2.jsonl", 2), dir = temp("keepout_frames"), png = temp("keepout_one.png");
  fs::remove_all(dir);
  const keepout::Replay r = keepout::read_replay(replay.string());
  ASSERT_EQ(keepout("render " + replay.string() + " -o " + dir.string() + " --fps 10").code, 0);
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir)) n += e.path().extension() == ".png";
  // every tenth tick and the last tick of each trial, where its outcome shows
  int expected = 0;
  for (const auto& t : r.trials) expected += static_cast<int>((t.frames.size() + 9) / 10 + ((t.frames.size() - 1) % 10 != 0));
  EXPECT_EQ(n, expected);
  ASSERT_EQ(keepout("render " + replay.string() + " -o " + png.string()).code, 0);
  EXPECT_EQ(slurp(png).substr(1, 3), "PNG");
  // the .png is the last frame of the whole replay: the folder's last frame
  EXPECT_TRUE(slurp(png) == slurp(dir / fmt::format("frame_{:05}.png", n - 1)));
  // a damaged replay names its line
  std::string text = slurp(replay);
  const auto second = text.find('\n') + 1;
  text.insert(second, "{\"trial\": 0, \"tick\": \"zero\"}\n");
  const fs::path bad = temp("keepout_render_bad.jsonl");
  std::ofstream(bad) << text;
  const Result e = keepout("render " + bad.string() + " -o " + png.string());
  EXPECT_EQ(e.code, 1);
  EXPECT_THAT(e.out, HasSubstr(bad.string() + ":2:"));
  // cut short: rendered with a warning
  std::ofstream(bad) << slurp(replay).substr(0, slurp(replay).size() / 2);
  const Result w = keepout("render " + bad.string() + " -o " + png.string());
  EXPECT_EQ(w.code, 0) << w.out;
  EXPECT_THAT(w.out, HasSubstr("warning"));
  EXPECT_THAT(keepout("render " + replay.string() + " -o x.bmp").out, HasSubstr(".gif, .mp4, .png or a folder"));
  fs::remove_all(dir);
  fs::remove(png);
  fs::remove(bad);
  fs::remove(replay);
}

#ifdef KEEPOUT_HAVE_SDL2
// with no display and no driver asked for, the viewer says so instead of
// running on a driver that shows nothing
TEST(Cli, ViewerWithNoDisplaySaysSo) {
  const Result r = keepout_cli_test::run("env -u DISPLAY -u WAYLAND_DISPLAY -u SDL_VIDEODRIVER " +
                                         std::string(KEEPOUT_CLI) + " view --exit-after 5 2>&1");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_THAT(r.out, HasSubstr("keepout: error: view: no display to show it on"));
  EXPECT_THAT(r.out, HasSubstr("SDL_VIDEODRIVER=offscreen"));
}

// the SDL viewer on SDL's offscreen driver: it plays the replay to its end and
// saves a screenshot showing the robots where the replay's last tick has them
TEST(Cli, ViewerShowsTheReplayedRobots) {
  const fs::path replay = record_replay("keepout_view.jsonl", 1), shot = temp("keepout_view.png");
  fs::remove(shot);
  setenv("SDL_VIDEODRIVER", "offscreen", 1);
  // SDL's video back ends, loaded with dlopen, keep allocations LeakSanitizer
  // cannot attribute; leak checks stay on for every other process
  setenv("LSAN_OPTIONS", "detect_leaks=0", 1);
  const Result run = keepout("view " + replay.string() + " --speed max --exit-after 2 --scale 0.3 --screenshot " +
                             shot.string());
  unsetenv("LSAN_OPTIONS");
  ASSERT_EQ(run.code, 0) << run.out;
  const keepout::Replay r = keepout::read_replay(replay.string());
  const auto& last = r.trials.back().frames.back();
  // decode the screenshot with the same library that wrote it
  png_image img{};
  img.version = PNG_IMAGE_VERSION;
  ASSERT_TRUE(png_image_begin_read_from_file(&img, shot.string().c_str()));
  img.format = PNG_FORMAT_RGBA;
  std::vector<unsigned char> px(PNG_IMAGE_SIZE(img));
  ASSERT_TRUE(png_image_finish_read(&img, nullptr, px.data(), 0, nullptr));
  keepout::RenderOptions o;
  o.px_per_mm = 0.3;
  EXPECT_EQ(static_cast<int>(img.width), keepout::canvas_width(r.sim, o));
  for (std::size_t i = 0; i < last.robots.size(); ++i) {
    const auto& rb = last.robots[i];
    const keepout::Rgba want = rb.role == keepout::Role::kAttacker ? keepout::colors::kAttacker : keepout::colors::kDefender;
    bool found = false;
    for (int k = 0; k < 16 && !found; ++k) {  // a point inside this disc, outside the other
      const keepout::Vec2 probe = rb.pos + keepout::polar(0.6 * r.sim.robot_radius_mm, k * keepout::kPi / 8);
      const auto& other = last.robots[1 - i];
      if (keepout::distance(probe, other.pos) < r.sim.robot_radius_mm + 10) continue;
      const keepout::Vec2 p = keepout::to_pixels(r.sim, o, probe);
      const std::size_t at = (static_cast<std::size_t>(p.y) * img.width + static_cast<std::size_t>(p.x)) * 4;
      found = std::abs(px[at] - want.r) < 16 && std::abs(px[at + 1] - want.g) < 16 && std::abs(px[at + 2] - want.b) < 16;
    }
    EXPECT_TRUE(found) << "robot " << i << " not drawn at (" << rb.pos.x << ", " << rb.pos.y << ")";
  }
  fs::remove(shot);
  fs::remove(replay);
}
#endif

}  // namespace

namespace {

// keepout nxt encode/decode on the vectors file's own lines: the same
// telegrams, the same decoded fields and errors, and bad lines named
TEST(Cli, NxtEncodeAndDecodeTheVectors) {
  std::ifstream in(std::string(KEEPOUT_SOURCE_DIR) + "/tests/data/robot_protocol_vectors.json");
  ASSERT_TRUE(in) << "tests/data/robot_protocol_vectors.json not found in the checkout";
  const auto vectors = nlohmann::json::parse(in)["nxt"]["vectors"];
  const fs::path enc = temp("keepout_nxt_encode.jsonl"), dec = temp("keepout_nxt_decode.jsonl");
  std::vector<nlohmann::json> sent, replied;
  {
    std::ofstream e(enc), d(dec);
    for (const auto& v : vectors) {
      if (v["telegram_hex"].is_null()) continue;
      e << nlohmann::json{{"command", v["command"]}, {"args", v["args"]}, {"reply", v["reply_requested"]}}.dump() << "\n";
      sent.push_back(v);
      if (!v.contains("reply_hex")) continue;
      d << nlohmann::json{{"command", v["command"]}, {"reply_hex", v["reply_hex"]}}.dump() << "\n";
      replied.push_back(v);
    }
  }
  const Result re = keepout("nxt encode < " + enc.string(), false);
  ASSERT_EQ(re.code, 0) << re.out;
  std::istringstream el(re.out);
  std::string line;
  for (const auto& v : sent) {
    ASSERT_TRUE(std::getline(el, line));
    EXPECT_EQ(line, v["telegram_hex"].get<std::string>()) << v["id"];
  }
  const Result rd = keepout("nxt decode < " + dec.string(), false);
  ASSERT_EQ(rd.code, 0) << rd.out;
  std::istringstream dl(rd.out);
  for (const auto& v : replied) {
    ASSERT_TRUE(std::getline(dl, line));
    const auto got = nlohmann::json::parse(line);
    if (v.contains("decoded")) {
      nlohmann::json want = nlohmann::json::object();
      for (const auto& [k, x] : v["decoded"].items())
        want[k] = x.is_object() ? (x.contains("value") ? x["value"] : x["hex"]) : x;
      EXPECT_EQ(got, want) << v["id"];
    } else {
      EXPECT_EQ(got["error"], v["raises"]["type"]) << v["id"];
    }
  }
  fs::remove(enc);
  fs::remove(dec);
  const fs::path bad = temp("keepout_nxt_bad.jsonl");
  std::ofstream(bad) << R"({"command": "PLAYTONE", "args": {"frequency_hz": 440, "duration_ms": 500}})" "\n"
                     << R"({"command": "PLAYTONE", "args": {"frequency_hz": 440, "duration_ms": -1}})" "\n";
  const Result rb = keepout("nxt encode < " + bad.string());
  EXPECT_EQ(rb.code, 2);
  EXPECT_THAT(rb.out, HasSubstr("06008003b801f401"));
  EXPECT_THAT(rb.out, HasSubstr("stdin:2: args.duration_ms: ushort format requires 0 <= number <= 65535"));
  fs::remove(bad);
}

}  // namespace

namespace {

// keepout ssl encode/decode on the vectors file's own lines (extra keys such
// as id and note are ignored): the same bytes, the same fields, and a bad
// line is that line's error, the stream going on
TEST(Cli, SslEncodeAndDecodeTheVectors) {
  std::ifstream in(std::string(KEEPOUT_SOURCE_DIR) + "/tests/data/robot_protocol_vectors.json");
  ASSERT_TRUE(in) << "tests/data/robot_protocol_vectors.json not found in the checkout";
  const auto all = nlohmann::ordered_json::parse(in);
  const fs::path lines = temp("keepout_ssl_vectors.jsonl");
  std::vector<nlohmann::ordered_json> vs;
  {
    std::ofstream out(lines);
    for (const char* group : {"ssl_vision", "grsim"})
      for (const auto& v : all[group]["vectors"]) {
        out << v.dump() << "\n";
        vs.push_back(v);
      }
    out << R"({"message": "grSim_Packet", "hex": "0a00"})" "\n"
        << R"({"message": "SSL_WrapperPacket", "fields": {"detection": {"frame_number": -1}}})" "\n";
  }
  ASSERT_EQ(vs.size(), 26u);
  const Result re = keepout("ssl encode < " + lines.string(), false);
  EXPECT_EQ(re.code, 2);  // the two bad lines
  std::istringstream el(re.out);
  std::string line;
  for (const auto& v : vs) {
    ASSERT_TRUE(std::getline(el, line));
    EXPECT_EQ(line, v["hex"].get<std::string>()) << v["id"];
  }
  EXPECT_THAT(re.out, HasSubstr(R"({"error":"bad input","line":27,"field":"fields","message":"missing; expected the message's fields as an object"})"));
  EXPECT_THAT(re.out, HasSubstr(R"("line":28,"field":"fields.detection.frame_number","message":"-1 is out of the field's range [0, 4294967295]")"));
  const Result rd = keepout("ssl decode < " + lines.string(), false);
  EXPECT_EQ(rd.code, 2);
  std::istringstream dl(rd.out);
  for (const auto& v : vs) {
    ASSERT_TRUE(std::getline(dl, line));
    EXPECT_EQ(line, nlohmann::ordered_json({{"fields", v["fields"]}}).dump()) << v["id"];
  }
  EXPECT_THAT(rd.out, HasSubstr(R"("line":27,"field":"hex","message":"grSim_Packet: required fields missing: commands.timestamp, commands.isteamyellow")"));
  EXPECT_THAT(rd.out, HasSubstr(R"("line":28,"field":"hex","message":"missing; expected the datagram's bytes as a hex string")"));
  // and on standard error, where a person reads them
  EXPECT_THAT(keepout("ssl decode < " + lines.string()).out,
              HasSubstr("keepout: ssl decode: stdin:28: hex: missing; expected the datagram's bytes as a hex string"));
  fs::remove(lines);
}

}  // namespace
