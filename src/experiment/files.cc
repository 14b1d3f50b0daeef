// files.h: outputs written atomically (or through to devices and FIFOs), inputs
// read with a bound
#include "keepout/files.h"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <istream>
#include <stdexcept>

#include <fmt/format.h>

namespace keepout {

std::string read_input_file(const std::string& path, std::string_view what, std::size_t max_bytes) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (fs::is_directory(st)) throw std::runtime_error(fmt::format("{}: is a directory, not a {}", path, what));
  // a FIFO could block forever and a device (/dev/zero) never end: only a
  // regular file is read, or a pipe this process was handed (/dev/stdin,
  // /dev/fd/N: a shell's <(...)), which ends when its writer does
  const bool handed = path == "/dev/stdin" || path.starts_with("/dev/fd/") || path.starts_with("/proc/self/fd/");
  if (fs::exists(st) && !fs::is_regular_file(st) && !(handed && fs::is_fifo(st))) {
    const char* kind = fs::is_fifo(st) ? "a FIFO" : fs::is_character_file(st) ? "a character device"
                       : fs::is_block_file(st) ? "a block device" : fs::is_socket(st) ? "a socket" : "not a regular file";
    throw std::runtime_error(fmt::format("{}: is {}; a {} is read from a regular file", path, kind, what));
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(fmt::format("{}: cannot read {}: {}", path, what, std::strerror(errno)));
  std::string out;
  char buf[1 << 16];
  while (in.read(buf, sizeof buf) || in.gcount() > 0) {
    out.append(buf, static_cast<std::size_t>(in.gcount()));
    if (out.size() > max_bytes)
      throw std::runtime_error(fmt::format("{}: larger than {} bytes; not a {}", path, max_bytes, what));
  }
  if (in.bad()) throw std::runtime_error(fmt::format("{}: cannot read {}: {}", path, what, std::strerror(errno)));
  return out;
}

void check_memory(double bytes, std::string_view what) {
  const double have = static_cast<double>(::sysconf(_SC_PHYS_PAGES)) * static_cast<double>(::sysconf(_SC_PAGE_SIZE));
  constexpr double kGiB = 1024.0 * 1024.0 * 1024.0;
  if (have > 0 && bytes > have)
    throw std::invalid_argument(fmt::format("{} would need {:.1f} GiB of memory; this machine has {:.1f} GiB", what,
                                            bytes / kGiB, have / kGiB));
}

bool read_bounded_line(std::istream& in, std::string& line, std::size_t max_bytes, std::string_view where,
                       bool* too_long) {
  line.clear();
  if (too_long != nullptr) *too_long = false;
  std::streambuf* sb = in.rdbuf();
  for (;;) {
    const int c = sb->sbumpc();
    if (c == std::char_traits<char>::eof()) {
      in.setstate(std::ios::eofbit);
      return !line.empty();
    }
    if (c == '\n') return true;
    if (line.size() == max_bytes && too_long != nullptr) {
      line.clear();
      *too_long = true;
      for (int d = c; d != '\n' && d != std::char_traits<char>::eof(); d = sb->sbumpc()) {}
      return true;
    }
    if (line.size() == max_bytes)
      throw std::runtime_error(fmt::format("{}: a line longer than {} bytes", where, max_bytes));
    line.push_back(static_cast<char>(c));
  }
}

OutputTarget output_target(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::path p = path;
  // follow a chain of links by hand, so that a dangling one names a new file
  for (int hops = 0; fs::is_symlink(fs::symlink_status(p, ec)); ++hops) {
    if (hops == 40) throw std::runtime_error(fmt::format("{}: too many levels of symbolic links", path));
    const fs::path to = fs::read_symlink(p, ec);
    if (ec) throw std::runtime_error(fmt::format("{}: cannot read the link: {}", path, ec.message()));
    p = to.is_absolute() ? to : p.parent_path() / to;
  }
  const fs::file_status st = fs::status(p, ec);
  if (fs::is_directory(st))
    throw std::runtime_error(fmt::format("{}: is a directory, not a file to write", path));
  const bool through = fs::exists(st) && !fs::is_regular_file(st);
  if (!through) {  // a temporary goes beside it: its folder must be there, and writable
    const fs::path dir = p.parent_path().empty() ? fs::path(".") : p.parent_path();
    if (!fs::is_directory(dir, ec))
      throw std::runtime_error(fmt::format("{}: the folder {} does not exist", path, dir.string()));
    if (::access(dir.c_str(), W_OK) != 0)
      throw std::runtime_error(fmt::format("{}: the folder {} is not writable: {}", path, dir.string(),
                                           std::strerror(errno)));
  }
  return {p.string(), through};
}

std::string temporary_beside(const std::string& path, std::string_view ext) {
  static std::atomic<std::uint64_t> counter{0};
  return fmt::format("{}.partial-{}-{}{}", path, ::getpid(), counter.fetch_add(1), ext);
}

namespace {

void sync_file(const std::string& tmp) {
  const int fd = ::open(tmp.c_str(), O_RDONLY);
  if (fd < 0 || ::fsync(fd) != 0) {
    const int err = errno;
    if (fd >= 0) ::close(fd);
    throw std::runtime_error(fmt::format("{}: fsync failed: {}", tmp, std::strerror(err)));
  }
  ::close(fd);
}

void rename_over(const std::string& tmp, const std::string& path) {
  if (std::rename(tmp.c_str(), path.c_str()) != 0)
    throw std::runtime_error(
        fmt::format("{}: cannot rename from {}: {}", path, tmp, std::strerror(errno)));
  const std::string dir = std::filesystem::path(path).parent_path().string();
  if (const int d = ::open(dir.empty() ? "." : dir.c_str(), O_RDONLY); d >= 0) {
    ::fsync(d);
    ::close(d);
  }
}

}  // namespace

void publish(const std::string& tmp, const std::string& path) {
  sync_file(tmp);  // the data reaches the disk before the name points at it
  rename_over(tmp, path);
}

AtomicFile::AtomicFile(std::string path) : path_(std::move(path)), target_(output_target(path_)) {
  if (!target_.through) tmp_ = temporary_beside(target_.path);
  const std::string& name = target_.through ? target_.path : tmp_;
  errno = 0;
  // through a device or FIFO: no truncation to ask for, and none possible
  out_.open(name, target_.through ? std::ios::binary | std::ios::out
                                  : std::ios::binary | std::ios::out | std::ios::trunc);
  if (!out_)
    throw std::runtime_error(fmt::format("{}: cannot open for writing: {}", path_,
                                         errno ? std::strerror(errno) : "unknown error"));
}

AtomicFile::~AtomicFile() {
  if (!committed_) {
    out_.close();
    if (!tmp_.empty()) std::remove(tmp_.c_str());
  }
}

void AtomicFile::prepare() {
  if (prepared_) return;
  // errno is what the stream's failing write left (ENOSPC for a full device)
  out_.flush();
  if (!out_)
    throw std::runtime_error(fmt::format("{}: write failed: {}", target_.through ? path_ : tmp_,
                                         errno ? std::strerror(errno) : "unknown error"));
  out_.close();
  if (!out_) throw std::runtime_error(fmt::format("{}: write failed on close", target_.through ? path_ : tmp_));
  if (!target_.through) sync_file(tmp_);
  prepared_ = true;
}

void AtomicFile::commit() {
  prepare();
  if (!target_.through) rename_over(tmp_, target_.path);
  committed_ = true;
}

}  // namespace keepout
