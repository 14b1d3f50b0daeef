// a brick over a link: pacing, time-outs, reconnects, keep-alive, motors off at the end
#include <thread>

#include <fmt/format.h>

#include "keepout/robot.h"

namespace keepout::robot {

namespace {
using Clock = std::chrono::steady_clock;
// nxt.motor's values
constexpr int kModeOn = 1, kModeBrake = 2, kModeRegulated = 4;
constexpr int kRegulationSpeed = 1;
constexpr int kRunStateRunning = 0x20;
}  // namespace

Brick::Brick(Connect connect, BrickOptions options) : connect_(std::move(connect)), opt_(options) {}

Brick::~Brick() {
  try {
    if (link_) stop_motors();
  } catch (...) {  // best effort: the link may be gone
  }
}

std::string Brick::name() const { return link_ ? link_->name() : "(not connected)"; }

void Brick::ensure_link() {
  if (link_) return;
  link_ = connect_();
  ++reconnects_;
  ready_at_ = Clock::now();
}

void Brick::pace_wait() {
  const auto now = Clock::now();
  if (now < ready_at_) std::this_thread::sleep_until(ready_at_);
}

nxt::Bytes Brick::exchange(const nxt::Bytes& telegram, bool reply) {
  const nxt::Bytes packet = nxt::frame(telegram);
  for (int attempt = 0;; ++attempt) {
    try {
      ensure_link();
      pace_wait();
      link_->write(packet);
      ++telegrams_;
      last_spoken_ = Clock::now();
      if (!reply) {
        ready_at_ = Clock::now() + opt_.pace;
        return {};
      }
      std::uint8_t len[2];
      link_->read(len, opt_.reply_timeout);
      nxt::Bytes body(static_cast<std::size_t>(len[0] | (len[1] << 8)));
      link_->read(body, opt_.reply_timeout);
      ready_at_ = Clock::now() + opt_.pace;
      return body;
    } catch (const LinkError& e) {
      link_.reset();
      if (attempt >= opt_.retries)
        throw LinkError(fmt::format("{} (gave up after {} tr{})", e.what(), attempt + 1, attempt == 0 ? "y" : "ies"));
    }
  }
}

nxt::Values Brick::call(nxt::Command c, const nxt::Values& args) { return call(c, args, nxt::spec(c).reply); }

nxt::Values Brick::call(nxt::Command c, const nxt::Values& args, bool reply) {
  const nxt::Bytes body = exchange(nxt::encode(c, args, reply), reply);
  if (!reply) return {};
  return nxt::decode_reply(c, body);
}

void Brick::set_power(int port, int power) {
  using nxt::Value;
  power = std::clamp(power, -100, 100);
  call(nxt::Command::kSetOutputState, {{"port", Value::of(port)},
                                       {"power", Value::of(power)},
                                       {"mode", Value::of(kModeOn | kModeBrake | kModeRegulated)},
                                       {"regulation_mode", Value::of(kRegulationSpeed)},
                                       {"turn_ratio", Value::of(0)},
                                       {"run_state", Value::of(kRunStateRunning)},
                                       {"tacho_limit", Value::of(0)}});
}

void Brick::stop_motors() {
  using nxt::Value;
  call(nxt::Command::kSetOutputState, {{"port", Value::of(0xff)},
                                       {"power", Value::of(0)},
                                       {"mode", Value::of(0)},
                                       {"regulation_mode", Value::of(0)},
                                       {"turn_ratio", Value::of(0)},
                                       {"run_state", Value::of(0)},
                                       {"tacho_limit", Value::of(0)}});
}

int Brick::battery_millivolts() {
  const auto v = call(nxt::Command::kGetBatteryLevel);
  return static_cast<int>(nxt::find(v, "millivolts")->integer);
}

void Brick::keep_alive_if_due() {
  if (link_ && Clock::now() - last_spoken_ < opt_.keep_alive) return;
  call(nxt::Command::kKeepAlive);
}

}  // namespace keepout::robot
