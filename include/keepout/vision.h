// The Image Processing Module of the report's Fig. 3: an overhead camera sees
// one ArUco marker on each robot; the field is calibrated by a homography
// (from four corner markers or four configured pixel corners); each robot is
// tracked by a constant-velocity Kalman filter that coasts through missed
// detections and declares the robot lost after a while. A synthetic overhead
// camera renders the simulated world with markers, perspective, blur, noise,
// lighting changes and occlusions, so the tracker is tested against known
// ground truth. Built only when OpenCV (with its contrib ArUco module) is
// found. docs/ROBOTS.md.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "keepout/geom.h"
#include "keepout/names.h"

namespace keepout::vision {

// one marker seen in an image
struct Detection {
  int id = 0;
  std::array<Vec2, 4> corners;  // pixels, the marker's own order: top-left, top-right, bottom-right, bottom-left
};

// ArUco markers of the 4x4 dictionary (50 ids) in a grey or colour image. The
// one place keepout calls OpenCV's ArUco API (it moved in OpenCV 4.7).
std::vector<Detection> detect_markers(const cv::Mat& image);
// a marker's picture, `side` pixels square with a one-cell black border and,
// around it, `quiet` pixels of white
cv::Mat marker_image(int id, int side, int quiet = 0);
// marker_image with its id printed small in the foot of the margin, for keepout track --write-markers
cv::Mat printable_marker(int id, int side, int quiet);
constexpr int kMaxMarkerId = 49;

// pixels to field millimetres, a plane-to-plane homography
class FieldCalibration {
 public:
  FieldCalibration() = default;
  // from four image points and the field points they show (any order)
  FieldCalibration(const std::array<Vec2, 4>& pixels, const std::array<Vec2, 4>& field_mm);
  // from the centres of the four corner markers ids[i] placed at field[i]; nullopt
  // unless all four are seen
  static std::optional<FieldCalibration> from_markers(const std::vector<Detection>& seen,
                                                      const std::array<int, 4>& ids,
                                                      const std::array<Vec2, 4>& field_mm);
  bool valid() const { return valid_; }
  Vec2 to_field(Vec2 px) const;
  Vec2 to_image(Vec2 mm) const;
  // a detection's centre (mm) and heading (rad, the direction of the marker's top edge)
  Vec2 centre(const Detection& d) const;
  double heading(const Detection& d) const;

 private:
  cv::Matx33d h_;      // image -> field
  cv::Matx33d h_inv_;  // field -> image
  bool valid_ = false;
};

// --- tracking ------------------------------------------------------------------

struct TrackerConfig {
  double position_noise_mm = 4.0;      // σ of a marker centre measurement
  double accel_noise_mm_s2 = 4000.0;   // σ of the unmodelled acceleration (robots brake and turn hard)
  double heading_smoothing = 0.5;      // 0..1: weight of a new heading measurement
  double lost_after_s = 0.5;           // coasting longer than this: declared lost
};
void validate(const TrackerConfig& c);

struct TrackState {
  enum class Status : std::uint8_t { kNeverSeen, kTracking, kCoasting, kLost };
  Status status = Status::kNeverSeen;
  Vec2 pos, vel;          // mm, mm/s
  double heading = 0.0;   // rad
  double last_seen_s = 0.0;
  std::array<double, 4> variance{};  // diagonal of the covariance (x, y, vx, vy)
  bool usable() const { return status == Status::kTracking || status == Status::kCoasting; }
};
inline constexpr Name<TrackState::Status> kTrackStatusNames[] = {{"never-seen", TrackState::Status::kNeverSeen},
                                                                 {"tracking", TrackState::Status::kTracking},
                                                                 {"coasting", TrackState::Status::kCoasting},
                                                                 {"lost", TrackState::Status::kLost}};
std::string_view to_string(TrackState::Status s);

// a constant-velocity Kalman filter, state (x, y, vx, vy)
class KalmanTrack {
 public:
  explicit KalmanTrack(const TrackerConfig& c);
  // predicts to time t, then (when z is given) corrects with a measured centre
  void update(double t_s, const std::optional<Vec2>& z, std::optional<double> heading = std::nullopt);
  const TrackState& state() const { return s_; }

