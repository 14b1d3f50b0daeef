// VisionGate: which detections a session may act on (ssl.h)
#include <algorithm>
#include <cmath>
#include <numeric>

#include "keepout/ssl.h"

namespace keepout::ssl {

long VisionGate::refused_total() const { return std::accumulate(refused_.begin(), refused_.end(), 0L); }

std::optional<double> VisionGate::refuse(Refusal r) {
  ++refused_[static_cast<std::size_t>(r)];
  last_ = r;
  return std::nullopt;
}

bool VisionGate::admit_sender(const Endpoint& from, double wall_s) {
  if (!source_) {
    if (!pinned_ || (from.host == pinned_->host && (pinned_->port == 0 || from.port == pinned_->port))) return true;
    count(Refusal::kOtherSource);
    return false;
  }
  if (from == *source_) {
    source_heard_ = wall_s;
    return true;
  }
  // the source's host from another port, the source quiet: the source restarted
  if (from.host == source_->host && (!pinned_ || pinned_->port == 0) && wall_s - source_heard_ >= c_.resync_s) {
    source_ = from;
    source_heard_ = wall_s;
    ++relocks_;
    return true;
  }
  count(Refusal::kOtherSource);
  return false;
}

void VisionGate::lock_source(const Endpoint& source, double wall_s) {
  source_ = source;
  source_heard_ = wall_s;
  // the clock from the source's next frame on, going on from where it is
  t0_.reset();
  cameras_.clear();
  jumped_offset_.reset();
}

void VisionGate::lock_cameras() {
  locked_cameras_.clear();
  for (const auto& c : cameras_) locked_cameras_.push_back(c.first);
  cameras_locked_ = true;
}

std::optional<double> VisionGate::admit(DetectionFrame& f, double wall_s, const std::optional<FieldSize>& field) {
  const double tc = f.t_capture;
  if (!std::isfinite(tc) || !std::isfinite(wall_s)) return refuse(Refusal::kTimeNotFinite);
  if (cameras_locked_ && std::find(locked_cameras_.begin(), locked_cameras_.end(), f.camera_id) == locked_cameras_.end())
    return refuse(Refusal::kUnknownCamera);
  auto cam = std::find_if(cameras_.begin(), cameras_.end(), [&](const auto& c) { return c.first == f.camera_id; });
  if (cam == cameras_.end() && static_cast<int>(cameras_.size()) >= c_.max_cameras)
    return refuse(Refusal::kTooManyCameras);
  if (!t0_) {  // the first frame is the clock's now
    t0_ = tc - t_;
    base_ = nudged_ = wall_s - (c_.time_scale > 0 ? t_ / c_.time_scale : 0.0);
    cameras_.clear();
    cam = cameras_.end();
    reanchor_ = false;
  } else if (reanchor_) {
    // after a backlog: the expectation from the first frame that goes on from
    // the clock; one far from it is judged against the old expectation below
    if (const double t = tc - *t0_; t >= t_ - c_.late_s && t <= t_ + c_.max_jump_s) {
      base_ = nudged_ = wall_s - (c_.time_scale > 0 ? t / c_.time_scale : 0.0);
      reanchor_ = false;
    }
  }
  // where the clock should be now (session seconds), and this frame against it
  const double expected = (wall_s - base_) * c_.time_scale;
  double t = tc - *t0_;
  if (!(t <= expected + c_.max_jump_s && t >= t_ - c_.late_s)) {
    // a run of frames jumped alike (within max_jump_s of each other's
    // offset) for resync_s is a sender whose clock moved: follow it
    const double offset = t - std::max(expected, t_);
    if (!jumped_offset_ || std::abs(offset - *jumped_offset_) > c_.max_jump_s) {
      jumped_offset_ = offset;
      jumped_since_ = wall_s;
      return refuse(Refusal::kTimeJump);
    }
    jumped_offset_ = offset;
    if (wall_s - jumped_since_ < c_.resync_s) return refuse(Refusal::kTimeJump);
    *t0_ += offset;  // the clock goes on from where it should be
    t = std::max(expected, t_);
    cameras_.clear();
    cam = cameras_.end();
    jumped_offset_.reset();
    ++resyncs_;
  } else {
    jumped_offset_.reset();
    // a frame a little ahead: the sender's clock runs a little fast, or the
    // first frame came late; the expectation follows, by at most 1% of the
    // wall time since it last did (so no run of frames can drive it faster)
    if (t > expected && c_.time_scale > 0) {
      base_ -= std::min((t - expected) / c_.time_scale, 0.01 * (wall_s - nudged_));
      nudged_ = wall_s;
    }
  }
  if (cam != cameras_.end() && !(tc > cam->second)) return refuse(Refusal::kTimeBeforeCamera);
  // a robot that is not finite makes the whole frame suspect; one off the
  // field (and its boundary) is left out
  for (const RobotSeen& r : f.robots)
    if (!std::isfinite(r.pos.x) || !std::isfinite(r.pos.y) || !std::isfinite(r.confidence) ||
        (r.orientation && !std::isfinite(*r.orientation)))
      return refuse(Refusal::kRobotNotFinite);
  const double hl = field ? field->length / 2 + field->boundary + c_.margin_mm : 20000.0;
  const double hw = field ? field->width / 2 + field->boundary + c_.margin_mm : 20000.0;
  std::erase_if(f.robots, [&](const RobotSeen& r) {
    if (std::abs(r.pos.x) > hl || std::abs(r.pos.y) > hw) {
      ++refused_[static_cast<std::size_t>(Refusal::kRobotOffField)];
      return true;
    }
    return false;
  });
  if (cam == cameras_.end())
    cameras_.emplace_back(f.camera_id, tc);
  else
    cam->second = tc;
  t_ = std::max(t_, t);
  ++used_;
  return t_;
}

}  // namespace keepout::ssl
