#include "device_session.hpp"

#include <boost/asio/co_spawn.hpp>
#include <boost/asio/detached.hpp>
#include <boost/asio/io_context.hpp>
#include <csignal>

#include "rams/host/device_link.hpp"
#include "rams/host/log.hpp"
#include "rams/proto/code_names.hpp"

namespace rams::ramsctl {

namespace {
volatile std::sig_atomic_t g_interrupted = 0;
void onSignal(int) { g_interrupted = 1; }
constexpr auto kSlice = std::chrono::milliseconds(20);  // longest stretch between checks of the signal flag
}  // namespace

struct DeviceSession::Impl final : host::DeviceLinkHandler {
  boost::asio::io_context io;
  std::unique_ptr<host::DeviceLink> link;
  std::optional<proto::Hello> hello;
  std::uint64_t hellos = 0;
  std::string last_down_reason;
  std::function<void(const proto::DecodedFrame&)> frame_handler;
  // The command being waited for.
  std::optional<std::uint16_t> awaited;
  Answer answer;

  void answered(std::uint16_t sequence, bool ok, std::uint8_t result) {
    if (!awaited || sequence != *awaited) return;
    answer.answered = true;
    answer.ok = ok;
    answer.result = result;
    awaited.reset();
  }
  void onLinkUp(host::DeviceLink& up) override { up.send(proto::GetInfo{}); }
  void onLinkDown(host::DeviceLink&, const std::string& reason) override { last_down_reason = reason; }
  void onFrame(host::DeviceLink&, const proto::DecodedFrame& frame) override {
    switch (frame.header.type) {
      case proto::MessageType::hello: {
        proto::Hello decoded;
        if (proto::decodePayload(frame, decoded)) {
          hello = decoded;
          ++hellos;
        }
        break;
      }
      case proto::MessageType::ack: {
        proto::Ack ack;
        if (proto::decodePayload(frame, ack)) answered(ack.command_sequence, true, 0);
        break;
      }
      case proto::MessageType::nack: {
        proto::Nack nack;
        if (proto::decodePayload(frame, nack))
          answered(nack.command_sequence, false, static_cast<std::uint8_t>(nack.result));
        break;
      }
      default:
        break;
    }
    if (frame_handler) frame_handler(frame);
  }
};

DeviceSession::DeviceSession(std::string port) : port_(std::move(port)), impl_(std::make_unique<Impl>()) {
  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);
}

DeviceSession::~DeviceSession() {
  if (impl_->link) {
    host::setLogLevel(host::LogLevel::error);  // the link's "down" at stop is ours, not news
    impl_->link->stop();
    impl_->io.run_for(std::chrono::milliseconds(200));  // let the link loop end and queued writes go out
  }
}

host::Result<void> DeviceSession::open(std::chrono::milliseconds timeout) {
  host::DeviceLinkOptions options;
  options.path = port_;
  options.retry_min = std::chrono::milliseconds(100);
  options.retry_max = std::chrono::milliseconds(500);
  impl_->link = std::make_unique<host::DeviceLink>(impl_->io, options, *impl_);
  boost::asio::co_spawn(impl_->io, impl_->link->run(), boost::asio::detached);
  if (runUntil(timeout, [&] { return impl_->hello.has_value(); })) return host::Result<void>{};
  if (interrupted()) return host::Error{"interrupted"};
  if (!impl_->link->isUp())
    return host::Error{"cannot open " + port_ + (impl_->last_down_reason.empty() ? "" : ": " + impl_->last_down_reason) +
           " (is the device plugged in, and is no other program, e.g. rams-gateway, holding the port?)"};
  return host::Error{"no hello from the device on " + port_ + " within " + std::to_string(timeout.count()) +
         " ms (is it a RAMS device?)"};
}

const proto::Hello& DeviceSession::hello() const { return *impl_->hello; }

bool DeviceSession::refreshHello(std::chrono::milliseconds timeout) {
  const std::uint64_t before = impl_->hellos;
  if (!impl_->link->send(proto::GetInfo{})) return false;
  return runUntil(timeout, [&] { return impl_->hellos > before; });
}

template <class Message>
DeviceSession::Answer DeviceSession::sendAndWait(const Message& message, std::chrono::milliseconds timeout) {
  impl_->answer = {};
  impl_->awaited = impl_->link->send(message);
  if (!impl_->awaited) return {};
  runUntil(timeout, [&] { return impl_->answer.answered; });
  impl_->awaited.reset();
  return impl_->answer;
}

DeviceSession::Answer DeviceSession::command(const proto::StartCalibration& m, std::chrono::milliseconds t) { return sendAndWait(m, t); }
DeviceSession::Answer DeviceSession::command(const proto::CancelCalibration& m, std::chrono::milliseconds t) { return sendAndWait(m, t); }
DeviceSession::Answer DeviceSession::command(const proto::SetZero& m, std::chrono::milliseconds t) { return sendAndWait(m, t); }
DeviceSession::Answer DeviceSession::command(const proto::SetAxis& m, std::chrono::milliseconds t) { return sendAndWait(m, t); }
DeviceSession::Answer DeviceSession::command(const proto::SetConfig& m, std::chrono::milliseconds t) { return sendAndWait(m, t); }
DeviceSession::Answer DeviceSession::command(const proto::AcceptCalibration& m, std::chrono::milliseconds t) { return sendAndWait(m, t); }
DeviceSession::Answer DeviceSession::command(const proto::DiscardCalibration& m, std::chrono::milliseconds t) { return sendAndWait(m, t); }

std::string DeviceSession::Answer::describe() const {
  if (!answered) return "no answer from the device";
  if (ok) return "ok";
  return std::string(proto::resultName(result)) + ": " + proto::describe(static_cast<proto::ResultCode>(result));
}

void DeviceSession::onFrame(std::function<void(const proto::DecodedFrame&)> handler) {
  impl_->frame_handler = std::move(handler);
}

bool DeviceSession::runUntil(std::chrono::milliseconds timeout, const std::function<bool()>& done) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (!g_interrupted) {
    if (done()) return true;
    const auto now = std::chrono::steady_clock::now();
    if (now >= deadline) return false;
    impl_->io.run_for(std::min<std::chrono::steady_clock::duration>(kSlice, deadline - now));
    if (impl_->io.stopped()) impl_->io.restart();
  }
  return done();
}

bool DeviceSession::interrupted() const { return g_interrupted != 0; }
bool DeviceSession::linkUp() const { return impl_->link && impl_->link->isUp(); }
const proto::DecoderStats& DeviceSession::stats() const { return impl_->link->stats(); }

}  // namespace rams::ramsctl
