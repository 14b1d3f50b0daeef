// field calibration (a homography) and the robots' Kalman tracks
#include <cmath>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "keepout/sim.h"
#include "keepout/vision.h"

namespace keepout::vision {

namespace {

Vec2 apply(const cv::Matx33d& h, Vec2 p) {
  const cv::Vec3d q = h * cv::Vec3d(p.x, p.y, 1.0);
  return {q[0] / q[2], q[1] / q[2]};
}

}  // namespace

FieldCalibration::FieldCalibration(const std::array<Vec2, 4>& pixels, const std::array<Vec2, 4>& field_mm) {
  std::array<cv::Point2f, 4> src, dst;
  for (std::size_t i = 0; i < 4; ++i) {
    src[i] = cv::Point2f(static_cast<float>(pixels[i].x), static_cast<float>(pixels[i].y));
    dst[i] = cv::Point2f(static_cast<float>(field_mm[i].x), static_cast<float>(field_mm[i].y));
  }
  const cv::Mat h = cv::getPerspectiveTransform(src.data(), dst.data(), cv::DECOMP_LU);
  if (h.empty() || !std::isfinite(cv::determinant(h)) || std::abs(cv::determinant(h)) < 1e-15)
    throw std::invalid_argument("calibration: the four points are degenerate (three on a line?)");
  h_ = cv::Matx33d(h);
  h_inv_ = h_.inv();
  valid_ = true;
}

std::optional<FieldCalibration> FieldCalibration::from_markers(const std::vector<Detection>& seen,
                                                               const std::array<int, 4>& ids,
                                                               const std::array<Vec2, 4>& field_mm) {
  std::array<Vec2, 4> px;
  for (std::size_t i = 0; i < 4; ++i) {
    const Detection* d = nullptr;
    for (const auto& s : seen)
      if (s.id == ids[i]) d = &s;
    if (!d) return std::nullopt;
    // the centre in the image: where the diagonals cross (a projective map keeps lines)
    const Vec2 a = d->corners[0], b = d->corners[2], c = d->corners[1], e = d->corners[3];
    const Vec2 r = b - a, s = e - c;
    const double den = r.x * s.y - r.y * s.x;
    const double t = std::abs(den) < 1e-12 ? 0.5 : ((c.x - a.x) * s.y - (c.y - a.y) * s.x) / den;
    px[i] = a + r * t;
  }
  return FieldCalibration(px, field_mm);
}

Vec2 FieldCalibration::to_field(Vec2 px) const { return apply(h_, px); }
Vec2 FieldCalibration::to_image(Vec2 mm) const { return apply(h_inv_, mm); }

Vec2 FieldCalibration::centre(const Detection& d) const {
  // mapped to the field the corners make a square; its centre is their mean
  Vec2 c{};
  for (const Vec2& p : d.corners) c = c + to_field(p);
  return c * 0.25;
}

double FieldCalibration::heading(const Detection& d) const {
  const Vec2 top = (to_field(d.corners[0]) + to_field(d.corners[1])) * 0.5;
  const Vec2 v = top - centre(d);
  return std::atan2(v.y, v.x);
}

void validate(const TrackerConfig& c) {
  auto positive = [](double v, const char* key) {
    if (!(v > 0.0) || !std::isfinite(v)) throw InvalidConfig(key, "must be a positive number");
  };
  positive(c.position_noise_mm, "tracker.position_noise_mm");
  positive(c.accel_noise_mm_s2, "tracker.accel_noise_mm_s2");
  positive(c.lost_after_s, "tracker.lost_after_s");
  if (!(c.heading_smoothing > 0.0 && c.heading_smoothing <= 1.0))
    throw InvalidConfig("tracker.heading_smoothing", "must be in (0, 1]");
}

std::string_view to_string(TrackState::Status s) { return name_in(kTrackStatusNames, s); }

KalmanTrack::KalmanTrack(const TrackerConfig& c) : c_(c), p_(cv::Matx44d::zeros()) { validate(c_); }

void KalmanTrack::update(double t_s, const std::optional<Vec2>& z, std::optional<double> heading) {
  using S = TrackState::Status;
  const double r2 = c_.position_noise_mm * c_.position_noise_mm;
  auto start = [&](Vec2 at) {
    const double v0 = 1500.0;  // the speed a robot may already have: the velocity's prior spread
    s_.pos = at;
    s_.vel = {};
    p_ = cv::Matx44d::diag(cv::Vec4d(r2, r2, v0 * v0, v0 * v0));
    if (heading) s_.heading = *heading;
  };
  if (s_.status == S::kNeverSeen || s_.status == S::kLost) {
    if (z) {
      start(*z);
      s_.status = S::kTracking;
      s_.last_seen_s = t_s;
    }
    t_ = t_s;
    for (int i = 0; i < 4; ++i) s_.variance[static_cast<std::size_t>(i)] = p_(i, i);
    return;
  }
  // predict
  const double dt = std::max(0.0, t_s - t_);
  t_ = t_s;
  const cv::Matx44d f(1, 0, dt, 0, 0, 1, 0, dt, 0, 0, 1, 0, 0, 0, 0, 1);
  const double q = c_.accel_noise_mm_s2 * c_.accel_noise_mm_s2;
  const double a = dt * dt * dt * dt / 4.0 * q, b = dt * dt * dt / 2.0 * q, g = dt * dt * q;
  const cv::Matx44d qm(a, 0, b, 0, 0, a, 0, b, b, 0, g, 0, 0, b, 0, g);
  s_.pos = s_.pos + s_.vel * dt;
  p_ = f * p_ * f.t() + qm;
  bool used = false;
  if (z) {
    // correct: H = [I 0], S = P_pp + R
    const cv::Matx22d sm(p_(0, 0) + r2, p_(0, 1), p_(1, 0), p_(1, 1) + r2);
    const cv::Matx22d si = sm.inv();
    const cv::Vec2d innov(z->x - s_.pos.x, z->y - s_.pos.y);
    const double d2 = (innov.t() * si * innov)(0);
    if (d2 < 100.0) {  // a measurement 10 σ off is not this robot: treated as a miss
      cv::Matx<double, 4, 2> ph;
      for (int i = 0; i < 4; ++i) {
        ph(i, 0) = p_(i, 0);
        ph(i, 1) = p_(i, 1);
      }
      const cv::Matx<double, 4, 2> k = ph * si;
      const cv::Vec4d dx = k * innov;
      s_.pos = s_.pos + Vec2{dx[0], dx[1]};
      s_.vel = s_.vel + Vec2{dx[2], dx[3]};
      cv::Matx<double, 2, 4> hm = cv::Matx<double, 2, 4>::zeros();
      hm(0, 0) = hm(1, 1) = 1.0;
      p_ = (cv::Matx44d::eye() - k * hm) * p_;
      used = true;
    }
  }
  if (used) {
    s_.status = S::kTracking;
    s_.last_seen_s = t_s;
    if (heading) s_.heading = wrap_angle(s_.heading + c_.heading_smoothing * wrap_angle(*heading - s_.heading));
  } else {
    s_.status = t_s - s_.last_seen_s > c_.lost_after_s ? S::kLost : S::kCoasting;
  }
  for (int i = 0; i < 4; ++i) s_.variance[static_cast<std::size_t>(i)] = p_(i, i);
}

Tracker::Tracker(const TrackerConfig& c, std::vector<int> robot_markers)
    : c_(c), markers_(std::move(robot_markers)), tracks_(markers_.size(), KalmanTrack(c)), states_(markers_.size()) {}

void Tracker::update(double t_s, const std::vector<Detection>& seen, const FieldCalibration& cal) {
  for (std::size_t i = 0; i < markers_.size(); ++i) {
    const Detection* d = nullptr;
    for (const auto& s : seen)
      if (s.id == markers_[i]) d = &s;
    if (d)
      tracks_[i].update(t_s, cal.centre(*d), cal.heading(*d));
    else
      tracks_[i].update(t_s, std::nullopt);
    states_[i] = tracks_[i].state();
  }
}

}  // namespace keepout::vision
