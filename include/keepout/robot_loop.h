// The closed loop of the report's Fig. 3 (keepout robot): camera -> tracker
// -> the world state -> agents (learning online, or frozen checkpoints) ->
// actuation, trial after trial, with a log. Runs on real hardware (a camera,
// NXT bricks over Bluetooth) or, for tests and rehearsal, on stand-ins that
// speak the same bytes: the synthetic camera and simulated bricks on
// pseudo-terminals, in simulated time. docs/ROBOTS.md.
#pragma once

#include <atomic>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "keepout/experiment.h"
#include "keepout/robot.h"
#include "keepout/ssl.h"
#include "keepout/vision.h"

namespace keepout::robot {

struct RobotSpec {
  Role role = Role::kAttacker;
  int marker = 10;  // the nxt back end: its ArUco marker (-1: none given)
  // "/dev/rfcomm0" (a serial device), "bt:00:16:53:01:02:03" (RFCOMM), "sim"
  // (a simulated brick on a pseudo-terminal) or "none" (nothing drives it: a
  // still robot, a box with a marker)
  std::string brick = "sim";
  std::string agent = "heuristic";  // random, heuristic, grawolf, pg, sarsa, ckpt:PATH
  // the ssl back end: its team and SSL-Vision's id for it (-1: none given)
  ssl::Team team = ssl::Team::kYellow;
  int id = -1;
};

// how a robot's brick is reached, from RobotSpec::brick: "sim", "none",
// "bt:ADDRESS" or a serial device's path
enum class BrickLinkKind : std::uint8_t { kSimulated, kNone, kBluetooth, kSerial };
struct BrickLink {
  BrickLinkKind kind = BrickLinkKind::kSimulated;
  std::string address;  // the RFCOMM address (bt:), or the device's path
};
// throws std::invalid_argument for "bt:" without an address and for ""
BrickLink brick_link(std::string_view brick);

// how the robots get to a trial's start: driven there, placed by a person
// who then presses Enter, or (grSim and the simulated SSL world) placed by
// replacement packets (session.reset)
enum class ResetMode : std::uint8_t { kDrive, kKey, kReplace };
inline constexpr Name<ResetMode> kResetModeNames[] = {
    {"drive", ResetMode::kDrive}, {"key", ResetMode::kKey}, {"replace", ResetMode::kReplace}};

// what the session sees and moves: an overhead camera and LEGO NXT bricks, or
// SSL-Vision detections and grSim-style velocity commands (session.backend)
enum class Backend : std::uint8_t { kNxt, kSsl };
inline constexpr Name<Backend> kBackendNames[] = {{"nxt", Backend::kNxt}, {"ssl", Backend::kSsl}};

// the SSL back end's world: grSim (commands and replacements), real robots
// behind a radio base that reads grSim_Packets (commands only), or keepout's
// simulated SSL world, started by the session on loopback
enum class SslWorld : std::uint8_t { kGrSim, kReal, kSimulated };
inline constexpr Name<SslWorld> kSslWorldNames[] = {
    {"grsim", SslWorld::kGrSim}, {"real", SslWorld::kReal}, {"simulated", SslWorld::kSimulated}};

// robots on the field that are not in the session: left alone, or moved off
// the arena by replacement at the start (grSim, simulated)
enum class OtherRobots : std::uint8_t { kIgnore, kRemove };
inline constexpr Name<OtherRobots> kOtherRobotsNames[] = {{"ignore", OtherRobots::kIgnore},
                                                          {"remove", OtherRobots::kRemove}};

// the field's geometry after calibration: fixed (a geometry packet with
// another field is refused and counted) or follow (the latest plausible one)
enum class GeometryMode : std::uint8_t { kFixed, kFollow };
inline constexpr Name<GeometryMode> kGeometryModeNames[] = {{"fixed", GeometryMode::kFixed},
                                                            {"follow", GeometryMode::kFollow}};

// the commands' protocol: grSim's grSim_Packet (commands and replacements on
// one port), or the league's simulation protocol (RobotControl with local
// velocities to each team's control port, teleports on the simulation-control port)
enum class CommandsProtocol : std::uint8_t { kGrSim, kSimulation };
inline constexpr Name<CommandsProtocol> kCommandsProtocolNames[] = {{"grsim", CommandsProtocol::kGrSim},
                                                                    {"simulation", CommandsProtocol::kSimulation}};

struct SslSessionConfig {
  SslWorld world = SslWorld::kGrSim;
  std::string vision = "224.5.23.2:10020";   // where detections arrive: SSL-Vision's multicast group, or unicast
  std::string interface;                     // multicast: the address of the interface to join on (empty: any)
  // the vision source: "" (whoever sent calibration's geometry packet), a
  // HOST (that host only) or HOST:PORT (that sender only)
  std::string vision_sender;
  GeometryMode geometry = GeometryMode::kFixed;
  std::string commands = "127.0.0.1:20011";  // where grSim_Packets go: grSim's command port
  CommandsProtocol commands_protocol = CommandsProtocol::kGrSim;
  // commands_protocol = "simulation": the simulator's simulation-control port
  // (teleports) and each team's robot-control port
  std::string simulation_control = "127.0.0.1:10300";
  std::string blue_control = "127.0.0.1:10301";
  std::string yellow_control = "127.0.0.1:10302";
  // the field point (mm, SSL-Vision's frame: origin at the centre) of the
  // arena's corner (0, 0); empty: the arena centred on the field
  std::vector<Vec2> arena_origin_mm;
  OtherRobots others = OtherRobots::kIgnore;
  double command_rate_hz = 60.0;   // command packets a second of session time
  double max_turn_rad_s = 4.0;     // the turn towards the ball
  // a command's velocity in the frame the robot will have half way to the
  // next command (it turns meanwhile); false: in its frame when sent
  bool turn_compensation = true;
  double quiet_timeout_s = 3.0;    // wall-clock seconds without a datagram: the source has ended
  double geometry_timeout_s = 5.0; // wall-clock seconds to wait for the first geometry packet
  ssl::SimWorldConfig sim;         // world = "simulated"
};

struct SessionConfig {
  Config game;                       // the game, its learners and its seed
  std::vector<RobotSpec> robots;     // attackers first, as in the game
  Backend backend = Backend::kNxt;
  SslSessionConfig ssl;              // backend = "ssl"
  // camera
  std::string source = "synthetic";  // a camera index, a video file, a folder of images, or "synthetic"
  double fps = 25.0;
  vision::CameraConfig camera;       // the synthetic camera
  // calibration: the four corner markers at these field points, or the
  // field's corners (0,0), (W,0), (W,H), (0,H) at these pixels
  std::array<int, 4> corner_markers = {0, 1, 2, 3};
  std::vector<Vec2> corner_positions_mm;  // empty: just outside the field's corners
  std::vector<Vec2> pixel_corners;        // non-empty: use these instead of the markers
  vision::TrackerConfig tracker;
  DriveConfig drive;
  BrickOptions bricks;
  // the session
  int trials = 5;
  ResetMode reset = ResetMode::kDrive;
  bool learn = true;                 // learners learn online (checkpoints: only with learn)
  // the fastest the rig's robots may be driven; each role drives at the game's
  // top speed (attacker.max_speed_mm_s, defender.max_speed_mm_s), and a game
  // faster than this is refused
  double max_speed_mm_s = 300.0;
  double lost_timeout_s = 3.0;       // a robot lost this long aborts the trial (not counted)
  double reset_timeout_s = 30.0;
  std::string log;                   // JSON lines, one per decision and one per trial; empty: none
  std::string save;                  // session.save: learners' checkpoints at the end; empty: none
  std::string source_name = "(built in code)";
  std::string game_file;             // robots.toml's game key: the game config file (empty: defaults)
};

// where the corner markers' centres are (configured, or just outside the
// field's corners), and the calibration from configured pixel corners
// (invalid when there are none: the markers are to be used)
std::array<Vec2, 4> corner_marker_positions(const SessionConfig& s);
vision::FieldCalibration pixel_calibration(const SessionConfig& s);

// reads robots.toml, then --set overrides: a key of robots.toml (docs/ROBOTS.md) or
// else of the game config. Errors are ConfigErrors naming file:line:col (or
// the --set) and the key, as the game config's are
SessionConfig read_session(const std::string& path, const std::vector<std::string>& sets = {});
// throws InvalidConfig naming the key (read_session turns it into its place);
// the [[robot]]s' agents are checked against the session's game as
// make_match_agents builds them (check_match_agents), checkpoints read
void validate_session(const SessionConfig& s);
// ssl.vision_sender as an endpoint (port 0: any port of the host), or nullopt
// when empty; throws std::invalid_argument for text that is neither HOST nor HOST:PORT
std::optional<ssl::Endpoint> vision_sender(const SslSessionConfig& ssl);
// every key of robots.toml with its effective value, as TOML (keepout robot --dump)
std::string dump_session(const SessionConfig& s);
// every dotted key robots.toml knows, in dump order
std::vector<std::string> session_keys();

// the session's game with its team sizes, the [[robot]]s' (attackers and
// defenders counted): the game the session plays, and the simulator beside it
Config session_game(const SessionConfig& cfg);


struct SessionTrial {
  Outcome outcome = Outcome::kRunning;
  double duration_s = 0.0;
  int decisions = 0;
  bool aborted = false;  // a robot was lost, the reset failed, or the camera's frames ended
  bool source_ended = false;  // aborted because the camera's frames ended: the session ends too
  std::string why;       // when aborted
};

struct SessionResult {
  std::vector<SessionTrial> trials;
  int attacker_wins = 0, defender_wins = 0, aborted = 0;
  // frames (nxt) or detection packets (ssl) processed per wall-clock second:
  // whether the loop keeps up with the camera (a rehearsal on a synthetic
  // camera runs as fast as it can)
  double frame_rate = 0.0;
  long telegrams = 0;       // sent to the bricks (nxt), or command and replacement packets (ssl)
  // decisions at which a reference robot was further than drive.leash_mm
  // from its robot and started again from it (a rig that cannot follow the
  // game's robots shows here)
  long guide_resets = 0;
  // on the simulated SSL world, where the truth is known: the tracks'
  // position and velocity errors (RMSE over every session robot at every detection packet)
  // and how old a detection is when the loop reads it (mean, wall-clock ms);
  // NaN elsewhere
  double tracking_rmse_mm = std::numeric_limits<double>::quiet_NaN();
  double velocity_rmse_mm_s = std::numeric_limits<double>::quiet_NaN();  // the tracks' velocity error, likewise
  double latency_ms = std::numeric_limits<double>::quiet_NaN();
  // ssl: detection frames refused as implausible (ssl::VisionGate: a time not
  // finite, out of its camera's order or far from the session clock; a robot
  // not finite), robots left out (off the field), and clock resyncs
  long vision_refused_frames = 0, vision_left_out_robots = 0, vision_resyncs = 0;
  // ssl.commands_protocol = "simulation": the robots' feedback the simulator
  // sent back (RobotControlResponse), and its errors (the last one's text)
  long simulator_feedback = 0, simulator_errors = 0;
  std::string simulator_error;
  // what the session could not do that it was asked to (write its log, save
  // its learners' checkpoints), with the system's reason; empty when it did
  // all. A log that cannot be written ends the session at once (the motors
  // stopped), keeping the trials played (in `trials`, and in the checkpoints)
  std::string failure;
};

// runs the session; `stop` set (by a signal) ends it at the next frame with
// every motor stopped; `on_frame` (may be empty) sees every frame with its
// overlay, for a window
SessionResult run_session(const SessionConfig& cfg, const std::atomic<bool>& stop,
                          const std::function<void(const cv::Mat&)>& on_frame = {});

}  // namespace keepout::robot
