// links to a brick: a serial device in raw mode, or a Bluetooth RFCOMM socket
#include <cerrno>
#include <cstring>

#include <fcntl.h>
#include <poll.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <fmt/format.h>

#include "keepout/robot.h"

#ifdef KEEPOUT_HAVE_BLUETOOTH
#include <bluetooth/bluetooth.h>
#include <bluetooth/rfcomm.h>
#endif

namespace keepout::robot {

namespace {

std::string errno_text() { return std::strerror(errno); }

// a file descriptor that reads with a time-out
class FdLink : public Link {
 public:
  FdLink(int fd, std::string name) : fd_(fd), name_(std::move(name)) {}
  ~FdLink() override { ::close(fd_); }

  void write(std::span<const std::uint8_t> bytes) override {
    std::size_t done = 0;
    while (done < bytes.size()) {
      const ssize_t n = ::write(fd_, bytes.data() + done, bytes.size() - done);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
        pollfd p{fd_, POLLOUT, 0};
        ::poll(&p, 1, 100);
        continue;
      }
      if (n <= 0) throw LinkError(fmt::format("{}: write failed: {}", name_, errno_text()));
      done += static_cast<std::size_t>(n);
    }
  }

  void read(std::span<std::uint8_t> out, Millis timeout) override {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    std::size_t got = 0;
    while (got < out.size()) {
      const auto left = std::chrono::duration_cast<Millis>(deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0)
        throw LinkError(fmt::format("{}: no reply within {} ms ({} of {} bytes)", name_, timeout.count(), got,
                                    out.size()));
      pollfd p{fd_, POLLIN, 0};
      const int r = ::poll(&p, 1, static_cast<int>(left.count()));
      if (r < 0 && errno == EINTR) continue;
      if (r < 0) throw LinkError(fmt::format("{}: poll failed: {}", name_, errno_text()));
      if (r == 0) continue;
      const ssize_t n = ::read(fd_, out.data() + got, out.size() - got);
      if (n < 0 && (errno == EINTR || errno == EAGAIN)) continue;
      if (n <= 0) throw LinkError(fmt::format("{}: the link closed ({})", name_, n == 0 ? "end of file" : errno_text()));
      got += static_cast<std::size_t>(n);
    }
  }

  std::string name() const override { return name_; }

 private:
  int fd_;
  std::string name_;
};

}  // namespace

std::unique_ptr<Link> open_serial(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDWR | O_NOCTTY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) throw LinkError(fmt::format("{}: cannot open: {}", path, errno_text()));
  termios t{};
  if (::tcgetattr(fd, &t) == 0) {
    ::cfmakeraw(&t);
    t.c_cflag |= CLOCAL | CREAD;
    t.c_cflag &= ~static_cast<tcflag_t>(CRTSCTS | CSTOPB | PARENB);
    t.c_cc[VMIN] = 0;
    t.c_cc[VTIME] = 0;
    ::cfsetispeed(&t, B115200);
    ::cfsetospeed(&t, B115200);
    if (::tcsetattr(fd, TCSANOW, &t) != 0) {
      const std::string why = errno_text();
      ::close(fd);
      throw LinkError(fmt::format("{}: cannot set raw mode: {}", path, why));
    }
    ::tcflush(fd, TCIOFLUSH);  // nothing stale from before
  }
  // (not a terminal, e.g. a FIFO: used as it is)
  return std::make_unique<FdLink>(fd, path);
}

bool have_bluetooth() {
#ifdef KEEPOUT_HAVE_BLUETOOTH
  return true;
#else
  return false;
#endif
}

std::unique_ptr<Link> open_rfcomm(const std::string& address, int channel) {
#ifdef KEEPOUT_HAVE_BLUETOOTH
  sockaddr_rc addr{};
  addr.rc_family = AF_BLUETOOTH;
  addr.rc_channel = static_cast<std::uint8_t>(channel);
  if (address.size() != 17 || ::str2ba(address.c_str(), &addr.rc_bdaddr) != 0)
    throw LinkError(fmt::format("bluetooth address \"{}\": expected six hex pairs like 00:16:53:0a:0b:0c", address));
  const int fd = ::socket(AF_BLUETOOTH, SOCK_STREAM | SOCK_CLOEXEC, BTPROTO_RFCOMM);
  if (fd < 0) throw LinkError(fmt::format("{}: no RFCOMM socket: {}", address, errno_text()));
  if (::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    const std::string why = errno_text();
    ::close(fd);
    throw LinkError(fmt::format("{} channel {}: cannot connect: {} (paired? switched on? Bluetooth visible?)", address,
                                channel, why));
  }
  return std::make_unique<FdLink>(fd, fmt::format("bt:{}", address));
#else
  (void)channel;
  throw LinkError(fmt::format("{}: keepout was built without BlueZ (apt-get install libbluetooth-dev, then "
                              "rebuild), or bind the brick with `rfcomm bind` and use its /dev/rfcommN",
                              address));
#endif
}

}  // namespace keepout::robot
