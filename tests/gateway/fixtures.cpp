// Test fixtures of the gateway suites: a pseudo-terminal device, a scripted WebSocket server and process helpers.
// Over 400 lines: each fixture is small, and the suites share them all.
#include "fixtures.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <pty.h>
#include <signal.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <boost/asio/as_tuple.hpp>
#include <boost/asio/co_spawn.hpp>
#include <boost/asio/detached.hpp>
#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/use_awaitable.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>
#include <cmath>
#include <cstring>
#include <deque>
#include <fstream>
#include <future>
#include <random>
#include <sstream>
#include <stdexcept>

#include "rams/proto/frame_codec.hpp"
#include "rams/proto/json/codec.hpp"

namespace rams::host::test {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace websocket = beast::websocket;
namespace json = proto::json;
namespace {
constexpr auto kNoThrow = asio::as_tuple(asio::use_awaitable);
}

bool waitUntil(const std::function<bool()>& condition, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    if (condition()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return condition();
}

std::uint64_t indexOf(double angle_rad) { return static_cast<std::uint64_t>(std::llround(angle_rad / 1e-5)); }

// ------------------------------------------------------------------------------------------------ FakeDevice

FakeDevice::FakeDevice(std::filesystem::path link, std::string serial)
    : link_(std::move(link)), serial_(std::move(serial)) {
  plug();
}

FakeDevice::~FakeDevice() { unplug(); }

void FakeDevice::plug() {
  unplug();
  termios raw{};
  cfmakeraw(&raw);
  raw.c_cflag |= CLOCAL | CREAD;
  if (openpty(&master_, &slave_, nullptr, &raw, nullptr) != 0) throw std::runtime_error("openpty failed");
  std::error_code ignored;
  std::filesystem::remove(link_, ignored);
  std::filesystem::create_symlink(ttyname(slave_), link_);
  running_ = true;
  reader_ = std::thread([this] { reader(); });
}

void FakeDevice::unplug() {
  running_ = false;
  if (reader_.joinable()) reader_.join();
  std::lock_guard lock(mutex_);
  if (master_ >= 0) ::close(master_);
  if (slave_ >= 0) ::close(slave_);
  master_ = slave_ = -1;
  std::error_code ignored;
  std::filesystem::remove(link_, ignored);
}

void FakeDevice::writeAll(const std::uint8_t* data, std::size_t size) {
  // Caller holds mutex_. A gateway that does not read for 5 s is a test failure, not a hang.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (size > 0 && master_ >= 0) {
    const ssize_t n = ::write(master_, data, size);
    if (n > 0) {
      data += n;
      size -= static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && errno != EAGAIN && errno != EINTR) throw std::runtime_error("pty write failed");
    if (std::chrono::steady_clock::now() > deadline) throw std::runtime_error("pty write stalled");
    pollfd pfd{master_, POLLOUT, 0};
    ::poll(&pfd, 1, 20);
  }
}

template <class Message>
void FakeDevice::send(const Message& message, std::uint64_t device_time_us) {
  proto::FrameHeader header;
  header.sequence = sequence_++;
  header.device_time_us = device_time_us;
  std::uint8_t frame[proto::kMaxFrameSize];
  const std::size_t size = proto::encodeFrame(header, message, frame, sizeof frame);
  if (size == 0) throw std::runtime_error("encodeFrame failed");
  writeAll(frame, size);
}

void FakeDevice::sendHello() {
  proto::Hello hello;
  std::memcpy(hello.serial_number.data(), serial_.data(), std::min(serial_.size(), hello.serial_number.size()));
  const std::string firmware = "0.1.0-test";
  std::memcpy(hello.firmware_version.data(), firmware.data(), firmware.size());
  hello.accel_chip_id = 0xED;
  hello.gyro_chip_id = 0x0F;
  hello.sample_rate_hz = 1000;
  hello.output_rate_hz = 1000;
  send(hello, deviceTimeUs());
}

void FakeDevice::sendMeasurements(std::size_t count) {
  std::lock_guard lock(mutex_);
  while (count > 0) {
    proto::Measurement measurement;
    measurement.count = static_cast<std::uint8_t>(std::min<std::size_t>(count, proto::kMaxMeasurementSamples));
    const std::uint64_t device_time_us = deviceTimeUs();
    for (std::size_t i = 0; i < measurement.count; ++i) {
      auto& sample = measurement.samples[i];
      sample.time_offset_us = static_cast<std::uint32_t>(i * 1000);
      sample.angle_rad = angleOf(next_sample_);
      sample.sigma_rad = 1e-4f;
      sample.bias_radps = 0;
      sample.status = 0;
      sample.flags = (next_sample_ % 2) ? proto::kMeasurementStationary : 0;
      ++next_sample_;
    }
    send(measurement, device_time_us);
    count -= measurement.count;
  }
}

void FakeDevice::sendCorruptedFrame() {
  std::lock_guard lock(mutex_);
  proto::Measurement measurement;
  measurement.count = 8;
  for (auto& sample : measurement.samples) sample.angle_rad = 0.5f;
  proto::FrameHeader header;
  header.sequence = sequence_++;
  header.device_time_us = deviceTimeUs();
  std::uint8_t frame[proto::kMaxFrameSize];
  const std::size_t size = proto::encodeFrame(header, measurement, frame, sizeof frame);
  // Flip one bit of a payload byte, never producing a zero (that would be a delimiter, a different test).
  std::size_t index = 20;
  frame[index] ^= 0x10;
  if (frame[index] == 0) frame[index] = 0x10;
  writeAll(frame, size);
}

void FakeDevice::sendGarbage(std::size_t bytes) {
  std::lock_guard lock(mutex_);
  std::mt19937 random(static_cast<unsigned>(bytes));
  std::vector<std::uint8_t> noise(bytes);
  for (auto& byte : noise) byte = static_cast<std::uint8_t>(random());
  noise.push_back(0);  // garbage ends at a delimiter at worst; the next real frame must be intact
  writeAll(noise.data(), noise.size());
}

void FakeDevice::releaseExclusive() {
  std::lock_guard lock(mutex_);
  if (slave_ >= 0) ::ioctl(slave_, TIOCNXCL);
}

void FakeDevice::sendCalibrationResult(bool accepted) {
  std::lock_guard lock(mutex_);
  proto::CalibrationResult result;
  result.accepted = accepted ? 1 : 0;
  result.state = accepted ? proto::CalibrationState::proposed : proto::CalibrationState::rejected;
  result.reason = accepted ? proto::CalibrationRejectionCode::none : proto::CalibrationRejectionCode::positions_too_close;
  result.positions_used = 3;
  result.axis = {0, 0, 1};
  result.gyro_axis_angle_rad = 0.01f;
  send(result, deviceTimeUs());
}

void FakeDevice::restart() {
  std::lock_guard lock(mutex_);
  first_sample_since_boot_ = next_sample_;
}

void FakeDevice::reader() {
  proto::FrameDecoder decoder;
  std::uint8_t buffer[1024];
  while (running_) {
    pollfd pfd{master_, POLLIN, 0};
    if (::poll(&pfd, 1, 20) <= 0 || !(pfd.revents & POLLIN)) continue;
    const ssize_t n = ::read(master_, buffer, sizeof buffer);
    if (n <= 0) continue;
    decoder.feed(buffer, static_cast<std::size_t>(n), [this](const proto::DecodedFrame& frame) {
      std::lock_guard lock(mutex_);
      if (frame.header.type == proto::MessageType::get_info) {
        sendHello();
        return;
      }
      if (!proto::isCommand(frame.header.type)) return;
      ++commands_received_;
      switch (answer_.load()) {
        case CommandAnswer::ack: {
          proto::Ack ack;
          ack.command_sequence = frame.header.sequence;
          ack.command_type = frame.header.type;
          send(ack, boot_us_ + next_sample_ * 1000);
          break;
        }
        case CommandAnswer::nack_busy: {
          proto::Nack nack;
          nack.command_sequence = frame.header.sequence;
          nack.command_type = frame.header.type;
          nack.result = proto::ResultCode::busy;
          send(nack, boot_us_ + next_sample_ * 1000);
          break;
        }
        case CommandAnswer::silent:
          break;
      }
    });
  }
}

// -------------------------------------------------------------------------------------------- ScriptedServer

struct ScriptedServer::Impl {
  struct Session {
    explicit Session(asio::ip::tcp::socket socket) : ws(std::move(socket)) {}
    websocket::stream<beast::tcp_stream> ws;
    std::deque<std::string> out;
    bool writing = false;
    bool open = true;
  };
  struct DeviceData {
    std::map<std::uint64_t, std::vector<std::uint64_t>> batches;  // seq -> sample indices
    std::vector<std::uint64_t> first_arrival;
    std::uint64_t committed = 0;
    std::uint64_t dropped_reported = 0;
  };

