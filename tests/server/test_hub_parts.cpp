// The hub's parts on their own, without sockets: the ingest ledger (exactly once per (stream, seq), a stream being
// one gateway's batches of one device; cumulative acks), the command tracker (phases, timeouts, which gateway may report), the device registry's presence of
// devices held by other instances (cluster_link.hpp), other instances' batches known by their summary, and what
// the browsers of this and other instances watch (LiveFanout::interest, PeerInterest). The whole-server tests in
// test_ingest.cpp and test_live_commands.cpp cover them through the wire.
#include <gtest/gtest.h>

#include <chrono>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "hub.hpp"
#include "ingest_ledger.hpp"
#include "peer_interest.hpp"
#include "server_fixture.hpp"

namespace rams::server::testing {
namespace {

using Admission = IngestLedger::Admission;

TEST(IngestLedgerTest, AcceptsInOrderAndAcksCumulatively) {
  IngestLedger ledger(100);
  EXPECT_EQ(ledger.admit({"dev-1", "gw-1"}, 1).admission, Admission::accept);
  EXPECT_EQ(ledger.admit({"dev-1", "gw-1"}, 2).admission, Admission::accept);
  EXPECT_EQ(ledger.admit({"dev-1", "gw-1"}, 3).admission, Admission::accept);
  EXPECT_EQ(ledger.committed({"dev-1", "gw-1"}, 1), 1u);
  EXPECT_EQ(ledger.committed({"dev-1", "gw-1"}, 2), 2u);
  EXPECT_EQ(ledger.committedSeq({"dev-1", "gw-1"}), 2u);
  // A late completion of an older seq never moves the ack back.
  EXPECT_EQ(ledger.committed({"dev-1", "gw-1"}, 3), 3u);
  EXPECT_EQ(ledger.committed({"dev-1", "gw-1"}, 2), 3u);
  // Devices are independent, and so are a device's streams from two gateways.
  EXPECT_EQ(ledger.committedSeq({"dev-2", "gw-1"}), 0u);
  EXPECT_EQ(ledger.admit({"dev-2", "gw-1"}, 1).admission, Admission::accept);
}

TEST(IngestLedgerTest, DuplicatesAreAckedAgainOrFollowTheirCommit) {
  IngestLedger ledger(100);
  ASSERT_EQ(ledger.admit({"dev-1", "gw-1"}, 1).admission, Admission::accept);
  ASSERT_EQ(ledger.admit({"dev-1", "gw-1"}, 2).admission, Admission::accept);
  // Reserved, not committed yet: its ack follows the commit under way.
  EXPECT_EQ(ledger.admit({"dev-1", "gw-1"}, 2).admission, Admission::in_flight);
  ledger.committed({"dev-1", "gw-1"}, 1);
  const auto again = ledger.admit({"dev-1", "gw-1"}, 1);
  EXPECT_EQ(again.admission, Admission::already_committed);
  EXPECT_EQ(again.committed_seq, 1u);  // the ack to send again
  EXPECT_EQ(ledger.admit({"dev-1", "gw-1"}, 0).admission, Admission::already_committed);
}

// Two instances on one database: a gateway fails over to this one after the other stored more of its batches.
TEST(IngestLedgerTest, GivenAnotherInstanceStoredMoreWhenTheGatewayConnectsThenItsNextSeqIsAcceptedNotAGap) {
  IngestLedger ledger(100);
  ledger.catchUp({"dev-1", "gw-1"}, 3);
  EXPECT_EQ(ledger.admit({"dev-1", "gw-1"}, 8).admission, Admission::gap);
  // WHEN the welcome reads seq 7 committed (by the other instance)
  ledger.catchUp({"dev-1", "gw-1"}, 7);
  // THEN 8 follows on, 7 and before are acked again, and an older reading never moves it back
  EXPECT_EQ(ledger.committedSeq({"dev-1", "gw-1"}), 7u);
  EXPECT_EQ(ledger.admit({"dev-1", "gw-1"}, 7).admission, Admission::already_committed);
  EXPECT_EQ(ledger.admit({"dev-1", "gw-1"}, 8).admission, Admission::accept);
  ledger.catchUp({"dev-1", "gw-1"}, 5);
  EXPECT_EQ(ledger.committedSeq({"dev-1", "gw-1"}), 7u);
  // A batch of its own still on its way to the writer: the ledger waits for it rather than jump over it.
  ledger.catchUp({"dev-1", "gw-1"}, 9);
  EXPECT_EQ(ledger.committedSeq({"dev-1", "gw-1"}), 7u);
  EXPECT_EQ(ledger.committed({"dev-1", "gw-1"}, 8), 8u);
}

TEST(IngestLedgerTest, AGapIsRefusedAndReservesNothing) {
  IngestLedger ledger(100);
  ASSERT_EQ(ledger.admit({"dev-1", "gw-1"}, 1).admission, Admission::accept);
  const auto gap = ledger.admit({"dev-1", "gw-1"}, 3);
  EXPECT_EQ(gap.admission, Admission::gap);
  EXPECT_EQ(gap.committed_seq, 0u);
  // The missing seq is still the next one.
  EXPECT_EQ(ledger.admit({"dev-1", "gw-1"}, 2).admission, Admission::accept);
  EXPECT_EQ(ledger.admit({"dev-1", "gw-1"}, 3).admission, Admission::accept);
}

TEST(IngestLedgerTest, ASeqTooFarAheadIsRefusedWhateverCameBefore) {
  IngestLedger ledger(10);
  ledger.catchUp({"dev-1", "gw-1"}, 5);
  EXPECT_EQ(ledger.admit({"dev-1", "gw-1"}, 16).admission, Admission::too_far);  // 11 past the committed 5
  EXPECT_EQ(ledger.admit({"dev-1", "gw-1"}, 15).admission, Admission::gap);      // within reach, but not the next
  EXPECT_EQ(ledger.admit({"dev-1", "gw-1"}, 6).admission, Admission::accept);
  EXPECT_EQ(ledger.admit({"dev-1", "gw-1"}, 5).admission, Admission::already_committed);  // as the store read it
}

TEST(IngestLedgerTest, AFailureReleasesTheLaterReservationsOnce) {
  IngestLedger ledger(100);
  const auto first = ledger.admit({"dev-1", "gw-1"}, 1);
  ASSERT_EQ(first.admission, Admission::accept);
  ledger.committed({"dev-1", "gw-1"}, 1);
  const auto second = ledger.admit({"dev-1", "gw-1"}, 2);
  const auto third = ledger.admit({"dev-1", "gw-1"}, 3);
  ASSERT_EQ(second.admission, Admission::accept);
  ASSERT_EQ(third.admission, Admission::accept);
  ASSERT_EQ(second.epoch, third.epoch);
  // Seq 2 failed: 2 and 3 are released, the gateway is told committed = 1.
  EXPECT_EQ(ledger.failed({"dev-1", "gw-1"}, second.epoch), std::optional<uint64_t>(1));
  // Seq 3, refused by the store behind the missing 2, reports a failure of the old epoch: nothing changes.
  EXPECT_EQ(ledger.failed({"dev-1", "gw-1"}, third.epoch), std::nullopt);
  // The resends are accepted in order, in the new epoch.
  const auto resent = ledger.admit({"dev-1", "gw-1"}, 2);
  EXPECT_EQ(resent.admission, Admission::accept);
  EXPECT_NE(resent.epoch, second.epoch);
  EXPECT_EQ(ledger.admit({"dev-1", "gw-1"}, 3).admission, Admission::accept);
  EXPECT_EQ(ledger.committed({"dev-1", "gw-1"}, 2), 2u);
}

// A device moved to another gateway (released by an admin): that gateway numbers its batches from 1.
TEST(IngestLedgerTest, GivenADeviceMovedToAnotherGatewayThenItsBatchesThereAreANewStreamNotDuplicates) {
  IngestLedger ledger(100);
  ledger.catchUp({"dev-1", "gw-1"}, 500);
  // WHEN the new gateway sends its seq 1
  const auto first = ledger.admit({"dev-1", "gw-2"}, 1);
  // THEN it is stored (not acked as one of the 500 the first gateway sent), and both streams go on
  EXPECT_EQ(first.admission, Admission::accept);
  EXPECT_EQ(first.committed_seq, 0u);
  EXPECT_EQ(ledger.committed({"dev-1", "gw-2"}, 1), 1u);
  EXPECT_EQ(ledger.admit({"dev-1", "gw-2"}, 2).admission, Admission::accept);
  EXPECT_EQ(ledger.admit({"dev-1", "gw-1"}, 500).admission, Admission::already_committed);
  EXPECT_EQ(ledger.admit({"dev-1", "gw-1"}, 501).admission, Admission::accept);
}

// A database restored from before a stream began: the gateway's oldest batch is no longer seq 1.
TEST(IngestLedgerTest, GivenAStreamTheStoreHoldsNothingOfThenItStartsAtItsFirstBatchWhateverItsSeq) {
  IngestLedger ledger(10);
  // WHEN the first batch is seq 301, far past any reach from 0
  const auto first = ledger.admit({"dev-1", "gw-1"}, 301);
  // THEN it is accepted, and the stream goes on from it in order, with the reach counted from its start
  EXPECT_EQ(first.admission, Admission::accept);
  EXPECT_EQ(ledger.admit({"dev-1", "gw-1"}, 303).admission, Admission::gap);
  EXPECT_EQ(ledger.admit({"dev-1", "gw-1"}, 302).admission, Admission::accept);
  EXPECT_EQ(ledger.admit({"dev-1", "gw-1"}, 300).admission, Admission::in_flight);  // before it: never acked
  EXPECT_EQ(ledger.admit({"dev-1", "gw-1"}, 312).admission, Admission::too_far);
  // AND when that first batch fails in the store, its resend starts the stream again
  EXPECT_EQ(ledger.failed({"dev-1", "gw-1"}, first.epoch), std::optional<uint64_t>(0));
  EXPECT_EQ(ledger.admit({"dev-1", "gw-1"}, 301).admission, Admission::accept);
  EXPECT_EQ(ledger.committed({"dev-1", "gw-1"}, 301), 301u);
  EXPECT_EQ(ledger.admit({"dev-1", "gw-1"}, 301).admission, Admission::already_committed);
  EXPECT_EQ(ledger.admit({"dev-1", "gw-1"}, 303).admission, Admission::gap);
}

// A WebSocket as the hub sees it: records what it was sent.
class RecordingPeer : public WebSocketPeer {
 public:
  void send(std::shared_ptr<const std::string> text, bool) override {
    std::lock_guard lock(mutex_);
    sent_.push_back(json::parse(*text));
  }
  void closeGoingAway() override {}
  std::vector<json> sent() {
    std::lock_guard lock(mutex_);
    return sent_;
  }
  std::vector<json> ofType(const std::string& type) {
    std::vector<json> out;
    for (const auto& message : sent()) {
      if (message["type"] == type) out.push_back(message);
    }
    return out;
  }

