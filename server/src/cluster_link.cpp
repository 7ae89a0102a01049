#include "cluster_link.hpp"

#include <unistd.h>

#include <cstdio>
#include <random>

#include "hub.hpp"
#include "rams/proto/json/batch_summary.hpp"
#include "rams/proto/json/codec.hpp"
#include "rams/proto/json/names.hpp"
#include "rams/server/log.hpp"
#include "rams/server/store.hpp"
#include "storage.hpp"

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
  bus_.subscribe(kInterestSubject, [this](const NatsBus::Message& m) { return receivedInterest(m); });
  hub_.live.onInterestChange([this] { announceInterest(false); });
  hub_.devices.onHeldChange([this](const pj::DeviceUpdate& update) { heldChanged(update); });
  if (!isPostgresLocation(context.config.database)) {
    log(LogLevel::info, "commands_not_relayed",
        {{"reason", "each instance has a database of its own (SQLite)"},
         {"effect", "a command for a device another instance holds fails held_elsewhere"}});
    return;
  }
  DurableStream stream;
  stream.name = kCommandStream;
  stream.subjects = kCommandSubjects;
  bus_.durableStream(stream);
  // One subscription for requests and updates: one ordered consumer, so a command's pending (from its requester)
  // reaches the holder's browsers before the holder's own sent.
  bus_.subscribeDurable(kCommandSubjects, [this](const NatsBus::Message& m) {
    if (m.subject.starts_with(kCommandRequestPrefix)) return receivedCommand(m);
    if (m.subject.starts_with(kCommandUpdatePrefix)) return receivedCommandUpdate(m);
    return std::string("not a subject of commands");
  });
  CommandTracker::Relay relay;
  relay.forward = [this](const CommandTracker::Relayed& relayed) {
    return bus_.publishDurable(kCommandRequestPrefix + relayed.command.device, pj::serialize(relayed.command),
                               {{kHolderHeader, relayed.holder},
                                {kRequestedByHeader, relayed.requested_by},
                                {kRelayedNsHeader, std::to_string(relayed.created_ns)}},
                               "request-" + relayed.command.id);
  };
  relay.announce = [this](const pj::CommandUpdate& update) {
    bus_.publishDurable(kCommandUpdatePrefix + update.device, pj::serialize(update), {},
                        "update-" + update.id + "-" + pj::name(update.phase));
  };
  hub_.commands.setRelay(std::move(relay));
}

void ClusterLink::start() {
  bus_.start();
  armPresence();
}

void ClusterLink::stop() {
  boost::asio::post(presence_timer_.get_executor(), [this] { presence_timer_.cancel(); });
  {
    // The others stop publishing whole batches for this instance's browsers now, not at expiry.
    std::lock_guard lock(announce_mutex_);
    if (!announced_.empty()) bus_.publish(kInterestSubject, pj::serializeInterest({}));
    stopped_ = true;
  }
  bus_.close(kCloseTimeout);
}

void ClusterLink::batchCommitted(const pj::MeasurementBatch& batch) {
  if (batch.samples.size() == 0) return;  // nothing to show of it anywhere (Hub::showBatch)
  const NatsBus::Headers headers{{kBatchSummaryHeader, pj::serializeSummary(pj::summarize(batch))}};
  if (peer_interest_.watched(batch.device, std::chrono::steady_clock::now())) {
    ++stats_.live_whole;
    bus_.publish(kLivePrefix + batch.device, pj::serialize(batch), headers);
  } else {
    ++stats_.live_summary;
    bus_.publish(kLivePrefix + batch.device, "", headers);
  }
}

void ClusterLink::announceInterest(bool refresh) {
  std::lock_guard lock(announce_mutex_);
  if (stopped_) return;
  auto interest = hub_.live.interest();
  if (refresh ? interest.empty() : interest == announced_) return;
  announced_ = std::move(interest);
  bus_.publish(kInterestSubject, pj::serializeInterest(announced_));
}

