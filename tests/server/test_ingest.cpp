// Gateway ingest over a real WebSocket: authentication, acks after commit, duplicates, hostile messages, restart.
#include "server_fixture.hpp"

namespace rams::server::testing {
namespace {

class IngestTest : public ServerFixture {};

constexpr int64_t kT0 = 1'765'000'000'000'000'000;
constexpr int64_t kSecond = 1'000'000'000;

TEST_F(IngestTest, BatchesAreAcknowledgedAfterCommitAndStored) {
  auto gateway = connectGateway();
  for (uint64_t seq = 1; seq <= 20; ++seq) {
    ASSERT_TRUE(gateway->send(makeBatch("dev-A", seq, kT0 + static_cast<int64_t>(seq) * 100'000'000, 100)));
  }
  ASSERT_TRUE(waitAck(*gateway, "dev-A", 20));
  EXPECT_EQ(storedRows("dev-A"), 2000);
  const auto device = get(port_, "/api/v1/devices/dev-A").parsed();
  EXPECT_EQ(device["last_batch_seq"], 20);
  EXPECT_EQ(device["gateway_id"], "gw-1");
  EXPECT_TRUE(device["live"]["connected"].get<bool>());
}

TEST_F(IngestTest, DuplicatesAreIgnoredAndAckedWithTheCommittedSequence) {
  auto gateway = connectGateway();
  for (uint64_t seq = 1; seq <= 5; ++seq) ASSERT_TRUE(gateway->send(makeBatch("dev-A", seq, kT0 + static_cast<int64_t>(seq) * 1'000'000'000, 50)));
  ASSERT_TRUE(waitAck(*gateway, "dev-A", 5));
  // The gateway lost our acks and replays everything (store-and-forward after a reconnect).
  gateway.reset();
  auto again = std::make_unique<WsClient>(port_, "/ws/gateway");
  pj::GatewayHello hello;
  hello.gateway_id = "gw-1";
  hello.token = gateway_token_;
  ASSERT_TRUE(again->send(hello));
  auto welcome = again->readMessage();
  ASSERT_TRUE(welcome && std::holds_alternative<pj::Welcome>(*welcome));
  const auto& committed = std::get<pj::Welcome>(*welcome).committed;
  ASSERT_EQ(committed.size(), 1u);
  EXPECT_EQ(committed[0].device, "dev-A");
  EXPECT_EQ(committed[0].seq, 5u);
  for (uint64_t seq = 1; seq <= 6; ++seq) ASSERT_TRUE(again->send(makeBatch("dev-A", seq, kT0 + static_cast<int64_t>(seq) * 1'000'000'000, 50)));
  ASSERT_TRUE(waitAck(*again, "dev-A", 6));
  EXPECT_EQ(storedRows("dev-A"), 300);
  const auto metrics = get(port_, "/metrics", viewer_token_).body;
  EXPECT_NE(metrics.find("rams_ingest_duplicate_batches_total 5"), std::string::npos) << metrics;
}

// A sensor moved from one gateway to another (an admin released it): the new gateway numbers its batches from 1.
TEST_F(IngestTest, GivenADeviceMovedToAnotherGatewayThenThatGatewaysFirstBatchesAreStoredNotTakenForDuplicates) {
  auto first = connectGateway("gw-1");
  for (uint64_t seq = 1; seq <= 5; ++seq) ASSERT_TRUE(first->send(makeBatch("dev-M", seq, kT0 + static_cast<int64_t>(seq) * kSecond, 100)));
  ASSERT_TRUE(waitAck(*first, "dev-M", 5));
  first.reset();
  ASSERT_EQ(httpRequest(port_, "POST", "/api/v1/devices/dev-M/release", "", admin_token_).status, 200u);
  // WHEN the second gateway sends its seqs 1..3, with samples after the first gateway's
  auto second = connectGateway("gw-2");
  for (uint64_t seq = 1; seq <= 3; ++seq) ASSERT_TRUE(second->send(makeBatch("dev-M", seq, kT0 + static_cast<int64_t>(seq + 10) * kSecond, 100)));
  // THEN each is stored and acknowledged in that gateway's numbering
  ASSERT_TRUE(waitAck(*second, "dev-M", 3));
  EXPECT_EQ(storedRows("dev-M"), 800);
  const auto device = get(port_, "/api/v1/devices/dev-M").parsed();
  EXPECT_EQ(device["gateway_id"], "gw-2");
  EXPECT_EQ(device["last_batch_seq"], 3);
  // AND each gateway's welcome says where its own stream stands
  second.reset();
  for (const auto& [gateway, seq] : {std::pair{"gw-1", 5u}, std::pair{"gw-2", 3u}}) {
    WsClient again(port_, "/ws/gateway");
    pj::GatewayHello hello;
    hello.gateway_id = gateway;
    hello.token = gatewayToken(gateway);
    ASSERT_TRUE(again.send(hello));
    const auto welcome = again.readMessage();
    ASSERT_TRUE(welcome && std::holds_alternative<pj::Welcome>(*welcome)) << gateway;
    const auto& committed = std::get<pj::Welcome>(*welcome).committed;
    ASSERT_EQ(committed.size(), 1u) << gateway;
    EXPECT_EQ(committed[0].device, "dev-M");
    EXPECT_EQ(committed[0].seq, seq) << gateway;
  }
  EXPECT_EQ(get(port_, "/api/v1/events?device=dev-M").parsed()["events"].dump().find("batches_lost"), std::string::npos);
}

// A database that never held the stream (a new one, or restored from a backup older than the device) while the
// gateway deleted the batches an earlier database acknowledged: its oldest batch is not seq 1.
TEST_F(IngestTest, GivenADatabaseThatNeverHeldTheStreamThenItStartsAtTheGatewaysOldestBatchAndRecordsTheLoss) {
  auto gateway = connectGateway();
  // WHEN the first batch the server sees is seq 301, then 302
  ASSERT_TRUE(gateway->send(makeBatch("dev-R", 301, kT0, 100)));
  ASSERT_TRUE(gateway->send(makeBatch("dev-R", 302, kT0 + kSecond, 100)));
  // THEN both are stored and acknowledged, and one event says how many batches before them are not here
  ASSERT_TRUE(waitAck(*gateway, "dev-R", 302));
  EXPECT_EQ(storedRows("dev-R"), 200);
  const json events = get(port_, "/api/v1/events?device=dev-R").parsed()["events"];
  std::vector<json> lost;
  for (const auto& e : events) {
    if (e["kind"] == "batches_lost") lost.push_back(e);
  }
  ASSERT_EQ(lost.size(), 1u) << events.dump();
  EXPECT_EQ(lost[0]["detail"]["code"], "not_in_server_database");
  EXPECT_EQ(lost[0]["detail"]["count"], 300);
  EXPECT_NE(lost[0]["detail"]["message"].get<std::string>().find("batches 1..300 of gateway gw-1"), std::string::npos);
  // AND from then on the stream is held to its order as any other
  ASSERT_TRUE(gateway->send(makeBatch("dev-R", 304, kT0 + 3 * kSecond, 100)));
  const auto refused = gateway->readMessage(std::chrono::milliseconds(10000));
  ASSERT_TRUE(refused && std::holds_alternative<pj::Error>(*refused));
  EXPECT_EQ(std::get<pj::Error>(*refused).field, "seq");
  EXPECT_EQ(storedRows("dev-R"), 200);
}

TEST_F(IngestTest, BadTokenIsRejectedAndClosed) {
  WsClient client(port_, "/ws/gateway");
  ASSERT_TRUE(client.connected());
  pj::GatewayHello hello;
  hello.gateway_id = "intruder";
  hello.token = "rams_not-a-token";
  ASSERT_TRUE(client.send(hello));
  auto reply = client.readMessage();
  ASSERT_TRUE(reply && std::holds_alternative<pj::Error>(*reply));
  EXPECT_EQ(std::get<pj::Error>(*reply).code, pj::ErrorCode::unauthorized);
  EXPECT_FALSE(client.read(std::chrono::milliseconds(3000)));  // closed by the server
  // A user token is not a gateway token either.
  WsClient user(port_, "/ws/gateway");
  hello.token = operator_token_;
  ASSERT_TRUE(user.send(hello));
  reply = user.readMessage();
  ASSERT_TRUE(reply && std::holds_alternative<pj::Error>(*reply));
  EXPECT_EQ(std::get<pj::Error>(*reply).code, pj::ErrorCode::unauthorized);
}

TEST_F(IngestTest, BatchBeforeHelloIsRefused) {
  WsClient client(port_, "/ws/gateway");
  ASSERT_TRUE(client.send(makeBatch("dev-A", 1, kT0, 10)));
  auto reply = client.readMessage();
  ASSERT_TRUE(reply && std::holds_alternative<pj::Error>(*reply));
  EXPECT_EQ(std::get<pj::Error>(*reply).code, pj::ErrorCode::not_allowed);
  EXPECT_EQ(storedRows("dev-A"), -1);
}

TEST_F(IngestTest, ConnectionThatNeverSaysHelloIsClosed) {
  // GIVEN a peer that opens /ws/gateway and then says nothing
  WsClient silent(port_, "/ws/gateway");
  ASSERT_TRUE(silent.connected());
  // WHEN it waits longer than the server's handshake deadline (5 s from accept, hello included)
  const auto start = std::chrono::steady_clock::now();
  EXPECT_FALSE(silent.read(std::chrono::milliseconds(20000)));
  // THEN the server closed it at the deadline, not our read timeout
  const auto waited = std::chrono::steady_clock::now() - start;
  EXPECT_GT(waited, std::chrono::seconds(3));
  EXPECT_LT(waited, std::chrono::seconds(8));
  EXPECT_EQ(silent.closeCode(), 1008u);  // policy error
  auto gateway = connectGateway();
  ASSERT_TRUE(gateway->send(makeBatch("dev-S", 1, kT0, 10)));
  EXPECT_TRUE(waitAck(*gateway, "dev-S", 1));
}

TEST_F(IngestTest, MalformedMessagesGetErrorsAndTheConnectionKeepsWorking) {
  auto gateway = connectGateway();
  for (const std::string& text : {std::string("{not json"), std::string("[1,2]"), std::string(R"({"v":1,"type":"nope"})"),
                                 std::string(R"({"v":1,"type":"measurement_batch","device":"d","seq":1,"count":2,"t_ns":[1],"angle_rad":[1],"sigma_rad":[1],"stationary":[1],"bias_radps":[1],"status":[1]})")}) {
    ASSERT_TRUE(gateway->write(text));
    auto reply = gateway->readMessage();
    ASSERT_TRUE(reply && std::holds_alternative<pj::Error>(*reply)) << text;
  }
  ASSERT_TRUE(gateway->send(makeBatch("dev-B", 1, kT0, 10)));
  ASSERT_TRUE(waitAck(*gateway, "dev-B", 1));
  EXPECT_EQ(storedRows("dev-B"), 10);
}

TEST_F(IngestTest, OversizedMessageClosesOnlyThatConnection) {
  auto gateway = connectGateway();
  // The server may close while the 2 MiB frame is still being written, so the write itself can fail either way;
  // what matters is that this connection is closed and the others keep working.
  (void)gateway->write(std::string(2u << 20, ' '));
  EXPECT_FALSE(gateway->read(std::chrono::milliseconds(5000)));
  auto other = connectGateway("gw-2");
  ASSERT_TRUE(other->send(makeBatch("dev-C", 1, kT0, 10)));
  EXPECT_TRUE(waitAck(*other, "dev-C", 1));
  EXPECT_EQ(get(port_, "/healthz").status, 200u);
}

TEST_F(IngestTest, RestartKeepsDataAndDeduplication) {
  {
    auto gateway = connectGateway();
    for (uint64_t seq = 1; seq <= 3; ++seq) ASSERT_TRUE(gateway->send(makeBatch("dev-A", seq, kT0 + static_cast<int64_t>(seq) * 1'000'000'000, 100)));
    ASSERT_TRUE(waitAck(*gateway, "dev-A", 3));
  }
  restartServer();
  EXPECT_EQ(storedRows("dev-A"), 300);
  auto gateway = connectGateway();
  ASSERT_TRUE(gateway->send(makeBatch("dev-A", 3, kT0 + 3'000'000'000, 100)));  // replay after the restart
  ASSERT_TRUE(waitAck(*gateway, "dev-A", 3));
  ASSERT_TRUE(gateway->send(makeBatch("dev-A", 4, kT0 + 4'000'000'000, 100)));
  ASSERT_TRUE(waitAck(*gateway, "dev-A", 4));
  EXPECT_EQ(storedRows("dev-A"), 400);
}

TEST_F(IngestTest, DeviceHelloStatusEventsAndCalibrationAreStored) {
  auto gateway = connectGateway();
  pj::DeviceHello hello;
  hello.device = "dev-H";
  hello.firmware_version = "1.2.3";
  hello.sample_rate_hz = 1000;
  hello.output_rate_hz = 100;
  hello.t_ns = kT0;
  ASSERT_TRUE(gateway->send(hello));
  pj::Event event;
  event.device = "dev-H";
  event.kind = pj::EventKind::measurements_dropped;
  event.count = 17;
  event.message = "outbox full";
  event.t_ns = kT0 + 1;
  ASSERT_TRUE(gateway->send(event));
  ASSERT_TRUE(gateway->send(event));  // a gateway resends events it has no ack for: stored once
  pj::CalibrationResult result;
  result.device = "dev-H";
  result.accepted = true;
  result.reason = "none";
  result.state = pj::CalibrationState::applied;
  result.axis = {0, 0, 1};
  result.quality.positions_used = 3;
  result.t_ns = kT0 + 2;
  ASSERT_TRUE(gateway->send(result));
  ASSERT_TRUE(gateway->send(makeBatch("dev-H", 1, kT0 + 10, 1)));  // its ack proves the earlier jobs committed
  ASSERT_TRUE(waitAck(*gateway, "dev-H", 1));
  const auto device = get(port_, "/api/v1/devices/dev-H").parsed();
  EXPECT_EQ(device["firmware"], "1.2.3");
  EXPECT_EQ(device["info"]["sample_rate_hz"], 1000.0);
  EXPECT_EQ(device["last_calibration"]["ok"], true);
  json events = json::array();
  const json all_events = get(port_, "/api/v1/events?device=dev-H").parsed()["events"];
  for (const auto& e : all_events) {
    if (e["kind"] == "measurements_dropped") events.push_back(e);  // the calibration is an event of its own
  }
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0]["detail"]["count"], 17);
  const auto calibrations = get(port_, "/api/v1/devices/dev-H/calibrations").parsed()["calibrations"];
  ASSERT_EQ(calibrations.size(), 1u);
  EXPECT_EQ(calibrations[0]["axis"], json::array({0.0, 0.0, 1.0}));
  // The accepted axis and its quality show in the device list without waiting for a device_hello.
  auto listed = get(port_, "/api/v1/devices").parsed()["devices"][0];
  EXPECT_EQ(listed["info"]["axis"], json::array({0.0, 0.0, 1.0}));
  EXPECT_EQ(listed["info"]["calibration"]["id"], calibrations[0]["id"]);
  EXPECT_EQ(listed["info"]["calibration"]["quality_figures"]["positions_used"], 3);
  EXPECT_EQ(listed["info"]["sample_rate_hz"], 1000.0);  // the rest of the hello's info is kept
  // A later hello that reports the axis keeps the calibration summary; one without an axis (the device lost its
  // calibration) clears both.
  hello.axis = std::array<double, 3>{0, 0, 1};
  ASSERT_TRUE(gateway->send(hello));
  ASSERT_TRUE(gateway->send(makeBatch("dev-H", 2, kT0 + 20, 1)));
  ASSERT_TRUE(waitAck(*gateway, "dev-H", 2));
  listed = get(port_, "/api/v1/devices").parsed()["devices"][0];
  EXPECT_EQ(listed["info"]["calibration"]["id"], calibrations[0]["id"]);
  hello.axis.reset();
  ASSERT_TRUE(gateway->send(hello));
  ASSERT_TRUE(gateway->send(makeBatch("dev-H", 3, kT0 + 30, 1)));
  ASSERT_TRUE(waitAck(*gateway, "dev-H", 3));
  listed = get(port_, "/api/v1/devices").parsed()["devices"][0];
  EXPECT_TRUE(listed["info"]["axis"].is_null());
  EXPECT_FALSE(listed["info"].contains("calibration"));
}

// The next message that is not an ack of another device, or nullopt (deadline: the client is unusable then).
std::optional<pj::Message> nextReply(WsClient& client, std::chrono::milliseconds timeout = std::chrono::milliseconds(10000)) {
  return client.readMessage(timeout);
}

uint64_t ackOf(const std::optional<pj::Message>& message, const std::string& device) {
  const auto* ack = message ? std::get_if<pj::Ack>(&*message) : nullptr;
  return ack && ack->device == device ? ack->seq : 0;
}

const pj::Error* errorOf(const std::optional<pj::Message>& message) {
  return message ? std::get_if<pj::Error>(&*message) : nullptr;
}

TEST_F(IngestTest, GapHoldsTheAckBackUntilTheMissingBatchArrives) {
  auto gateway = connectGateway();
  ASSERT_TRUE(gateway->send(makeBatch("dev-G", 1, kT0, 100)));
  ASSERT_EQ(ackOf(nextReply(*gateway), "dev-G"), 1u);
  // GIVEN seq 1 committed, WHEN seq 3 comes before seq 2
  ASSERT_TRUE(gateway->send(makeBatch("dev-G", 3, kT0 + 3 * kSecond, 100)));
  // THEN it is refused, not acknowledged (an ack of 3 would let the gateway delete seq 2 unsent)
  const auto refused = nextReply(*gateway);
  const auto* error = errorOf(refused);
  ASSERT_NE(error, nullptr) << (refused ? pj::typeName(*refused) : "nothing");
  EXPECT_EQ(error->field, "seq");
  EXPECT_EQ(storedRows("dev-G"), 100);
  // AND the ack moves one batch at a time as the missing one and then the refused one arrive
  ASSERT_TRUE(gateway->send(makeBatch("dev-G", 2, kT0 + 2 * kSecond, 100)));
  EXPECT_EQ(ackOf(nextReply(*gateway), "dev-G"), 2u);
  ASSERT_TRUE(gateway->send(makeBatch("dev-G", 3, kT0 + 3 * kSecond, 100)));
  EXPECT_EQ(ackOf(nextReply(*gateway), "dev-G"), 3u);
  EXPECT_EQ(storedRows("dev-G"), 300);
}

TEST_F(IngestTest, SeqFarAheadIsRefusedAndNothingAfterItIsAcknowledged) {
  auto gateway = connectGateway();
  ASSERT_TRUE(gateway->send(makeBatch("dev-J", 1, kT0, 100)));
  ASSERT_EQ(ackOf(nextReply(*gateway), "dev-J"), 1u);
  ASSERT_TRUE(gateway->send(makeBatch("dev-J", 1'000'000'000'000'000'000, kT0 + kSecond, 100)));
  const auto refused = nextReply(*gateway);
  const auto* error = errorOf(refused);
  ASSERT_NE(error, nullptr);
  EXPECT_EQ(error->code, pj::ErrorCode::out_of_range);
  EXPECT_EQ(error->field, "seq");
  EXPECT_FALSE(gateway->read(std::chrono::milliseconds(3000)));  // closed: no honest gateway is that far ahead
  EXPECT_EQ(storedRows("dev-J"), 100);
  // A new connection learns seq 1, and the batches after 1 are stored and acknowledged one by one as before.
  auto again = std::make_unique<WsClient>(port_, "/ws/gateway");
  pj::GatewayHello hello;
  hello.gateway_id = "gw-1";
  hello.token = gateway_token_;
  ASSERT_TRUE(again->send(hello));
  const auto welcome = again->readMessage();
  ASSERT_TRUE(welcome && std::holds_alternative<pj::Welcome>(*welcome));
  ASSERT_EQ(std::get<pj::Welcome>(*welcome).committed.size(), 1u);
  EXPECT_EQ(std::get<pj::Welcome>(*welcome).committed[0].seq, 1u);
  ASSERT_TRUE(again->send(makeBatch("dev-J", 2, kT0 + 2 * kSecond, 100)));
  EXPECT_EQ(ackOf(nextReply(*again), "dev-J"), 2u);
  EXPECT_EQ(storedRows("dev-J"), 200);
}

TEST_F(IngestTest, SeqOf63BitsOrMoreIsRefusedAtTheWire) {
  auto gateway = connectGateway();
  for (const char* seq : {"9223372036854775808", "18446744073709551615"}) {
    std::string text = pj::serialize(makeBatch("dev-K", 1, kT0, 100));
    const auto at = text.find("\"seq\":1");
    ASSERT_NE(at, std::string::npos) << text;
    text.replace(at, 7, std::string("\"seq\":") + seq);
    ASSERT_TRUE(gateway->write(text));
    const auto reply = nextReply(*gateway);
    const auto* error = errorOf(reply);
    ASSERT_NE(error, nullptr) << seq;
    EXPECT_EQ(error->code, pj::ErrorCode::out_of_range) << seq;
    EXPECT_EQ(error->field, "seq") << seq;
  }
  EXPECT_EQ(storedRows("dev-K"), -1);
  ASSERT_TRUE(gateway->send(makeBatch("dev-K", 1, kT0, 100)));
  EXPECT_EQ(ackOf(nextReply(*gateway), "dev-K"), 1u);
  EXPECT_EQ(storedRows("dev-K"), 100);
}

TEST_F(IngestTest, FailedCommitIsNotAcknowledgedUntilItsResendIsCommitted) {
  auto gateway = connectGateway();
  ASSERT_TRUE(gateway->send(makeBatch("dev-F", 1, kT0, 100)));
  ASSERT_EQ(ackOf(nextReply(*gateway), "dev-F"), 1u);
  {
    // GIVEN writes fail: another connection holds the write lock past the writer's 5 s busy wait
    Database blocker((dir_.path() / "data" / "rams.db").string(), Database::Mode::read_write);
    blocker.exec("BEGIN IMMEDIATE");
    ASSERT_TRUE(gateway->send(makeBatch("dev-F", 2, kT0 + 2 * kSecond, 100)));
    // THEN the gateway is told that seq 2 was not stored, and /healthz says storage is failing
    const auto failed = nextReply(*gateway, std::chrono::milliseconds(15000));
    const auto* error = errorOf(failed);
    ASSERT_NE(error, nullptr) << (failed ? pj::typeName(*failed) : "nothing");
    EXPECT_EQ(error->code, pj::ErrorCode::internal);
    EXPECT_EQ(error->field, "seq");
    const auto health = get(port_, "/healthz").parsed();
    EXPECT_EQ(health["storage"], "failing") << health.dump();
    blocker.exec("ROLLBACK");
  }
  // WHEN the writes work again and seq 3 comes before the resend of 2, 3 is refused (an ack would skip 2)
  ASSERT_TRUE(gateway->send(makeBatch("dev-F", 3, kT0 + 3 * kSecond, 100)));
  const auto skipped = nextReply(*gateway);
  const auto* gap = errorOf(skipped);
  ASSERT_NE(gap, nullptr);
  EXPECT_EQ(gap->field, "seq");
  EXPECT_EQ(storedRows("dev-F"), 100);
  // AND the resends are stored and acknowledged in order, each row once
  ASSERT_TRUE(gateway->send(makeBatch("dev-F", 2, kT0 + 2 * kSecond, 100)));
  EXPECT_EQ(ackOf(nextReply(*gateway), "dev-F"), 2u);
  ASSERT_TRUE(gateway->send(makeBatch("dev-F", 3, kT0 + 3 * kSecond, 100)));
  EXPECT_EQ(ackOf(nextReply(*gateway), "dev-F"), 3u);
  EXPECT_EQ(storedRows("dev-F"), 300);
  // AND the failure is on record: an event once storage works again, a counter, and health back to ok
  const auto events = get(port_, "/api/v1/events").parsed()["events"];
  int storage_events = 0;
  for (const auto& event : events) {
    if (event["kind"] == "storage_failed") {
      ++storage_events;
      EXPECT_EQ(event["detail"]["failed_batches"], 1) << event.dump();
    }
  }
  EXPECT_EQ(storage_events, 1) << events.dump();
  EXPECT_NE(get(port_, "/metrics", viewer_token_).body.find("rams_storage_failures_total 1\n"), std::string::npos);
  EXPECT_EQ(get(port_, "/healthz").parsed()["storage"], "ok");
}

TEST_F(IngestTest, LinkEventsAreStoredOncePerChange) {
  auto gateway = connectGateway();
  pj::DeviceStatus status;
  status.device = "dev-L";
  int64_t t = kT0;
  // The gateway repeats its status (periodically, and on every reconnect): down x3, up x2, down x2.
  for (const auto link : {pj::LinkState::down, pj::LinkState::down, pj::LinkState::down, pj::LinkState::up,
                          pj::LinkState::up, pj::LinkState::down, pj::LinkState::down}) {
    status.link = link;
    status.t_ns = t += 1000;
    ASSERT_TRUE(gateway->send(status));
  }
  ASSERT_TRUE(gateway->send(makeBatch("dev-L", 1, kT0 + kSecond, 1)));  // its ack proves the earlier jobs committed
  ASSERT_TRUE(waitAck(*gateway, "dev-L", 1));
  const auto events = get(port_, "/api/v1/events?device=dev-L").parsed()["events"];
  ASSERT_EQ(events.size(), 3u) << events.dump();
  EXPECT_EQ(events[0]["kind"], "link_down");  // newest first
  EXPECT_EQ(events[1]["kind"], "link_up");
  EXPECT_EQ(events[2]["kind"], "link_down");
}

class DiskReserveTest : public ServerFixture {
  void configure(ServerConfig& config) override { config.disk_reserve_bytes = uint64_t{1} << 62; }  // never free
};

TEST_F(DiskReserveTest, BelowTheReserveBatchesAreRefusedAndHealthSaysSo) {
  auto gateway = connectGateway();
  ASSERT_TRUE(gateway->send(makeBatch("dev-R", 1, kT0, 100)));
  const auto refused = nextReply(*gateway);
  const auto* error = errorOf(refused);
  ASSERT_NE(error, nullptr);
  EXPECT_EQ(error->code, pj::ErrorCode::internal);
  EXPECT_NE(error->message.find("reserve"), std::string::npos) << error->message;
  EXPECT_EQ(storedRows("dev-R"), -1);
  const auto health = get(port_, "/healthz").parsed();
  EXPECT_EQ(health["storage"], "failing") << health.dump();
  EXPECT_GT(health["disk_free_bytes"].get<uint64_t>(), 0u);
  const auto metrics = get(port_, "/metrics", viewer_token_).body;
  EXPECT_NE(metrics.find("rams_ingest_reserve_refused_total 1\n"), std::string::npos) << metrics;
  EXPECT_NE(metrics.find("rams_disk_free_bytes "), std::string::npos);
}

}  // namespace
}  // namespace rams::server::testing
