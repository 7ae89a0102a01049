#include "cluster_link.hpp"

#include <unistd.h>

#include <cstdio>
#include <random>

#include "hub.hpp"
#include "rams/proto/json/codec.hpp"
#include "rams/proto/json/names.hpp"
#include "rams/server/log.hpp"

namespace rams::server {

std::string newInstanceId() {
  char host[64] = {};
  if (::gethostname(host, sizeof host - 1) != 0 || host[0] == '\0') std::snprintf(host, sizeof host, "host");
  std::random_device random;
  char id[128];
  std::snprintf(id, sizeof id, "%s-%d-%08x", host, static_cast<int>(::getpid()), static_cast<unsigned>(random()));
  return id;
}

namespace {

// The device a message is about, from its subject (prefix + serial), or "" when the rest is not a device name.
std::string serialOf(const std::string& subject, std::string_view prefix) {
  if (subject.size() <= prefix.size() || subject.compare(0, prefix.size(), prefix) != 0) return "";
  std::string serial = subject.substr(prefix.size());
  return pj::isValidName(serial) ? serial : "";
}

// The message of type T in text about the device of the subject, or why it is not one.
template <class T>
std::variant<std::string, T> parseFor(const NatsBus::Message& message, std::string_view prefix) {
  const std::string serial = serialOf(message.subject, prefix);
  if (serial.empty()) return std::string("the subject names no valid device");
  auto parsed = pj::parseMessage(message.data);
  if (const auto* error = std::get_if<pj::ParseError>(&parsed)) return error->message;
  auto* typed = std::get_if<T>(&std::get<pj::Message>(parsed));
  if (!typed) return std::string("not a ") + std::string(pj::typeName(pj::Message{T{}}));
  if (typed->device != serial) return "the message is about " + typed->device + ", the subject about " + serial;
  return std::move(*typed);
}

}  // namespace

ClusterLink::ClusterLink(Context& context, Hub& hub)
    : context_(context),
      hub_(hub),
      bus_(context.io, context.config.nats_urls, newInstanceId()),
      presence_timer_(boost::asio::make_strand(context.io)) {
  bus_.subscribe(std::string(kLivePrefix) + ">", [this](const NatsBus::Message& m) { return receivedLive(m); });
  bus_.subscribe(std::string(kPresencePrefix) + ">", [this](const NatsBus::Message& m) { return receivedPresence(m); });
  hub_.devices.onHeldChange([this](const pj::DeviceUpdate& update) { heldChanged(update); });
}

void ClusterLink::start() {
  bus_.start();
  armPresence();
}

void ClusterLink::stop() {
  boost::asio::post(presence_timer_.get_executor(), [this] { presence_timer_.cancel(); });
  bus_.close(kCloseTimeout);
}

void ClusterLink::batchCommitted(const pj::MeasurementBatch& batch) {
  bus_.publish(kLivePrefix + batch.device, pj::serialize(batch));
}

void ClusterLink::heldChanged(const pj::DeviceUpdate& update) {
  bus_.publish(kPresencePrefix + update.device, pj::serialize(update));
}

std::string ClusterLink::receivedLive(const NatsBus::Message& message) {
  auto parsed = parseFor<pj::MeasurementBatch>(message, kLivePrefix);
  if (const auto* error = std::get_if<std::string>(&parsed)) return *error;
  hub_.showBatch(std::get<pj::MeasurementBatch>(parsed));
  return "";
}

std::string ClusterLink::receivedPresence(const NatsBus::Message& message) {
  auto parsed = parseFor<pj::DeviceUpdate>(message, kPresencePrefix);
  if (const auto* error = std::get_if<std::string>(&parsed)) return *error;
  hub_.devices.remoteUpdate(std::get<pj::DeviceUpdate>(parsed), message.origin,
                            std::chrono::steady_clock::now() + kPresenceExpiry);
  return "";
}

void ClusterLink::armPresence() {
  presence_timer_.expires_after(kPresencePeriod);
  presence_timer_.async_wait([this](const boost::system::error_code& error) {
    if (error) return;
    for (const auto& update : hub_.devices.heldUpdates()) heldChanged(update);
    if (const size_t expired = hub_.devices.expireRemote(std::chrono::steady_clock::now())) {
      log(LogLevel::info, "presence_expired",
          {{"devices", expired}, {"after_ms", kPresenceExpiry.count()}, {"reason", "their instance stopped refreshing them"}});
    }
    armPresence();
  });
}

}  // namespace rams::server