 private:
  TrackerConfig c_;
  TrackState s_;
  double t_ = 0.0;
  cv::Matx44d p_;  // covariance
};

// The robots' tracks from one camera: marker id -> robot index.
class Tracker {
 public:
  Tracker(const TrackerConfig& c, std::vector<int> robot_markers);
  // one frame at time t: detections (already in field mm by `cal`)
  void update(double t_s, const std::vector<Detection>& seen, const FieldCalibration& cal);
  const std::vector<TrackState>& tracks() const { return states_; }
  const std::vector<int>& markers() const { return markers_; }

 private:
  TrackerConfig c_;
  std::vector<int> markers_;
  std::vector<KalmanTrack> tracks_;
  std::vector<TrackState> states_;
};

// --- a synthetic overhead camera ---------------------------------------------------

struct CameraConfig {
  int width_px = 960, height_px = 800;
  // where the field's corners (0,0), (W,0), (W,H), (0,H) appear: a tilted camera
  // sees a trapezoid; empty: a straight-down view with a margin
  std::vector<Vec2> field_corners_px;
  double marker_mm = 120.0;           // robot markers' side
  double corner_marker_mm = 160.0;    // calibration markers' side
  double blur_px = 0.8;               // Gaussian σ (0: none)
  double noise = 6.0;                 // σ of per-pixel noise, grey levels
  double lighting = 0.25;             // brightness swings by up to this fraction, slowly, with a gradient
  double occlusion_rate = 0.0;        // chance per marker per frame that a blob hides part of it
  std::uint64_t seed = 1;
};

// a marker to draw: where (field mm) and which way its top edge faces
struct MarkerPose {
  int id = 0;
  Vec2 pos;
  double heading = 0.0;
  bool hidden = false;  // fully covered this frame (a hand, another robot)
};

// Renders marker poses into frames, with its own seeded noise (Rng): the same
// poses and seed, the same pixels. Owns its images; one thread a camera
class SyntheticCamera {
 public:
  SyntheticCamera(const CameraConfig& c, double field_w_mm, double field_h_mm);
  // the four calibration markers: ids and their centres (outside the field's corners)
  const std::array<int, 4>& corner_ids() const { return corner_ids_; }
  const std::array<Vec2, 4>& corner_centres_mm() const { return corner_mm_; }
  // the true field -> image mapping
  const FieldCalibration& truth() const { return truth_; }
  // one grey frame at time t
  cv::Mat render(const std::vector<MarkerPose>& robots, double t_s);

 private:
  void draw_marker(cv::Mat& img, int id, Vec2 centre_mm, double heading, double side_mm);
  CameraConfig c_;
  double w_, h_;
  std::array<int, 4> corner_ids_ = {0, 1, 2, 3};
  std::array<Vec2, 4> corner_mm_;
  FieldCalibration truth_;
  Rng rng_;  // keepout's own generator: the same draws on every standard library
  std::vector<cv::Mat> marker_cache_;
};

// Ground truth for the tracker: robots of the simulator (acceleration-limited,
// as in the game) sent to random points every 0.6 s, seen every 1/fps s;
// marker ids first_marker, first_marker + 1, ...; headings along the velocity
struct TruthFrame {
  double t_s = 0.0;
  std::vector<MarkerPose> markers;
  std::vector<Vec2> velocities;
};
std::vector<TruthFrame> random_drive(double seconds, double fps, int robots, int first_marker, std::uint64_t seed);

// --- frame sources ------------------------------------------------------------------

// frames from a camera index ("0"), a video file, or a folder of images (read
// in name order at `fps`); throws std::runtime_error naming the source
class FrameSource {
 public:
  virtual ~FrameSource() = default;
  // the next frame and its time; false at the end
  virtual bool next(cv::Mat& frame, double& t_s) = 0;
  virtual std::string name() const = 0;
};
// open_source is in keepout_capture (src/vision/capture.cc), the one part of
// keepout's vision that needs OpenCV's video and image I/O: a program that
// links it and wants the rigs to read real sources calls
// set_source_opener(&open_source) at start (keepout-robot does). Without it a
// rig's open_registered_source throws, naming the source.
std::unique_ptr<FrameSource> open_source(const std::string& source, double fps = 25.0);
using SourceOpener = std::unique_ptr<FrameSource> (*)(const std::string& source, double fps);
void set_source_opener(SourceOpener opener);
std::unique_ptr<FrameSource> open_registered_source(const std::string& source, double fps);

// detections and estimates drawn over a frame (colour)
cv::Mat overlay(const cv::Mat& frame, const std::vector<Detection>& seen, const Tracker& tracker,
                const FieldCalibration& cal);

}  // namespace keepout::vision