 private:
  std::mutex mutex_;
  std::vector<json> sent_;
};

class CommandTrackerTest : public ::testing::Test {
 protected:
  CommandTrackerTest() : context_(config()) {
    setLogLevel("warn");  // each phase is logged at info
    hub().live.addBrowser(browser_);
    hub().subscribe(browser_.get(), {"*"});
    hub().devices.gatewayConnected("gw-1", gateway_);
    hub().devices.gatewayConnected("gw-2", other_);
  }

  ServerConfig config() {
    ServerConfig config;
    config.data_dir = (dir_.path() / "data").string();
    return config;
  }
  Hub& hub() { return *context_.hub; }
  // The phases the browser saw for the command, in order.
  std::vector<std::string> phases(int64_t id) {
    std::vector<std::string> out;
    for (const auto& update : browser_->ofType("command_update")) {
      if (update["id"] == std::to_string(id)) out.push_back(update["phase"]);
    }
    return out;
  }
  pj::CommandResult result(int64_t id, pj::CommandState state) {
    pj::CommandResult out;
    out.id = std::to_string(id);
    out.device = "dev-1";
    out.state = state;
    return out;
  }

  TempDir dir_;
  Context context_;
  std::shared_ptr<RecordingPeer> browser_ = std::make_shared<RecordingPeer>();
  std::shared_ptr<RecordingPeer> gateway_ = std::make_shared<RecordingPeer>();
  std::shared_ptr<RecordingPeer> other_ = std::make_shared<RecordingPeer>();
};

TEST_F(CommandTrackerTest, ACommandForAnOfflineDeviceFailsAtOnce) {
  hub().commands.dispatch(7, "dev-9", pj::CommandKind::zero, json::object(), 1000, "alice");
  EXPECT_EQ(phases(7), (std::vector<std::string>{"pending", "failed"}));
  EXPECT_EQ(browser_->ofType("command_update").back()["code"], "device_offline");
  EXPECT_EQ(hub().commands.open(), 0u);
  EXPECT_TRUE(gateway_->ofType("command").empty());
}

TEST_F(CommandTrackerTest, OnlyTheGatewayItWasSentToReportsOnIt) {
  hub().devices.deviceOnGateway("dev-1", "gw-1");
  hub().commands.dispatch(8, "dev-1", pj::CommandKind::zero, json::object(), 5000, "alice");
  ASSERT_EQ(gateway_->ofType("command").size(), 1u);
  EXPECT_EQ(gateway_->ofType("command")[0]["id"], "8");
  EXPECT_TRUE(other_->ofType("command").empty());
  // Another gateway's result is refused and changes nothing.
  EXPECT_FALSE(hub().commands.result(result(8, pj::CommandState::done), "gw-2"));
  EXPECT_EQ(phases(8), (std::vector<std::string>{"pending", "sent"}));
  EXPECT_EQ(hub().commands.open(), 1u);
  // Its own gateway's results move it on to the end.
  EXPECT_TRUE(hub().commands.result(result(8, pj::CommandState::acknowledged), "gw-1"));
  EXPECT_TRUE(hub().commands.result(result(8, pj::CommandState::done), "gw-1"));
  EXPECT_EQ(phases(8), (std::vector<std::string>{"pending", "sent", "acknowledged", "done"}));
  EXPECT_EQ(hub().commands.open(), 0u);
  // A late result for a final command is harmless: accepted, nothing sent.
  EXPECT_TRUE(hub().commands.result(result(8, pj::CommandState::failed), "gw-2"));
  EXPECT_EQ(phases(8).size(), 4u);
  // An id that is not a number names no command.
  auto bad = result(8, pj::CommandState::done);
  bad.id = "8x";
  EXPECT_FALSE(hub().commands.result(bad, "gw-1"));
}

TEST_F(CommandTrackerTest, NoFinalResultInTimeIsTimedOutByTheServer) {
  hub().devices.deviceOnGateway("dev-1", "gw-1");
  hub().commands.dispatch(9, "dev-1", pj::CommandKind::zero, json::object(), 100, "alice");
  EXPECT_TRUE(hub().commands.result(result(9, pj::CommandState::acknowledged), "gw-1"));
  // Not before the command's own timeout plus the grace period for the gateway's timed_out.
  context_.io.run_for(std::chrono::milliseconds(100) + CommandTracker::kGrace - std::chrono::milliseconds(300));
  EXPECT_EQ(hub().commands.open(), 1u);
  context_.io.run_for(std::chrono::milliseconds(600));
  EXPECT_EQ(phases(9), (std::vector<std::string>{"pending", "sent", "acknowledged", "timed_out"}));
  EXPECT_EQ(browser_->ofType("command_update").back()["code"], "no_response");
  EXPECT_EQ(context_.metrics.commands_timed_out.load(), 1u);
  EXPECT_EQ(hub().commands.open(), 0u);
}

// Commands between instances sharing one database (CommandTracker::Relay; cluster_link.hpp carries them on NATS).
class RelayTest : public CommandTrackerTest {
 protected:
  RelayTest() {
    CommandTracker::Relay relay;
    relay.forward = [this](const CommandTracker::Relayed& relayed) {
      forwarded_.push_back(relayed);
      return forward_ok_;
    };
    relay.announce = [this](const pj::CommandUpdate& update) { announced_.push_back(update); };
    relay.window = kWindow;
    hub().commands.setRelay(std::move(relay));
    pj::DeviceUpdate held;
    held.device = "dev-r";
    held.gateway_id = "gw-a";
    held.link = pj::LinkState::up;
    hub().devices.remoteUpdate(held, "instance-a", std::chrono::steady_clock::now() + std::chrono::hours(1));
  }
  static pj::CommandUpdate phase(int64_t id, pj::CommandPhase phase) {
    pj::CommandUpdate update;
    update.id = std::to_string(id);
    update.device = "dev-r";
    update.kind = pj::CommandKind::zero;
    update.phase = phase;
    update.t_ns = nowNs();
    return update;
  }
  static CommandTracker::Relayed relayed(int64_t id, int64_t created_ns) {
    CommandTracker::Relayed out;
    out.command.id = std::to_string(id);
    out.command.device = "dev-1";
    out.command.kind = pj::CommandKind::zero;
    out.command.args = json::object();
    out.command.timeout_ms = 1000;
    out.requested_by = "bob";
    out.holder = "this-instance";
    out.created_ns = created_ns;
    return out;
  }

