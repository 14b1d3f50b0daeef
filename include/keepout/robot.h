// The Actuation Module of the report's Fig. 3: links to LEGO NXT bricks
// (Bluetooth RFCOMM or a serial device), a Brick that speaks the direct-command
// protocol over one with the pacing, time-outs, reconnects and keep-alives a
// real brick needs, the differential-drive controller that turns a navigation
// point into two motor powers, and a simulated brick on a pseudo-terminal that
// answers like a real one and drives a simulated robot. docs/ROBOTS.md.
#pragma once

#include <atomic>
#include <chrono>
#include <functional>
#include <memory>
#include <mutex>
#include <span>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "keepout/geom.h"
#include "keepout/sim.h"
#include "keepout/nxt.h"

namespace keepout::robot {

using Millis = std::chrono::milliseconds;

// the link failed or went quiet: the Brick reconnects on these
class LinkError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// a byte stream to one brick
class Link {
 public:
  virtual ~Link() = default;
  virtual void write(std::span<const std::uint8_t> bytes) = 0;
  // exactly out.size() bytes, or LinkError when `timeout` passes first
  virtual void read(std::span<std::uint8_t> out, Millis timeout) = 0;
  virtual std::string name() const = 0;
};

// a serial device (/dev/rfcomm0 bound with `rfcomm bind`, a USB adapter, a
// pseudo-terminal) put in raw mode, 8N1, no flow control
std::unique_ptr<Link> open_serial(const std::string& path);
// a Bluetooth RFCOMM socket to "00:16:53:xx:xx:xx" (the brick listens on
// channel 1); throws LinkError naming the address, or saying BlueZ was not
// found when keepout was built
std::unique_ptr<Link> open_rfcomm(const std::string& address, int channel = 1);
bool have_bluetooth();

struct BrickOptions {
  Millis reply_timeout{1000};
  // the brick drops a command that follows a reply too closely: wait this
  // long after each reply (and after each command that asks for none)
  Millis pace{30};
  int retries = 2;            // reconnect and resend this many times on a LinkError
  Millis keep_alive{60000};   // send KEEPALIVE when the brick was last spoken to longer ago
};

// One brick. Thread-compatible (one thread at a time). On destruction it stops
// every motor (best effort) before the link closes.
class Brick {
 public:
  using Connect = std::function<std::unique_ptr<Link>()>;
  Brick(Connect connect, BrickOptions options = {});
  ~Brick();
  Brick(const Brick&) = delete;
  Brick& operator=(const Brick&) = delete;

  // sends the command (with nxt-python's reply choice unless `reply` is given)
  // and, when a reply was asked for, returns its fields; throws
  // nxt::ProtocolError for an error reply and LinkError when every retry failed
  nxt::Values call(nxt::Command c, const nxt::Values& args = {});
  nxt::Values call(nxt::Command c, const nxt::Values& args, bool reply);

  // SETOUTPUTSTATE for one port (0 A, 1 B, 2 C, 0xff all): power -100..100,
  // motor on with speed regulation (power 0: brake)
  void set_power(int port, int power);
  // every motor off (coast), all ports
  void stop_motors();
  int battery_millivolts();
  // KEEPALIVE if the brick has not been spoken to for options.keep_alive
  void keep_alive_if_due();

  std::string name() const;
  int reconnects() const { return reconnects_; }
  // telegrams written to the link so far
  long telegrams() const { return telegrams_; }

 private:
  void ensure_link();
  void pace_wait();
  nxt::Bytes exchange(const nxt::Bytes& telegram, bool reply);

  Connect connect_;
  BrickOptions opt_;
  std::unique_ptr<Link> link_;
  std::chrono::steady_clock::time_point ready_at_{}, last_spoken_{};
  int reconnects_ = -1;  // the first connection is not a reconnect
  long telegrams_ = 0;
};

// --- the differential-drive controller --------------------------------------

struct Pose {
  Vec2 pos;             // mm
  double heading = 0;   // rad, counter-clockwise from +x
};

struct DriveConfig {
  double wheel_base_mm = 120.0;    // between the wheels' contact points
  double wheel_radius_mm = 28.0;   // the NXT kit's 56 mm wheel
  double max_rpm = 160.0;          // a wheel's speed at power 100 (a loaded NXT motor)
  int left_port = 1;               // B
  int right_port = 2;              // C
  bool reverse = false;            // motors mounted backwards: forward is negative power
  double turn_gain = 2.5;          // rad/s of turn per rad of heading error
  double slow_radius_mm = 150.0;   // closer than this the speed falls off linearly
  double arrive_mm = 20.0;         // this close counts as there: stop
  int min_power = 8;               // below this an NXT motor does not turn a loaded wheel
  // following a reference robot (the robot loop in a trial): the velocity
  // commanded is the reference's plus follow_gain times the position error,
  // and the reference is taken lead_s ahead of the measured time, for the
  // rig's delay from command to motion
  double follow_gain = 4.0;        // 1/s
  double lead_s = 0.03;
  // a reference robot further than this from its robot at a decision starts
  // again from the robot's measured state (it was pushed, held or lost)
  double leash_mm = 150.0;
  // a robot behind its reference, which drives at the role's top speed, must
  // be a little faster to catch it up: the velocity commanded may reach this
  // many times the role's top speed (never more than session.max_speed_mm_s)
  double catch_up = 1.25;

