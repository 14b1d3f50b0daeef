// robots.toml: the session of keepout robot (docs/ROBOTS.md lists every key).
// Read by the same machinery as the game config (src/config/keys.h): one
// list of keys behind the file, --set, --dump and the checks' file:line:col.
#include <cmath>
#include <filesystem>

#include <fmt/format.h>
#include <toml++/toml.h>

#include "keepout/robot_loop.h"
#include "config/keys.h"

namespace keepout::robot {

constexpr int kMaxSslId = 15;  // SSL-Vision's pattern ids

// the key machinery's hooks for the session's own types (found through this
// namespace): a duration in whole units, a list of points, four marker ids,
// the reset mode and the [[robot]] tables
template <class D>  // Millis or const Millis
struct Duration {
  D& value;
  std::int64_t ms_per_unit;  // 1: milliseconds, 1000: seconds
};
template <class V>  // std::vector<Vec2>, const or not
struct Points {
  V& value;
};
template <class A>  // std::array<int, 4>, const or not
struct MarkerIds {
  A& value;
};
// the wrappers of a field of a SessionConfig or a const one
template <class D>
Duration<D> duration(D& value, std::int64_t ms_per_unit) { return {value, ms_per_unit}; }
template <class V>
Points<V> points(V& value) { return {value}; }
template <class A>
MarkerIds<A> marker_ids(A& value) { return {value}; }

static std::span<const Name<ResetMode>> choices(ResetMode) { return kResetModeNames; }
static std::span<const Name<Backend>> choices(Backend) { return kBackendNames; }
static std::span<const Name<SslWorld>> choices(SslWorld) { return kSslWorldNames; }
static std::span<const Name<OtherRobots>> choices(OtherRobots) { return kOtherRobotsNames; }
static std::span<const Name<GeometryMode>> choices(GeometryMode) { return kGeometryModeNames; }
static std::span<const Name<CommandsProtocol>> choices(CommandsProtocol) { return kCommandsProtocolNames; }

template <class D>
static std::string format_value(const Duration<D>& d) {
  return fmt::format("{}", d.value.count() / d.ms_per_unit);
}
static void assign(const keys::Assign& to, Duration<Millis>& d) {
  auto i = to.node.as_integer();
  if (i == nullptr) to.fail("an integer");
  const std::int64_t most = 1'000'000'000 / d.ms_per_unit;  // 1e9 ms, in the key's unit
  if (i->get() < 0 || i->get() > most)
    to.fail_at(to.key, fmt::format("must be in [0, {}] (got {})", most, i->get()));
  d.value = Millis{i->get() * d.ms_per_unit};
}

template <class V>
static std::string format_value(const Points<V>& p) {
  std::string out = "[";
  for (const Vec2& v : p.value)
    out += fmt::format("{}[{}, {}]", out.size() > 1 ? ", " : "", keys::format_double(v.x), keys::format_double(v.y));
  return out + "]";
}
static void assign(const keys::Assign& to, Points<std::vector<Vec2>>& p) {
  auto a = to.node.as_array();
  if (a == nullptr) to.fail("an array of points [x, y]");
  std::vector<Vec2> out;
  for (const auto& x : *a) {
    auto q = x.as_array();
    Vec2 v;
    if (q == nullptr || q->size() != 2 || !keys::Assign::number(*q->get(0), v.x) ||
        !keys::Assign::number(*q->get(1), v.y))
      to.fail("an array of points [x, y]");
    out.push_back(v);
  }
  p.value = std::move(out);
}

template <class A>
static std::string format_value(const MarkerIds<A>& m) {
  return fmt::format("[{}, {}, {}, {}]", m.value[0], m.value[1], m.value[2], m.value[3]);
}
static void assign(const keys::Assign& to, MarkerIds<std::array<int, 4>>& m) {
  auto a = to.node.as_array();
  if (a == nullptr || a->size() != 4) to.fail("4 marker ids");
  for (std::size_t i = 0; i < 4; ++i) {
    auto id = a->get(i)->as_integer();
    if (id == nullptr || id->get() < 0 || id->get() > vision::kMaxMarkerId)
      to.fail(fmt::format("4 marker ids of the 4x4 dictionary, 0..{}", vision::kMaxMarkerId));
    m.value[i] = static_cast<int>(id->get());
  }
}

static std::string format_value(const std::vector<RobotSpec>& robots) {
  std::string out = "[";
  for (const RobotSpec& r : robots)
    out += fmt::format("{}{{role = \"{}\", marker = {}, brick = {}, agent = {}, team = \"{}\", id = {}}}",
                       out.size() > 1 ? ", " : "", name_in(kRoleNames, r.role), r.marker, keys::quote_toml(r.brick),
                       keys::quote_toml(r.agent), ssl::to_string(r.team), r.id);
  return out + "]";
}
static void assign(const keys::Assign& to, std::vector<RobotSpec>& robots) {
  auto a = to.node.as_array();
  if (a == nullptr) to.fail("[[robot]] tables");
  static constexpr std::string_view kKeys[] = {"role", "marker", "brick", "agent", "team", "id"};
  std::vector<RobotSpec> out;
  for (std::size_t i = 0; i < a->size(); ++i) {
    keys::Entry e(to, i, "a [[robot]]");
    e.only(kKeys);
    RobotSpec r;
    r.marker = -1;  // the back end says which of marker and id it needs (validate_session)
    {
      const keys::Assign v = e.value("role", "\"attacker\" or \"defender\"");
      const auto s = v.node.as_string();
      const auto role = s ? value_in(kRoleNames, s->get()) : std::nullopt;
      if (!role) v.fail("\"attacker\" or \"defender\"");
      r.role = *role;
    }
    if (e.has("marker")) {
      const keys::Assign v = e.value("marker", "");
      v(r.marker);
      if (r.marker < -1 || r.marker > vision::kMaxMarkerId)
        v.fail(fmt::format("a marker id of the 4x4 dictionary, 0..{} (or -1: none)", vision::kMaxMarkerId));
    }
    if (e.has("brick")) e.value("brick", "")(r.brick);
    if (e.has("agent")) e.value("agent", "")(r.agent);
    // SSL teams by role unless given: attackers yellow, defenders blue
    r.team = r.role == Role::kAttacker ? ssl::Team::kYellow : ssl::Team::kBlue;
    if (e.has("team")) {
      const keys::Assign v = e.value("team", "");
      const auto s = v.node.as_string();
      const auto team = s ? value_in(ssl::kTeamNames, s->get()) : std::nullopt;
      if (!team) v.fail("\"yellow\" or \"blue\"");
      r.team = *team;
    }
    if (e.has("id")) {
      const keys::Assign v = e.value("id", "");
      v(r.id);
      if (r.id < -1 || r.id > kMaxSslId) v.fail(fmt::format("an SSL robot id, 0..{} (or -1: none)", kMaxSslId));
    }
    out.push_back(r);
  }
  robots = std::move(out);
}

namespace {

using keys::Key;

// The one list of robots.toml's keys. Top-level keys first (a dump is TOML).
template <class S, class F>
void visit_session(S& s, F&& f) {
  f(Key{"game", "the game config file, relative to this file (empty: the defaults)"}, s.game_file);
  f(Key{"robot", "[[robot]] tables, attackers first: role, agent (random, heuristic, grawolf, pg, sarsa, "
        "ckpt:PATH); nxt: marker (ArUco 4x4 id), brick (/dev/rfcomm0, bt:ADDRESS, sim or none); ssl: team "
        "(yellow, blue; by default attackers yellow) and id (SSL-Vision's, 0..15)"}, s.robots);
  f(Key{"camera.source", "a camera index, a video file, a folder of images, or synthetic"}, s.source);
  f(Key{"camera.fps", "frames a second of the video or image folder (a live camera sets its own)"}, s.fps);
  auto& cam = s.camera;
  f(Key{"camera.width_px", "the synthetic camera's image"}, cam.width_px);
  f(Key{"camera.height_px", ""}, cam.height_px);
  auto field_corners = points(cam.field_corners_px);
  f(Key{"camera.field_corners_px", "where the field's corners (0,0), (W,0), (W,H), (0,H) appear: 4 points or "
        "none (straight down)"}, field_corners);
  f(Key{"camera.marker_mm", "robot markers' side"}, cam.marker_mm);
  f(Key{"camera.corner_marker_mm", "calibration markers' side"}, cam.corner_marker_mm);
  f(Key{"camera.blur_px", "synthetic: Gaussian sigma (0: none)"}, cam.blur_px);
  f(Key{"camera.noise", "synthetic: sigma of per-pixel noise, grey levels"}, cam.noise);
  f(Key{"camera.lighting", "synthetic: brightness swings by up to this fraction"}, cam.lighting);
  f(Key{"camera.occlusion_rate", "synthetic: chance per marker per frame that a blob hides part of it"},
    cam.occlusion_rate);
  f(Key{"camera.seed", "synthetic: its noise and occlusions"}, cam.seed);
  auto corners = marker_ids(s.corner_markers);
  f(Key{"calibration.corner_markers", "the four corner markers' ids"}, corners);
  auto positions = points(s.corner_positions_mm);
  f(Key{"calibration.corner_positions_mm", "their centres on the field: 4 points, or none (just outside the "
        "corners)"}, positions);
  auto pixels = points(s.pixel_corners);
  f(Key{"calibration.pixel_corners", "the field's corners in pixels: 4 points instead of the markers, or none"},
    pixels);
  auto& trk = s.tracker;
  f(Key{"tracker.position_noise_mm", "sigma of a marker centre measurement"}, trk.position_noise_mm);
  f(Key{"tracker.accel_noise_mm_s2", "sigma of the unmodelled acceleration"}, trk.accel_noise_mm_s2);
  f(Key{"tracker.heading_smoothing", "(0, 1]: weight of a new heading measurement"}, trk.heading_smoothing);
  f(Key{"tracker.lost_after_s", "coasting longer than this: lost"}, trk.lost_after_s);
  auto& drv = s.drive;
  f(Key{"drive.wheel_base_mm", "between the wheels' contact points"}, drv.wheel_base_mm);
  f(Key{"drive.wheel_radius_mm", ""}, drv.wheel_radius_mm);
  f(Key{"drive.max_rpm", "a wheel's speed at power 100"}, drv.max_rpm);
  f(Key{"drive.left_port", "0 (A), 1 (B) or 2 (C)"}, drv.left_port);
  f(Key{"drive.right_port", ""}, drv.right_port);
  f(Key{"drive.reverse", "motors mounted backwards"}, drv.reverse);
  f(Key{"drive.turn_gain", "rad/s of turn per rad of heading error"}, drv.turn_gain);
  f(Key{"drive.slow_radius_mm", "closer than this the speed falls off linearly"}, drv.slow_radius_mm);
  f(Key{"drive.arrive_mm", "this close counts as there"}, drv.arrive_mm);
  f(Key{"drive.min_power", "below this a motor does not turn a loaded wheel"}, drv.min_power);
  f(Key{"drive.follow_gain", "in a trial: 1/s of speed per mm of distance from the reference robot"},
    drv.follow_gain);
  f(Key{"drive.lead_s", "in a trial: follow the reference robot this far ahead (the rig's delay)"}, drv.lead_s);
  f(Key{"drive.catch_up", "in a trial: a robot may drive up to this many times its role's top speed (within "
        "session.max_speed_mm_s) to catch up with its reference robot"}, drv.catch_up);
  f(Key{"drive.leash_mm", "in a trial: a reference robot this far from its robot at a decision starts again "
        "from it"}, drv.leash_mm);
  auto pace = duration(s.bricks.pace, 1);
  f(Key{"bricks.pace_ms", "wait this long after each reply (a real brick needs ~30)"}, pace);
  auto reply = duration(s.bricks.reply_timeout, 1);
  f(Key{"bricks.reply_timeout_ms", ""}, reply);
  f(Key{"bricks.retries", "reconnect and resend this many times"}, s.bricks.retries);
  auto keep_alive = duration(s.bricks.keep_alive, 1000);
  f(Key{"bricks.keep_alive_s", "send KEEPALIVE after this long without a word"}, keep_alive);
  f(Key{"session.trials", "trials this session"}, s.trials);
  f(Key{"session.reset", "drive (the robots drive to the next start), key (placed by hand, then Enter) or "
        "replace (ssl on grSim or simulated: placed by replacement packets)"}, s.reset);
  f(Key{"session.learn", "learners learn online"}, s.learn);
  f(Key{"session.max_speed_mm_s", "the fastest the rig's robots may drive: a game whose roles are faster is refused"}, s.max_speed_mm_s);
  f(Key{"session.lost_timeout_s", "a robot lost this long aborts the trial (not counted)"}, s.lost_timeout_s);
  f(Key{"session.reset_timeout_s", "driving to a start takes at most this long"}, s.reset_timeout_s);
  f(Key{"session.log", "JSON lines, one a decision and one a trial (empty: none)"}, s.log);
  f(Key{"session.save", "a folder for the learners' checkpoints at the end (empty: none)"}, s.save);
  f(Key{"session.backend", "nxt (an overhead camera and NXT bricks) or ssl (SSL-Vision and grSim)"}, s.backend);
  auto& ssl = s.ssl;
  f(Key{"ssl.world", "grsim, real (robots behind a radio base that reads grSim packets: no replacement) or "
        "simulated (keepout's stand-in for grSim, on loopback)"}, ssl.world);
  f(Key{"ssl.vision", "where detections arrive: SSL-Vision's multicast group 224.5.23.2:10006 (grSim's: "
        "10020), or a unicast HOST:PORT to listen on"}, ssl.vision);
  f(Key{"ssl.interface", "multicast: the address of the interface to join the group on (empty: any)"}, ssl.interface);
  f(Key{"ssl.vision_sender", "the vision source: empty (whoever sends calibration's geometry packet), HOST or "
        "HOST:PORT; any other sender's datagrams are refused"}, ssl.vision_sender);
  f(Key{"ssl.geometry", "after calibration: fixed (a geometry packet with another field is refused) or follow"},
    ssl.geometry);
  f(Key{"ssl.commands", "where grSim_Packets go: grSim's command port"}, ssl.commands);
  f(Key{"ssl.commands_protocol", "grsim (grSim_Packet to ssl.commands) or simulation (the league's simulation "
        "protocol: RobotControl to each team's control port, teleports to the simulation-control port)"},
    ssl.commands_protocol);
  f(Key{"ssl.simulation_control", "simulation protocol: the simulator's simulation-control port (teleports)"},
    ssl.simulation_control);
  f(Key{"ssl.blue_control", "simulation protocol: the blue team's robot-control port"}, ssl.blue_control);
  f(Key{"ssl.yellow_control", "simulation protocol: the yellow team's robot-control port"}, ssl.yellow_control);
  auto origin = points(ssl.arena_origin_mm);
  f(Key{"ssl.arena_origin_mm", "the field point (mm, SSL-Vision's frame) of the arena's corner (0, 0): 1 point, "
        "or none (the arena centred on the field)"}, origin);
  f(Key{"ssl.others", "robots on the field not in the session: ignore, or remove (moved off the arena by "
        "replacement)"}, ssl.others);
  f(Key{"ssl.command_rate_hz", "command packets a second of session time"}, ssl.command_rate_hz);
  f(Key{"ssl.max_turn_rad_s", "the robots turn to face the ball at up to this"}, ssl.max_turn_rad_s);
  f(Key{"ssl.turn_compensation", "a command's velocity in the frame a turning robot has half way to the next "
        "command (false: its frame when sent)"}, ssl.turn_compensation);
  f(Key{"ssl.quiet_timeout_s", "wall-clock seconds without a datagram: the source has ended"}, ssl.quiet_timeout_s);
  f(Key{"ssl.geometry_timeout_s", "wall-clock seconds to wait for the field's geometry packet"},
    ssl.geometry_timeout_s);
  auto& w = ssl.sim;
  f(Key{"ssl_sim.time_scale", "simulated seconds per wall-clock second"}, w.time_scale);
  f(Key{"ssl_sim.field_length_mm", "the field inside its boundary"}, w.field_length_mm);
  f(Key{"ssl_sim.field_width_mm", ""}, w.field_width_mm);
  f(Key{"ssl_sim.boundary_mm", ""}, w.boundary_mm);
  f(Key{"ssl_sim.robots_per_team", "robots of each team on the field, ids 0.. (current grSim starts with 11)"},
    w.robots_per_team);
  f(Key{"ssl_sim.robot_radius_mm", ""}, w.robot_radius_mm);
  f(Key{"ssl_sim.max_speed_mm_s", "a robot's top speed"}, w.max_speed_mm_s);
  f(Key{"ssl_sim.max_accel_mm_s2", "and acceleration"}, w.max_accel_mm_s2);
  f(Key{"ssl_sim.max_angular_rad_s", ""}, w.max_angular_rad_s);
  f(Key{"ssl_sim.command_timeout_s", "a robot without a command this long stops"}, w.command_timeout_s);
  f(Key{"ssl_sim.cameras", "1, 2 or 4, each seeing its part of the field"}, w.cameras);
  f(Key{"ssl_sim.camera_overlap_mm", "how far a camera sees past its part"}, w.camera_overlap_mm);
  f(Key{"ssl_sim.frame_rate_hz", "each camera's"}, w.frame_rate_hz);
  f(Key{"ssl_sim.noise_mm", "sigma of a detection's position"}, w.noise_mm);
  f(Key{"ssl_sim.noise_rad", "sigma of its orientation"}, w.noise_rad);
  f(Key{"ssl_sim.miss_rate", "chance that a robot in view is missed in a frame"}, w.miss_rate);
  f(Key{"ssl_sim.geometry_period_s", "a geometry packet this often"}, w.geometry_period_s);
  f(Key{"ssl_sim.seed", "its noise and misses"}, w.seed);
}

struct SessionKeys {
  template <class S, class F>
  void operator()(S& s, F&& f) const { visit_session(s, f); }
};
const auto& key_list() { return keys::list_of<SessionConfig, SessionKeys>(); }

}  // namespace

BrickLink brick_link(std::string_view brick) {
  if (brick == "sim") return {BrickLinkKind::kSimulated, {}};
  if (brick == "none") return {BrickLinkKind::kNone, {}};
  if (brick.starts_with("bt:")) {
    if (brick.size() == 3) throw std::invalid_argument("bt: needs the brick's Bluetooth address, bt:00:16:53:01:02:03");
    return {BrickLinkKind::kBluetooth, std::string(brick.substr(3))};
  }
  if (brick.empty())
    throw std::invalid_argument("expected sim, none, bt:ADDRESS or a serial device (/dev/rfcomm0)");
  return {BrickLinkKind::kSerial, std::string(brick)};
}

// (no [[robot]] is allowed here: keepout track reads robots.toml for its
// calibration alone; run_session refuses a session without robots)
namespace {

// one car: NXT cars in a game of cars (robots.drive = "differential") are the
// game's car, which the reference robots drive and the policies learned in:
// the rig's drive.* keys must give the game's robots.* car (to half a percent,
// so that 160 rpm of a 28 mm wheel, 469.1 mm/s, is the game's 469)
void check_one_car(const SessionConfig& s, const SimConfig& sim) {
  if (s.backend != Backend::kNxt || sim.drive != DriveModel::kDifferential) return;
  const CarConfig rig = s.drive.car();
  const std::string game = s.game_file.empty() ? std::string("the game") : fmt::format("the game ({})", s.game_file);
  auto differ = [](double a, double b) { return !(std::abs(a - b) <= 0.005 * std::max(std::abs(a), std::abs(b))); };
  auto refuse = [&](const char* key, const std::string& rig_value, const char* game_key, double game_value) {
    throw InvalidConfig(key, fmt::format("{}, but {} has {} = {}: the rig's cars and the simulator's are one car "
                                         "(docs/ROBOTS.md); set the two alike",
                                         rig_value, game, game_key, game_value));
  };
  if (differ(rig.turn_gain_per_s, sim.car.turn_gain_per_s))
    refuse("drive.turn_gain", fmt::format("{} /s", s.drive.turn_gain), "robots.turn_gain_per_s",
           sim.car.turn_gain_per_s);
  if (differ(rig.wheel_base_mm, sim.car.wheel_base_mm))
    refuse("drive.wheel_base_mm", fmt::format("{} mm", s.drive.wheel_base_mm), "robots.wheel_base_mm",
           sim.car.wheel_base_mm);
  if (differ(rig.wheel_speed_mm_s, sim.car.wheel_speed_mm_s))
    refuse("drive.max_rpm",
           fmt::format("{} rpm of a {} mm wheel (drive.wheel_radius_mm) is {:.1f} mm/s", s.drive.max_rpm,
                       s.drive.wheel_radius_mm, rig.wheel_speed_mm_s),
           "robots.wheel_speed_mm_s", sim.car.wheel_speed_mm_s);
}

}  // namespace

std::optional<ssl::Endpoint> vision_sender(const SslSessionConfig& ssl) {
  if (ssl.vision_sender.empty()) return std::nullopt;
  if (ssl.vision_sender.find(':') != std::string::npos) return ssl::parse_endpoint(ssl.vision_sender);
  return ssl::parse_endpoint(ssl.vision_sender + ":0");
}

void validate_session(const SessionConfig& s) {
  auto fail = [](std::string key, std::string message) { throw InvalidConfig(std::move(key), std::move(message)); };
  bool defenders = false;
  for (std::size_t i = 0; i < s.robots.size(); ++i) {
    const RobotSpec& r = s.robots[i];
    if (r.role == Role::kDefender)
      defenders = true;
    else if (defenders)
      fail(fmt::format("robot[{}].role", i), "attackers come first, then defenders");
    if (s.backend == Backend::kSsl) {
      if (r.id < 0) fail(fmt::format("robot[{}].id", i), "the ssl back end needs each robot's SSL-Vision id, 0..15");
      for (std::size_t j = 0; j < i; ++j)
        if (s.robots[j].team == r.team && s.robots[j].id == r.id)
          fail(fmt::format("robot[{}].id", i),
               fmt::format("robot[{}] is also {} {}", j, ssl::to_string(r.team), r.id));
      continue;
    }
    if (r.marker < 0) fail(fmt::format("robot[{}].marker", i), "the nxt back end needs each robot's marker id");
    for (std::size_t j = 0; j < i; ++j)
      if (s.robots[j].marker == r.marker)
        fail(fmt::format("robot[{}].marker", i), fmt::format("robot[{}] has the same marker {}", j, r.marker));
    BrickLink link;
    try {
      link = brick_link(r.brick);
    } catch (const std::invalid_argument& e) {
      fail(fmt::format("robot[{}].brick", i), e.what());
    }
    if (link.kind != BrickLinkKind::kNone && (link.kind == BrickLinkKind::kSimulated) != (s.source == "synthetic"))
      fail(fmt::format("robot[{}].brick", i),
           fmt::format("\"{}\" with camera.source \"{}\": simulated bricks go with the synthetic camera, real bricks "
                       "with a real one",
                       r.brick, s.source));
    for (int c : s.corner_markers)
      if (c == r.marker && s.pixel_corners.empty())
        fail(fmt::format("robot[{}].marker", i), fmt::format("{} is a corner marker (calibration.corner_markers)", c));
  }
  const SslSessionConfig& ssl = s.ssl;
  for (const auto& [text, key] : {std::pair{&ssl.vision, "ssl.vision"}, {&ssl.commands, "ssl.commands"},
                                  {&ssl.simulation_control, "ssl.simulation_control"},
                                  {&ssl.blue_control, "ssl.blue_control"}, {&ssl.yellow_control, "ssl.yellow_control"}}) {
    try {
      (void)ssl::parse_endpoint(*text);
    } catch (const std::invalid_argument& e) {
      fail(key, e.what());
    }
  }
  if (!ssl.vision_sender.empty()) {
    try {
      (void)vision_sender(ssl);
    } catch (const std::invalid_argument& e) {
      fail("ssl.vision_sender", std::string(e.what()) + "; expected HOST or HOST:PORT, an IPv4 address");
    }
  }
  if (!ssl.interface.empty()) {
    try {
      (void)ssl::parse_endpoint(ssl.interface + ":0");
    } catch (const std::invalid_argument&) {
      fail("ssl.interface", fmt::format("\"{}\" is not an IPv4 address", ssl.interface));
    }
  }
  if (ssl.arena_origin_mm.size() > 1) fail("ssl.arena_origin_mm", "must be 1 point [x, y], or none");
  for (const auto& [v, key] : {std::pair{ssl.command_rate_hz, "ssl.command_rate_hz"},
                               {ssl.max_turn_rad_s, "ssl.max_turn_rad_s"},
                               {ssl.quiet_timeout_s, "ssl.quiet_timeout_s"},
                               {ssl.geometry_timeout_s, "ssl.geometry_timeout_s"}})
    if (!(v > 0) || !std::isfinite(v) || v > 1e6) fail(key, "must be a positive number (at most 1e6)");
  try {
    ssl::validate(ssl.sim);
  } catch (const InvalidConfig& e) {
    fail("ssl_sim." + e.key(), e.message());
  }
  if (s.reset == ResetMode::kReplace && (s.backend != Backend::kSsl || ssl.world == SslWorld::kReal))
    fail("session.reset", "replace needs backend = \"ssl\" with ssl.world = \"grsim\" or \"simulated\"");
  if (ssl.others == OtherRobots::kRemove && ssl.world == SslWorld::kReal)
    fail("ssl.others", "remove needs replacement packets: ssl.world = \"grsim\" or \"simulated\"");
  for (const auto& [points, key] : {std::pair{&s.camera.field_corners_px, "camera.field_corners_px"},
                                    {&s.corner_positions_mm, "calibration.corner_positions_mm"},
                                    {&s.pixel_corners, "calibration.pixel_corners"}})
    if (!points->empty() && points->size() != 4) fail(key, "must be 4 points [x, y], or none");
  if (!(s.fps > 0) || !std::isfinite(s.fps)) fail("camera.fps", "must be a positive number");
  if (s.camera.width_px < 16 || s.camera.height_px < 16 || s.camera.width_px > 8192 || s.camera.height_px > 8192)
    fail(s.camera.width_px < 16 || s.camera.width_px > 8192 ? "camera.width_px" : "camera.height_px",
         "must be in [16, 8192] pixels");
  if (s.trials < 1) fail("session.trials", "must be at least 1");
  for (const auto& [v, key] : {std::pair{s.max_speed_mm_s, "session.max_speed_mm_s"},
                               {s.lost_timeout_s, "session.lost_timeout_s"},
                               {s.reset_timeout_s, "session.reset_timeout_s"}})
    if (!(v > 0) || !std::isfinite(v)) fail(key, "must be a positive number");
  if (s.bricks.retries < 0) fail("bricks.retries", "must be 0 or more");
  if (s.bricks.reply_timeout.count() < 1) fail("bricks.reply_timeout_ms", "must be at least 1");
  if (s.bricks.keep_alive.count() < 1000) fail("bricks.keep_alive_s", "must be at least 1");
  validate(s.drive);
  vision::validate(s.tracker);
  // the agents, as the match builder builds them: names read against the
  // tables (no fresh learner is built), what it cannot honour refused, each
  // checkpoint loaded once to check it (its role, actions, inputs, settings)
  if (s.robots.empty()) return;
  const Config game = session_game(s);
  check_one_car(s, game.game.sim);
  std::vector<std::string> agents;
  for (const RobotSpec& r : s.robots) agents.push_back(r.agent);
  try {
    check_match_agents(game, agents, s.learn);
  } catch (const MatchError& e) {
    fail(e.robot() < 0 ? "robot" : fmt::format("robot[{}].agent", e.robot()), e.what());
  }
  for (std::size_t i = 0; i < s.robots.size(); ++i) {
    if (!agents[i].starts_with("ckpt:") || (i > 0 && agents[i] == agents[i - 1] && s.robots[i].role == s.robots[i - 1].role))
      continue;
    try {
      (void)load_agent(agents[i], s.robots[i].role, game, 0, s.learn);
    } catch (const std::exception& e) {
      fail(fmt::format("robot[{}].agent", i), e.what());
    }
  }
}

SessionConfig read_session(const std::string& file, const std::vector<std::string>& sets) {
  std::string bytes;
  try {
    bytes = read_input_file(file, "robots config file", kMaxConfigBytes);
  } catch (const std::runtime_error& e) {
    throw ConfigError(e.what());
  }
  toml::table root;
  try {
    root = toml::parse(bytes, file);
  } catch (const toml::parse_error& e) {
    const auto& b = e.source().begin;
    throw ConfigError(fmt::format("{}:{}:{}: TOML syntax error: {}", file, b.line, b.column, e.description()));
  }
  SessionConfig s;
  s.source_name = file;
  keys::Where where;
  key_list().read(root, "", file, s, where, [](const std::string&, const toml::node&) { return false; });
  // --set: a key of robots.toml, or else one of the game's
  std::vector<std::string> game_sets;
  for (const std::string& set : sets) {
    const std::string_view key = keys::trim(std::string_view(set).substr(0, set.find('=')));
    if (key_list().is_key(key) || key_list().is_section(keys::section_of(key)))
      key_list().set(set, s, where);
    else
      game_sets.push_back(set);
  }
  ConfigBuilder b;
  if (!s.game_file.empty()) {
    // a relative path is taken from the session file's folder
    std::filesystem::path g(s.game_file);
    if (g.is_relative()) g = std::filesystem::path(file).parent_path() / g;
    b.file(g.string());
  }
  for (const auto& set : game_sets) b.set(set);
  s.game = b.build();
  try {
    validate_session(s);  // after the game: the agents are checked against it
  } catch (const InvalidConfig& e) {
    key_list().fail_check(e, s, where, file);
  }
  return s;
}

std::string dump_session(const SessionConfig& s) {
  return "# keepout robot: every key of robots.toml with its effective value.\n"
         "# The game's keys: keepout config --dump (with --config set to the game file).\n\n" +
         key_list().dump(s);
}

std::vector<std::string> session_keys() { return key_list().paths(); }

}  // namespace keepout::robot
