// What an operator needs to trust a reading, as REST shows it: the pending calibration proposal (weak ones need an
// explicit accept anyway), the zero (where, when, by whom), the positive direction, and the events behind them.
#include <thread>

#include "server_fixture.hpp"

namespace rams::server::testing {
namespace {

constexpr int64_t kT0 = 1'766'000'000'000'000'000;

class TrustTest : public ServerFixture {
 protected:
  // A device known to the server through a hello; every message is committed once the batch seq is acked.
  void hello(WsClient& gateway, const pj::DeviceHello& message) {
    ASSERT_TRUE(gateway.send(message));
    sync(gateway);
  }
  void sync(WsClient& gateway) {
    ++seq_;
    ASSERT_TRUE(gateway.send(makeBatch(message_device_, seq_, kT0 + static_cast<int64_t>(seq_) * 1000, 1)));
    ASSERT_TRUE(waitAck(gateway, message_device_, seq_));
  }
  pj::DeviceHello baseHello() const {
    pj::DeviceHello h;
    h.device = message_device_;
    h.firmware_version = std::string(1, '1');  // not = "1": GCC 12 -O3 reports a false -Wrestrict for that
    h.sample_rate_hz = 1000;
    h.output_rate_hz = 100;
    h.axis = std::array<double, 3>{1, 0, 0};
    h.centre_mps2 = std::array<double, 3>{0, 0, 0};
    h.t_ns = kT0;
    return h;
  }
  pj::CalibrationResult weakProposal(const std::string& command_id) const {
    pj::CalibrationResult r;
    r.device = message_device_;
    r.command_id = command_id;
    r.accepted = true;
    r.reason = "none";
    r.state = pj::CalibrationState::proposed;
    r.warnings = (1u << 1) | (1u << 4);
    r.weak = true;
    r.weak_reasons = {"gyro_axis_used", "positions_merged"};
    r.advice = {"two of the stops were only 5 degrees apart and were merged; hold positions at least 10 degrees apart"};
    r.axis = {0, 0.6, 0.8};
    r.quality.axis_sigma_rad = 0.0175;
    r.quality.positions_used = 2;
    r.t_ns = kT0 + 100;
    return r;
  }
  json device() { return get(port_, "/api/v1/devices/" + message_device_).parsed(); }
  json events() { return get(port_, "/api/v1/events?device=" + message_device_).parsed()["events"]; }
  static int countKind(const json& events, const std::string& kind) {
    int n = 0;
    for (const auto& e : events) n += e["kind"] == kind ? 1 : 0;
    return n;
  }
  HttpResult post(const std::string& kind, const std::string& body) {
    return httpRequest(port_, "POST", "/api/v1/devices/" + message_device_ + "/commands/" + kind, body, operator_token_);
  }
  std::optional<pj::Command> nextCommand(WsClient& gateway) {
    for (int i = 0; i < 20; ++i) {
      auto message = gateway.readMessage(std::chrono::milliseconds(3000));
      if (!message) return std::nullopt;
      if (auto* command = std::get_if<pj::Command>(&*message)) return *command;
    }
    return std::nullopt;
  }
  json waitState(int64_t id, const std::string& state) {
    json command;
    for (int i = 0; i < 100; ++i) {
      command = get(port_, "/api/v1/commands/" + std::to_string(id)).parsed();
      if (command.value("state", "") == state) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return command;
  }

  std::string message_device_ = "dev-T";
  uint64_t seq_ = 0;
};

TEST_F(TrustTest, WeakProposalNeedsAcceptAnywayAndOnlyAnAppliedResultChangesTheAxis) {
  auto gateway = connectGateway();
  hello(*gateway, baseHello());
  // Nothing waits: accepting is a conflict, not a command the device would refuse later.
  auto nothing = post("accept_calibration", R"({"args":{}})");
  EXPECT_EQ(nothing.status, 409u) << nothing.body;
  EXPECT_EQ(nothing.parsed()["code"], "no_proposal");

  ASSERT_TRUE(gateway->send(weakProposal("")));
  sync(*gateway);
  auto shown = device();
  ASSERT_TRUE(shown["proposal"].is_object()) << shown.dump();
  EXPECT_EQ(shown["proposal"]["state"], "proposed");
  EXPECT_EQ(shown["proposal"]["weak"], true);
  EXPECT_EQ(shown["proposal"]["weak_reasons"], json::array({"gyro_axis_used", "positions_merged"}));
  EXPECT_EQ(shown["proposal"]["advice"].size(), 1u);
  EXPECT_EQ(shown["proposal"]["quality"], 0.0175);
  // The device still measures about its previous axis until the proposal is applied.
  EXPECT_EQ(shown["info"]["axis"], json::array({1.0, 0.0, 0.0}));
  EXPECT_EQ(shown["last_calibration"]["ok"], false);

  auto refused = post("accept_calibration", R"({"args":{"reset_zero":false}})");
  EXPECT_EQ(refused.status, 409u) << refused.body;
  EXPECT_EQ(refused.parsed()["code"], "needs_confirmation");
  const std::string why = refused.parsed()["message"];
  EXPECT_NE(why.find("gyro_axis_used"), std::string::npos) << why;
  EXPECT_NE(why.find("positions_merged"), std::string::npos) << why;
  EXPECT_NE(why.find("accept_weak"), std::string::npos) << why;
  auto wrong_type = post("accept_calibration", R"({"args":{"accept_weak":"yes"}})");
  EXPECT_EQ(wrong_type.status, 400u) << wrong_type.body;
  EXPECT_NE(wrong_type.parsed()["message"].get<std::string>().find("args.accept_weak"), std::string::npos);

  auto accepted = post("accept_calibration", R"({"args":{"accept_weak":true}})");
  ASSERT_EQ(accepted.status, 202u) << accepted.body;
  const int64_t id = accepted.parsed()["id"].get<int64_t>();
  const auto command = nextCommand(*gateway);
  ASSERT_TRUE(command);
  EXPECT_EQ(command->kind, pj::CommandKind::accept_calibration);
  EXPECT_EQ(command->args.value("accept_weak", false), true);
  ASSERT_TRUE(gateway->send(pj::CommandResult{command->id, message_device_, pj::CommandState::done, "ok", ""}));
  EXPECT_EQ(waitState(id, "done")["state"], "done");
  auto applied = weakProposal("");
  applied.state = pj::CalibrationState::applied;
  applied.t_ns = kT0 + 200;
  ASSERT_TRUE(gateway->send(applied));
  sync(*gateway);
  shown = device();
  EXPECT_TRUE(shown["proposal"].is_null()) << shown.dump();
  EXPECT_EQ(shown["info"]["axis"], json::array({0.0, 0.6, 0.8}));
  EXPECT_EQ(shown["last_calibration"]["ok"], true);

  const auto stored = events();
  EXPECT_EQ(countKind(stored, "calibration_proposed"), 1) << stored.dump();
  EXPECT_EQ(countKind(stored, "calibration_applied"), 1) << stored.dump();
  for (const auto& e : stored) {
    if (e["kind"] == "calibration_applied") {
      EXPECT_EQ(e["detail"]["answered_by"], "alice");
    }
    if (e["kind"] == "calibration_proposed") {
      EXPECT_EQ(e["detail"]["weak"], true);
    }
  }
}

TEST_F(TrustTest, DiscardedAndExpiredProposalsAreStoredAndAHelloWithoutOneClearsIt) {
  auto gateway = connectGateway();
  hello(*gateway, baseHello());
  auto proposal = weakProposal("");
  proposal.weak = false;
  proposal.weak_reasons.clear();
  ASSERT_TRUE(gateway->send(proposal));
  sync(*gateway);
  ASSERT_TRUE(device()["proposal"].is_object());
  auto discarded = proposal;
  discarded.state = pj::CalibrationState::discarded;
  discarded.accepted = false;
  discarded.t_ns = kT0 + 300;
  ASSERT_TRUE(gateway->send(discarded));
  sync(*gateway);
  EXPECT_TRUE(device()["proposal"].is_null());
  EXPECT_EQ(device()["info"]["axis"], json::array({1.0, 0.0, 0.0})) << "a discarded axis is never shown as in use";

  proposal.t_ns = kT0 + 400;
  ASSERT_TRUE(gateway->send(proposal));
  sync(*gateway);
  auto expired = discarded;
  expired.state = pj::CalibrationState::expired;
  expired.t_ns = kT0 + 500;
  ASSERT_TRUE(gateway->send(expired));
  sync(*gateway);
  EXPECT_TRUE(device()["proposal"].is_null());

  // A proposal the device no longer holds (its hello says so) is not shown as waiting.
  proposal.t_ns = kT0 + 600;
  ASSERT_TRUE(gateway->send(proposal));
  sync(*gateway);
  ASSERT_TRUE(device()["proposal"].is_object());
  hello(*gateway, baseHello());
  EXPECT_TRUE(device()["proposal"].is_null());

  const auto stored = events();
  EXPECT_EQ(countKind(stored, "calibration_proposed"), 3) << stored.dump();
  EXPECT_EQ(countKind(stored, "calibration_discarded"), 1);
  EXPECT_EQ(countKind(stored, "calibration_expired"), 1);
}

TEST_F(TrustTest, ZeroShowsWhereWhenAndWhoSetIt) {
  auto gateway = connectGateway();
  hello(*gateway, baseHello());
  EXPECT_TRUE(device()["zero"].is_null());
  // A zero the server did not set: the field tool.
  auto field = baseHello();
  field.zero_reference_mps2 = std::array<double, 3>{0.5, 0.25, 9.8};
  field.zero_source = pj::ZeroSource::field_tool;
  field.t_ns = kT0 + 10;
  hello(*gateway, field);
  auto zero = device()["zero"];
  ASSERT_TRUE(zero.is_object()) << device().dump();
  EXPECT_EQ(zero["reference_mps2"], json::array({0.5, 0.25, 9.8}));
  EXPECT_EQ(zero["source"], "field_tool");
  EXPECT_EQ(zero["set_by"], "field tool");
  EXPECT_EQ(zero["set_ns"], kT0 + 10);
  // The same zero again is no change.
  hello(*gateway, field);
  EXPECT_EQ(countKind(events(), "zero_changed"), 1);

  // A zero command from a REST user, then the device's hello with the new zero.
  auto posted = post("zero", "{}");
  ASSERT_EQ(posted.status, 202u) << posted.body;
  const int64_t id = posted.parsed()["id"].get<int64_t>();
  const auto command = nextCommand(*gateway);
  ASSERT_TRUE(command);
  ASSERT_TRUE(gateway->send(pj::CommandResult{command->id, message_device_, pj::CommandState::done, "ok", ""}));
  const int64_t done_ns = waitState(id, "done")["updated_ns"].get<int64_t>();
  auto remote = field;
  remote.zero_reference_mps2 = std::array<double, 3>{0.1, 0.2, 9.8};
  remote.zero_source = pj::ZeroSource::remote;
  hello(*gateway, remote);
  zero = device()["zero"];
  EXPECT_EQ(zero["set_by"], "alice");
  EXPECT_EQ(zero["source"], "remote");
  EXPECT_EQ(zero["set_ns"], done_ns);
  EXPECT_EQ(zero["reference_mps2"], json::array({0.1, 0.2, 9.8}));
  // The device lost its zero (a new axis): none is shown.
  hello(*gateway, baseHello());
  EXPECT_TRUE(device()["zero"].is_null());
  EXPECT_EQ(countKind(events(), "zero_changed"), 3);
  // Accepting a calibration on a device without a zero puts it at the first stop: the one who accepted set it.
  ASSERT_TRUE(gateway->send(weakProposal("")));
  sync(*gateway);
  auto accepted = post("accept_calibration", R"({"args":{"accept_weak":true}})");
  ASSERT_EQ(accepted.status, 202u) << accepted.body;
  const auto accept = nextCommand(*gateway);
  ASSERT_TRUE(accept);
  ASSERT_TRUE(gateway->send(pj::CommandResult{accept->id, message_device_, pj::CommandState::done, "ok", ""}));
  waitState(accepted.parsed()["id"].get<int64_t>(), "done");
  auto first_stop = baseHello();
  first_stop.zero_reference_mps2 = std::array<double, 3>{0.3, 0.3, 9.7};
  first_stop.zero_source = pj::ZeroSource::calibration;
  hello(*gateway, first_stop);
  EXPECT_EQ(device()["zero"]["set_by"], "alice");
  EXPECT_EQ(device()["zero"]["source"], "calibration");
  // A zero the device says the field tool set is the field tool's, whatever the server did before.
  first_stop.zero_reference_mps2 = std::array<double, 3>{0.2, 0.3, 9.7};
  first_stop.zero_source = pj::ZeroSource::field_tool;
  hello(*gateway, first_stop);
  EXPECT_EQ(device()["zero"]["set_by"], "field tool");
}

TEST_F(TrustTest, InvertAndPositiveDirectionRoundTrip) {
  auto gateway = connectGateway();
  auto inverted = baseHello();
  inverted.invert = true;
  hello(*gateway, inverted);
  EXPECT_EQ(device()["invert"], true);
  EXPECT_EQ(device()["positive_direction"], "");
  auto set = httpRequest(port_, "PATCH", "/api/v1/devices/dev-T", R"({"positive_direction":"  trailing edge down "})",
                         operator_token_);
  ASSERT_EQ(set.status, 200u) << set.body;
  EXPECT_EQ(device()["positive_direction"], "trailing edge down");
  EXPECT_EQ(get(port_, "/api/v1/devices").parsed()["devices"][0]["positive_direction"], "trailing edge down");
  EXPECT_EQ(device()["name"], "") << "setting the direction does not rename";
  for (const std::string& bad : std::vector<std::string>{R"({"positive_direction":"up\u0007"})", R"({"positive_direction":7})",
                                                          R"({"positive_direction":")" + std::string(65, 'x') + "\"}", "{}"}) {
    auto refused = httpRequest(port_, "PATCH", "/api/v1/devices/dev-T", bad, operator_token_);
    EXPECT_EQ(refused.status, 400u) << bad << ": " << refused.body;
    EXPECT_EQ(refused.parsed()["code"], "bad_body");
  }
  EXPECT_EQ(httpRequest(port_, "PATCH", "/api/v1/devices/dev-T", R"({"positive_direction":"x"})", viewer_token_).status,
            403u);
  EXPECT_EQ(device()["positive_direction"], "trailing edge down");
  hello(*gateway, baseHello());
  EXPECT_EQ(device()["invert"], false);
  // invert travels as a set_config argument; a wrong type is refused before anything is sent.
  auto bad = post("set_config", R"({"args":{"invert":"yes"}})");
  EXPECT_EQ(bad.status, 400u) << bad.body;
  EXPECT_NE(bad.parsed()["message"].get<std::string>().find("args.invert"), std::string::npos) << bad.body;
  EXPECT_EQ(post("set_config", R"({"args":{"invert":true}})").status, 202u);
}

TEST_F(TrustTest, AngleStepFaultIsStoredAsAnEvent) {
  auto gateway = connectGateway();
  hello(*gateway, baseHello());
  pj::Event step;
  step.device = message_device_;
  step.kind = pj::EventKind::fault;
  step.code = "angle_step";
  step.count = 2;
  step.message = "angle step: the reading changed by 1.146 deg within one sample while stationary (step 2 since boot)";
  step.t_ns = kT0 + 50;
  ASSERT_TRUE(gateway->send(step));
  sync(*gateway);
  const auto stored = events();
  ASSERT_EQ(countKind(stored, "fault"), 1) << stored.dump();
  for (const auto& e : stored) {
    if (e["kind"] != "fault") continue;
    EXPECT_EQ(e["detail"]["code"], "angle_step");
    EXPECT_EQ(e["detail"]["count"], 2);
  }
}

}  // namespace
}  // namespace rams::server::testing