  double max_wheel_speed_mm_s() const;
  // the car these keys describe, as the simulator's model takes it (sim.h):
  // the wheels' top speed, the wheel base, the heading gain
  CarConfig car() const;
};
void validate(const DriveConfig& c);

struct WheelPowers {
  int left = 0, right = 0;  // -100..100
};

// the powers that take a robot at `pose` towards `point` at up to `max_speed`
// mm/s: turn on the spot when the point is well behind, otherwise drive an arc
// whose turn rate is proportional to the heading error
WheelPowers drive_to(const DriveConfig& c, const Pose& pose, Vec2 point, double max_speed_mm_s);
// the same idea for a holonomic robot (an SSL robot drives in any direction):
// its velocity in the field's frame towards `point`, at up to `max_speed`,
// slowing within slow_radius_mm and stopping within arrive_mm
Vec2 velocity_to(const DriveConfig& c, Vec2 pos, Vec2 point, double max_speed_mm_s);
// that velocity in the robot's own frame (tangent forward, normal to its
// left, mm/s) and a turn towards `face` at turn_gain (rad/s, at most max_turn)
struct HolonomicCommand {
  double tangent = 0.0, normal = 0.0, angular = 0.0;
};
HolonomicCommand holonomic_to(const DriveConfig& c, const Pose& pose, Vec2 point, Vec2 face, double max_speed_mm_s,
                              double max_turn_rad_s, double hold_s = 0.0);
// where the simulator's robot is now and how fast it moves: what a rig's robot
// follows in a trial, so that it drives as the game's robots do
// (docs/ROBOTS.md, "From the simulator to the robots")
struct Reference {
  Vec2 pos, vel;
};
// the velocity (field frame) that follows a reference from `pos`: its velocity
// plus drive.follow_gain times the position error, at most max_speed
Vec2 follow_velocity(const DriveConfig& c, Vec2 pos, const Reference& ref, double max_speed_mm_s);
// a velocity (field frame) on a differential drive, by the simulator's car
// (car_steer, car_wheel_limit: sim.h): turn towards it (on the spot when it
// is well behind), forward at its speed (at most the wheels') times the cosine
// of the heading error; standing still slower than kCarStandStillShare of the
// wheels' top speed
WheelPowers velocity_powers(const DriveConfig& c, const Pose& pose, Vec2 velocity);
// turning on the spot to face `point`, at turn_gain times the heading error
WheelPowers turn_powers(const DriveConfig& c, const Pose& pose, Vec2 point);
// a velocity (field frame) on a holonomic robot, in its own frame, turning to
// face `face`. The command holds for hold_s seconds (until the next one) while
// the robot turns at its `angular`: the velocity is given in the frame the
// robot has half way through (heading + angular hold_s / 2), so that a turning
// robot's mean velocity over the hold is the one asked, not one turned by the
// robot's own rotation (hold_s = 0: in its frame now)
HolonomicCommand holonomic_velocity(const DriveConfig& c, const Pose& pose, Vec2 velocity, Vec2 face,
                                    double max_turn_rad_s, double hold_s = 0.0);
// the game's walls, and for a defender the zone (unless the game lets it in),
// kept as the simulator keeps them, on a robot that cannot stop at once: the
// part of `velocity` towards each of them is cut to what lets a robot at `pos`
// stop there braking at `brake_mm_s2` after `delay_s` (the rig's delay). The
// simulator's robots stop dead at a wall or the zone; a rig's cannot.
Vec2 brake_for_rules(const SimConfig& game, Role role, Vec2 pos, Vec2 velocity, double brake_mm_s2, double delay_s);
// wheel speeds (mm/s) from powers, and the body's motion in dt seconds, by
// the simulator's car (car_of_wheels, car_move: sim.h)
void move(const DriveConfig& c, const WheelPowers& p, double dt_s, Pose& pose, Vec2* velocity = nullptr);

// --- a simulated brick ---------------------------------------------------------

// A brick's state and a differential-drive body on its two drive motors. It
// answers telegrams as the firmware does (status codes included: no program
// running, empty mailbox, bad port, unknown opcode, insane packet).
class SimBrick {
 public:
  SimBrick(DriveConfig drive, Pose start);

  // one telegram in (no prefix), its reply out (empty when none was asked for)
  nxt::Bytes handle(std::span<const std::uint8_t> telegram);
  // the motors turn and the body moves for dt seconds of simulated time
  void advance(double dt_s);

  Pose pose() const;
  Vec2 velocity() const;
  void place(const Pose& p);
  WheelPowers powers() const;
  int telegrams() const;
  // a program running on the brick (mailboxes work only then)
  void run_program(const std::string& name);

 private:
  struct Motor {
    int power = 0, mode = 0, regulation = 0, turn_ratio = 0, run_state = 0;
    std::int64_t tacho_limit = 0, tacho = 0, block = 0, rotation = 0;
    double angle_deg = 0;  // fractional degrees turned
  };
  int effective_power(const Motor& m) const;
  nxt::Values reply_fields(const nxt::Request& r, std::uint8_t& status);

  mutable std::mutex mu_;
  DriveConfig drive_;
  Pose pose_;
  Vec2 vel_;
  Motor motors_[3];
  int input_type_[4] = {}, input_mode_[4] = {};
  std::vector<std::string> mailbox_[20];
  std::string program_;
  int battery_mv_ = 7900;
  int telegrams_ = 0;
};

// A SimBrick served on a pseudo-terminal: open slave_path() with open_serial
// and speak the Bluetooth framing to it, as to /dev/rfcomm0. A thread reads
// framed telegrams and writes framed replies.
class PtyBrick {
 public:
  explicit PtyBrick(SimBrick& brick);
  ~PtyBrick();
  PtyBrick(const PtyBrick&) = delete;
  PtyBrick& operator=(const PtyBrick&) = delete;
  const std::string& slave_path() const { return slave_path_; }

 private:
  void serve();
  SimBrick& brick_;
  int master_ = -1, slave_ = -1;
  std::string slave_path_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace keepout::robot
