// a simulated NXT brick: the firmware's answers and a differential-drive body;
// and the same brick served on a pseudo-terminal
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>

#include <fcntl.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <fmt/format.h>

#include "keepout/robot.h"

namespace keepout::robot {

namespace {

using nxt::Command;
using nxt::Value;

constexpr std::uint8_t kOk = 0x00, kPending = 0x20, kMailboxEmpty = 0x40, kRequestFailed = 0xbd,
                       kOutOfRange = 0xc0, kNotConfigured = 0xe0, kNoProgram = 0xec, kBadMailbox = 0xee;
constexpr int kModeOn = 1;
constexpr int kRunIdle = 0x00, kRampUp = 0x10, kRunning = 0x20, kRampDown = 0x40;
constexpr int kLowSpeed = 0x0a, kLowSpeed9V = 0x0b;
constexpr std::uint32_t kSleepTimeoutMs = 600000;  // the firmware's 10 minutes
const char* const kFiles[] = {"keepout.rxe", "! Startup.rso", "Woops.rso"};

bool file_exists(const std::string& name) {
  for (const char* f : kFiles)
    if (name == f) return true;
  return false;
}

std::int64_t arg(const nxt::Request& r, const char* name) { return nxt::find(r.args, name)->integer; }

}  // namespace

SimBrick::SimBrick(DriveConfig drive, Pose start) : drive_(drive), pose_(start) { validate(drive_); }

int SimBrick::effective_power(const Motor& m) const {
  const bool on = (m.mode & kModeOn) != 0;
  const bool running = m.run_state == kRampUp || m.run_state == kRunning || m.run_state == kRampDown;
  return on && running ? m.power : 0;
}

void SimBrick::advance(double dt_s) {
  std::lock_guard lock(mu_);
  for (Motor& m : motors_) {
    const double deg = effective_power(m) / 100.0 * drive_.max_rpm * 6.0 * dt_s;
    const double before = m.angle_deg;
    m.angle_deg += deg;
    const auto step = static_cast<std::int64_t>(std::floor(m.angle_deg) - std::floor(before));
    m.tacho += step;
    m.block += step;
    m.rotation += step;
    if (m.tacho_limit > 0 && std::abs(m.tacho) >= m.tacho_limit) {  // reached its limit: stop
      m.power = 0;
      m.run_state = kRunIdle;
    }
  }
  const WheelPowers p{effective_power(motors_[drive_.left_port]), effective_power(motors_[drive_.right_port])};
  move(drive_, p, dt_s, pose_, &vel_);
}

Pose SimBrick::pose() const {
  std::lock_guard lock(mu_);
  return pose_;
}
Vec2 SimBrick::velocity() const {
  std::lock_guard lock(mu_);
  return vel_;
}
void SimBrick::place(const Pose& p) {
  std::lock_guard lock(mu_);
  pose_ = p;
  vel_ = {};
}
WheelPowers SimBrick::powers() const {
  std::lock_guard lock(mu_);
  return {effective_power(motors_[drive_.left_port]), effective_power(motors_[drive_.right_port])};
}
int SimBrick::telegrams() const {
  std::lock_guard lock(mu_);
  return telegrams_;
}
void SimBrick::run_program(const std::string& name) {
  std::lock_guard lock(mu_);
  program_ = name;
}

nxt::Values SimBrick::reply_fields(const nxt::Request& r, std::uint8_t& status) {
  status = kOk;
  auto port_ok = [&](std::int64_t p, int count) {
    if (p < 0 || p >= count) status = kOutOfRange;
    return status == kOk;
  };
  switch (r.command) {
    case Command::kStartProgram: {
      const std::string name = nxt::find(r.args, "name")->bytes;
      if (!file_exists(name) || name.find(".rxe") == std::string::npos) status = kRequestFailed;
      else program_ = name;
      return {};
    }
    case Command::kStopProgram:
      if (program_.empty()) status = kNoProgram;
      program_.clear();
      return {};
    case Command::kPlaySoundFile:
      if (!file_exists(nxt::find(r.args, "name")->bytes)) status = kRequestFailed;
      return {};
    case Command::kPlayTone:
    case Command::kStopSoundPlayback:
      return {};
    case Command::kSetOutputState: {
      const std::int64_t p = arg(r, "port");
      if (p != 0xff && !port_ok(p, 3)) return {};
      for (int i = 0; i < 3; ++i) {
        if (p != 0xff && p != i) continue;
        Motor& m = motors_[i];
        m.power = static_cast<int>(arg(r, "power"));
        m.mode = static_cast<int>(arg(r, "mode"));
        m.regulation = static_cast<int>(arg(r, "regulation_mode"));
        m.turn_ratio = static_cast<int>(arg(r, "turn_ratio"));
        m.run_state = static_cast<int>(arg(r, "run_state"));
        m.tacho_limit = arg(r, "tacho_limit");
        if (m.tacho_limit > 0) m.tacho = 0;
      }
      return {};
    }
    case Command::kSetInputMode: {
      const std::int64_t p = arg(r, "port");
      if (!port_ok(p, 4)) return {};
      input_type_[p] = static_cast<int>(arg(r, "sensor_type"));
      input_mode_[p] = static_cast<int>(arg(r, "sensor_mode"));
      return {};
    }
    case Command::kGetOutputState: {
      const std::int64_t p = arg(r, "port");
      if (!port_ok(p, 3)) return {};
      const Motor& m = motors_[p];
      return {{"port", Value::of(p)},
              {"power", Value::of(m.power)},
              {"mode", Value::of(m.mode)},
              {"regulation_mode", Value::of(m.regulation)},
              {"turn_ratio", Value::of(m.turn_ratio)},
              {"run_state", Value::of(m.run_state)},
              {"tacho_limit", Value::of(m.tacho_limit)},
              {"tacho_count", Value::of(m.tacho)},
              {"block_tacho_count", Value::of(m.block)},
              {"rotation_count", Value::of(m.rotation)}};
    }
    case Command::kGetInputValues: {
      const std::int64_t p = arg(r, "port");
      if (!port_ok(p, 4)) return {};
      return {{"port", Value::of(p)},
              {"valid", Value::of(1)},
              {"calibrated", Value::of(0)},
              {"sensor_type", Value::of(input_type_[p])},
              {"sensor_mode", Value::of(input_mode_[p])},
              {"raw_value", Value::of(1023)},
              {"normalized_value", Value::of(1023)},
              {"scaled_value", Value::of(0)},
              {"calibrated_value", Value::of(1023)}};
    }
    case Command::kResetInputScaledValue:
      port_ok(arg(r, "port"), 4);
      return {};
    case Command::kMessageWrite: {
      const std::int64_t box = arg(r, "inbox");
      if (box < 0 || box >= 10) status = kBadMailbox;
      else if (program_.empty()) status = kNoProgram;
      else mailbox_[box].push_back(nxt::find(r.args, "message")->bytes);
      return {};
    }
    case Command::kResetMotorPosition: {
      const std::int64_t p = arg(r, "port");
      if (!port_ok(p, 3)) return {};
      if (arg(r, "relative") != 0) motors_[p].block = 0;
      else motors_[p].rotation = 0;
      return {};
    }
    case Command::kGetBatteryLevel:
      return {{"millivolts", Value::of(battery_mv_)}};
    case Command::kKeepAlive:
      return {{"sleep_timeout_ms", Value::of(kSleepTimeoutMs)}};
    case Command::kLsGetStatus:
    case Command::kLsWrite:
    case Command::kLsRead: {
      const std::int64_t p = arg(r, "port");
      if (!port_ok(p, 4)) return {};
      if (input_type_[p] != kLowSpeed && input_type_[p] != kLowSpeed9V) {
        status = kNotConfigured;
        return {};
      }
      // no device answers on the bus: nothing ready, nothing read
      if (r.command == Command::kLsGetStatus) return {{"bytes_ready", Value::of(0)}};
      if (r.command == Command::kLsRead) status = kPending;
      return {};
    }
    case Command::kGetCurrentProgramName:
      if (program_.empty()) status = kNoProgram;
      return {{"name", Value::of_bytes(program_)}};
    case Command::kMessageRead: {
      const std::int64_t box = arg(r, "remote_inbox");
      if (box < 0 || box >= 20) {
        status = kBadMailbox;
        return {};
      }
      if (program_.empty()) {
        status = kNoProgram;
        return {};
      }
      auto& q = mailbox_[box];
      if (q.empty()) {
        status = kMailboxEmpty;
        return {};
      }
      std::string m = q.front() + std::string(1, '\0');
      if (arg(r, "remove") != 0) q.erase(q.begin());
      return {{"local_inbox", Value::of(arg(r, "local_inbox"))}, {"message", Value::of_bytes(m)}};
    }
  }
  return {};
}

nxt::Bytes SimBrick::handle(std::span<const std::uint8_t> telegram) {
  std::lock_guard lock(mu_);
  ++telegrams_;
  nxt::Request req;
  try {
    req = nxt::decode_request(telegram);
  } catch (const nxt::ProtocolError& e) {
    // a reply, with the firmware's status, if one was asked for
    if (telegram.size() < 2 || (telegram[0] & 0x80) != 0) return {};
    return {0x02, telegram[1], static_cast<std::uint8_t>(e.status().value_or(0xbf))};
  }
  std::uint8_t status = kOk;
  const nxt::Values fields = reply_fields(req, status);
  if (!req.reply) return {};
  return nxt::encode_reply(req.command, status, fields);
}

// --- on a pseudo-terminal ------------------------------------------------------

PtyBrick::PtyBrick(SimBrick& brick) : brick_(brick) {
  master_ = ::posix_openpt(O_RDWR | O_NOCTTY | O_CLOEXEC);
  if (master_ < 0 || ::grantpt(master_) != 0 || ::unlockpt(master_) != 0)
    throw LinkError(fmt::format("cannot make a pseudo-terminal: {}", std::strerror(errno)));
  char name[128];
  if (::ptsname_r(master_, name, sizeof name) != 0)
    throw LinkError(fmt::format("ptsname: {}", std::strerror(errno)));
  slave_path_ = name;
  // hold the slave open in raw mode: no echo, no line discipline, and the
  // master does not see a hang-up between clients
  slave_ = ::open(name, O_RDWR | O_NOCTTY | O_CLOEXEC);
  if (slave_ < 0) throw LinkError(fmt::format("{}: {}", slave_path_, std::strerror(errno)));
  termios t{};
  ::tcgetattr(slave_, &t);
  ::cfmakeraw(&t);
  ::tcsetattr(slave_, TCSANOW, &t);
  thread_ = std::thread([this] { serve(); });
}

PtyBrick::~PtyBrick() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
  if (slave_ >= 0) ::close(slave_);
  if (master_ >= 0) ::close(master_);
}

void PtyBrick::serve() {
  nxt::Bytes buf;
  std::uint8_t chunk[512];
  while (!stop_) {
    pollfd p{master_, POLLIN, 0};
    if (::poll(&p, 1, 20) <= 0) continue;
    const ssize_t n = ::read(master_, chunk, sizeof chunk);
    if (n <= 0) continue;
    buf.insert(buf.end(), chunk, chunk + n);
    while (buf.size() >= 2) {
      const std::size_t len = buf[0] | (static_cast<std::size_t>(buf[1]) << 8);
      if (buf.size() < 2 + len) break;
      const nxt::Bytes reply = brick_.handle(std::span(buf).subspan(2, len));
      buf.erase(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(2 + len));
      if (reply.empty()) continue;
      const nxt::Bytes framed = nxt::frame(reply);
      std::size_t done = 0;
      while (done < framed.size()) {
        const ssize_t w = ::write(master_, framed.data() + done, framed.size() - done);
        if (w <= 0) break;
        done += static_cast<std::size_t>(w);
      }
    }
  }
}

}  // namespace keepout::robot
