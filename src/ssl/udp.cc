// UDP sockets for SSL-Vision and grSim: unicast and IPv4 multicast
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cstring>

#include <fmt/format.h>

#include "keepout/ssl.h"

namespace keepout::ssl {

namespace {

constexpr std::size_t kMaxDatagram = 65536;

std::string reason() { return std::strerror(errno); }

sockaddr_in address_of(const Endpoint& e) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(e.port));
  if (::inet_pton(AF_INET, e.host.c_str(), &a.sin_addr) != 1)
    throw std::invalid_argument(fmt::format("\"{}\" is not an IPv4 address", e.host));
  return a;
}

}  // namespace

std::string Endpoint::str() const { return fmt::format("{}:{}", host, port); }

bool Endpoint::multicast() const {
  in_addr a{};
  return ::inet_pton(AF_INET, host.c_str(), &a) == 1 && (ntohl(a.s_addr) >> 28) == 0xe;  // 224.0.0.0/4
}

Endpoint parse_endpoint(std::string_view text) {
  const auto colon = text.rfind(':');
  if (colon == std::string_view::npos)
    throw std::invalid_argument(fmt::format("\"{}\" is not HOST:PORT (such as 224.5.23.2:10020)", text));
  Endpoint e{std::string(text.substr(0, colon)), 0};
  const std::string_view port = text.substr(colon + 1);
  const auto [end, ec] = std::from_chars(port.data(), port.data() + port.size(), e.port);
  if (port.empty() || ec != std::errc{} || end != port.data() + port.size() || e.port < 0 || e.port > 65535)
    throw std::invalid_argument(fmt::format("\"{}\": the port must be a number from 0 to 65535", text));
  (void)address_of(e);  // the host must be an IPv4 address
  return e;
}

UdpSocket::UdpSocket() : name_("udp sender") {
  fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd_ < 0) throw std::runtime_error(fmt::format("cannot open a UDP socket: {}", reason()));
}

UdpSocket::UdpSocket(const Endpoint& at, const std::string& interface) : name_(at.str()) {
  fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd_ < 0) throw std::runtime_error(fmt::format("{}: cannot open a UDP socket: {}", name_, reason()));
  const int one = 1;
  ::setsockopt(fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);  // several listeners of one multicast group
  sockaddr_in a = address_of(at);
  const bool group = at.multicast();
  if (group) a.sin_addr.s_addr = htonl(INADDR_ANY);  // a group's datagrams come to any address of the port
  if (::bind(fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0) {
    const std::string why = reason();
    ::close(fd_);
    throw std::runtime_error(fmt::format("{}: cannot listen: {}", name_, why));
  }
  if (group) {
    ip_mreq m{};
    m.imr_multiaddr = address_of(at).sin_addr;
    m.imr_interface.s_addr = htonl(INADDR_ANY);
    if (!interface.empty()) m.imr_interface = address_of({interface, 0}).sin_addr;
    if (::setsockopt(fd_, IPPROTO_IP, IP_ADD_MEMBERSHIP, &m, sizeof m) != 0) {
      const std::string why = reason();
      ::close(fd_);
      throw std::runtime_error(fmt::format("{}: cannot join the multicast group{}: {}", name_,
                                           interface.empty() ? "" : " on " + interface, why));
    }
  }
}

UdpSocket::~UdpSocket() {
  if (fd_ >= 0) ::close(fd_);
}

UdpSocket::UdpSocket(UdpSocket&& o) noexcept : fd_(o.fd_), name_(std::move(o.name_)), buf_(std::move(o.buf_)) {
  o.fd_ = -1;
}

UdpSocket& UdpSocket::operator=(UdpSocket&& o) noexcept {
  if (this != &o) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = o.fd_;
    name_ = std::move(o.name_);
    buf_ = std::move(o.buf_);
    o.fd_ = -1;
  }
  return *this;
}

void UdpSocket::send(const Endpoint& to, std::string_view bytes) {
  const sockaddr_in a = address_of(to);
  const ssize_t n = ::sendto(fd_, bytes.data(), bytes.size(), 0, reinterpret_cast<const sockaddr*>(&a), sizeof a);
  // nothing listening yet (ECONNREFUSED from an earlier datagram) is not an error for UDP
  if (n < 0 && errno != ECONNREFUSED)
    throw std::runtime_error(fmt::format("{}: cannot send {} bytes: {}", to.str(), bytes.size(), reason()));
}

std::optional<std::string> UdpSocket::receive(std::chrono::milliseconds timeout) {
  std::string buf;
  Endpoint from;
  if (!receive(buf, from, timeout)) return std::nullopt;
  return buf;
}

bool UdpSocket::receive(std::string& into, Endpoint& from, std::chrono::milliseconds timeout) {
  pollfd p{fd_, POLLIN, 0};
  int r = 0;
  do {
    r = ::poll(&p, 1, static_cast<int>(timeout.count()));
  } while (r < 0 && errno == EINTR);
  if (r < 0) throw std::runtime_error(fmt::format("{}: cannot wait for a datagram: {}", name_, reason()));
  if (r == 0) return false;
  // into the socket's own buffer, then only the datagram's bytes into `into`
  // (no 64 KB cleared a datagram: a flood of small ones stays cheap)
  buf_.resize(kMaxDatagram);
  sockaddr_in a{};
  socklen_t len = sizeof a;
  const ssize_t n = ::recvfrom(fd_, buf_.data(), buf_.size(), 0, reinterpret_cast<sockaddr*>(&a), &len);
  if (n < 0) {
    into.clear();
    if (errno == EINTR || errno == EAGAIN || errno == ECONNREFUSED) return false;
    throw std::runtime_error(fmt::format("{}: cannot receive: {}", name_, reason()));
  }
  into.assign(buf_.data(), static_cast<std::size_t>(n));
  char host[INET_ADDRSTRLEN] = {};
  if (a.sin_family == AF_INET && ::inet_ntop(AF_INET, &a.sin_addr, host, sizeof host) != nullptr) {
    from.host = host;
    from.port = ntohs(a.sin_port);
  } else {
    from = {};
  }
  return true;
}

int UdpSocket::port() const {
  sockaddr_in a{};
  socklen_t len = sizeof a;
  if (::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len) != 0) return -1;
  return ntohs(a.sin_port);
}

}  // namespace keepout::ssl
