// The second robot back end: RoboCup Small Size League rigs. SSL-Vision (or
// grSim) publishes SSL_WrapperPacket detections over UDP; grSim (or a team's
// radio base) takes grSim_Packet velocity commands and, on grSim,
// replacements that place robots and the ball. This header has the packets as
// plain structs in keepout's units (mm, mm/s, rad; the wire's m and degrees
// are converted inside), UDP sockets (unicast and multicast), and a simulated
// SSL world that stands in for grSim in tests. The robot loop's SSL rig is in
// src/loop/ssl_rig.cc; docs/ROBOTS.md.
#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "keepout/geom.h"
#include "keepout/names.h"

namespace keepout::ssl {

enum class Team : std::uint8_t { kYellow, kBlue };
inline constexpr Name<Team> kTeamNames[] = {{"yellow", Team::kYellow}, {"blue", Team::kBlue}};
std::string_view to_string(Team t);

// bytes that are not the message they should be
class ProtocolError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// --- SSL-Vision: SSL_WrapperPacket ---------------------------------------------

// in the field's frame: origin at the centre, x along the field's length, mm
struct RobotSeen {
  Team team = Team::kYellow;
  int id = 0;
  Vec2 pos;
  std::optional<double> orientation;  // rad
  double confidence = 1.0;
};

struct DetectionFrame {
  std::uint32_t frame_number = 0;
  std::uint32_t camera_id = 0;
  double t_capture = 0.0, t_sent = 0.0;  // s (the sender's clock)
  std::vector<RobotSeen> robots;
  std::vector<Vec2> balls;
};

// the playing field's size and the boundary around it (mm)
struct FieldSize {
  double length = 0.0, width = 0.0, boundary = 0.0;
};

struct VisionPacket {
  std::optional<DetectionFrame> detection;
  std::optional<FieldSize> field;
};

VisionPacket parse_vision(std::string_view datagram);
std::string serialize(const VisionPacket& p);

// --- grSim: grSim_Packet ---------------------------------------------------------

// a holonomic robot's velocity in its own frame: tangent is forward (along
// its orientation), normal to its left; mm/s and rad/s
struct RobotCommand {
  int id = 0;
  double tangent = 0.0, normal = 0.0, angular = 0.0;
};

// a robot put somewhere by grSim (field frame, mm, rad)
struct Placement {
  Team team = Team::kYellow;
  int id = 0;
  Vec2 pos;
  double orientation = 0.0;
};

struct GrSimPacket {
  std::optional<Team> team;  // set: `commands` are for this team's robots
  double timestamp = 0.0;
  std::vector<RobotCommand> commands;
  std::vector<Placement> placements;
  std::optional<Vec2> ball;  // placed at rest
};

GrSimPacket parse_grsim(std::string_view datagram);
std::string serialize(const GrSimPacket& p);

// --- the league's simulation protocol (grSim, ER-Force's simulator) -----------------

// the default ports of a simulator that speaks it
inline constexpr int kSimulationControlPort = 10300, kBlueControlPort = 10301, kYellowControlPort = 10302;

// RobotControl: local velocities (RobotCommand's tangent is `forward`, normal
// `left`) for robots of the team whose control port it is sent to
struct RobotControl {
  std::vector<RobotCommand> commands;
};
// a simulator's error, as its responses carry them
struct SimulatorError {
  std::string code, message;
};
// RobotControlResponse: the simulator's answer on a team's control port
struct RobotFeedback {
  Team team = Team::kYellow;
  int id = 0;
  std::optional<bool> ball_contact;  // dribbler_ball_contact
};
struct RobotControlResponse {
  std::vector<SimulatorError> errors;
  std::vector<RobotFeedback> feedback;
};
// SimulatorCommand's control: robots teleported (at rest) and the ball
struct SimulatorCommand {
  std::vector<Placement> teleports;
  std::optional<Vec2> ball;  // at rest
};
struct SimulatorResponse {
  std::vector<SimulatorError> errors;
};

RobotControl parse_robot_control(std::string_view datagram);
RobotControlResponse parse_robot_control_response(std::string_view datagram);
SimulatorCommand parse_simulator_command(std::string_view datagram);
SimulatorResponse parse_simulator_response(std::string_view datagram);
std::string serialize(const RobotControl& p);
std::string serialize(const RobotControlResponse& p);
std::string serialize(const SimulatorCommand& p);
std::string serialize(const SimulatorResponse& p);

// --- UDP ------------------------------------------------------------------------

// "HOST:PORT": an IPv4 address (a multicast group such as 224.5.23.2, or a
// unicast one) and a port (0: any free one, for a socket that listens)
struct Endpoint {
  std::string host;
  int port = 0;
  std::string str() const;
  bool multicast() const;
  bool operator==(const Endpoint&) const = default;
};
// throws std::invalid_argument saying what is wrong
Endpoint parse_endpoint(std::string_view text);

// Owns one UDP socket (closed with it; movable, not copyable); one thread a socket
class UdpSocket {
 public:
  // a socket for sending only
  UdpSocket();
  // listening at `at`; a multicast group is joined on the interface with
  // address `interface` (empty: the system's choice). Throws
  // std::runtime_error naming the endpoint and the system's reason
  explicit UdpSocket(const Endpoint& at, const std::string& interface = "");
  ~UdpSocket();
  UdpSocket(UdpSocket&& o) noexcept;
  UdpSocket& operator=(UdpSocket&& o) noexcept;
  UdpSocket(const UdpSocket&) = delete;
  UdpSocket& operator=(const UdpSocket&) = delete;

