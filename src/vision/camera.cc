// a synthetic overhead camera, frame sources, and the tracking overlay
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "keepout/vision.h"

#include "keepout/sim.h"

namespace keepout::vision {

namespace {

constexpr int kMarkerPx = 60;    // the marker pictures warped into frames: 6 cells of 10 px
constexpr int kQuietPx = 10;     // one cell of white round each
constexpr double kRobotRadiusMm = 90.0;

cv::Point to_point(Vec2 p) { return {static_cast<int>(std::lround(p.x)), static_cast<int>(std::lround(p.y))}; }

}  // namespace

SyntheticCamera::SyntheticCamera(const CameraConfig& c, double field_w_mm, double field_h_mm)
    : c_(c), w_(field_w_mm), h_(field_h_mm), rng_(c.seed) {
  if (c_.width_px < 64 || c_.height_px < 64) throw std::invalid_argument("camera: width_px and height_px must be at least 64");
  const double out = 0.5 * c_.corner_marker_mm + 40.0;  // the calibration markers sit just outside the corners
  corner_mm_ = {Vec2{-out, -out}, Vec2{w_ + out, -out}, Vec2{w_ + out, h_ + out}, Vec2{-out, h_ + out}};
  std::array<Vec2, 4> px;
  if (c_.field_corners_px.empty()) {
    const double span_w = w_ + 2 * (out + c_.corner_marker_mm), span_h = h_ + 2 * (out + c_.corner_marker_mm);
    const double s = std::min(c_.width_px / span_w, c_.height_px / span_h);
    const double cx = 0.5 * c_.width_px, cy = 0.5 * c_.height_px;
    auto map = [&](double x, double y) { return Vec2{cx + s * (x - 0.5 * w_), cy - s * (y - 0.5 * h_)}; };
    px = {map(0, 0), map(w_, 0), map(w_, h_), map(0, h_)};
  } else {
    if (c_.field_corners_px.size() != 4) throw std::invalid_argument("camera.field_corners_px: expected 4 points");
    std::copy(c_.field_corners_px.begin(), c_.field_corners_px.end(), px.begin());
  }
  truth_ = FieldCalibration(px, {Vec2{0, 0}, Vec2{w_, 0}, Vec2{w_, h_}, Vec2{0, h_}});
  marker_cache_.resize(kMaxMarkerId + 1);
}

void SyntheticCamera::draw_marker(cv::Mat& img, int id, Vec2 c, double heading, double side_mm) {
  if (id < 0 || id > kMaxMarkerId) throw std::invalid_argument(fmt::format("camera: marker id {} outside 0..{}", id, kMaxMarkerId));
  cv::Mat& m = marker_cache_[static_cast<std::size_t>(id)];
  if (m.empty()) m = marker_image(id, kMarkerPx, kQuietPx);
  const double outer = side_mm * (kMarkerPx + 2.0 * kQuietPx) / kMarkerPx;
  const Vec2 up{std::cos(heading), std::sin(heading)}, right{std::sin(heading), -std::cos(heading)};
  const double h = 0.5 * outer;
  const std::array<Vec2, 4> mm = {c - right * h + up * h, c + right * h + up * h, c + right * h - up * h,
                                  c - right * h - up * h};
  std::array<cv::Point2f, 4> dst, src;
  double x0 = 1e18, y0 = 1e18, x1 = -1e18, y1 = -1e18;
  for (std::size_t i = 0; i < 4; ++i) {
    const Vec2 p = truth_.to_image(mm[i]);
    x0 = std::min(x0, p.x), y0 = std::min(y0, p.y), x1 = std::max(x1, p.x), y1 = std::max(y1, p.y);
    dst[i] = cv::Point2f(static_cast<float>(p.x), static_cast<float>(p.y));
  }
  const float s = static_cast<float>(m.cols);
  src = {cv::Point2f(0, 0), cv::Point2f(s, 0), cv::Point2f(s, s), cv::Point2f(0, s)};
  cv::Rect roi(static_cast<int>(std::floor(x0)) - 1, static_cast<int>(std::floor(y0)) - 1,
               static_cast<int>(std::ceil(x1 - x0)) + 3, static_cast<int>(std::ceil(y1 - y0)) + 3);
  roi &= cv::Rect(0, 0, img.cols, img.rows);
  if (roi.area() == 0) return;
  for (auto& p : dst) p -= cv::Point2f(static_cast<float>(roi.x), static_cast<float>(roi.y));
  const cv::Mat t = cv::getPerspectiveTransform(src.data(), dst.data());
  cv::Mat view = img(roi);
  cv::warpPerspective(m, view, t, roi.size(), cv::INTER_LINEAR, cv::BORDER_TRANSPARENT);
}

cv::Mat SyntheticCamera::render(const std::vector<MarkerPose>& robots, double t_s) {
  cv::Mat img(c_.height_px, c_.width_px, CV_8UC1, cv::Scalar(110));
  // the floor of the field, its edge and the target zone
  std::vector<cv::Point> field;
  for (Vec2 p : {Vec2{0, 0}, Vec2{w_, 0}, Vec2{w_, h_}, Vec2{0, h_}}) field.push_back(to_point(truth_.to_image(p)));
  cv::fillConvexPoly(img, field, cv::Scalar(150), cv::LINE_AA);
  cv::polylines(img, field, true, cv::Scalar(70), 2, cv::LINE_AA);
  for (std::size_t i = 0; i < 4; ++i) draw_marker(img, corner_ids_[i], corner_mm_[i], 0.5 * kPi, c_.corner_marker_mm);
  // the robots' bodies, then their markers on top (a marker sits higher than any robot's body)
  for (const MarkerPose& r : robots) {
    std::vector<cv::Point> body;
    for (int k = 0; k < 24; ++k) {
      const double a = 2 * kPi * k / 24;
      body.push_back(to_point(truth_.to_image(r.pos + Vec2{std::cos(a), std::sin(a)} * kRobotRadiusMm)));
    }
    cv::fillConvexPoly(img, body, cv::Scalar(45), cv::LINE_AA);
  }
  for (const MarkerPose& r : robots) {
    if (r.hidden) continue;
    draw_marker(img, r.id, r.pos, r.heading, c_.marker_mm);
    if (c_.occlusion_rate > 0 && rng_.uniform() < c_.occlusion_rate) {
      // a blob (a cable, a hand's shadow) over part of the marker
      const double rad = c_.marker_mm * (0.25 + 0.3 * rng_.uniform());
      const Vec2 at = r.pos + Vec2{rng_.uniform() - 0.5, rng_.uniform() - 0.5} * c_.marker_mm;
      const Vec2 p = truth_.to_image(at), q = truth_.to_image(at + Vec2{rad, 0});
      cv::circle(img, to_point(p), std::max(1, static_cast<int>(norm(q - p))), cv::Scalar(30), cv::FILLED, cv::LINE_AA);
    }
  }
  if (c_.blur_px > 0) cv::GaussianBlur(img, img, cv::Size(0, 0), c_.blur_px);
  // lighting: a slow swing in brightness and a gradient across the image
  if (c_.lighting > 0) {
    const double swing = 1.0 + 0.6 * c_.lighting * std::sin(2 * kPi * t_s / 7.0);
    std::vector<int> gain(static_cast<std::size_t>(img.cols));
    for (int x = 0; x < img.cols; ++x)
      gain[static_cast<std::size_t>(x)] =
          static_cast<int>(256.0 * swing * (1.0 + 0.4 * c_.lighting * (2.0 * x / img.cols - 1.0)));
    for (int y = 0; y < img.rows; ++y) {
      std::uint8_t* row = img.ptr<std::uint8_t>(y);
      for (int x = 0; x < img.cols; ++x) row[x] = cv::saturate_cast<std::uint8_t>((row[x] * gain[static_cast<std::size_t>(x)]) >> 8);
    }
  }
  if (c_.noise > 0) {
    cv::Mat n(img.size(), CV_16SC1);
    cv::RNG rng(rng_.next_u64());
    rng.fill(n, cv::RNG::NORMAL, 0.0, c_.noise);
    cv::Mat wide;
    img.convertTo(wide, CV_16SC1);
    wide += n;
    wide.convertTo(img, CV_8UC1);
  }
  return img;
}

std::vector<TruthFrame> random_drive(double seconds, double fps, int robots, int first_marker, std::uint64_t seed) {
  if (!(fps > 0) || robots < 1 || robots > 8) throw std::invalid_argument("random_drive: fps > 0 and 1..8 robots");
  SimConfig cfg;
  cfg.time_limit_s = 1e9;
  std::vector<Role> roles;
  std::vector<Vec2> start;
  Rng rng(seed);
  for (int i = 0; i < robots; ++i) {
    roles.push_back(i == 0 ? Role::kAttacker : Role::kDefender);
    start.push_back({rng.uniform(300, cfg.arena_width_mm - 300), rng.uniform(300, cfg.arena_height_mm - 300)});
  }
  World w = make_world(cfg, roles, start);
  std::vector<double> heading(static_cast<std::size_t>(robots), 0.0);
  std::vector<Command> cmds;
  std::vector<TruthFrame> out;
  double next_frame = 0.0;
  for (std::int64_t tick = 0; static_cast<double>(tick) * cfg.tick_s <= seconds; ++tick) {
    cmds.clear();
    if (tick % 60 == 0)
      for (int i = 0; i < robots; ++i)
        cmds.push_back({i, {rng.uniform(200, cfg.arena_width_mm - 200), rng.uniform(200, cfg.arena_height_mm - 200)}});
    step(cfg, w, cmds);
    w.outcome = Outcome::kRunning;  // no game here: they just drive
    for (Robot& r : w.robots) r.impeded = false;
    const double t = w.time_s(cfg);
    if (t + 1e-9 < next_frame) continue;
    next_frame += 1.0 / fps;
    TruthFrame f;
    f.t_s = t;
    for (std::size_t i = 0; i < w.robots.size(); ++i) {
      const Robot& r = w.robots[i];
      if (norm(r.vel) > 50) heading[i] = std::atan2(r.vel.y, r.vel.x);
      f.markers.push_back({first_marker + static_cast<int>(i), r.pos, heading[i], false});
      f.velocities.push_back(r.vel);
    }
    out.push_back(std::move(f));
  }
  return out;
}

// --- frame sources ------------------------------------------------------------------

namespace {
SourceOpener g_source_opener = nullptr;
}  // namespace

void set_source_opener(SourceOpener opener) { g_source_opener = opener; }

std::unique_ptr<FrameSource> open_registered_source(const std::string& source, double fps) {
  if (g_source_opener == nullptr)
    throw std::runtime_error(fmt::format(
        "camera.source \"{}\": this program reads no camera, video or image folder (keepout robot and keepout "
        "track do: the keepout-robot binary, which links keepout_capture)",
        source));
  return g_source_opener(source, fps);
}

namespace {

// text with its baseline at `at`, moved inside the image so that none of it is cut off
void put_label(cv::Mat& out, const std::string& text, cv::Point at, double scale, const cv::Scalar& colour) {
  int base = 0;
  const cv::Size size = cv::getTextSize(text, cv::FONT_HERSHEY_SIMPLEX, scale, 1, &base);
  at.x = std::clamp(at.x, 2, std::max(2, out.cols - size.width - 2));
  at.y = std::clamp(at.y, size.height + 2, std::max(size.height + 2, out.rows - base - 2));
  cv::putText(out, text, at, cv::FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv::LINE_AA);
}

}  // namespace

cv::Mat overlay(const cv::Mat& frame, const std::vector<Detection>& seen, const Tracker& tracker,
                const FieldCalibration& cal) {
  cv::Mat out;
  if (frame.channels() == 1) cv::cvtColor(frame, out, cv::COLOR_GRAY2BGR);
  else out = frame.clone();
  // each marker's outline and id above it; a track's label goes under its marker, so neither covers the other
  std::map<int, cv::Rect> boxes;
  for (const Detection& d : seen) {
    std::vector<cv::Point> poly;
    for (Vec2 p : d.corners) poly.push_back(to_point(p));
    const cv::Rect box = cv::boundingRect(poly);
    boxes[d.id] = box;
    cv::polylines(out, poly, true, cv::Scalar(0, 200, 0), 2, cv::LINE_AA);
    put_label(out, std::to_string(d.id), {box.x, box.y - 5}, 0.5, cv::Scalar(0, 200, 0));
  }
  if (!cal.valid()) return out;
  for (std::size_t i = 0; i < tracker.tracks().size(); ++i) {
    const TrackState& s = tracker.tracks()[i];
    if (s.status == TrackState::Status::kNeverSeen) continue;
    const cv::Scalar colour = s.status == TrackState::Status::kTracking ? cv::Scalar(0, 0, 255)
                              : s.status == TrackState::Status::kCoasting ? cv::Scalar(0, 200, 255)
                                                                         : cv::Scalar(128, 128, 128);
    const cv::Point p = to_point(cal.to_image(s.pos));
    cv::circle(out, p, 6, colour, 2, cv::LINE_AA);
    cv::arrowedLine(out, p, to_point(cal.to_image(s.pos + s.vel * 0.5)), colour, 2, cv::LINE_AA);
    const auto box = boxes.find(tracker.markers()[i]);
    const cv::Point at = box != boxes.end() ? cv::Point(box->second.x, box->second.br().y + 16) : p + cv::Point(8, 20);
    put_label(out, fmt::format("#{} {}", tracker.markers()[i], to_string(s.status)), at, 0.45, colour);
  }
  return out;
}

}  // namespace keepout::vision
