#include "host_link.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>

namespace rams::device_sim {
namespace {
void setNonBlocking(int fd) { fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) | O_NONBLOCK); }
std::string systemError(const char* what) { return std::string(what) + ": " + std::strerror(errno); }
}  // namespace

HostLink::~HostLink() {
  if (client_fd_ >= 0) close(client_fd_);
  if (pty_slave_fd_ >= 0) close(pty_slave_fd_);
  if (listen_fd_ >= 0) close(listen_fd_);
}

bool HostLink::openPty(std::string& error) {
  const int master = posix_openpt(O_RDWR | O_NOCTTY);
  if (master < 0 || grantpt(master) != 0 || unlockpt(master) != 0) {
    error = systemError("cannot create a pseudo-terminal");
    return false;
  }
  const char* name = ptsname(master);
  if (!name) {
    error = systemError("ptsname");
    return false;
  }
  path_ = name;
  pty_slave_fd_ = open(name, O_RDWR | O_NOCTTY);
  if (pty_slave_fd_ < 0) {
    error = systemError("cannot open the pty slave");
    return false;
  }
  // Raw bytes, like a CDC-ACM port: no echo, no line editing, no CR/LF translation.
  termios settings{};
  tcgetattr(pty_slave_fd_, &settings);
  cfmakeraw(&settings);
  tcsetattr(pty_slave_fd_, TCSANOW, &settings);
  setNonBlocking(master);
  client_fd_ = master;
  return true;
}

bool HostLink::listenTcp(uint16_t port, std::string& error) {
  tcp_ = true;
  listen_fd_ = socket(AF_INET, SOCK_STREAM, 0);
  const int yes = 1;
  setsockopt(listen_fd_, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(port);
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (listen_fd_ < 0 || bind(listen_fd_, reinterpret_cast<sockaddr*>(&address), sizeof address) != 0 ||
      listen(listen_fd_, 1) != 0) {
    error = systemError("cannot listen on 127.0.0.1");
    return false;
  }
  socklen_t length = sizeof address;
  getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&address), &length);
  port_ = ntohs(address.sin_port);
  setNonBlocking(listen_fd_);
  path_ = "127.0.0.1:" + std::to_string(port_);
  return true;
}

void HostLink::acceptClient() {
  const int fd = accept(listen_fd_, nullptr, nullptr);
  if (fd < 0) return;
  setNonBlocking(fd);
  client_fd_ = fd;
  new_connection_ = true;
  std::fprintf(stderr, "rams-device-sim: gateway connected on %s\n", path_.c_str());
}

void HostLink::closeClient() {
  close(client_fd_);
  client_fd_ = -1;
  std::fprintf(stderr, "rams-device-sim: gateway disconnected from %s\n", path_.c_str());
}

size_t HostLink::write(const uint8_t* data, size_t size) {
  size_t written = 0;
  while (written < size && transmit_.push(data[written])) ++written;
  return written;
}

size_t HostLink::read(uint8_t* data, size_t capacity) {
  size_t count = 0;
  while (count < capacity && receive_.pop(data[count])) ++count;
  return count;
}

void HostLink::pump(const std::vector<uint8_t>& noise) {
  if (tcp_ && client_fd_ < 0) acceptClient();
  if (client_fd_ < 0) {
    // Nobody listens: a USB device with no host drops what it cannot send.
    uint8_t byte;
    while (transmit_.pop(byte)) ++dropped_;
    return;
  }
  uint8_t buffer[4096];
  for (int round = 0; round < 4; ++round) {
    const ssize_t got = ::read(client_fd_, buffer, sizeof buffer);
    if (got > 0) {
      for (ssize_t i = 0; i < got; ++i) receive_.push(buffer[i]);
      continue;
    }
    if (got == 0 && tcp_) closeClient();
    break;
  }
  if (client_fd_ < 0) return;
  if (!noise.empty()) {
    [[maybe_unused]] const ssize_t ignored = ::write(client_fd_, noise.data(), noise.size());
  }
  // Send what the OS takes. The rest stays queued and the ring is only refilled from the application
  // once it is sent, so a stalled reader makes writeSpace() shrink (flow control) instead of losing bytes.
  if (pending_.empty()) {
    uint8_t byte;
    while (transmit_.pop(byte)) pending_.push_back(byte);
  }
  if (pending_.empty()) return;
  const ssize_t sent = ::write(client_fd_, pending_.data(), pending_.size());
  if (sent > 0) {
    pending_.erase(pending_.begin(), pending_.begin() + sent);
  } else if (sent < 0 && errno != EAGAIN && errno != EWOULDBLOCK && tcp_) {
    pending_.clear();
    closeClient();
  }
}

FileFlash::FileFlash(std::string path) : path_(std::move(path)), bytes_(kSlots * kSlotSize, 0xFF) {
  if (path_.empty()) return;
  std::ifstream in(path_, std::ios::binary);
  if (!in) return;
  in.read(reinterpret_cast<char*>(bytes_.data()), static_cast<std::streamsize>(bytes_.size()));
}

bool FileFlash::store() {
  if (path_.empty()) return true;
  const std::string temporary = path_ + ".tmp";
  {
    std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(bytes_.data()), static_cast<std::streamsize>(bytes_.size()));
    if (!out) return false;
  }
  return std::rename(temporary.c_str(), path_.c_str()) == 0;
}

bool FileFlash::erase(int slot) {
  if (slot < 0 || slot >= kSlots) return false;
  std::memset(bytes_.data() + slot * kSlotSize, 0xFF, kSlotSize);
  return store();
}

bool FileFlash::program(int slot, size_t offset, const uint8_t* data, size_t size) {
  if (slot < 0 || slot >= kSlots || offset > kSlotSize || size > kSlotSize - offset) return false;
  for (size_t i = 0; i < size; ++i) bytes_[slot * kSlotSize + offset + i] &= data[i];
  return store();
}

bool FileFlash::read(int slot, size_t offset, uint8_t* data, size_t size) const {
  if (slot < 0 || slot >= kSlots || offset > kSlotSize || size > kSlotSize - offset) return false;
  std::memcpy(data, bytes_.data() + slot * kSlotSize + offset, size);
  return true;
}

}  // namespace rams::device_sim