  void send(const Endpoint& to, std::string_view bytes);
  // the next datagram, or nullopt when none came within `timeout`
  std::optional<std::string> receive(std::chrono::milliseconds timeout);
  // the next datagram into `into` (its storage reused: nothing allocated once
  // it has grown) and who sent it into `from`; false when none came within `timeout`
  bool receive(std::string& into, Endpoint& from, std::chrono::milliseconds timeout);
  // the port it listens on (the one chosen, for port 0)
  int port() const;

 private:
  int fd_ = -1;
  std::string name_;
  std::vector<char> buf_;  // what a datagram is received into (kMaxDatagram, from the first receive on)
};

// --- a simulated SSL world, standing in for grSim --------------------------------

struct SimWorldConfig {
  // the field (division B): 9 x 6 m inside a 300 mm boundary
  double field_length_mm = 9000.0, field_width_mm = 6000.0, boundary_mm = 300.0;
  int robots_per_team = 11;             // as current grSim starts: ids 0..10 of each team on the field
  double robot_radius_mm = 90.0;
  double max_speed_mm_s = 2000.0;       // a robot's top speed
  double max_accel_mm_s2 = 4000.0;      // and acceleration
  double max_angular_rad_s = 8.0;
  double command_timeout_s = 0.25;      // a robot with no command this long stops
  int cameras = 4;                      // each sees a quarter of the field (and a margin beyond)
  double camera_overlap_mm = 300.0;
  double frame_rate_hz = 60.0;          // each camera's
  double noise_mm = 3.0;                // σ of a detection's position
  double noise_rad = 0.02;              // σ of its orientation
  double miss_rate = 0.03;              // chance that a robot in view is missed in a frame
  double geometry_period_s = 1.0;       // a geometry packet this often (and in the first frame)
  double time_scale = 1.0;              // simulated seconds per wall-clock second (tests run faster)
  std::uint64_t seed = 1;
};
// throws InvalidConfig naming the key as this struct names it (field_length_mm; robots.toml
// reads it as ssl_sim.field_length_mm) and the rule it breaks
void validate(const SimWorldConfig& c);

// A thread that moves holonomic robots by the grSim_Packet commands (or the
// league's simulation protocol's RobotControl) it receives (speed, acceleration and turn limits; robots push each other apart
// and stay inside the boundary), places robots and the ball by replacement,
// and sends SSL_WrapperPacket detections from each camera at its frame rate,
// with noise and missed detections, to `vision_to`. Times in the packets are
// simulated seconds from the start.
class SimWorld {
 public:
  struct Body {
    Team team = Team::kYellow;
    int id = 0;
    Vec2 pos, vel;          // mm, mm/s
    double orientation = 0.0, angular = 0.0;
    RobotCommand command;
    double command_t = -1e9;  // when the command came (simulated s)
  };