  asio::io_context io;
  asio::executor_work_guard<asio::io_context::executor_type> work{io.get_executor()};
  std::optional<asio::ip::tcp::acceptor> acceptor;
  std::vector<std::shared_ptr<Session>> sessions;
  std::thread thread;
  std::mutex mutex;  // guards the data below
  std::map<std::string, DeviceData> devices;
  std::uint64_t duplicates = 0, hellos = 0, rejected = 0, device_hellos = 0, repeated_events = 0;
  std::vector<json::Event> events;
  std::vector<ReceivedCommandResult> results;

  void send(const std::shared_ptr<Session>& session, std::string text) {
    if (!session->open) return;
    session->out.push_back(std::move(text));
    if (session->writing) return;
    session->writing = true;
    asio::co_spawn(io, drain(session), asio::detached);
  }
  asio::awaitable<void> drain(std::shared_ptr<Session> session) {
    while (!session->out.empty() && session->open) {
      auto [error, n] = co_await session->ws.async_write(asio::buffer(session->out.front()), kNoThrow);
      if (error) break;
      session->out.pop_front();
    }
    session->out.clear();
    session->writing = false;
  }

  const std::atomic<bool>* discarding = nullptr;
  const std::atomic<bool>* refusing_storage = nullptr;

  asio::awaitable<void> accept(const std::string& token, const std::atomic<bool>& acking) {
    while (acceptor && acceptor->is_open()) {
      auto [error, socket] = co_await acceptor->async_accept(kNoThrow);
      if (error) break;
      auto session = std::make_shared<Session>(std::move(socket));
      sessions.push_back(session);
      asio::co_spawn(io, serve(session, token, acking), asio::detached);
    }
  }