  static constexpr std::chrono::milliseconds kWindow{1000};  // the default's 15 s would make the test slow
  bool forward_ok_ = true;
  std::vector<CommandTracker::Relayed> forwarded_;
  std::vector<pj::CommandUpdate> announced_;
};

TEST_F(RelayTest, ACommandForADeviceAnotherInstanceHoldsGoesToThatInstanceAndEndsWithItsPhases) {
  // GIVEN dev-r held by instance-a's gateway
  // WHEN a command for it is posted here
  const int64_t before = nowNs();
  hub().commands.dispatch(11, "dev-r", pj::CommandKind::zero, json::object(), 1000, "alice");
  // THEN it is relayed to instance-a, not sent to any gateway of ours
  ASSERT_EQ(forwarded_.size(), 1u);
  EXPECT_EQ(forwarded_[0].holder, "instance-a");
  EXPECT_EQ(forwarded_[0].command.id, "11");
  EXPECT_EQ(forwarded_[0].command.device, "dev-r");
  EXPECT_EQ(forwarded_[0].command.timeout_ms, 1000u);
  EXPECT_EQ(forwarded_[0].requested_by, "alice");
  EXPECT_GE(forwarded_[0].created_ns, before);
  EXPECT_TRUE(gateway_->ofType("command").empty());
  EXPECT_TRUE(other_->ofType("command").empty());
  EXPECT_EQ(phases(11), (std::vector<std::string>{"pending"}));
  ASSERT_EQ(announced_.size(), 1u);  // its pending is this instance's news
  EXPECT_EQ(context_.metrics.commands_relayed.load(), 1u);
  // WHEN the holder reports its phases THEN this instance's browsers see them, and its wait ends at the final one
  hub().commands.remotePhase(phase(11, pj::CommandPhase::sent));
  EXPECT_EQ(hub().commands.open(), 1u);
  hub().commands.remotePhase(phase(11, pj::CommandPhase::done));
  EXPECT_EQ(phases(11), (std::vector<std::string>{"pending", "sent", "done"}));
  EXPECT_EQ(hub().commands.open(), 0u);
  EXPECT_EQ(announced_.size(), 1u);  // another instance's phases are not announced again
  // A gateway of ours cannot report on a command another instance holds.
  hub().commands.dispatch(12, "dev-r", pj::CommandKind::zero, json::object(), 1000, "alice");
  EXPECT_FALSE(hub().commands.result(result(12, pj::CommandState::done), "gw-1"));
  EXPECT_EQ(hub().commands.open(), 1u);
}

TEST_F(RelayTest, TheHolderDispatchesARelayedCommandOnceAndAnnouncesEveryPhase) {
  hub().devices.deviceOnGateway("dev-1", "gw-1");
  EXPECT_EQ(hub().commands.relayed(relayed(21, nowNs())), "");
  ASSERT_EQ(gateway_->ofType("command").size(), 1u);
  EXPECT_EQ(gateway_->ofType("command")[0]["id"], "21");
  EXPECT_EQ(phases(21), (std::vector<std::string>{"sent"}));  // pending was the requester's to announce
  // Delivered twice: dispatched once.
  EXPECT_EQ(hub().commands.relayed(relayed(21, nowNs())), "");
  EXPECT_EQ(gateway_->ofType("command").size(), 1u);
  EXPECT_TRUE(hub().commands.result(result(21, pj::CommandState::done), "gw-1"));
  ASSERT_EQ(announced_.size(), 2u);
  EXPECT_EQ(announced_[0].phase, pj::CommandPhase::sent);
  EXPECT_EQ(announced_[1].phase, pj::CommandPhase::done);
  EXPECT_EQ(announced_[1].id, "21");
  EXPECT_NE(hub().commands.relayed(relayed(0, nowNs())), "");  // names no command: refused
}

TEST_F(RelayTest, ARelayedCommandThatArrivesTooLateIsNotSent) {
  hub().devices.deviceOnGateway("dev-1", "gw-1");
  const auto late = std::chrono::duration_cast<std::chrono::nanoseconds>(kWindow).count() + 500'000'000;
  EXPECT_EQ(hub().commands.relayed(relayed(22, nowNs() - late)), "");
  EXPECT_TRUE(gateway_->ofType("command").empty());
  EXPECT_EQ(phases(22), (std::vector<std::string>{"failed"}));
  EXPECT_EQ(browser_->ofType("command_update").back()["code"], "relay_expired");
  ASSERT_EQ(announced_.size(), 1u);  // so that its requester stops waiting
  EXPECT_EQ(hub().commands.open(), 0u);
}

TEST_F(RelayTest, TheRequesterTimesOutACommandWhoseHolderGoesSilent) {
  hub().commands.dispatch(31, "dev-r", pj::CommandKind::zero, json::object(), 100, "alice");
  // Not before the holder's own deadline (timeout + grace) plus the relay window.
  const auto deadline = std::chrono::milliseconds(100) + CommandTracker::kGrace + kWindow;
  context_.io.run_for(deadline - std::chrono::milliseconds(300));
  EXPECT_EQ(hub().commands.open(), 1u);
  context_.io.run_for(std::chrono::milliseconds(600));
  EXPECT_EQ(phases(31), (std::vector<std::string>{"pending", "timed_out"}));
  const auto last = browser_->ofType("command_update").back();
  EXPECT_EQ(last["code"], "no_response");
  EXPECT_NE(last["message"].get<std::string>().find("instance-a"), std::string::npos) << last;
  EXPECT_EQ(hub().commands.open(), 0u);
}

TEST_F(RelayTest, ACommandThatCannotBeRelayedFailsAtOnceSayingWhy) {
  forward_ok_ = false;
  hub().commands.dispatch(41, "dev-r", pj::CommandKind::zero, json::object(), 1000, "alice");
  EXPECT_EQ(phases(41), (std::vector<std::string>{"pending", "failed"}));
  EXPECT_EQ(browser_->ofType("command_update").back()["code"], "relay_failed");
  hub().commands.setRelay({});  // instances with a database each
  hub().commands.dispatch(42, "dev-r", pj::CommandKind::zero, json::object(), 1000, "alice");
  EXPECT_EQ(phases(42), (std::vector<std::string>{"pending", "failed"}));
  const auto last = browser_->ofType("command_update").back();
  EXPECT_EQ(last["code"], "held_elsewhere");
  EXPECT_NE(last["message"].get<std::string>().find("instance-a"), std::string::npos) << last;
  EXPECT_EQ(hub().commands.open(), 0u);
}

// Devices another instance's gateways hold (DeviceRegistry::remoteUpdate, expireRemote), and what this instance
// announces of its own (onHeldChange).
class PresenceTest : public CommandTrackerTest {
 protected:
  PresenceTest() {
    hub().devices.onHeldChange([this](const pj::DeviceUpdate& update) { announced_.push_back(update); });
  }
  static pj::DeviceUpdate held(const std::string& gateway, pj::LinkState link = pj::LinkState::up) {
    pj::DeviceUpdate update;
    update.device = "dev-r";
    update.gateway_id = gateway;
    update.link = link;
    update.firmware_version = "1.2.3";
    return update;
  }
  std::vector<json> updates() { return browser_->ofType("device_update"); }