  // commands_at: where to listen for grSim_Packets (port 0: any free one)
  SimWorld(const SimWorldConfig& c, const Endpoint& vision_to, const Endpoint& commands_at = {"127.0.0.1", 0});
  ~SimWorld();
  SimWorld(const SimWorld&) = delete;
  SimWorld& operator=(const SimWorld&) = delete;

  Endpoint commands_endpoint() const;
  // the league's simulation protocol, on loopback at ports of its own:
  // SimulatorCommand (teleports) and each team's RobotControl, each answered
  // to its sender (SimulatorResponse; RobotControlResponse with every
  // commanded robot's feedback, or the error of a command it cannot read)
  Endpoint simulation_endpoint() const;
  Endpoint control_endpoint(Team team) const;
  // the true state, for tests and measurements
  std::vector<Body> bodies() const;
  double time() const;
  long packets_received() const { return received_.load(); }

 private:
  void serve();
  void answer_simulation();
  void apply(const GrSimPacket& p);
  void advance(double dt);
  std::string frame_for(int camera, std::uint32_t number);

  SimWorldConfig c_;
  Endpoint vision_to_;
  UdpSocket in_, out_;
  UdpSocket simulation_, control_[2];  // the simulation protocol's ports: control, yellow's and blue's robots
  mutable std::mutex mu_;
  std::vector<Body> bodies_;
  std::optional<Vec2> ball_;
  double t_ = 0.0;
  Rng rng_;  // keepout's own generator: the same draws on every standard library
  std::atomic<long> received_{0};
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

// --- untrusted detections ---------------------------------------------------------

// Anything on the network can send to a vision port, so a detection is used
// only if it is plausible. A frame is used only if its t_capture is finite,
// after its camera's last frame, no more than late_s behind the session clock
// and no more than max_jump_s ahead of where the clock should be (the
// wall-clock time since the first frame, times time_scale; that expectation
// follows a sender whose clock runs fast, by at most 1% of the time, so no run
// of frames can drive the clock faster than the wall clock), and only if every
// robot in it is finite (position, orientation, confidence). Of a used frame,
// a robot off the field and its boundary (by more than margin_mm; before the
// first geometry packet, beyond 20 m) is left out. The rest is counted, never
// acted on, and the session clock never goes back. A sender whose clock
// jumped and stays jumped (a vision restart) is followed again after resync_s
// wall-clock seconds of frames consistent with each other, the session clock
// going on from where it should be, without a jump.
struct VisionGateConfig {
  double max_jump_s = 0.5;   // session seconds a frame may run ahead of the expected clock
  double late_s = 0.25;      // or lag behind it (another camera's frame, a little late)
  double time_scale = 1.0;   // session seconds per wall-clock second (the simulated world's time_scale)
  double resync_s = 1.0;     // wall-clock seconds of consistently jumped frames before the clock follows them
  double margin_mm = 500.0;  // beyond the field's boundary
  int max_cameras = 64;
};

// why input was not used: datagrams (another sender, a geometry packet that
// would move the field), frames, and robots left out of a used frame
enum class Refusal : std::uint8_t {
  kTimeNotFinite, kTimeBeforeCamera, kTimeJump, kTooManyCameras,
  kRobotNotFinite, kRobotOffField,
  kOtherSource, kUnknownCamera, kGeometryChanged, kRobotJump,
};
inline constexpr Name<Refusal> kRefusalNames[] = {
    {"t_capture not finite", Refusal::kTimeNotFinite},
    {"t_capture not after the camera's last frame", Refusal::kTimeBeforeCamera},
    {"t_capture far from the session clock", Refusal::kTimeJump},
    {"more cameras than max_cameras", Refusal::kTooManyCameras},
    {"a robot not finite", Refusal::kRobotNotFinite},
    {"robot off the field (left out)", Refusal::kRobotOffField},
    {"another sender than the vision source locked at calibration", Refusal::kOtherSource},
    {"a camera the vision source did not have at calibration", Refusal::kUnknownCamera},
    {"a geometry packet with another field after calibration (ssl.geometry = \"fixed\")", Refusal::kGeometryChanged},
    {"robot where it cannot have got to since its last detection (left out)", Refusal::kRobotJump}};
inline constexpr std::size_t kRefusals = std::size(kRefusalNames);
// the refusals that leave a robot out of a frame that is used; the others refuse a datagram or a frame whole
constexpr bool robot_left_out(Refusal r) { return r == Refusal::kRobotOffField || r == Refusal::kRobotJump; }

// What of SSL-Vision's input may be used (times, cameras, finite robots) and
// the session clock it gives; owns its counts; one thread (the rig's)
class VisionGate {
 public:
  explicit VisionGate(VisionGateConfig c = {}) : c_(c) {}

