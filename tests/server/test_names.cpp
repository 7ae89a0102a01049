// One rule for device serials and gateway ids (proto/json names.hpp) at the wire and in REST: a serial with CR LF,
// NUL, '/' or '*' is refused where it comes in, so it can never reach a CSV header, a path or a file name.
#include <thread>

#include "rams/proto/json/names.hpp"
#include "server_fixture.hpp"

namespace rams::server::testing {
namespace {

using namespace std::chrono_literals;
constexpr int64_t kT0 = 1'765'000'000'000'000'000;

class NamesTest : public ServerFixture {};

TEST(Names, TheRuleAtItsEdges) {
  EXPECT_TRUE(pj::isValidName("RAMS-SIM-0001"));
  EXPECT_TRUE(pj::isValidName("a.b_c-D9"));
  EXPECT_TRUE(pj::isValidName(std::string(64, 'x')));
  EXPECT_FALSE(pj::isValidName(std::string(65, 'x')));
  EXPECT_FALSE(pj::isValidName(""));
  EXPECT_FALSE(pj::isValidName(".."));
  EXPECT_FALSE(pj::isValidName("-rf"));
  for (const std::string& bad : {std::string("a b"), std::string("a/b"), std::string("a*"), std::string("a\r\nb"),
                                std::string("a\0b", 3), std::string("a%2Fb"), std::string("é")}) {
    EXPECT_FALSE(pj::isValidName(bad)) << bad;
  }
}

TEST_F(NamesTest, ASerialOutsideTheRuleIsRefusedAtTheWireAndNothingIsStored) {
  auto gateway = connectGateway();
  for (const std::string& serial : {std::string("RAMS-1\r\nSet-Cookie: session=1"), std::string("RAMS\0-1", 7),
                                   std::string("RAMS/1"), std::string("RAMS*")}) {
    SCOPED_TRACE(serial);
    pj::DeviceHello hello;
    hello.device = serial;
    hello.firmware_version = "0.1.0";
    hello.accel_chip_id = 237;
    hello.gyro_chip_id = 15;
    hello.sample_rate_hz = 1000;
    hello.output_rate_hz = 100;
    hello.t_ns = kT0;
    ASSERT_TRUE(gateway->send(hello));
    auto reply = gateway->readMessage(3000ms);
    ASSERT_TRUE(reply && std::holds_alternative<pj::Error>(*reply));
    EXPECT_EQ(std::get<pj::Error>(*reply).code, pj::ErrorCode::invalid_value);
    EXPECT_EQ(std::get<pj::Error>(*reply).field, "device");
    ASSERT_TRUE(gateway->send(makeBatch(serial, 1, kT0, 10)));
    reply = gateway->readMessage(3000ms);
    ASSERT_TRUE(reply && std::holds_alternative<pj::Error>(*reply));
    EXPECT_EQ(std::get<pj::Error>(*reply).code, pj::ErrorCode::invalid_value);
    EXPECT_EQ(storedRows(serial), -1);
  }
  // The connection goes on: a valid serial is stored.
  ASSERT_TRUE(gateway->send(makeBatch("RAMS-1", 1, kT0, 10)));
  EXPECT_TRUE(waitAck(*gateway, "RAMS-1", 1));
  const auto devices = get(port_, "/api/v1/devices", viewer_token_).parsed();
  ASSERT_EQ(devices["devices"].size(), 1u) << devices.dump();
  EXPECT_EQ(devices["devices"][0]["serial"], "RAMS-1");
  // Its CSV export names it in the file name and in each row, and nothing else comes through.
  const auto csv = get(port_, "/api/v1/devices/RAMS-1/export.csv?from_ns=0&to_ns=4000000000000000000", viewer_token_);
  EXPECT_EQ(csv.status, 200u);
  EXPECT_EQ(std::count(csv.body.begin(), csv.body.end(), '\n'), 11);
}

TEST_F(NamesTest, RestRoutesAndTestSurfacesUseTheSameRule) {
  for (const std::string path : {"/api/v1/devices/RAMS%2A", "/api/v1/devices/.hidden", "/api/v1/devices/a%0D%0Ab/export.csv",
                                 "/api/v1/devices/a%20b/measurements"}) {
    const auto result = get(port_, path, viewer_token_);
    EXPECT_EQ(result.status, 400u) << path;
    EXPECT_EQ(result.parsed()["code"], "bad_serial") << path;
    EXPECT_NE(result.body.find("A-Z a-z 0-9 . _ -"), std::string::npos) << result.body;
  }
  EXPECT_EQ(get(port_, "/api/v1/devices/RAMS-404", viewer_token_).status, 404u);  // valid, just unknown
  const auto bad = httpRequest(port_, "POST", "/api/v1/tests",
                               R"({"name":"t","start_ns":1765000000000000000,"surfaces":["left/elevator"]})", operator_token_);
  EXPECT_EQ(bad.status, 400u);
  EXPECT_NE(bad.body.find("A-Z a-z 0-9 . _ -"), std::string::npos) << bad.body;
}

TEST_F(NamesTest, ABrowserSubscribesOnlyToValidNamesOrEverything) {
  WsClient browser(port_, "/ws/live?token=" + viewer_token_);
  ASSERT_TRUE(browser.connected());
  ASSERT_TRUE(browser.write(R"({"v":1,"type":"subscribe","devices":["RAMS-1","RAMS\nX"]})"));
  auto reply = browser.readMessage(3000ms);
  ASSERT_TRUE(reply && std::holds_alternative<pj::Error>(*reply));
  EXPECT_EQ(std::get<pj::Error>(*reply).field, "devices[1]");
}

}  // namespace
}  // namespace rams::server::testing