  asio::awaitable<void> serve(std::shared_ptr<Session> session, std::string token, const std::atomic<bool>& acking) {
    auto [accept_error] = co_await session->ws.async_accept(kNoThrow);
    if (accept_error) co_return;
    session->ws.text(true);
    beast::flat_buffer buffer;
    auto [hello_error, hello_size] = co_await session->ws.async_read(buffer, kNoThrow);
    if (hello_error) co_return;
    auto parsed = json::parseMessage(beast::buffers_to_string(buffer.data()));
    buffer.consume(buffer.size());
    const auto* message = std::get_if<json::Message>(&parsed);
    const auto* hello = message ? std::get_if<json::GatewayHello>(message) : nullptr;
    if (!hello || hello->token != token) {
      {
        std::lock_guard lock(mutex);
        ++rejected;
      }
      json::Error error;
      error.code = json::ErrorCode::unauthorized;
      error.message = "bad token";
      co_await session->ws.async_write(asio::buffer(json::serialize(error)), kNoThrow);
      co_await session->ws.async_close(websocket::close_code::policy_error, kNoThrow);
      co_return;
    }
    json::Welcome welcome;
    {
      std::lock_guard lock(mutex);
      ++hellos;
      for (const auto& [device, data] : devices) welcome.committed.push_back({device, data.committed});
    }
    send(session, json::serialize(welcome));
    while (session->open) {
      auto [error, n] = co_await session->ws.async_read(buffer, kNoThrow);
      if (error) break;
      auto incoming = json::parseMessage(beast::buffers_to_string(buffer.data()));
      buffer.consume(buffer.size());
      auto* in = std::get_if<json::Message>(&incoming);
      if (!in || *discarding) continue;
      std::lock_guard lock(mutex);
      if (auto* batch = std::get_if<json::MeasurementBatch>(in)) {
        auto& data = devices[batch->device];
        if (*refusing_storage) {
          json::Error refusal;
          refusal.code = json::ErrorCode::internal;
          refusal.field = "seq";
          refusal.message = "below the disk reserve: batch not stored, seq ";
          refusal.message += std::to_string(batch->seq);
          send(session, json::serialize(refusal));
          continue;
        }
        if (data.batches.count(batch->seq)) {
          ++duplicates;
        } else {
          std::vector<std::uint64_t> indices;
          for (double angle : batch->samples.angle_rad) indices.push_back(indexOf(angle));
          data.batches[batch->seq] = std::move(indices);
          data.first_arrival.push_back(batch->seq);
          while (data.batches.count(data.committed + 1)) ++data.committed;
        }
        if (acking) send(session, json::serialize(json::Ack{batch->device, data.committed}));
      } else if (auto* event = std::get_if<json::Event>(in)) {
        if (std::find(events.begin(), events.end(), *event) != events.end()) {
          ++repeated_events;
          continue;
        }
        events.push_back(*event);
        if (event->kind == json::EventKind::measurements_dropped) devices[event->device].dropped_reported += event->count;
      } else if (auto* result = std::get_if<json::CommandResult>(in)) {
        results.push_back({result->id, result->state, result->code});
      } else if (std::get_if<json::DeviceHello>(in)) {
        ++device_hellos;
      }
    }
    session->open = false;
  }
};

ScriptedServer::ScriptedServer(std::string token) : impl_(std::make_unique<Impl>()), token_(std::move(token)) {
  impl_->discarding = &discarding_;
  impl_->refusing_storage = &refusing_storage_;
  impl_->thread = std::thread([this] { impl_->io.run(); });
  start();
}

ScriptedServer::~ScriptedServer() {
  stop();
  impl_->work.reset();
  impl_->io.stop();
  impl_->thread.join();
}

void ScriptedServer::start() {
  std::promise<void> done;
  asio::post(impl_->io, [&] {
    auto& acceptor = impl_->acceptor.emplace(impl_->io);
    const asio::ip::tcp::endpoint endpoint(asio::ip::make_address("127.0.0.1"), port_);
    acceptor.open(endpoint.protocol());
    acceptor.set_option(asio::socket_base::reuse_address(true));
    acceptor.bind(endpoint);
    acceptor.listen();
    port_ = acceptor.local_endpoint().port();
    asio::co_spawn(impl_->io, impl_->accept(token_, acking_), asio::detached);
    done.set_value();
  });
  done.get_future().wait();
}

void ScriptedServer::stop() {
  std::promise<void> done;
  asio::post(impl_->io, [&] {
    boost::system::error_code ignored;
    if (impl_->acceptor) impl_->acceptor->close(ignored);
    for (auto& session : impl_->sessions) {
      session->open = false;
      beast::get_lowest_layer(session->ws).socket().close(ignored);  // abrupt, like a crashed server
    }
    impl_->sessions.clear();
    done.set_value();
  });
  done.get_future().wait();
}

void ScriptedServer::sendCommand(const json::Command& command) {
  const std::string text = json::serialize(command);
  asio::post(impl_->io, [this, text] {
    for (auto& session : impl_->sessions) impl_->send(session, text);
  });
}

std::size_t ScriptedServer::uniqueSamples(const std::string& device) {
  std::lock_guard lock(impl_->mutex);
  std::size_t total = 0;
  for (const auto& [seq, indices] : impl_->devices[device].batches) total += indices.size();
  return total;
}

std::vector<std::uint64_t> ScriptedServer::sampleIndices(const std::string& device) {
  std::lock_guard lock(impl_->mutex);
  std::vector<std::uint64_t> all;
  for (const auto& [seq, indices] : impl_->devices[device].batches) all.insert(all.end(), indices.begin(), indices.end());
  return all;
}

std::vector<std::uint64_t> ScriptedServer::sampleIndices(const std::string& device, std::uint64_t max_seq) {
  std::lock_guard lock(impl_->mutex);
  std::vector<std::uint64_t> all;
  for (const auto& [seq, indices] : impl_->devices[device].batches)
    if (seq <= max_seq) all.insert(all.end(), indices.begin(), indices.end());
  return all;
}

void ScriptedServer::setCommitted(const std::string& device, std::uint64_t seq) {
  std::lock_guard lock(impl_->mutex);
  auto& data = impl_->devices[device];
  data.committed = std::max(data.committed, seq);
  while (data.batches.count(data.committed + 1)) ++data.committed;
}

std::vector<std::uint64_t> ScriptedServer::seqsInFirstArrivalOrder(const std::string& device) {
  std::lock_guard lock(impl_->mutex);
  return impl_->devices[device].first_arrival;
}

std::uint64_t ScriptedServer::duplicateBatches() {
  std::lock_guard lock(impl_->mutex);
  return impl_->duplicates;
}
std::uint64_t ScriptedServer::helloCount() {
  std::lock_guard lock(impl_->mutex);
  return impl_->hellos;
}
std::uint64_t ScriptedServer::rejectedHellos() {
  std::lock_guard lock(impl_->mutex);
  return impl_->rejected;
}
std::uint64_t ScriptedServer::droppedReported(const std::string& device) {
  std::lock_guard lock(impl_->mutex);
  return impl_->devices[device].dropped_reported;
}
std::uint64_t ScriptedServer::repeatedEvents() {
  std::lock_guard lock(impl_->mutex);
  return impl_->repeated_events;
}

std::vector<json::Event> ScriptedServer::events() {
  std::lock_guard lock(impl_->mutex);
  return impl_->events;
}
std::vector<ReceivedCommandResult> ScriptedServer::commandResults() {
  std::lock_guard lock(impl_->mutex);
  return impl_->results;
}
std::uint64_t ScriptedServer::deviceHellos() {
  std::lock_guard lock(impl_->mutex);
  return impl_->device_hellos;
}

// -------------------------------------------------------------------------------------------- GatewayProcess

GatewayProcess::GatewayProcess(std::vector<std::string> args, std::filesystem::path log)
    : ChildProcess(RAMS_GATEWAY_BINARY, std::move(args), std::move(log)) {}

std::string httpGet(unsigned short port, const std::string& path) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return {};
  timeval timeout{2, 0};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof timeout);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(port);
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  std::string response;
  if (::connect(fd, reinterpret_cast<sockaddr*>(&address), sizeof address) == 0) {
    const std::string request = "GET " + path + " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n";
    if (::send(fd, request.data(), request.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(request.size())) {
      char buffer[4096];
      ssize_t n;
      while ((n = ::recv(fd, buffer, sizeof buffer, 0)) > 0) response.append(buffer, static_cast<std::size_t>(n));
    }
  }
  ::close(fd);
  const auto body = response.find("\r\n\r\n");
  return body == std::string::npos ? std::string() : response.substr(body + 4);
}

unsigned short freePort() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ::bind(fd, reinterpret_cast<sockaddr*>(&address), sizeof address);
  socklen_t length = sizeof address;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&address), &length);
  ::close(fd);
  return ntohs(address.sin_port);
}

}  // namespace rams::host::test
