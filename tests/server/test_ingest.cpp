// Gateway ingest over a real WebSocket: authentication, acks after commit, duplicates, hostile messages, restart.
#include "server_fixture.hpp"

namespace rams::server::testing {
namespace {

class IngestTest : public ServerFixture {};

constexpr int64_t kT0 = 1'765'000'000'000'000'000;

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
  const auto metrics = get(port_, "/metrics").body;
  EXPECT_NE(metrics.find("rams_ingest_duplicate_batches_total 5"), std::string::npos) << metrics;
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
  // WHEN it waits longer than the server's 10 s hello deadline
  const auto start = std::chrono::steady_clock::now();
  EXPECT_FALSE(silent.read(std::chrono::milliseconds(20000)));
  // THEN the server closed it at the deadline, not our read timeout
  const auto waited = std::chrono::steady_clock::now() - start;
  EXPECT_GT(waited, std::chrono::seconds(8));
  EXPECT_LT(waited, std::chrono::seconds(16));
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
  const auto events = get(port_, "/api/v1/events?device=dev-H").parsed()["events"];
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0]["kind"], "measurements_dropped");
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

}  // namespace
}  // namespace rams::server::testing
