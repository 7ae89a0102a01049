// Limits over REST: CRUD per device and per test surface (travel and rate), roles (operator writes, viewer reads), 4xx that name
// what is wrong, excursion alarms acknowledged once, and the audit trail of both; the CSV's new columns and sidecar;
// brotli and gzip of responses.
#include <brotli/decode.h>
#include <zlib.h>

#include <algorithm>
#include <thread>

#include "compression.hpp"
#include "rams/core/types.hpp"
#include "server_fixture.hpp"

namespace rams::server::testing {
namespace {

constexpr int64_t kT0 = 1'765'000'000'000'000'000;
const std::string kLimits = "/api/v1/devices/dev-1/limits";

class LimitsRestTest : public ServerFixture {
 protected:
  void SetUp() override {
    ServerFixture::SetUp();
    gateway_ = connectGateway();
    ASSERT_TRUE(gateway_->send(makeBatch("dev-1", 1, kT0, 10)));
    ASSERT_TRUE(waitAck(*gateway_, "dev-1", 1));
  }
  HttpResult call(const std::string& method, const std::string& target, const std::string& body, const std::string& token) {
    return httpRequest(port_, method, target, body, token);
  }
  // The oldest stored event of this kind (GET /events lists the newest first); null when there is none.
  json eventOfKind(const std::string& kind) {
    json found;
    const json events = get(port_, "/api/v1/events", viewer_token_).parsed()["events"];
    for (const auto& e : events) {
      if (e["kind"] == kind) found = e;
    }
    return found;
  }
  std::unique_ptr<WsClient> gateway_;
};

TEST_F(LimitsRestTest, CrudRolesAndAudit) {
  const std::string body = R"({"min_rad":-0.5,"max_rad":0.5,"tolerance_rad":0.05})";
  auto none = get(port_, kLimits, viewer_token_);
  EXPECT_EQ(none.status, 200u);
  EXPECT_TRUE(none.parsed()["limits"].is_null());

  EXPECT_EQ(call("PUT", kLimits, body, viewer_token_).status, 403u);  // a viewer reads, never writes
  const auto anonymous = call("PUT", kLimits, body, "");
  EXPECT_TRUE(anonymous.status == 401u || anonymous.status == 403u) << anonymous.status;
  EXPECT_TRUE(get(port_, kLimits, viewer_token_).parsed()["limits"].is_null());

  auto bad = call("PUT", kLimits, R"({"min_rad":0.5,"max_rad":0.1})", operator_token_);
  EXPECT_EQ(bad.status, 400u);
  EXPECT_NE(bad.parsed()["message"].get<std::string>().find("max_rad"), std::string::npos) << bad.body;
  EXPECT_EQ(call("PUT", "/api/v1/devices/nope/limits", body, operator_token_).status, 404u);

  auto put = call("PUT", kLimits, body, operator_token_);
  ASSERT_EQ(put.status, 200u) << put.body;
  EXPECT_EQ(put.parsed()["limits"]["updated_by"], "alice");
  auto read = get(port_, kLimits, viewer_token_).parsed();
  EXPECT_EQ(read["scope"], "device");
  EXPECT_DOUBLE_EQ(read["limits"]["tolerance_rad"].get<double>(), 0.05);

  auto created = call("POST", "/api/v1/tests", R"({"name":"sweep","surfaces":[{"device":"dev-1","surface":"left aileron"}]})", operator_token_);
  ASSERT_EQ(created.status, 201u) << created.body;
  const std::string test = "/api/v1/tests/" + std::to_string(created.parsed()["id"].get<int64_t>());
  EXPECT_EQ(get(port_, test + "/surfaces/dev-1/limits", viewer_token_).parsed()["scope"], "device");
  ASSERT_EQ(call("PUT", test + "/surfaces/dev-1/limits", R"({"min_rad":-0.2,"max_rad":0.2})", operator_token_).status, 200u);
  EXPECT_EQ(get(port_, test + "/surfaces/dev-1/limits", viewer_token_).parsed()["scope"], "test");
  EXPECT_EQ(get(port_, kLimits, viewer_token_).parsed()["limits"]["max_rad"], 0.5);  // the device's own are unchanged
  EXPECT_EQ(call("PUT", test + "/surfaces/dev-2/limits", body, operator_token_).status, 404u);

  EXPECT_EQ(call("DELETE", kLimits, "", viewer_token_).status, 403u);
  EXPECT_EQ(call("DELETE", kLimits, "", operator_token_).status, 200u);
  EXPECT_EQ(call("DELETE", kLimits, "", operator_token_).status, 404u);

  auto audit = get(port_, "/api/v1/audit", viewer_token_);
  ASSERT_EQ(audit.status, 200u);
  const auto trail = audit.parsed()["audit"];
  ASSERT_EQ(trail.size(), 3u) << audit.body;  // refused writes leave no trace
  EXPECT_EQ(trail[0]["action"], "limits_deleted");
  EXPECT_EQ(trail[1]["target"], "test " + std::to_string(created.parsed()["id"].get<int64_t>()) + " surface dev-1");
  EXPECT_EQ(trail[2]["action"], "limits_set");
  for (const auto& entry : trail) EXPECT_EQ(entry["who"], "alice");
}

TEST_F(LimitsRestTest, ExcursionAlarmIsAcknowledgedOnce) {
  ASSERT_EQ(call("PUT", kLimits, R"({"min_rad":-0.5,"max_rad":0.5})", operator_token_).status, 200u);
  pj::MeasurementBatch batch;
  batch.device = "dev-1";
  batch.seq = 2;
  const uint16_t valid = core::AngleStatus::axis_valid;
  for (int i = 0; i < 5; ++i) batch.samples.push(kT0 + 1'000'000'000 + i * 1'000'000, i == 2 ? 0.7 : 0.1, 1e-4, false, 0, valid);
  ASSERT_TRUE(gateway_->send(batch));
  ASSERT_TRUE(waitAck(*gateway_, "dev-1", 2));
  const json excursion = eventOfKind("limit_excursion");
  ASSERT_TRUE(excursion.is_object());
  EXPECT_DOUBLE_EQ(excursion["detail"]["peak_rad"].get<double>(), 0.7);
  EXPECT_EQ(excursion["detail"]["end_ns"], kT0 + 1'003'000'000);
  EXPECT_TRUE(excursion["acked_by"].is_null());
  const std::string ack = "/api/v1/events/" + std::to_string(excursion["id"].get<int64_t>()) + "/ack";
  EXPECT_EQ(call("POST", ack, "{}", viewer_token_).status, 403u);
  auto done = call("POST", ack, "{}", operator_token_);
  ASSERT_EQ(done.status, 200u) << done.body;
  EXPECT_EQ(done.parsed()["acked_by"], "alice");
  EXPECT_EQ(call("POST", ack, "{}", operator_token_).status, 409u);
  EXPECT_EQ(call("POST", "/api/v1/events/999999/ack", "{}", operator_token_).status, 404u);
  const auto trail = get(port_, "/api/v1/audit", viewer_token_).parsed()["audit"];
  EXPECT_EQ(trail[0]["action"], "event_acknowledged");
  EXPECT_EQ(trail[0]["who"], "alice");
}

// The rate limit rides in the same CRUD (rad/s; null: none) and a too fast sweep is a rate_excursion alarm.
TEST_F(LimitsRestTest, RateLimitIsStoredAndAFastSweepIsAnAlarm) {
  auto bad = call("PUT", kLimits, R"({"min_rad":-0.5,"max_rad":0.5,"max_rate_radps":"fast"})", operator_token_);
  EXPECT_EQ(bad.status, 400u);
  EXPECT_NE(bad.parsed()["message"].get<std::string>().find("max_rate_radps"), std::string::npos) << bad.body;
  EXPECT_EQ(call("PUT", kLimits, R"({"min_rad":-0.5,"max_rad":0.5,"max_rate_radps":-2})", operator_token_).status, 400u);
  ASSERT_EQ(call("PUT", kLimits, R"({"min_rad":-0.5,"max_rad":0.5,"max_rate_radps":1.0})", operator_token_).status, 200u);
  EXPECT_DOUBLE_EQ(get(port_, kLimits, viewer_token_).parsed()["limits"]["max_rate_radps"].get<double>(), 1.0);
  pj::MeasurementBatch batch;
  batch.device = "dev-1";
  batch.seq = 2;
  const uint16_t valid = core::AngleStatus::axis_valid;
  // 10 ms apart: 0.001 rad is 0.1 rad/s, the step to 0.041 is 4 rad/s, then still again.
  const double angles[] = {0.0, 0.001, 0.041, 0.042, 0.043};
  for (int i = 0; i < 5; ++i) batch.samples.push(kT0 + 1'000'000'000 + i * 10'000'000, angles[i], 1e-4, false, 0, valid);
  ASSERT_TRUE(gateway_->send(batch));
  ASSERT_TRUE(waitAck(*gateway_, "dev-1", 2));
  const json excursion = eventOfKind("rate_excursion");
  ASSERT_TRUE(excursion.is_object());
  EXPECT_NEAR(excursion["detail"]["peak_radps"].get<double>(), 4.0, 1e-9);
  EXPECT_EQ(excursion["detail"]["start_ns"], kT0 + 1'020'000'000);
  EXPECT_EQ(excursion["detail"]["end_ns"], kT0 + 1'030'000'000);
  EXPECT_TRUE(excursion["acked_by"].is_null());
  ASSERT_EQ(call("PUT", kLimits, R"({"min_rad":-0.5,"max_rad":0.5,"max_rate_radps":null})", operator_token_).status, 200u);
  EXPECT_TRUE(get(port_, kLimits, viewer_token_).parsed()["limits"]["max_rate_radps"].is_null());
  const auto trail = get(port_, "/api/v1/audit", viewer_token_).parsed()["audit"];
  EXPECT_DOUBLE_EQ(trail[0]["before"]["max_rate_radps"].get<double>(), 1.0);  // who removed the rate limit, from what
  EXPECT_TRUE(trail[0]["after"]["max_rate_radps"].is_null());
}

TEST_F(LimitsRestTest, CsvHasUtcTimesAndNamesAndASidecar) {
  ASSERT_EQ(httpRequest(port_, "PATCH", "/api/v1/devices/dev-1", R"({"name":"left, outer aileron"})", operator_token_).status, 200u);
  auto csv = get(port_, "/api/v1/devices/dev-1/export.csv?from_ns=0&to_ns=4000000000000000000", viewer_token_);
  ASSERT_EQ(csv.status, 200u);
  const std::string first = csv.body.substr(csv.body.find('\n') + 1, csv.body.find('\n', csv.body.find('\n') + 1) - csv.body.find('\n') - 1);
  EXPECT_NE(first.find(",2025-12-06T05:46:40.000000000Z,\"left, outer aileron\""), std::string::npos) << first;
  auto meta = get(port_, "/api/v1/devices/dev-1/export.json?from_ns=0&to_ns=4000000000000000000", viewer_token_);
  ASSERT_EQ(meta.status, 200u) << meta.body;
  EXPECT_EQ(meta.parsed()["surfaces"][0]["surface"], "left, outer aileron");
  EXPECT_EQ(meta.parsed()["from_utc"], "1970-01-01T00:00:00.000000000Z");
}

std::string gunzip(const std::string& data) {
  z_stream s{};
  EXPECT_EQ(inflateInit2(&s, 15 + 16), Z_OK);
  s.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(data.data()));
  s.avail_in = static_cast<uInt>(data.size());
  std::string out;
  char buffer[4096];
  int result = Z_OK;
  while (result == Z_OK) {
    s.next_out = reinterpret_cast<Bytef*>(buffer);
    s.avail_out = sizeof buffer;
    result = inflate(&s, Z_NO_FLUSH);
    out.append(buffer, sizeof buffer - s.avail_out);
  }
  EXPECT_EQ(result, Z_STREAM_END);
  inflateEnd(&s);
  return out;
}

std::string unbrotli(const std::string& data) {
  BrotliDecoderState* state = BrotliDecoderCreateInstance(nullptr, nullptr, nullptr);
  size_t available_in = data.size();
  const auto* next_in = reinterpret_cast<const uint8_t*>(data.data());
  std::string out;
  BrotliDecoderResult result = BROTLI_DECODER_RESULT_NEEDS_MORE_OUTPUT;
  while (result == BROTLI_DECODER_RESULT_NEEDS_MORE_OUTPUT) {
    uint8_t buffer[4096];
    size_t available_out = sizeof buffer;
    uint8_t* next_out = buffer;
    result = BrotliDecoderDecompressStream(state, &available_in, &next_in, &available_out, &next_out, nullptr);
    out.append(reinterpret_cast<const char*>(buffer), sizeof buffer - available_out);
  }
  EXPECT_EQ(result, BROTLI_DECODER_RESULT_SUCCESS);
  EXPECT_EQ(available_in, 0u);  // nothing after the end of the stream
  BrotliDecoderDestroyInstance(state);
  return out;
}

TEST(Compression, BrotliIsPreferredAndRoundTrips) {
  EXPECT_EQ(chooseEncoding("gzip, deflate, br"), Encoding::br);
  EXPECT_EQ(chooseEncoding("gzip, br;q=0"), Encoding::gzip);
  EXPECT_EQ(chooseEncoding("deflate"), Encoding::identity);
  EXPECT_EQ(chooseEncoding(""), Encoding::identity);
  std::string text;
  for (int i = 0; i < 2000; ++i) text += "dev-1," + std::to_string(1'765'000'000'000'000'000 + i * 1'000'000) + ",0.125,7.16\n";
  const auto packed = compress(text, Encoding::br);
  ASSERT_TRUE(packed.has_value());
  EXPECT_LT(packed->size() * 5, text.size());
  EXPECT_EQ(unbrotli(*packed), text);
  CompressStream stream(Encoding::br);  // in pieces, as the CSV export sends it
  std::string pieces;
  ASSERT_TRUE(stream.write(text.substr(0, 1000), false, pieces));
  EXPECT_GT(pieces.size(), 0u);  // flushed: the first chunk is on its way before the rest exists
  ASSERT_TRUE(stream.write(text.substr(1000), true, pieces));
  EXPECT_EQ(unbrotli(pieces), text);
}

TEST(Compression, AcceptEncodingAndRoundTrip) {
  EXPECT_TRUE(acceptsGzip("gzip, deflate, br"));
  EXPECT_TRUE(acceptsGzip("br;q=1.0, GZIP;q=0.5"));
  EXPECT_TRUE(acceptsGzip("*"));
  EXPECT_FALSE(acceptsGzip("gzip;q=0"));
  EXPECT_FALSE(acceptsGzip("gzip;q=0.000, deflate"));
  EXPECT_FALSE(acceptsGzip("identity"));
  EXPECT_FALSE(acceptsGzip("xgzip"));
  EXPECT_FALSE(acceptsGzip(""));
  EXPECT_TRUE(compressibleType("application/json"));
  EXPECT_TRUE(compressibleType("text/csv; charset=utf-8"));
  EXPECT_FALSE(compressibleType("image/png"));

  std::string text;
  for (int i = 0; i < 5000; ++i) text += "{\"t_ns\":" + std::to_string(1'700'000'000'000'000'000 + i) + ",\"angle_rad\":0.1234},";
  const auto packed = gzip(text);
  ASSERT_TRUE(packed);
  EXPECT_LT(packed->size() * 4, text.size());
  EXPECT_EQ(gunzip(*packed), text);

  CompressStream stream;
  std::string pieces;
  ASSERT_TRUE(stream.write(text.substr(0, 1000), false, pieces));
  const size_t after_first = pieces.size();
  EXPECT_GT(after_first, 0u);  // flushed: the first chunk is on its way before the rest exists
  ASSERT_TRUE(stream.write(text.substr(1000), true, pieces));
  EXPECT_EQ(gunzip(pieces), text);
}

class StaleAlarmTest : public LimitsRestTest {
 protected:
  void configure(ServerConfig& config) override { config.stale_alarm_s = 1; }
};

TEST_F(StaleAlarmTest, QuietDeviceRaisesOneAlarmEndedByItsNextBatch) {
  const auto stale = [&] {
    json out = json::array();
    const json events = get(port_, "/api/v1/events?device=dev-1", viewer_token_).parsed()["events"];
    for (const auto& e : events) {
      if (e["kind"] == "data_stale") out.push_back(e);
    }
    return out;
  };
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (stale().empty() && std::chrono::steady_clock::now() < deadline) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // more checks while still quiet: still one alarm
  ASSERT_EQ(stale().size(), 1u);
  EXPECT_TRUE(stale()[0]["detail"]["end_ns"].is_null());
  ASSERT_TRUE(gateway_->send(makeBatch("dev-1", 2, kT0 + 1'000'000'000, 10)));
  ASSERT_TRUE(waitAck(*gateway_, "dev-1", 2));
  std::this_thread::sleep_for(std::chrono::milliseconds(1300));
  ASSERT_EQ(stale().size(), 1u);
  EXPECT_TRUE(stale()[0]["detail"]["end_ns"].is_number());
}

TEST_F(LimitsRestTest, JsonIsGzippedWhenAccepted) {
  ASSERT_TRUE(gateway_->send(makeBatch("dev-1", 2, kT0 + 1'000'000'000, 300)));  // a body well above kCompressMinBytes
  ASSERT_TRUE(waitAck(*gateway_, "dev-1", 2));
  const std::string target = "/api/v1/devices/dev-1/measurements?from_ns=0&to_ns=4000000000000000000&max_points=2000";
  const auto exchange = [&](const std::string& extra) {
    const auto raw = rawExchange(port_, "GET " + target + " HTTP/1.0\r\nHost: 127.0.0.1\r\nAuthorization: Bearer " + viewer_token_ +
                                            "\r\n" + extra + "\r\n", std::chrono::milliseconds(10000));
    const auto end = raw.received.find("\r\n\r\n");
    std::string header = raw.received.substr(0, end);
    std::transform(header.begin(), header.end(), header.begin(), [](unsigned char c) { return std::tolower(c); });
    return std::make_pair(header, raw.received.substr(end + 4));
  };
  const auto [plain_header, plain] = exchange("");
  EXPECT_EQ(plain_header.find("content-encoding"), std::string::npos) << plain_header;
  EXPECT_NE(plain_header.find("vary: accept-encoding"), std::string::npos) << plain_header;
  const auto [header, packed] = exchange("Accept-Encoding: gzip, deflate\r\n");
  EXPECT_NE(header.find("content-encoding: gzip"), std::string::npos) << header;
  EXPECT_LT(packed.size() * 2, plain.size());
  EXPECT_EQ(gunzip(packed), plain);
  const auto [br_header, br] = exchange("Accept-Encoding: gzip, deflate, br\r\n");  // what browsers send
  EXPECT_NE(br_header.find("content-encoding: br"), std::string::npos) << br_header;
  EXPECT_LT(br.size(), packed.size());
  EXPECT_EQ(unbrotli(br), plain);
  // The CSV export is compressed chunk by chunk (HTTP/1.1 chunked): brotli too.
  const auto csv = rawExchange(port_, "GET /api/v1/devices/dev-1/export.csv?from_ns=0&to_ns=4000000000000000000 HTTP/1.1\r\n"
                                      "Host: 127.0.0.1\r\nConnection: close\r\nAccept-Encoding: br\r\nAuthorization: Bearer " +
                                          viewer_token_ + "\r\n\r\n", std::chrono::milliseconds(10000)).received;
  const auto csv_end = csv.find("\r\n\r\n");
  std::string csv_header = csv.substr(0, csv_end);
  std::transform(csv_header.begin(), csv_header.end(), csv_header.begin(), [](unsigned char c) { return std::tolower(c); });
  EXPECT_NE(csv_header.find("content-encoding: br"), std::string::npos) << csv_header;
  std::string body;  // de-chunked
  for (size_t at = csv_end + 4; at < csv.size();) {
    const size_t line_end = csv.find("\r\n", at);
    if (line_end == std::string::npos) break;
    const size_t size = std::stoul(csv.substr(at, line_end - at), nullptr, 16);
    if (size == 0) break;
    body += csv.substr(line_end + 2, size);
    at = line_end + 2 + size + 2;
  }
  const std::string rows = unbrotli(body);
  EXPECT_TRUE(rows.starts_with("device,t_ns,")) << rows.substr(0, 40);
  EXPECT_EQ(std::count(rows.begin(), rows.end(), '\n'), 1 + 10 + 300);
  const auto [refused_header, refused] = exchange("Accept-Encoding: gzip;q=0\r\n");
  EXPECT_EQ(refused_header.find("content-encoding"), std::string::npos) << refused_header;
  EXPECT_EQ(refused, plain);
}

}  // namespace
}  // namespace rams::server::testing
