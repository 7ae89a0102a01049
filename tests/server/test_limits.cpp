// Limits, excursions, acknowledgements and their audit trail in the store, on both backends; the export metadata.
#include "export_meta.hpp"
#include "limits.hpp"
#include "rams/core/types.hpp"
#include "rest_json.hpp"
#include "store_backends.hpp"

namespace rams::server::testing {
namespace {

using nlohmann::json;
constexpr uint16_t kValid = core::AngleStatus::axis_valid | core::AngleStatus::zero_set;

class LimitsTest : public BackendTest {
 protected:
  json events(const std::string& kind) {
    json out = json::array();
    for (const auto& e : db_->listEvents(std::string("dev-1"), 100)) {
      if (e.kind == kind) out.push_back(rest::toJson(e));
    }
    return out;
  }
  int64_t seq_ = 0;
  void batch(const std::vector<std::pair<double, uint16_t>>& samples, int64_t t0) {
    MeasurementColumns columns;
    for (size_t i = 0; i < samples.size(); ++i) columns.push(t0 + static_cast<int64_t>(i) * 10, samples[i].first, 0.001, false, 0.0, samples[i].second);
    db_->writeBatch("dev-1", ++seq_, columns, t0);
  }
};

std::string invalidMessage(const json& body) {
  try {
    limits::parse(body);
  } catch (const limits::Invalid& error) {
    return error.what();
  }
  return "accepted";
}

TEST(LimitsParseTest, ParseNamesWhatIsWrong) {
  EXPECT_NE(invalidMessage({{"max_rad", 0.5}}).find("'min_rad' is required"), std::string::npos);
  EXPECT_NE(invalidMessage({{"min_rad", "0"}, {"max_rad", 0.5}}).find("'min_rad' must be a number"), std::string::npos);
  EXPECT_NE(invalidMessage({{"min_rad", 0.5}, {"max_rad", 0.5}}).find("less than 'max_rad'"), std::string::npos);
  EXPECT_NE(invalidMessage({{"min_rad", -4.0}, {"max_rad", 0.5}}).find("within"), std::string::npos);
  EXPECT_NE(invalidMessage({{"min_rad", -0.5}, {"max_rad", 0.5}, {"tolerance_rad", 0.5}}).find("'tolerance_rad'"), std::string::npos);
  EXPECT_NE(invalidMessage({{"min_rad", -0.5}, {"max_rad", 0.5}, {"max_deg", 30}}).find("unknown field 'max_deg'"), std::string::npos);
  EXPECT_NE(invalidMessage({{"min_rad", -0.5}, {"max_rad", 0.5}, {"max_rate_radps", "fast"}}).find("'max_rate_radps' must be a number"), std::string::npos);
  EXPECT_NE(invalidMessage({{"min_rad", -0.5}, {"max_rad", 0.5}, {"max_rate_radps", -1.0}}).find("'max_rate_radps' must be within"), std::string::npos);
  EXPECT_NE(invalidMessage({{"min_rad", -0.5}, {"max_rad", 0.5}, {"max_rate_radps", 1e9}}).find("'max_rate_radps' must be within"), std::string::npos);
  EXPECT_DOUBLE_EQ(limits::parse({{"min_rad", -0.5}, {"max_rad", 0.5}, {"max_rate_radps", nullptr}}).max_rate_radps, 0.0);
  EXPECT_DOUBLE_EQ(limits::parse({{"min_rad", -0.5}, {"max_rad", 0.5}, {"max_rate_radps", 0.75}}).max_rate_radps, 0.75);
  const auto ok = limits::parse({{"min_rad", -0.5}, {"max_rad", 0.25}, {"tolerance_rad", 0.05}});
  EXPECT_DOUBLE_EQ(ok.max_rate_radps, 0.0);  // absent: no rate limit
  EXPECT_DOUBLE_EQ(ok.min_rad, -0.5);
  EXPECT_DOUBLE_EQ(ok.max_rad, 0.25);
  EXPECT_DOUBLE_EQ(ok.tolerance_rad, 0.05);
}

TEST_P(LimitsTest, DeviceAndTestScopesWithAuditTrail) {
  EXPECT_FALSE(db_->effectiveLimits("dev-1", std::nullopt).stored.has_value());
  db_->setLimits("dev-1", std::nullopt, {-0.5, 0.5, 0.05}, "alice", 100);
  db_->setLimits("dev-1", std::nullopt, {-0.4, 0.5, 0.05}, "bob", 200);
  const int64_t test = db_->createTest({{"name", "sweep"}, {"surfaces", {{{"device", "dev-1"}, {"surface", "left aileron"}}}}}, 300);
  db_->setLimits("dev-1", test, {-0.2, 0.2, 0.0}, "carol", 400);

  const auto device = db_->effectiveLimits("dev-1", std::nullopt);
  ASSERT_TRUE(device.stored.has_value());
  EXPECT_STREQ(device.scope, "device");
  EXPECT_DOUBLE_EQ(device.stored->limits.min_rad, -0.4);
  EXPECT_EQ(device.stored->updated_by, "bob");
  EXPECT_EQ(device.stored->updated_ns, 200);
  const auto override = db_->effectiveLimits("dev-1", test);
  ASSERT_TRUE(override.stored.has_value());
  EXPECT_STREQ(override.scope, "test");
  EXPECT_DOUBLE_EQ(override.stored->limits.max_rad, 0.2);
  // The REST form of the same answer.
  const json answer = rest::toJson(override);
  EXPECT_EQ(answer["scope"], "test");
  EXPECT_DOUBLE_EQ(answer["limits"]["max_rad"].get<double>(), 0.2);
  EXPECT_EQ(answer["limits"]["updated_by"], "carol");
  EXPECT_TRUE(answer["limits"]["max_rate_radps"].is_null());
  EXPECT_EQ(rest::toJson(limits::EffectiveLimits{}), json({{"limits", nullptr}, {"scope", nullptr}}));

  EXPECT_TRUE(db_->removeLimits("dev-1", test, "carol", 500));
  EXPECT_FALSE(db_->removeLimits("dev-1", test, "carol", 600));  // nothing left: no audit entry either
  EXPECT_STREQ(db_->effectiveLimits("dev-1", test).scope, "device");

  const json trail = rest::toJson(db_->auditList(10));
  ASSERT_EQ(trail.size(), 4u);  // newest first
  EXPECT_EQ(trail[0]["action"], "limits_deleted");
  EXPECT_EQ(trail[0]["who"], "carol");
  EXPECT_EQ(trail[0]["target"], "test " + std::to_string(test) + " surface dev-1");
  EXPECT_TRUE(trail[0]["after"].is_null());
  EXPECT_EQ(trail[2]["who"], "bob");
  EXPECT_EQ(trail[2]["t_ns"], 200);
  EXPECT_DOUBLE_EQ(trail[2]["before"]["min_rad"].get<double>(), -0.5);
  EXPECT_DOUBLE_EQ(trail[2]["after"]["min_rad"].get<double>(), -0.4);
  EXPECT_TRUE(trail[3]["before"].is_null());
  EXPECT_EQ(trail[3]["target"], "device dev-1");
}

TEST_P(LimitsTest, ExcursionHasStartPeakEndAcrossBatches) {
  db_->setLimits("dev-1", std::nullopt, {-0.5, 0.5, 0.05}, "alice", 1);
  batch({{0.0, kValid}, {0.6, kValid}, {0.8, kValid}}, 1000);
  json open = events("limit_excursion");
  ASSERT_EQ(open.size(), 1u);
  EXPECT_EQ(open[0]["t_ns"], 1010);
  EXPECT_EQ(open[0]["detail"]["limit"], "max");
  EXPECT_TRUE(open[0]["detail"]["end_ns"].is_null());
  batch({{0.9, kValid}, {0.7, kValid}, {0.2, kValid}, {0.1, kValid}}, 2000);
  const json done = events("limit_excursion");
  ASSERT_EQ(done.size(), 1u);
  const json& d = done[0]["detail"];
  EXPECT_EQ(d["start_ns"], 1010);
  EXPECT_DOUBLE_EQ(d["peak_rad"].get<double>(), 0.9);
  EXPECT_EQ(d["peak_ns"], 2000);
  EXPECT_EQ(d["end_ns"], 2020);
  EXPECT_EQ(d["surface"], "dev-1");
  // An angle that means nothing (no axis, waiting for a stop) passes no limit; a rising slip flag is an event.
  batch({{2.0, 0}, {2.0, kValid | core::AngleStatus::awaiting_stop}, {-0.7, kValid | core::AngleStatus::slip_suspected}}, 3000);
  const json all = events("limit_excursion");
  ASSERT_EQ(all.size(), 2u);
  EXPECT_EQ(all[0]["detail"]["limit"], "min");
  EXPECT_EQ(all[0]["t_ns"], 3020);
  EXPECT_EQ(events("slip_suspected").size(), 1u);
}

// Samples 10 ns apart here, so an angle step of 1e-8 rad is a rate of 1 rad/s.
TEST_P(LimitsTest, RateExcursionHasStartSignedPeakEndAcrossBatches) {
  const auto stored = db_->setLimits("dev-1", std::nullopt, {-0.5, 0.5, 0.0, 1.0}, "alice", 1);
  EXPECT_DOUBLE_EQ(stored.limits.max_rate_radps, 1.0);
  EXPECT_DOUBLE_EQ(db_->auditList(1)[0].after["max_rate_radps"].get<double>(), 1.0);
  batch({{0.0, kValid}, {1e-9, kValid}, {6e-8, kValid}, {1.3e-7, kValid}}, 1000);  // 0.1, 5.9, 7 rad/s
  json open = events("rate_excursion");
  ASSERT_EQ(open.size(), 1u);
  EXPECT_EQ(open[0]["t_ns"], 1020);
  EXPECT_TRUE(open[0]["detail"]["end_ns"].is_null());
  EXPECT_NEAR(open[0]["detail"]["peak_radps"].get<double>(), 7.0, 1e-6);
  EXPECT_EQ(open[0]["detail"]["peak_ns"], 1030);
  EXPECT_TRUE(events("limit_excursion").empty());  // fast, but inside the travel limits
  batch({{1.31e-7, kValid}, {1.3e-7, kValid}}, 1040);  // 0.1 rad/s from the previous batch's last sample: over
  json done = events("rate_excursion");
  ASSERT_EQ(done.size(), 1u);
  const json& d = done[0]["detail"];
  EXPECT_EQ(d["start_ns"], 1020);
  EXPECT_EQ(d["end_ns"], 1040);
  EXPECT_DOUBLE_EQ(d["limit_radps"].get<double>(), 1.0);
  EXPECT_EQ(d["surface"], "dev-1");
  batch({{0.0, kValid}}, 1060);  // -1.3e-7 rad in 10 ns: -13 rad/s, the other way
  const json back = events("rate_excursion");
  ASSERT_EQ(back.size(), 2u);
  EXPECT_NEAR(back[0]["detail"]["peak_radps"].get<double>(), -13.0, 1e-6);
  // An angle that means nothing breaks the chain: no rate across it.
  batch({{0.0, kValid}, {0.3, 0}, {0.3, kValid}, {0.3, kValid}}, 2000);
  const json after = events("rate_excursion");
  ASSERT_EQ(after.size(), 2u);
  EXPECT_EQ(after[0]["detail"]["end_ns"], 2000);
  // Without a rate limit nothing is looked at.
  db_->setLimits("dev-1", std::nullopt, {-0.5, 0.5, 0.0, 0.0}, "alice", 2);
  EXPECT_EQ(db_->limits("dev-1", std::nullopt).value().limits.max_rate_radps, 0.0);
  EXPECT_TRUE(rest::toJson(*db_->limits("dev-1", std::nullopt))["max_rate_radps"].is_null());
  batch({{0.0, kValid}, {0.4, kValid}}, 3000);
  EXPECT_EQ(events("rate_excursion").size(), 2u);
}

TEST_P(LimitsTest, AcknowledgeOnceAndAudited) {
  const int64_t id = db_->insertEvent(std::string("dev-1"), "fault", {{"code", "sensor_lost"}}, 50);
  EXPECT_EQ(db_->acknowledge(id, "alice", 60), std::optional<bool>(true));
  EXPECT_EQ(db_->acknowledge(id, "bob", 70), std::optional<bool>(false));
  EXPECT_EQ(db_->acknowledge(id + 100, "bob", 70), std::nullopt);
  const json fault = events("fault")[0];
  EXPECT_EQ(fault["acked_by"], "alice");
  EXPECT_EQ(fault["acked_ns"], 60);
  const auto trail = db_->auditList(10);
  ASSERT_EQ(trail.size(), 1u);
  EXPECT_EQ(trail[0].action, "event_acknowledged");
  EXPECT_EQ(trail[0].target, "event " + std::to_string(id) + " (fault dev-1)");
}

TEST_P(LimitsTest, StaleDataIsOneAlarmPerSilence) {
  db_->checkStale(1'000'000, 3'000'000'000);  // no device yet: nothing
  batch({{0.0, kValid}}, 1'000'000'000);
  db_->checkStale(3'000'000'000, 3'000'000'000);
  EXPECT_TRUE(events("data_stale").empty());
  db_->checkStale(4'100'000'000, 3'000'000'000);
  db_->checkStale(5'000'000'000, 3'000'000'000);
  json stale = events("data_stale");
  ASSERT_EQ(stale.size(), 1u);
  EXPECT_EQ(stale[0]["t_ns"], 4'000'000'000);
  EXPECT_EQ(stale[0]["detail"]["last_batch_ns"], 1'000'000'000);
  EXPECT_TRUE(stale[0]["detail"]["end_ns"].is_null());
  batch({{0.0, kValid}}, 6'000'000'000);
  db_->checkStale(6'500'000'000, 3'000'000'000);
  stale = events("data_stale");
  ASSERT_EQ(stale.size(), 1u);
  EXPECT_EQ(stale[0]["detail"]["end_ns"], 6'000'000'000);
}

TEST_P(LimitsTest, ExportMetadataAndIsoTimes) {
  EXPECT_EQ(isoUtc(0), "1970-01-01T00:00:00.000000000Z");
  EXPECT_EQ(isoUtc(1'797'541'416'657'000'123), "2026-12-17T21:03:36.657000123Z");
  EXPECT_EQ(isoUtc(-1), "1969-12-31T23:59:59.999999999Z");
  batch({{0.0, kValid}}, 1000);
  db_->setLimits("dev-1", std::nullopt, {-0.5, 0.5, 0.05}, "alice", 1);
  const json meta = exportMetadata(*db_, std::nullopt, {{"dev-1", "left aileron"}}, 0, 2'000'000'000);
  EXPECT_EQ(meta["to_utc"], "1970-01-01T00:00:02.000000000Z");
  ASSERT_EQ(meta["surfaces"].size(), 1u);
  EXPECT_EQ(meta["surfaces"][0]["surface"], "left aileron");
  EXPECT_EQ(meta["surfaces"][0]["limits_scope"], "device");
  EXPECT_DOUBLE_EQ(meta["surfaces"][0]["limits"]["max_rad"].get<double>(), 0.5);
  EXPECT_TRUE(meta["test"].is_null());
}

RAMS_STORE_BACKENDS(LimitsTest);

}  // namespace
}  // namespace rams::server::testing
