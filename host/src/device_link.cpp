#include "rams/host/device_link.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/ioctl.h>
#include <termios.h>
#include <unistd.h>

#include <boost/asio/as_tuple.hpp>
#include <boost/asio/connect.hpp>
#include <boost/asio/experimental/awaitable_operators.hpp>
#include <boost/asio/use_awaitable.hpp>
#include <boost/asio/write.hpp>
#include <cerrno>
#include <cstring>

#include "rams/host/log.hpp"

namespace rams::host {

namespace asio = boost::asio;
using namespace asio::experimental::awaitable_operators;
namespace {
constexpr auto kNoThrow = asio::as_tuple(asio::use_awaitable);

bool baudConstant(unsigned baud, speed_t& out) {
  struct Entry {
    unsigned baud;
    speed_t value;
  };
  static constexpr Entry table[] = {{9600, B9600},       {19200, B19200},     {38400, B38400},
                                    {57600, B57600},     {115200, B115200},   {230400, B230400},
                                    {460800, B460800},   {921600, B921600},   {1000000, B1000000},
                                    {2000000, B2000000}, {3000000, B3000000}, {4000000, B4000000}};
  for (const auto& entry : table) {
    if (entry.baud == baud) {
      out = entry.value;
      return true;
    }
  }
  return false;
}

Error errnoError(const std::string& what) { return Error{what + ": " + std::strerror(errno)}; }

// Raw 8N1, no flow control, no echo or line editing: the bytes are binary frames.
Result<void> makeRaw(int fd, unsigned baud) {
  termios settings{};
  if (tcgetattr(fd, &settings) != 0) return errnoError("tcgetattr");
  cfmakeraw(&settings);
  settings.c_cflag |= CLOCAL | CREAD;
  settings.c_cflag &= ~static_cast<tcflag_t>(CRTSCTS);
  settings.c_cc[VMIN] = 1;
  settings.c_cc[VTIME] = 0;
  speed_t speed = B115200;
  if (!baudConstant(baud, speed)) return Error{"unsupported baud rate " + std::to_string(baud)};
  cfsetispeed(&settings, speed);
  cfsetospeed(&settings, speed);
  if (tcsetattr(fd, TCSANOW, &settings) != 0) return errnoError("tcsetattr");
  return {};
}
}  // namespace

DeviceLink::DeviceLink(asio::io_context& io, DeviceLinkOptions options, DeviceLinkHandler& handler)
    : io_(io),
      options_(std::move(options)),
      handler_(handler),
      backoff_(options_.retry_min, options_.retry_max),
      retry_timer_(io) {}

asio::awaitable<Result<void>> DeviceLink::open() {
  const std::string& path = options_.path;
  if (path.rfind("tcp:", 0) == 0) {
    const auto colon = path.rfind(':');
    if (colon <= 4) co_return Error{"expected tcp:HOST:PORT"};
    const std::string host = path.substr(4, colon - 4), port = path.substr(colon + 1);
    asio::ip::tcp::resolver resolver(io_);
    auto [resolve_error, endpoints] = co_await resolver.async_resolve(host, port, kNoThrow);
    if (resolve_error) co_return Error{"resolve " + host + ": " + resolve_error.message()};
    asio::ip::tcp::socket socket(io_);
    asio::steady_timer timeout(io_, options_.connect_timeout);
    auto outcome = co_await (asio::async_connect(socket, endpoints, kNoThrow) || timeout.async_wait(kNoThrow));
    if (outcome.index() == 1) co_return Error{"connect timed out"};
    const auto [connect_error, endpoint] = std::get<0>(outcome);
    if (connect_error) co_return Error{"connect: " + connect_error.message()};
    socket.set_option(asio::ip::tcp::no_delay(true));
    tcp_.emplace(std::move(socket));
    co_return Result<void>{};
  }
  const int fd = ::open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) co_return errnoError("open");
  // One RAMS program per port: a second reader would steal bytes. An flock, not TIOCEXCL: the kernel drops it
  // when its holder dies (kill -9 included), while TIOCEXCL stays on a tty that another process keeps open
  // (rams-device-sim's pty) and root ignores it.
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    const Error error = errno == EWOULDBLOCK ? Error{"in use by another program (rams-gateway, ramsctl or "
                                                     "rams-server --device holds its lock)"}
                                             : errnoError("flock");
    ::close(fd);
    co_return error;
  }
  if (isatty(fd)) {
    if (auto raw = makeRaw(fd, options_.baud); !raw) {
      ::close(fd);
      co_return Error{raw.error()};
    }
  }
  serial_.emplace(io_, fd);
  co_return Result<void>{};
}