  using Clock = std::chrono::steady_clock;
  const Clock::time_point now_ = Clock::now();
  std::vector<pj::DeviceUpdate> announced_;
};

TEST_F(PresenceTest, AnotherInstancesDeviceIsHeldUntilItsPresenceExpires) {
  hub().devices.remoteUpdate(held("gw-a"), "instance-a", now_ + std::chrono::seconds(3));
  ASSERT_EQ(updates().size(), 1u);
  EXPECT_EQ(updates().back()["link"], "up");
  EXPECT_EQ(updates().back()["gateway_id"], "gw-a");
  EXPECT_EQ(updates().back()["firmware_version"], "1.2.3");
  EXPECT_TRUE(hub().devices.liveStatus("dev-r").connected);
  // A refresh that changes nothing is not sent again, and moves the expiry on.
  hub().devices.remoteUpdate(held("gw-a"), "instance-a", now_ + std::chrono::seconds(5));
  EXPECT_EQ(updates().size(), 1u);
  EXPECT_EQ(hub().devices.expireRemote(now_ + std::chrono::seconds(4)), 0u);
  EXPECT_EQ(hub().devices.expireRemote(now_ + std::chrono::seconds(6)), 1u);
  ASSERT_EQ(updates().size(), 2u);
  EXPECT_EQ(updates().back()["link"], "down");
  EXPECT_EQ(updates().back()["gateway_id"], "");
  EXPECT_FALSE(hub().devices.liveStatus("dev-r").connected);
  EXPECT_TRUE(announced_.empty());  // nothing of another instance's is announced again
}

TEST_F(PresenceTest, OnlyTheInstanceHoldingADeviceTakesItDown) {
  hub().devices.remoteUpdate(held("gw-a"), "instance-a", now_ + std::chrono::seconds(3));
  hub().devices.remoteUpdate(held("", pj::LinkState::down), "instance-b", now_ + std::chrono::seconds(3));
  EXPECT_EQ(updates().back()["link"], "up");
  EXPECT_TRUE(hub().devices.liveStatus("dev-r").connected);
  hub().devices.remoteUpdate(held("", pj::LinkState::down), "instance-a", now_ + std::chrono::seconds(3));
  EXPECT_EQ(updates().back()["link"], "down");
  EXPECT_FALSE(hub().devices.liveStatus("dev-r").connected);
  EXPECT_EQ(hub().devices.expireRemote(now_ + std::chrono::seconds(10)), 0u);  // nothing left to expire
}

TEST_F(PresenceTest, ADeviceOurGatewayHoldsKeepsItsLocalStatusAndIsAnnounced) {
  hub().devices.deviceOnGateway("dev-r", "gw-1");
  ASSERT_EQ(announced_.size(), 1u);
  EXPECT_EQ(announced_.back().gateway_id, "gw-1");
  EXPECT_EQ(announced_.back().link, pj::LinkState::up);
  const size_t sent = updates().size();
  hub().devices.remoteUpdate(held("gw-a"), "instance-a", now_ + std::chrono::seconds(3));
  EXPECT_EQ(updates().size(), sent);
  EXPECT_EQ(hub().devices.liveStatus("dev-r").gateway_id, "gw-1");
  ASSERT_EQ(hub().devices.heldUpdates().size(), 1u);
  // Its gateway goes: the loss is announced (other instances show it down at once), and it is held no more.
  hub().devices.gatewayDisconnected("gw-1", gateway_.get());
  ASSERT_EQ(announced_.size(), 2u);
  EXPECT_EQ(announced_.back().link, pj::LinkState::down);
  EXPECT_TRUE(hub().devices.heldUpdates().empty());
}

// Another instance's batches (cluster_link.hpp): while no browser of this instance wants a device, its batches are
// known by their summary only (Hub::showSummary), which must leave the live status and the live rate estimate as
// the whole batch would have, so that a browser subscribing later gets the same live samples.
class PeerBatchTest : public ::testing::Test {
 protected:
  PeerBatchTest() : context_(config()) {
    setLogLevel("warn");
    hub().live.addBrowser(browser_);
    hub().subscribe(browser_.get(), {"dev-w"});
  }
  ServerConfig config() {
    ServerConfig config;
    config.data_dir = (dir_.path() / "data").string();
    return config;
  }
  Hub& hub() { return *context_.hub; }
  // count samples from first_t_ns, period_ns apart, the angle of each its index in mrad.
  static pj::MeasurementBatch batch(const std::string& device, uint64_t seq, int64_t first_t_ns, int64_t period_ns,
                                    size_t count) {
    pj::MeasurementBatch out{device, seq, {}};
    for (size_t i = 0; i < count; ++i) {
      out.samples.push(first_t_ns + static_cast<int64_t>(i) * period_ns, 1e-3 * static_cast<double>(i), 1e-4, i % 2 == 1,
                       0.0, 0);
    }
    return out;
  }
  // The live entry of the device in the browser's live messages so far.
  json liveEntry(const std::string& device) {
    for (const auto& message : browser_->ofType("live")) {
      for (const auto& entry : message["batches"]) {
        if (entry["device"] == device) return entry;
      }
    }
    return nullptr;
  }

