#include "keepout/vision.h"

#include <cmath>
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#include "keepout/learn.h"
#include "keepout/sim.h"

namespace keepout::vision {
namespace {

constexpr double kW = 2800, kH = 2300;

// a camera tilted so that the far side of the field looks shorter
CameraConfig tilted() {
  CameraConfig c;
  c.width_px = 960;
  c.height_px = 800;
  c.field_corners_px = {{110, 725}, {850, 725}, {780, 85}, {180, 85}};
  return c;
}

TEST(Vision, MarkersAreDetectedWithTheirIds) {
  cv::Mat img(400, 400, CV_8UC1, cv::Scalar(255));
  marker_image(7, 120, 20).copyTo(img(cv::Rect(40, 40, 160, 160)));
  marker_image(12, 120, 20).copyTo(img(cv::Rect(220, 220, 160, 160)));
  const auto d = detect_markers(img);
  ASSERT_EQ(d.size(), 2u);
  EXPECT_EQ(d[0].id, 7);
  EXPECT_EQ(d[1].id, 12);
  EXPECT_NEAR(d[0].corners[0].x, 60, 1.0);  // top-left of the black square
  EXPECT_NEAR(d[0].corners[0].y, 60, 1.0);
}

// a printed marker carries its id in small print in its margin, and is still read as that id
TEST(Vision, PrintableMarkersCarryTheirIdAndAreStillRead) {
  const cv::Mat m = printable_marker(13, 600, 100);
  ASSERT_EQ(m.rows, 800);
  const auto d = detect_markers(m);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].id, 13);
  // grey print in the foot of the margin, white above it up to the square
  EXPECT_GT(cv::countNonZero(m(cv::Rect(0, 740, 800, 60)) < 200), 50);
  EXPECT_EQ(cv::countNonZero(m(cv::Rect(0, 700, 800, 30)) < 200), 0);
  EXPECT_EQ(cv::countNonZero(marker_image(13, 600, 100)(cv::Rect(0, 740, 800, 60)) < 200), 0);
}

// the overlay's id of a marker at the image's top edge is drawn inside the
// image, over the marker's top (above it, where it goes, there is no room:
// it was drawn off the image)
TEST(Vision, OverlayLabelsStayInsideTheImage) {
  cv::Mat img(300, 300, CV_8UC1, cv::Scalar(255));
  marker_image(3, 100, 6).copyTo(img(cv::Rect(184, 0, 112, 112)));  // the square's top at y = 6
  const auto seen = detect_markers(img);
  ASSERT_EQ(seen.size(), 1u);
  const Tracker tracker(TrackerConfig{}, {10});
  const cv::Mat out = overlay(img, seen, tracker, FieldCalibration{});
  // green pixels inside the square, clear of its green outline: the label
  int green = 0;
  for (int y = 9; y < 40; ++y)
    for (int x = 193; x < 285; ++x) {
      const cv::Vec3b p = out.at<cv::Vec3b>(y, x);
      green += p[1] > 100 && p[1] > p[0] + 60 && p[1] > p[2] + 60;
    }
  EXPECT_GT(green, 5);  // 14 here; 0 when it was drawn above the image
}

TEST(Vision, CalibrationFromTheFourCornerMarkers) {
  SyntheticCamera cam(tilted(), kW, kH);
  const cv::Mat frame = cam.render({}, 0.0);
  const auto seen = detect_markers(frame);
  const auto cal = FieldCalibration::from_markers(seen, cam.corner_ids(), cam.corner_centres_mm());
  ASSERT_TRUE(cal.has_value()) << seen.size() << " markers seen";
  double worst = 0;
  for (double x = 0; x <= kW; x += 350)
    for (double y = 0; y <= kH; y += 287.5) {
      const Vec2 p{x, y};
      worst = std::max(worst, distance(cal->to_field(cam.truth().to_image(p)), p));
    }
  std::printf("calibration from corner markers, tilted camera: worst error %.2f mm over a 9x9 grid\n", worst);
  EXPECT_LT(worst, 6.0);
  // one corner hidden: no calibration
  std::vector<Detection> three(seen.begin() + 1, seen.end());
  EXPECT_FALSE(FieldCalibration::from_markers(three, cam.corner_ids(), cam.corner_centres_mm()).has_value());
  EXPECT_THROW(FieldCalibration({Vec2{0, 0}, Vec2{1, 1}, Vec2{2, 2}, Vec2{3, 3}},
                                {Vec2{0, 0}, Vec2{1, 0}, Vec2{1, 1}, Vec2{0, 1}}),
               std::invalid_argument);
}

// ground truth: two simulated robots driving to random points, 25 frames/s
struct Truth {
  std::vector<double> t;
  std::vector<std::vector<MarkerPose>> poses;
  std::vector<std::vector<Vec2>> vel;
};

Truth simulated(double seconds) {
  Truth truth;
  for (const TruthFrame& f : random_drive(seconds, 25.0, 2, 10, 9)) {
    truth.t.push_back(f.t_s);
    truth.poses.push_back(f.markers);
    truth.vel.push_back(f.velocities);
  }
  return truth;
}