void DeviceLink::closeStream() {
  ++generation_;
  boost::system::error_code ignored;
  if (serial_) serial_->close(ignored);
  if (tcp_) tcp_->close(ignored);
  serial_.reset();
  tcp_.reset();
  write_queue_.clear();
  writing_ = false;
}

asio::awaitable<std::string> DeviceLink::readLoop() {
  std::uint8_t buffer[4096];
  while (!stopped_) {
    boost::system::error_code error;
    std::size_t n = 0;
    if (serial_) {
      std::tie(error, n) = co_await serial_->async_read_some(asio::buffer(buffer), kNoThrow);
    } else {
      std::tie(error, n) = co_await tcp_->async_read_some(asio::buffer(buffer), kNoThrow);
    }
    if (n > 0) {
      bytes_received_ += n;
      decoder_.feed(buffer, n, [this](const proto::DecodedFrame& frame) { handler_.onFrame(*this, frame); });
      handler_.onChunkDecoded(*this);
    }
    if (error == asio::error::eof) co_return "end of stream (device closed or unplugged)";
    if (error) co_return "read: " + error.message();
  }
  co_return "stopped";
}

asio::awaitable<void> DeviceLink::run() {
  bool reported_failure = false;
  while (!stopped_) {
    std::string failure;  // empty once open
    try {
      if (auto opened = co_await open(); !opened) failure = opened.error();
    } catch (const std::exception& error) {  // Asio's own (a socket option): the link's edge
      closeStream();
      failure = error.what();
    }
    if (stopped_) {
      closeStream();
      break;
    }
    if (failure.empty()) {
      ++opens_;
      backoff_.succeeded();
      reported_failure = false;
      decoder_.reset();
      up_ = true;
      logInfo("device " + options_.path, "link up");
      handler_.onLinkUp(*this);
      const std::string reason = co_await readLoop();
      up_ = false;
      closeStream();
      logWarning("device " + options_.path, "link down: " + reason);
      handler_.onLinkDown(*this, reason);
    } else if (!reported_failure) {
      logWarning("device " + options_.path, "not available (" + failure + "); retrying with backoff");
      reported_failure = true;
    }
    if (stopped_) break;
    retry_timer_.expires_after(backoff_.next());
    co_await retry_timer_.async_wait(kNoThrow);
  }
}

void DeviceLink::stop() {
  stopped_ = true;
  retry_timer_.cancel();
  boost::system::error_code ignored;
  if (serial_) serial_->cancel(ignored);
  if (tcp_) tcp_->cancel(ignored);
}

bool DeviceLink::queueFrame(std::vector<std::uint8_t> frame) {
  if (!up_) return false;
  if (write_queue_.size() >= options_.max_queued_frames) {
    ++rejected_writes_;
    return false;
  }
  write_queue_.push_back(std::move(frame));
  if (!writing_) writeNext();
  return true;
}

void DeviceLink::writeNext() {
  if (write_queue_.empty() || !up_) {
    writing_ = false;
    return;
  }
  writing_ = true;
  const std::uint64_t generation = generation_;
  auto done = [this, generation](const boost::system::error_code& error, std::size_t) {
    if (generation != generation_) return;  // the stream was closed and maybe reopened meanwhile
    if (!write_queue_.empty()) write_queue_.pop_front();
    if (error) {
      logWarning("device " + options_.path, "write: " + error.message());
      write_queue_.clear();
      writing_ = false;
      return;
    }
    writeNext();
  };
  if (serial_) {
    asio::async_write(*serial_, asio::buffer(write_queue_.front()), done);
  } else if (tcp_) {
    asio::async_write(*tcp_, asio::buffer(write_queue_.front()), done);
  }
}

}  // namespace rams::host
