#include "host_link.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>

#include "rams/host/log.hpp"

namespace rams::device_sim {
namespace {
void setNonBlocking(int fd) { fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) | O_NONBLOCK); }
std::string systemError(const char* what) { return std::string(what) + ": " + std::strerror(errno); }
}  // namespace

HostLink::~HostLink() {
  if (client_fd_ >= 0) close(client_fd_);
  if (pty_slave_fd_ >= 0) close(pty_slave_fd_);
  if (listen_fd_ >= 0) close(listen_fd_);
  if (!stable_link_.empty()) {
    // Another simulator may have taken the name over since: only remove our own link.
    char target[4096];
    const ssize_t length = readlink(stable_link_.c_str(), target, sizeof target - 1);
    if (length >= 0 && std::string(target, static_cast<size_t>(length)) == path_) unlink(stable_link_.c_str());
  }
}

bool HostLink::openPty(const std::string& stable_link, std::string& error) {
  const int master = posix_openpt(O_RDWR | O_NOCTTY);
  if (master < 0 || grantpt(master) != 0 || unlockpt(master) != 0) {
    error = systemError("cannot create a pseudo-terminal");
    return false;
  }
  client_fd_ = master;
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
  if (!stable_link.empty()) {
    struct stat existing{};
    if (lstat(stable_link.c_str(), &existing) == 0 && !S_ISLNK(existing.st_mode)) {
      error = "--pty-link " + stable_link + " exists and is not a symlink: not replacing it";
      return false;
    }
    // Made under a temporary name and renamed over the old one, so the path never points nowhere.
    const std::string temporary = stable_link + ".new-" + std::to_string(getpid());
    unlink(temporary.c_str());
    if (symlink(path_.c_str(), temporary.c_str()) != 0 || std::rename(temporary.c_str(), stable_link.c_str()) != 0) {
      error = systemError(("cannot create the symlink " + stable_link).c_str());
      unlink(temporary.c_str());
      return false;
    }
    stable_link_ = stable_link;
  }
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
  host::logInfo("device_sim", "gateway connected on " + path_);
}

void HostLink::closeClient() {
  close(client_fd_);
  client_fd_ = -1;
  host::logInfo("device_sim", "gateway disconnected from " + path_);
}

void HostLink::corruptBytes(double fraction, uint64_t seed) {
  corrupt_fraction_ = fraction;
  corrupt_random_.seed(seed);
}

void HostLink::noteMeasurements(uint32_t frames, uint32_t samples) {
  if (frames == 0) return;
  markers_.push_back({accepted_, frames, samples});
}

void HostLink::settle(size_t count, bool sent) {
  settled_ += count;
  while (!markers_.empty() && markers_.front().end <= settled_) {
    if (sent) {
      delivery_.measurement_frames += markers_.front().frames;
      delivery_.measurement_samples += markers_.front().samples;
    }
    markers_.pop_front();
  }
}

void HostLink::moveToPending() {
  std::uniform_real_distribution<double> chance(0.0, 1.0);
  std::uniform_int_distribution<int> bit(0, 7);
  uint8_t byte;
  while (transmit_.pop(byte)) {
    if (corrupt_fraction_ > 0 && chance(corrupt_random_) < corrupt_fraction_) {
      byte = static_cast<uint8_t>(byte ^ (1u << bit(corrupt_random_)));
      ++delivery_.corrupted_bytes;
    }
    pending_.push_back(byte);
  }
}

void HostLink::pump(const std::vector<uint8_t>& noise) {
  if (tcp_ && client_fd_ < 0) acceptClient();
  if (client_fd_ < 0) {
    // Nobody listens: a USB device with no host drops what it cannot send.
    const size_t lost = transmit_.size();
    uint8_t byte;
    while (transmit_.pop(byte)) {
    }
    dropped_ += lost;
    settle(lost, false);
    return;
  }
  uint8_t buffer[4096];
  for (int round = 0; round < 4; ++round) {
    const ssize_t got = ::read(client_fd_, buffer, sizeof buffer);
    if (got > 0) {
      receive_.write(buffer, static_cast<size_t>(got));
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
  if (pending_.empty()) moveToPending();
  if (pending_.empty()) return;
  const ssize_t sent = ::write(client_fd_, pending_.data(), pending_.size());
  if (sent > 0) {
    pending_.erase(pending_.begin(), pending_.begin() + sent);
    settle(static_cast<size_t>(sent), true);
  } else if (sent < 0 && errno != EAGAIN && errno != EWOULDBLOCK && tcp_) {
    dropped_ += pending_.size();
    settle(pending_.size(), false);
    pending_.clear();
    closeClient();
  }
}

size_t HostLink::flush(int timeout_ms) {
  // A pty loses what its reader has not read yet when the master closes, so wait for that too. FIONREAD sees
  // only what reached the reader's line discipline, not bytes still in the kernel's flip buffer on their way
  // there: "nothing left" must hold for kQuietMs in a row.
  constexpr int kQuietMs = 50;
  size_t left = 0;
  for (int waited = 0, quiet = 0; waited <= timeout_ms; ++waited) {
    pump({});
    int unread = 0;
    if (pty_slave_fd_ >= 0 && ioctl(pty_slave_fd_, FIONREAD, &unread) != 0) unread = 0;
    left = pending_.size() + transmit_.size() + static_cast<size_t>(unread);
    quiet = left == 0 ? quiet + 1 : 0;
    if (quiet >= (pty_slave_fd_ >= 0 ? kQuietMs : 1)) return 0;
    usleep(1000);
  }
  return left;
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