std::string ClusterLink::receivedInterest(const NatsBus::Message& message) {
  return peer_interest_.announced(message.origin, message.data, std::chrono::steady_clock::now());
}

void ClusterLink::heldChanged(const pj::DeviceUpdate& update) {
  bus_.publish(kPresencePrefix + update.device, pj::serialize(update));
}

std::string ClusterLink::receivedLive(const NatsBus::Message& message) {
  // The batch is parsed only when a browser of this instance wants the device's samples: else its summary
  // header gives all that is shown of it. A message without one (an older instance) is parsed in full. An empty
  // payload is the summary alone (the sender did not know yet that a browser here watches the device).
  if (const auto header = message.headers.find(kBatchSummaryHeader); header != message.headers.end()) {
    const std::string serial = serialOf(message.subject, kLivePrefix);
    if (serial.empty()) return "the subject names no valid device";
    const auto summary = pj::parseSummary(header->second);
    if (const auto* error = std::get_if<pj::ParseError>(&summary)) {
      return std::string("header ") + kBatchSummaryHeader + ": " + error->message;
    }
    if (hub_.showSummary(serial, std::get<pj::BatchSummary>(summary), !message.data.empty())) return "";
  }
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

std::string ClusterLink::receivedCommand(const NatsBus::Message& message) {
  const auto header = [&](const char* name) {
    const auto it = message.headers.find(name);
    return it == message.headers.end() ? std::string() : it->second;
  };
  if (header(kHolderHeader) != bus_.instance()) return "";  // for another instance: not ours to act on
  auto parsed = parseFor<pj::Command>(message, kCommandRequestPrefix);
  if (const auto* error = std::get_if<std::string>(&parsed)) return *error;
  // Checked again as the REST handler checked it: what reaches a gateway is within the device's ranges, whoever
  // put it on the bus.
  const auto arguments = pj::parseCommandArgs(std::get<pj::Command>(parsed).kind, std::get<pj::Command>(parsed).args);
  if (const auto* error = std::get_if<pj::ParseError>(&arguments)) return "its arguments: " + error->message;
  CommandTracker::Relayed relayed;
  relayed.command = std::move(std::get<pj::Command>(parsed));
  relayed.holder = bus_.instance();
  relayed.requested_by = header(kRequestedByHeader);
  try {
    relayed.created_ns = std::stoll(header(kRelayedNsHeader));
  } catch (const std::exception&) {
    return std::string("header ") + kRelayedNsHeader + " is not a time in ns";
  }
  return hub_.commands.relayed(relayed);
}

std::string ClusterLink::receivedCommandUpdate(const NatsBus::Message& message) {
  auto parsed = parseFor<pj::CommandUpdate>(message, kCommandUpdatePrefix);
  if (const auto* error = std::get_if<std::string>(&parsed)) return *error;
  hub_.commands.remotePhase(std::get<pj::CommandUpdate>(parsed));
  return "";
}

void ClusterLink::armPresence() {
  presence_timer_.expires_after(kPresencePeriod);
  presence_timer_.async_wait([this](const boost::system::error_code& error) {
    if (error) return;
    for (const auto& update : hub_.devices.heldUpdates()) heldChanged(update);
    announceInterest(true);
    if (const size_t expired = peer_interest_.expire(std::chrono::steady_clock::now())) {
      log(LogLevel::info, "interest_expired",
          {{"instances", expired}, {"after_ms", kInterestExpiry.count()}, {"reason", "they stopped refreshing it"}});
    }
    if (const size_t expired = hub_.devices.expireRemote(std::chrono::steady_clock::now())) {
      log(LogLevel::info, "presence_expired",
          {{"devices", expired}, {"after_ms", kPresenceExpiry.count()}, {"reason", "their instance stopped refreshing them"}});
    }
    armPresence();
  });
}

}  // namespace rams::server