  // The vision source. Before lock_source any sender is read (pinned:
  // only senders on `pinned`'s host, and port if it has one). lock_source(S)
  // (calibration's geometry packet came from S) reads S alone from then on,
  // its clock anchored anew by its next frame; lock_cameras() then keeps
  // the cameras S sent frames from since. Every other sender's datagram is
  // refused (kOtherSource) before it is parsed, so it costs a receive: it
  // cannot move the clock or a track, and a flood of them is cheap. One
  // exception: S's host from a new port, once S has been quiet for resync_s
  // wall seconds, is S restarted (SSL-Vision, grSim), and is followed.
  // wall_s: the monotonic wall clock admit takes
  void pin(std::optional<Endpoint> pinned) { pinned_ = std::move(pinned); }
  bool admit_sender(const Endpoint& from, double wall_s);
  void lock_source(const Endpoint& source, double wall_s);
  void lock_cameras();
  const std::optional<Endpoint>& source() const { return source_; }
  const std::vector<std::uint32_t>& locked_cameras() const { return locked_cameras_; }
  long relocks() const { return relocks_; }
  // input refused outside admit (the rig's own checks: a geometry packet, a robot's jump)
  void count(Refusal r) { ++refused_[static_cast<std::size_t>(r)]; last_ = r; }

  // the frame's session time (seconds since the first frame used, never
  // less than the last) if it may be used, its unusable robots removed from
  // f.robots; nullopt (and why in last_refusal) if not. wall_s: a monotonic
  // wall clock, in seconds
  std::optional<double> admit(DetectionFrame& f, double wall_s, const std::optional<FieldSize>& field);
  // frames refused by reason, and robots left out (kRobotOffField), in
  // kRefusalNames' order; frames used; resyncs
  const std::array<long, kRefusals>& refused() const { return refused_; }
  long used() const { return used_; }
  long resyncs() const { return resyncs_; }
  long refused_total() const;
  Refusal last_refusal() const { return last_; }
  double clock() const { return t_; }  // the session time of the last frame used
  // the wall-clock expectation is set anew from the next frame that goes on
  // from the clock (its session time within late_s behind and max_jump_s
  // ahead of the last used): after a backlog was drained, whose first frame
  // came late. The sender's offset is kept, so a frame far from it (another
  // sender's, a forged one) cannot take the clock there: it is refused
  void reanchor() { reanchor_ = true; }

 private:
  std::optional<double> refuse(Refusal r);
  VisionGateConfig c_;
  std::optional<double> t0_;            // the sender's time of session time 0
  double t_ = 0.0;                      // the clock: the latest session time used
  double base_ = 0.0, nudged_ = 0.0;    // the wall time of session time 0, and when it last moved
  bool reanchor_ = false;               // reanchor(): base_ from the next frame that goes on from the clock
  std::vector<std::pair<std::uint32_t, double>> cameras_;  // each camera's last t_capture used
  std::optional<double> jumped_offset_; // a run of jumped frames: their sender time minus the clock's expectation
  double jumped_since_ = 0.0;           // ... since this wall time
  std::array<long, kRefusals> refused_{};
  long used_ = 0, resyncs_ = 0, relocks_ = 0;
  std::optional<Endpoint> pinned_, source_;
  double source_heard_ = 0.0;              // the wall time of the source's last datagram
  std::vector<std::uint32_t> locked_cameras_;  // lock_cameras(): the source's cameras (empty: not yet locked)
  bool cameras_locked_ = false;
  Refusal last_ = Refusal::kTimeNotFinite;
};

}  // namespace keepout::ssl