  TempDir dir_;
  Context context_;
  std::shared_ptr<RecordingPeer> browser_ = std::make_shared<RecordingPeer>();
};

TEST_F(PeerBatchTest, ABatchNoBrowserWantsIsShownFromItsSummaryAsTheWholeBatchWouldBe) {
  constexpr int64_t kStart = 1765584000000000000;
  // dev-a is shown whole, dev-b by summaries; neither is wanted yet. 500 Hz first, then 1 kHz: the live rate
  // estimate is smoothed over batches, so the history counts.
  for (uint64_t seq = 1; seq <= 5; ++seq) {
    const auto b = batch("dev-a", seq, kStart + static_cast<int64_t>(seq) * 200'000'000, 2'000'000, 100);
    hub().showBatch(b);
    ASSERT_TRUE(hub().showSummary("dev-b", pj::summarize(b)));
  }
  const auto a = hub().devices.liveStatus("dev-a");
  const auto b = hub().devices.liveStatus("dev-b");
  EXPECT_TRUE(b.known);
  EXPECT_EQ(b.last_t_ns, a.last_t_ns);
  EXPECT_EQ(b.last_angle_rad, a.last_angle_rad);
  EXPECT_EQ(b.stationary, a.stationary);
  EXPECT_EQ(b.last_seen_ns, a.last_seen_ns);
  EXPECT_EQ(b.last_t_ns, kStart + 5 * 200'000'000 + 99 * 2'000'000);
  EXPECT_TRUE(b.stationary);
  EXPECT_TRUE(browser_->ofType("live").empty());

  // A browser subscribes to both at 10 Hz; the next batch of each (1 kHz) is decimated alike.
  auto late = std::make_shared<RecordingPeer>();
  hub().live.addBrowser(late);
  ASSERT_EQ(hub().subscribe(late.get(), {"dev-a", "dev-b"}, 10), "");
  EXPECT_FALSE(hub().showSummary("dev-b", pj::summarize(batch("dev-b", 6, kStart + 1'300'000'000, 1'000'000, 400))));
  hub().showBatch(batch("dev-a", 6, kStart + 1'300'000'000, 1'000'000, 400));
  hub().showBatch(batch("dev-b", 6, kStart + 1'300'000'000, 1'000'000, 400));
  context_.io.run_for(std::chrono::milliseconds(200));
  std::map<std::string, json> entries;
  for (const auto& message : late->ofType("live")) {
    for (const auto& entry : message["batches"]) entries[entry["device"]] = entry;
  }
  ASSERT_TRUE(entries.contains("dev-a") && entries.contains("dev-b")) << late->sent().size();
  auto expected = entries["dev-a"];
  expected["device"] = "dev-b";
  EXPECT_EQ(entries["dev-b"], expected);
  // The history made the estimate: well under the 1 kHz of the last batch alone (decimation 100 at 10 Hz).
  EXPECT_LT(entries["dev-a"]["decimation"].get<int>(), 90) << entries["dev-a"];
  EXPECT_EQ(liveEntry("dev-b"), nullptr);  // the first browser wants neither
}

TEST_F(PeerBatchTest, ASummaryOfADeviceABrowserWantsIsLeftToTheWholeBatch) {
  const auto b = batch("dev-w", 1, 1765584000000000000, 1'000'000, 10);
  EXPECT_FALSE(hub().showSummary("dev-w", pj::summarize(b)));
  EXPECT_FALSE(hub().devices.liveStatus("dev-w").known);
  hub().showBatch(b);
  EXPECT_TRUE(hub().devices.liveStatus("dev-w").known);
  context_.io.run_for(std::chrono::milliseconds(100));
  EXPECT_NE(liveEntry("dev-w"), nullptr);
}

// Published as its summary alone (the holder did not know yet that a browser here watches the device): the live
// status and rate still follow it, and the browser gets the samples of the next batch published whole.
TEST_F(PeerBatchTest, ASummaryAloneOfADeviceABrowserWantsStillGivesItsLiveStatus) {
  const auto b = batch("dev-w", 1, 1765584000000000000, 1'000'000, 10);
  EXPECT_TRUE(hub().showSummary("dev-w", pj::summarize(b), false));
  const auto status = hub().devices.liveStatus("dev-w");
  EXPECT_TRUE(status.known);
  EXPECT_EQ(status.last_t_ns, b.samples.t_ns.back());
  context_.io.run_for(std::chrono::milliseconds(100));
  EXPECT_EQ(liveEntry("dev-w"), nullptr);
  hub().showBatch(batch("dev-w", 2, 1765584000010000000, 1'000'000, 10));
  context_.io.restart();  // the run above ran out of work
  context_.io.run_for(std::chrono::milliseconds(100));
  EXPECT_NE(liveEntry("dev-w"), nullptr);
}

// What this instance's browsers watch, as ClusterLink announces it on rams.interest: the union of their
// subscriptions, "*" when one watches everything or past the protocol's bound of names, and a notice after every
// change to the subscriptions.
TEST_F(PeerBatchTest, TheInterestIsTheUnionOfTheBrowsersSubscriptionsAndEveryChangeIsNoticed) {
  int notices = 0;
  hub().live.onInterestChange([&] { ++notices; });
  EXPECT_EQ(hub().live.interest(), (pj::Interest{false, {"dev-w"}}));
  auto other = std::make_shared<RecordingPeer>();
  hub().live.addBrowser(other);
  ASSERT_EQ(hub().subscribe(other.get(), {"dev-c", "dev-a"}), "");
  EXPECT_EQ(notices, 1);
  EXPECT_EQ(hub().live.interest(), (pj::Interest{false, {"dev-a", "dev-c", "dev-w"}}));
  hub().live.unsubscribe(browser_.get(), {"dev-w"});
  EXPECT_EQ(notices, 2);
  EXPECT_EQ(hub().live.interest(), (pj::Interest{false, {"dev-a", "dev-c"}}));
  ASSERT_EQ(hub().subscribe(browser_.get(), {"*"}), "");
  EXPECT_EQ(hub().live.interest(), (pj::Interest{true, {}}));
  hub().live.removeBrowser(browser_.get());
  EXPECT_EQ(notices, 4);
  EXPECT_EQ(hub().live.interest(), (pj::Interest{false, {"dev-a", "dev-c"}}));
  hub().live.removeBrowser(other.get());
  EXPECT_TRUE(hub().live.interest().empty());
  hub().live.onInterestChange({});  // notices is about to go
}

TEST_F(PeerBatchTest, MoreDistinctDevicesThanTheProtocolBoundAreAnnouncedAsEveryDevice) {
  std::vector<std::string> names;
  for (size_t i = 0; i < pj::kMaxInterestNames; ++i) names.push_back(std::string("d").append(std::to_string(i)));
  for (size_t first = 0; first < names.size(); first += 1000) {  // --max-subscriptions 1024 per subscribe
    const auto end = names.begin() + static_cast<std::ptrdiff_t>(std::min(names.size(), first + 1000));
    auto more = std::make_shared<RecordingPeer>();
    hub().live.addBrowser(more);
    ASSERT_EQ(hub().subscribe(more.get(), {names.begin() + static_cast<std::ptrdiff_t>(first), end}), "");
  }
  EXPECT_TRUE(hub().live.interest().all);  // dev-w and the 4096 others
  hub().live.unsubscribe(browser_.get(), {"dev-w"});
  EXPECT_EQ(hub().live.interest().devices.size(), pj::kMaxInterestNames);
}

// The other instances' announcements (PeerInterest): each holds until it expires unrefreshed or the instance
// announces nothing; hostile ones are refused naming what is wrong, and the number of instances is bounded.
TEST(PeerInterestTest, AnAnnouncementHoldsUntilItExpiresUnrefreshedOrNothingIsAnnounced) {
  using namespace std::chrono_literals;
  PeerInterest peers(3s);
  const auto t0 = PeerInterest::Clock::time_point{} + 100s;
  EXPECT_FALSE(peers.watched("dev-1", t0));
  ASSERT_EQ(peers.announced("inst-b", "dev-2 dev-1", t0), "");
  ASSERT_EQ(peers.announced("inst-c", "*", t0 + 2s), "");
  EXPECT_TRUE(peers.watched("dev-1", t0));
  EXPECT_TRUE(peers.watched("dev-2", t0 + 2999ms));
  EXPECT_EQ(peers.instances(), 2u);
  // inst-b's expired: only inst-c's "*" is left, until it expires too.
  EXPECT_EQ(peers.expire(t0 + 3s), 1u);
  EXPECT_TRUE(peers.watched("dev-9", t0 + 4s));
  EXPECT_FALSE(peers.watched("dev-9", t0 + 5s));  // expired, even before expire() forgets it
  // A refresh moves the expiry; "" forgets the instance at once.
  ASSERT_EQ(peers.announced("inst-b", "dev-1", t0 + 10s), "");
  ASSERT_EQ(peers.announced("inst-b", "dev-1", t0 + 12s), "");
  EXPECT_TRUE(peers.watched("dev-1", t0 + 14s));
  EXPECT_FALSE(peers.watched("dev-2", t0 + 14s));
  ASSERT_EQ(peers.announced("inst-b", "", t0 + 14s), "");
  EXPECT_FALSE(peers.watched("dev-1", t0 + 14s));
  EXPECT_EQ(peers.instances(), 0u);  // inst-c's expired announcement went when inst-b came back
}

TEST(PeerInterestTest, HostileAnnouncementsAreRefusedNamingWhatIsWrongAndTheLastGoodOneStays) {
  using namespace std::chrono_literals;
  PeerInterest peers(3s);
  const auto t0 = PeerInterest::Clock::time_point{} + 100s;
  ASSERT_EQ(peers.announced("inst-b", "dev-1", t0), "");
  EXPECT_EQ(peers.announced("inst-b", "dev-1 dev/2", t0).rfind("interest.devices: device 2 must be", 0), 0u);
  EXPECT_EQ(peers.announced("inst-b", "* dev-2", t0).rfind("interest.devices: \"*\" stands alone", 0), 0u);
  EXPECT_NE(peers.announced("inst-b", "dev-2 dev-2", t0).find("dev-2 named twice"), std::string::npos);
  EXPECT_EQ(peers.announced("", "dev-2", t0).rfind("interest.instance:", 0), 0u);
  EXPECT_EQ(peers.announced(std::string(PeerInterest::kMaxInstanceIdLength + 1, 'x'), "dev-2", t0)
                .rfind("interest.instance:", 0), 0u);
  EXPECT_TRUE(peers.watched("dev-1", t0 + 1s));
  EXPECT_FALSE(peers.watched("dev-2", t0 + 1s));
  EXPECT_EQ(peers.instances(), 1u);
}

TEST(PeerInterestTest, AtMostTheBoundOfInstancesAndAnExpiredOneMakesRoom) {
  using namespace std::chrono_literals;
  PeerInterest peers(3s);
  const auto t0 = PeerInterest::Clock::time_point{} + 100s;
  for (size_t i = 0; i < PeerInterest::kMaxInstances; ++i) {
    ASSERT_EQ(peers.announced("inst-" + std::to_string(i), "dev-1", i == 0 ? t0 : t0 + 2s), "");
  }
  const std::string refused = peers.announced("inst-new", "dev-2", t0 + 2s);
  EXPECT_NE(refused.find(std::to_string(PeerInterest::kMaxInstances) + " other instances"), std::string::npos) << refused;
  EXPECT_FALSE(peers.watched("dev-2", t0 + 2s));
  ASSERT_EQ(peers.announced("inst-1", "dev-1 dev-3", t0 + 2s), "");  // one already known is refreshed
  // inst-0's announcement expired at t0 + 3 s: the newcomer takes its place.
  ASSERT_EQ(peers.announced("inst-new", "dev-2", t0 + 3s), "");
  EXPECT_TRUE(peers.watched("dev-2", t0 + 3s));
  EXPECT_EQ(peers.instances(), PeerInterest::kMaxInstances);
}

}  // namespace
}  // namespace rams::server::testing