TEST(Vision, TracksSimulatedTrialsThroughTheSyntheticCamera) {
  CameraConfig c = tilted();
  c.occlusion_rate = 0.05;
  SyntheticCamera cam(c, kW, kH);
  const Truth truth = simulated(8.0);
  const auto cal = FieldCalibration::from_markers(detect_markers(cam.render({}, 0)), cam.corner_ids(),
                                                  cam.corner_centres_mm());
  ASSERT_TRUE(cal.has_value());
  Tracker tracker(TrackerConfig{}, {10, 11});
  double pos2 = 0, vel2 = 0, raw2 = 0;
  long n = 0, nraw = 0, missed = 0, frames = 0;
  for (std::size_t f = 0; f < truth.t.size(); ++f) {
    const cv::Mat frame = cam.render(truth.poses[f], truth.t[f]);
    const auto seen = detect_markers(frame);
    tracker.update(truth.t[f], seen, *cal);
    ++frames;
    for (std::size_t i = 0; i < 2; ++i) {
      bool found = false;
      for (const auto& s : seen)
        if (s.id == truth.poses[f][i].id) {
          raw2 += std::pow(distance(cal->centre(s), truth.poses[f][i].pos), 2);
          ++nraw;
          found = true;
        }
      if (!found) ++missed;
      const TrackState& s = tracker.tracks()[i];
      // skip the first frames, while the velocity settles
      if (!s.usable() || f < 6) continue;
      pos2 += std::pow(distance(s.pos, truth.poses[f][i].pos), 2);
      vel2 += std::pow(distance(s.vel, truth.vel[f][i]), 2);
      ++n;
    }
  }
  const double pos_rmse = std::sqrt(pos2 / n), vel_rmse = std::sqrt(vel2 / n), raw_rmse = std::sqrt(raw2 / nraw);
  std::printf("synthetic tracking, 8 s of two simulated robots driving to random points, tilted camera, %ld frames at 25/s: markers missed %ld of %ld; "
              "raw marker centre RMSE %.2f mm; filtered position RMSE %.2f mm, velocity RMSE %.1f mm/s (n = %ld)\n",
              frames, missed, 2 * frames, raw_rmse, pos_rmse, vel_rmse, n);
  EXPECT_GT(n, 200);
  EXPECT_LT(missed, frames / 5);
  EXPECT_LT(pos_rmse, 6.0);
  EXPECT_LT(vel_rmse, 160.0);
}

TEST(Vision, CoastsThroughMissedFramesThenIsLostThenFoundAgain) {
  TrackerConfig c;
  c.lost_after_s = 0.5;
  KalmanTrack k(c);
  using S = TrackState::Status;
  EXPECT_EQ(k.state().status, S::kNeverSeen);
  k.update(0.0, std::nullopt);
  EXPECT_EQ(k.state().status, S::kNeverSeen);
  const Vec2 v{500, -200};
  auto at = [&](double t) { return Vec2{400, 1500} + v * t; };
  double t = 0;
  for (int f = 0; f < 25; ++f, t += 0.04) k.update(t, at(t));
  EXPECT_EQ(k.state().status, S::kTracking);
  EXPECT_LT(distance(k.state().vel, v), 20);
  // 0.4 s without a detection: coasting on the estimated velocity
  for (int f = 0; f < 10; ++f, t += 0.04) k.update(t, std::nullopt);
  EXPECT_EQ(k.state().status, S::kCoasting);
  EXPECT_TRUE(k.state().usable());
  EXPECT_LT(distance(k.state().pos, at(t - 0.04)), 15);
  for (int f = 0; f < 5; ++f, t += 0.04) k.update(t, at(t));
  EXPECT_EQ(k.state().status, S::kTracking);
  // 1 s without: lost
  for (int f = 0; f < 25; ++f, t += 0.04) k.update(t, std::nullopt);
  EXPECT_EQ(k.state().status, S::kLost);
  EXPECT_FALSE(k.state().usable());
  // seen again somewhere else: found, tracking from there
  const Vec2 there{2000, 300};
  k.update(t, there);
  EXPECT_EQ(k.state().status, S::kTracking);
  EXPECT_LT(distance(k.state().pos, there), 1e-9);
  // a wild measurement far from the prediction is not taken
  k.update(t + 0.04, there + Vec2{800, 0});
  EXPECT_EQ(k.state().status, S::kCoasting);
}

// the rigs open real sources through the opener a program sets (keepout-robot
// sets keepout_capture's open_source); the tests link no video I/O, so without
// one the source is refused by name, and with one it is what opens it
class OneFrame : public FrameSource {
 public:
  bool next(cv::Mat& frame, double& t_s) override {
    if (done_) return false;
    frame = cv::Mat::zeros(64, 64, CV_8UC1);
    t_s = 0;
    done_ = true;
    return true;
  }
  std::string name() const override { return "one frame"; }

 private:
  bool done_ = false;
};

std::unique_ptr<FrameSource> open_one_frame(const std::string& source, double fps) {
  if (source != "clip.mp4" || fps != 30) throw std::invalid_argument("not the source asked for");
  return std::make_unique<OneFrame>();
}

TEST(Vision, RigsOpenSourcesThroughTheOpenerTheProgramSets) {
  try {
    open_registered_source("clip.mp4", 30);
    FAIL() << "opened a source with no opener set";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("camera.source \"clip.mp4\": this program reads no camera"), std::string::npos)
        << e.what();
  }
  set_source_opener(&open_one_frame);
  const auto source = open_registered_source("clip.mp4", 30);
  set_source_opener(nullptr);
  cv::Mat frame;
  double t = -1;
  ASSERT_TRUE(source->next(frame, t));
  EXPECT_EQ(frame.rows, 64);
  EXPECT_EQ(t, 0);
  EXPECT_FALSE(source->next(frame, t));
  EXPECT_THROW(open_registered_source("clip.mp4", 30), std::runtime_error);
}

}  // namespace
}  // namespace keepout::vision
