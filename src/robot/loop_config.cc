// robots.toml: the session of keepout robot (docs/ROBOTS.md lists every key)
#include <filesystem>
#include <functional>
#include <map>

#include <fmt/format.h>
#include <toml++/toml.h>

#include "keepout/robot_loop.h"

namespace keepout::robot {

namespace {

std::string where(const std::string& file, const toml::node& n) {
  const auto& b = n.source().begin;
  return b.line == 0 ? file : fmt::format("{}:{}:{}", file, b.line, b.column);
}

[[noreturn]] void fail(const std::string& file, const toml::node& n, const std::string& key, const std::string& what) {
  throw ConfigError(fmt::format("{}: {}: {}", where(file, n), key, what));
}

double number(const std::string& file, const toml::node& n, const std::string& key) {
  if (auto f = n.as_floating_point()) return f->get();
  if (auto i = n.as_integer()) return static_cast<double>(i->get());
  fail(file, n, key, "expected a number");
}
int integer(const std::string& file, const toml::node& n, const std::string& key) {
  auto i = n.as_integer();
  if (!i || i->get() < -1000000000 || i->get() > 1000000000) fail(file, n, key, "expected an integer");
  return static_cast<int>(i->get());
}
bool boolean(const std::string& file, const toml::node& n, const std::string& key) {
  auto b = n.as_boolean();
  if (!b) fail(file, n, key, "expected true or false");
  return b->get();
}
std::string text(const std::string& file, const toml::node& n, const std::string& key) {
  auto s = n.as_string();
  if (!s) fail(file, n, key, "expected a string");
  return s->get();
}
std::vector<Vec2> points(const std::string& file, const toml::node& n, const std::string& key, std::size_t count) {
  auto a = n.as_array();
  if (!a || a->size() != count) fail(file, n, key, fmt::format("expected {} points [x, y]", count));
  std::vector<Vec2> out;
  for (std::size_t i = 0; i < a->size(); ++i) {
    auto p = a->get(i)->as_array();
    const std::string k = fmt::format("{}[{}]", key, i);
    if (!p || p->size() != 2) fail(file, *a->get(i), k, "expected a point [x, y]");
    out.push_back({number(file, *p->get(0), k), number(file, *p->get(1), k)});
  }
  return out;
}

using Setter = std::function<void(const toml::node&, const std::string& key)>;

void read_table(const std::string& file, const toml::table& t, const std::string& prefix,
                const std::map<std::string, Setter>& keys) {
  for (const auto& [k, v] : t) {
    const std::string key = prefix + std::string(k.str());
    auto it = keys.find(std::string(k.str()));
    if (it == keys.end()) {
      std::string known;
      for (const auto& [name, _] : keys) known += (known.empty() ? "" : ", ") + name;
      const std::string table = prefix.empty() ? std::string("the top level") : fmt::format("[{}]", std::string_view(prefix).substr(0, prefix.size() - 1));
      fail(file, v, key, fmt::format("unknown key; {} has {}", table, known));
    }
    it->second(v, key);
  }
}

}  // namespace

SessionConfig read_session(const std::string& file, const std::vector<std::string>& game_sets) {
  toml::table root;
  std::string bytes;
  try {
    bytes = read_input_file(file, "robots config file", kMaxConfigBytes);
  } catch (const std::runtime_error& e) {
    throw ConfigError(e.what());
  }
  try {
    root = toml::parse(bytes, file);
  } catch (const toml::parse_error& e) {
    const auto& b = e.source().begin;
    if (b.line == 0) throw ConfigError(fmt::format("{}: {}", file, e.description()));
    throw ConfigError(fmt::format("{}:{}:{}: {}", file, b.line, b.column, e.description()));
  }
  SessionConfig s;
  s.source_name = file;
  std::string game_file;
  auto table_of = [&](const toml::node& n, const std::string& key) -> const toml::table& {
    auto t = n.as_table();
    if (!t) fail(file, n, key, "expected a table");
    return *t;
  };
  auto& cam = s.camera;
  auto& trk = s.tracker;
  auto& drv = s.drive;
  std::map<std::string, Setter> top = {
      {"game", [&](const toml::node& n, const std::string& k) { game_file = text(file, n, k); }},
      {"camera",
       [&](const toml::node& n, const std::string& k) {
         read_table(file, table_of(n, k), "camera.",
                    {{"source", [&](auto& v, auto& kk) { s.source = text(file, v, kk); }},
                     {"fps", [&](auto& v, auto& kk) { s.fps = number(file, v, kk); }},
                     {"width_px", [&](auto& v, auto& kk) { cam.width_px = integer(file, v, kk); }},
                     {"height_px", [&](auto& v, auto& kk) { cam.height_px = integer(file, v, kk); }},
                     {"field_corners_px", [&](auto& v, auto& kk) { cam.field_corners_px = points(file, v, kk, 4); }},
                     {"marker_mm", [&](auto& v, auto& kk) { cam.marker_mm = number(file, v, kk); }},
                     {"corner_marker_mm", [&](auto& v, auto& kk) { cam.corner_marker_mm = number(file, v, kk); }},
                     {"blur_px", [&](auto& v, auto& kk) { cam.blur_px = number(file, v, kk); }},
                     {"noise", [&](auto& v, auto& kk) { cam.noise = number(file, v, kk); }},
                     {"lighting", [&](auto& v, auto& kk) { cam.lighting = number(file, v, kk); }},
                     {"occlusion_rate", [&](auto& v, auto& kk) { cam.occlusion_rate = number(file, v, kk); }},
                     {"seed", [&](auto& v, auto& kk) { cam.seed = static_cast<std::uint64_t>(integer(file, v, kk)); }}});
       }},
      {"calibration",
       [&](const toml::node& n, const std::string& k) {
         read_table(file, table_of(n, k), "calibration.",
                    {{"corner_markers",
                      [&](auto& v, auto& kk) {
                        auto a = v.as_array();
                        if (!a || a->size() != 4) fail(file, v, kk, "expected 4 marker ids");
                        for (std::size_t i = 0; i < 4; ++i) s.corner_markers[i] = integer(file, *a->get(i), kk);
                      }},
                     {"corner_positions_mm", [&](auto& v, auto& kk) { s.corner_positions_mm = points(file, v, kk, 4); }},
                     {"pixel_corners", [&](auto& v, auto& kk) { s.pixel_corners = points(file, v, kk, 4); }}});
       }},
      {"tracker",
       [&](const toml::node& n, const std::string& k) {
         read_table(file, table_of(n, k), "tracker.",
                    {{"position_noise_mm", [&](auto& v, auto& kk) { trk.position_noise_mm = number(file, v, kk); }},
                     {"accel_noise_mm_s2", [&](auto& v, auto& kk) { trk.accel_noise_mm_s2 = number(file, v, kk); }},
                     {"heading_smoothing", [&](auto& v, auto& kk) { trk.heading_smoothing = number(file, v, kk); }},
                     {"lost_after_s", [&](auto& v, auto& kk) { trk.lost_after_s = number(file, v, kk); }}});
       }},
      {"drive",
       [&](const toml::node& n, const std::string& k) {
         read_table(file, table_of(n, k), "drive.",
                    {{"wheel_base_mm", [&](auto& v, auto& kk) { drv.wheel_base_mm = number(file, v, kk); }},
                     {"wheel_radius_mm", [&](auto& v, auto& kk) { drv.wheel_radius_mm = number(file, v, kk); }},
                     {"max_rpm", [&](auto& v, auto& kk) { drv.max_rpm = number(file, v, kk); }},
                     {"left_port", [&](auto& v, auto& kk) { drv.left_port = integer(file, v, kk); }},
                     {"right_port", [&](auto& v, auto& kk) { drv.right_port = integer(file, v, kk); }},
                     {"reverse", [&](auto& v, auto& kk) { drv.reverse = boolean(file, v, kk); }},
                     {"turn_gain", [&](auto& v, auto& kk) { drv.turn_gain = number(file, v, kk); }},
                     {"slow_radius_mm", [&](auto& v, auto& kk) { drv.slow_radius_mm = number(file, v, kk); }},
                     {"arrive_mm", [&](auto& v, auto& kk) { drv.arrive_mm = number(file, v, kk); }},
                     {"min_power", [&](auto& v, auto& kk) { drv.min_power = integer(file, v, kk); }}});
       }},
      {"bricks",
       [&](const toml::node& n, const std::string& k) {
         read_table(file, table_of(n, k), "bricks.",
                    {{"pace_ms", [&](auto& v, auto& kk) { s.bricks.pace = Millis{integer(file, v, kk)}; }},
                     {"reply_timeout_ms", [&](auto& v, auto& kk) { s.bricks.reply_timeout = Millis{integer(file, v, kk)}; }},
                     {"retries", [&](auto& v, auto& kk) { s.bricks.retries = integer(file, v, kk); }},
                     {"keep_alive_s", [&](auto& v, auto& kk) { s.bricks.keep_alive = Millis{1000 * integer(file, v, kk)}; }}});
       }},
      {"session",
       [&](const toml::node& n, const std::string& k) {
         read_table(file, table_of(n, k), "session.",
                    {{"trials", [&](auto& v, auto& kk) { s.trials = integer(file, v, kk); }},
                     {"reset", [&](auto& v, auto& kk) {
                        const auto mode = value_in(kResetModeNames, text(file, v, kk));
                        if (!mode) fail(file, v, kk, "expected \"drive\" or \"key\"");
                        s.reset = *mode;
                      }},
                     {"learn", [&](auto& v, auto& kk) { s.learn = boolean(file, v, kk); }},
                     {"max_speed_mm_s", [&](auto& v, auto& kk) { s.max_speed_mm_s = number(file, v, kk); }},
                     {"lost_timeout_s", [&](auto& v, auto& kk) { s.lost_timeout_s = number(file, v, kk); }},
                     {"reset_timeout_s", [&](auto& v, auto& kk) { s.reset_timeout_s = number(file, v, kk); }},
                     {"log", [&](auto& v, auto& kk) { s.log = text(file, v, kk); }},
                     {"save", [&](auto& v, auto& kk) { s.save_dir = text(file, v, kk); }}});
       }},
      {"robot",
       [&](const toml::node& n, const std::string& k) {
         auto a = n.as_array();
         if (!a) fail(file, n, k, "expected [[robot]] tables");
         for (std::size_t i = 0; i < a->size(); ++i) {
           RobotSpec r;
           const std::string prefix = fmt::format("robot[{}].", i);
           bool has_role = false, has_marker = false;
           read_table(file, table_of(*a->get(i), prefix), prefix,
                      {{"role",
                        [&](auto& v, auto& kk) {
                          const std::string role = text(file, v, kk);
                          const auto parsed = value_in(kRoleNames, role);
                          if (!parsed) fail(file, v, kk, "expected \"attacker\" or \"defender\"");
                          r.role = *parsed;
                          has_role = true;
                        }},
                       {"marker",
                        [&](auto& v, auto& kk) {
                          r.marker = integer(file, v, kk);
                          if (r.marker < 0 || r.marker > vision::kMaxMarkerId)
                            fail(file, v, kk, fmt::format("expected a marker id of the 4x4 dictionary, 0..{}", vision::kMaxMarkerId));
                          has_marker = true;
                        }},
                       {"brick", [&](auto& v, auto& kk) { r.brick = text(file, v, kk); }},
                       {"agent", [&](auto& v, auto& kk) { r.agent = text(file, v, kk); }}});
           if (!has_role || !has_marker)
             fail(file, *a->get(i), prefix.substr(0, prefix.size() - 1), "needs role and marker");
           s.robots.push_back(r);
         }
       }},
  };
  read_table(file, root, "", top);
  ConfigBuilder b;
  if (!game_file.empty()) {
    // a relative path is taken from the session file's folder
    std::filesystem::path g(game_file);
    if (g.is_relative()) g = std::filesystem::path(file).parent_path() / g;
    b.file(g.string());
  }
  for (const auto& set : game_sets) b.set(set);
  s.game = b.build();
  return s;
}

}  // namespace keepout::robot
