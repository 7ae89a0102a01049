// Bound identities: a gateway token speaks for the one gateway id it is named after; a device belongs to the
// gateway that first announced it until an admin releases it; a command's result counts only from the gateway
// it was sent to.
#include <thread>

#include "server_fixture.hpp"

namespace rams::server::testing {
namespace {

using namespace std::chrono_literals;
constexpr int64_t kT0 = 1'765'000'000'000'000'000;

class IdentityTest : public ServerFixture {
 protected:
  json command(int64_t id) { return get(port_, "/api/v1/commands/" + std::to_string(id), viewer_token_).parsed(); }
  // Reads the gateway's messages until the error or ack that answers the last message sent.
  static std::optional<pj::Error> nextError(WsClient& gateway) {
    for (int i = 0; i < 10; ++i) {
      auto message = gateway.readMessage(3000ms);
      if (!message) return std::nullopt;
      if (auto* error = std::get_if<pj::Error>(&*message)) return *error;
    }
    return std::nullopt;
  }
};

TEST_F(IdentityTest, AGatewayTokenSpeaksOnlyForItsOwnGatewayId) {
  auto real = connectGateway("gw-2");
  WsClient impostor(port_, "/ws/gateway");
  pj::GatewayHello hello;
  hello.gateway_id = "gw-2";
  hello.token = gatewayToken("gw-1");  // a valid gateway token, of another gateway
  ASSERT_TRUE(impostor.send(hello));
  auto reply = impostor.readMessage();
  ASSERT_TRUE(reply && std::holds_alternative<pj::Error>(*reply));
  EXPECT_EQ(std::get<pj::Error>(*reply).code, pj::ErrorCode::unauthorized);
  EXPECT_NE(std::get<pj::Error>(*reply).message.find("speaks for gateway 'gw-1'"), std::string::npos);
  EXPECT_FALSE(impostor.read(3000ms));
  // The real gw-2 was not taken over: it is still connected and its data is stored.
  ASSERT_TRUE(real->send(makeBatch("dev-2", 1, kT0, 10)));
  EXPECT_TRUE(waitAck(*real, "dev-2", 1));
  EXPECT_EQ(storedRows("dev-2"), 10);
}

TEST_F(IdentityTest, ADeviceBelongsToTheGatewayThatFirstAnnouncedItUntilAnAdminReleasesIt) {
  auto owner = connectGateway("gw-1");
  ASSERT_TRUE(owner->send(makeBatch("dev-1", 1, kT0, 10)));
  ASSERT_TRUE(waitAck(*owner, "dev-1", 1));
  auto other = connectGateway("gw-2");
  pj::DeviceHello hello;
  hello.device = "dev-1";
  hello.firmware_version = "1";
  hello.sample_rate_hz = 1000;
  hello.output_rate_hz = 100;
  ASSERT_TRUE(other->send(hello));
  auto refused = nextError(*other);
  ASSERT_TRUE(refused);
  EXPECT_EQ(refused->code, pj::ErrorCode::not_allowed);
  EXPECT_NE(refused->message.find("belongs to gateway gw-1"), std::string::npos) << refused->message;
  ASSERT_TRUE(other->send(makeBatch("dev-1", 2, kT0 + 1'000'000'000, 10)));
  ASSERT_TRUE(nextError(*other));
  EXPECT_EQ(storedRows("dev-1"), 10);
  // A command still goes to the owner, not to the gateway that claimed the device last.
  auto posted = httpRequest(port_, "POST", "/api/v1/devices/dev-1/commands/zero", R"({"timeout_ms":5000})", operator_token_);
  ASSERT_EQ(posted.status, 202u) << posted.body;
  bool owner_got_it = false;
  for (int i = 0; i < 10 && !owner_got_it; ++i) {
    auto message = owner->readMessage(3000ms);
    if (!message) break;
    owner_got_it = std::holds_alternative<pj::Command>(*message);
  }
  EXPECT_TRUE(owner_got_it);
  // Released by an admin (an operator may not), the next gateway to announce it owns it.
  EXPECT_EQ(httpRequest(port_, "POST", "/api/v1/devices/dev-1/release", "", operator_token_).status, 403u);
  const auto released = httpRequest(port_, "POST", "/api/v1/devices/dev-1/release", "", admin_token_);
  ASSERT_EQ(released.status, 200u) << released.body;
  EXPECT_EQ(released.parsed()["gateway_id"], "");
  ASSERT_TRUE(other->send(makeBatch("dev-1", 2, kT0 + 1'000'000'000, 10)));
  EXPECT_TRUE(waitAck(*other, "dev-1", 2));
  EXPECT_EQ(storedRows("dev-1"), 20);
}

TEST_F(IdentityTest, ACommandResultCountsOnlyFromTheGatewayTheCommandWasSentTo) {
  auto holder = connectGateway("gw-1");
  ASSERT_TRUE(holder->send(makeBatch("dev-1", 1, kT0, 10)));
  ASSERT_TRUE(waitAck(*holder, "dev-1", 1));
  auto other = connectGateway("gw-2");
  ASSERT_TRUE(other->send(makeBatch("dev-2", 1, kT0, 10)));
  ASSERT_TRUE(waitAck(*other, "dev-2", 1));
  auto posted = httpRequest(port_, "POST", "/api/v1/devices/dev-1/commands/zero", R"({"timeout_ms":20000})", operator_token_);
  ASSERT_EQ(posted.status, 202u) << posted.body;
  const int64_t id = posted.parsed()["id"].get<int64_t>();
  std::this_thread::sleep_for(300ms);
  ASSERT_EQ(command(id)["state"], "sent");
  // gw-2 answers for it, once naming the device, once naming one of its own.
  for (const std::string device : {"dev-1", "dev-2"}) {
    pj::CommandResult forged{std::to_string(id), device, pj::CommandState::done, "ok", ""};
    ASSERT_TRUE(other->send(forged));
    const auto error = nextError(*other);
    ASSERT_TRUE(error) << device;
    EXPECT_EQ(error->code, pj::ErrorCode::not_allowed) << device;
  }
  EXPECT_EQ(command(id)["state"], "sent");
  pj::CommandResult real{std::to_string(id), "dev-1", pj::CommandState::done, "ok", ""};
  ASSERT_TRUE(holder->send(real));
  const auto deadline = std::chrono::steady_clock::now() + 5s;
  while (command(id)["state"] != "done" && std::chrono::steady_clock::now() < deadline) std::this_thread::sleep_for(50ms);
  EXPECT_EQ(command(id)["state"], "done");
}

TEST_F(IdentityTest, TheDatabaseFilesAreReadableByTheirOwnerOnly) {
  auto gateway = connectGateway();
  ASSERT_TRUE(gateway->send(makeBatch("dev-1", 1, kT0, 10)));
  ASSERT_TRUE(waitAck(*gateway, "dev-1", 1));  // the WAL file exists now
  for (const std::string suffix : {"", "-wal", "-shm"}) {
    const auto file = database_path_ + suffix;
    ASSERT_TRUE(std::filesystem::exists(file)) << file;
    EXPECT_EQ(std::filesystem::status(file).permissions() & std::filesystem::perms::all,
              std::filesystem::perms::owner_read | std::filesystem::perms::owner_write)
        << file;
  }
}

}  // namespace
}  // namespace rams::server::testing
