// frames from a camera, a video file or a folder of images: the part of
// keepout's vision that needs OpenCV's video and image I/O (and their couple of
// hundred shared libraries), kept in keepout_capture, which only the
// keepout-robot binary links; it sets itself as the rigs' opener
// (set_source_opener in keepout/vision.h)
#include <algorithm>
#include <filesystem>

#include <fmt/format.h>
#include <opencv2/core/utils/logger.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "keepout/vision.h"

namespace keepout::vision {

namespace {

class CaptureSource : public FrameSource {
 public:
  CaptureSource(cv::VideoCapture cap, std::string name, double fps) : cap_(std::move(cap)), name_(std::move(name)), fps_(fps) {}
  bool next(cv::Mat& frame, double& t_s) override {
    if (!cap_.read(frame) || frame.empty()) return false;
    const double ms = cap_.get(cv::CAP_PROP_POS_MSEC);
    t_s = ms > 0 ? ms / 1000.0 : static_cast<double>(n_) / fps_;
    ++n_;
    return true;
  }
  std::string name() const override { return name_; }

 private:
  cv::VideoCapture cap_;
  std::string name_;
  double fps_;
  long n_ = 0;
};

class FolderSource : public FrameSource {
 public:
  FolderSource(std::vector<std::filesystem::path> files, std::string name, double fps)
      : files_(std::move(files)), name_(std::move(name)), fps_(fps) {}
  bool next(cv::Mat& frame, double& t_s) override {
    if (i_ >= files_.size()) return false;
    frame = cv::imread(files_[i_].string(), cv::IMREAD_GRAYSCALE);
    if (frame.empty()) throw std::runtime_error(fmt::format("{}: not an image OpenCV can read", files_[i_].string()));
    t_s = static_cast<double>(i_) / fps_;
    ++i_;
    return true;
  }
  std::string name() const override { return name_; }

 private:
  std::vector<std::filesystem::path> files_;
  std::string name_;
  double fps_;
  std::size_t i_ = 0;
};

}  // namespace

std::unique_ptr<FrameSource> open_source(const std::string& source, double fps) {
  namespace fs = std::filesystem;
  if (!(fps > 0)) throw std::invalid_argument("camera fps must be positive");
  if (!source.empty() && std::all_of(source.begin(), source.end(), [](char c) { return c >= '0' && c <= '9'; })) {
    // a camera index is /dev/videoN: a few digits (std::stoi would throw a bare "stoi" past int)
    if (source.size() > 4)
      throw std::runtime_error(fmt::format("camera {}: not a camera index (0 to 9999, /dev/video0 on)", source));
    // OpenCV's back ends each log a warning when there is no such camera;
    // the error below says it once, in keepout's words
    const auto level = cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_ERROR);
    cv::VideoCapture cap(std::stoi(source));
    cv::utils::logging::setLogLevel(level);
    if (!cap.isOpened()) throw std::runtime_error(fmt::format("camera {}: cannot open (is one connected? /dev/video{})", source, source));
    return std::make_unique<CaptureSource>(std::move(cap), "camera " + source, fps);
  }
  if (fs::is_directory(source)) {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(source)) {
      std::string ext = e.path().extension().string();
      std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
      if (ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".bmp" || ext == ".pgm" || ext == ".tif")
        files.push_back(e.path());
    }
    if (files.empty()) throw std::runtime_error(fmt::format("{}: no images (.png, .jpg, .bmp, .pgm, .tif) in the folder", source));
    std::sort(files.begin(), files.end());
    return std::make_unique<FolderSource>(std::move(files), source, fps);
  }
  if (!fs::exists(source)) throw std::runtime_error(fmt::format("{}: no such file, folder or camera index", source));
  cv::VideoCapture cap(source);
  if (!cap.isOpened()) throw std::runtime_error(fmt::format("{}: not a video OpenCV can read", source));
  return std::make_unique<CaptureSource>(std::move(cap), source, fps);
}

}  // namespace keepout::vision
