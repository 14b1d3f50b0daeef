// The one file that calls OpenCV's ArUco API: in OpenCV 4.7 it moved from the
// contrib module (cv::aruco::detectMarkers, drawMarker, DetectorParameters::create,
// dictionaries behind a Ptr) into objdetect (cv::aruco::ArucoDetector,
// generateImageMarker, dictionaries and parameters by value). Debian 12 ships
// 4.6, Debian 13 4.10: both are built, the same parameters on each.
#include <fmt/format.h>
#include <opencv2/aruco.hpp>
#include <opencv2/core/version.hpp>
#include <opencv2/imgproc.hpp>

#include "keepout/vision.h"

#if CV_VERSION_MAJOR > 4 || (CV_VERSION_MAJOR == 4 && CV_VERSION_MINOR >= 7)
#define KEEPOUT_ARUCO_DETECTOR 1
#include <opencv2/objdetect/aruco_detector.hpp>
#endif

namespace keepout::vision {

namespace {

void tune(cv::aruco::DetectorParameters& p) {
  p.cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX;  // sub-pixel corners: millimetres, not centimetres
  // two threshold windows (7 and 23 px) instead of three: half the time, and
  // still robust to the lighting gradient of an overhead lamp
  p.adaptiveThreshWinSizeMin = 7;
  p.adaptiveThreshWinSizeMax = 23;
  p.adaptiveThreshWinSizeStep = 16;
}

#ifdef KEEPOUT_ARUCO_DETECTOR

const cv::aruco::Dictionary& dictionary() {
  static const cv::aruco::Dictionary d = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_4X4_50);
  return d;
}

const cv::aruco::ArucoDetector& detector() {
  static const cv::aruco::ArucoDetector det = [] {
    cv::aruco::DetectorParameters p;
    tune(p);
    return cv::aruco::ArucoDetector(dictionary(), p);
  }();
  return det;
}

void detect(const cv::Mat& grey, std::vector<std::vector<cv::Point2f>>& corners, std::vector<int>& ids) {
  detector().detectMarkers(grey, corners, ids);
}

void draw(int id, int side, cv::Mat& m) { cv::aruco::generateImageMarker(dictionary(), id, side, m, 1); }

#else

const cv::Ptr<cv::aruco::Dictionary>& dictionary() {
  static const cv::Ptr<cv::aruco::Dictionary> d = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_4X4_50);
  return d;
}

void detect(const cv::Mat& grey, std::vector<std::vector<cv::Point2f>>& corners, std::vector<int>& ids) {
  static const cv::Ptr<cv::aruco::DetectorParameters> params = [] {
    auto p = cv::aruco::DetectorParameters::create();
    tune(*p);
    return p;
  }();
  cv::aruco::detectMarkers(grey, dictionary(), corners, ids, params);
}

void draw(int id, int side, cv::Mat& m) { cv::aruco::drawMarker(dictionary(), id, side, m, 1); }

#endif

}  // namespace

std::vector<Detection> detect_markers(const cv::Mat& image) {
  cv::Mat grey = image;
  if (image.channels() != 1) cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  std::vector<std::vector<cv::Point2f>> corners;
  std::vector<int> ids;
  detect(grey, corners, ids);
  std::vector<Detection> out(ids.size());
  for (std::size_t i = 0; i < ids.size(); ++i) {
    out[i].id = ids[i];
    for (std::size_t k = 0; k < 4; ++k) out[i].corners[k] = {corners[i][k].x, corners[i][k].y};
  }
  std::sort(out.begin(), out.end(), [](const Detection& a, const Detection& b) { return a.id < b.id; });
  return out;
}

cv::Mat marker_image(int id, int side, int quiet) {
  cv::Mat m;
  draw(id, side, m);
  if (quiet > 0) cv::copyMakeBorder(m, m, quiet, quiet, quiet, quiet, cv::BORDER_CONSTANT, cv::Scalar(255));
  return m;
}

cv::Mat printable_marker(int id, int side, int quiet) {
  cv::Mat m = marker_image(id, side, quiet);
  // its id in small grey print at the foot of the white margin, clear of the
  // square (the margin the detector needs stays white around it)
  const std::string label = fmt::format("keepout marker {} (ArUco 4x4_50)", id);
  const double scale = std::max(0.3, quiet / 220.0);
  cv::putText(m, label, cv::Point(quiet / 4, m.rows - quiet / 4), cv::FONT_HERSHEY_SIMPLEX, scale,
              cv::Scalar(150), 1, cv::LINE_AA);
  return m;
}

}  // namespace keepout::vision
