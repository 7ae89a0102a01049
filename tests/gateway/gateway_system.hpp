#pragma once
// The fixture of the gateway system tests: the real rams-gateway (fixtures.hpp) with a fake device on a
// pseudo-terminal, in a fresh directory, and helpers that read its /status.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <numeric>

#include "fixtures.hpp"
#include "test_directory.hpp"

namespace rams::host::test {

inline constexpr const char* kSerial = "RAMS-TEST-0001";

class GatewaySystem : public ::testing::Test {
 protected:
  void SetUp() override {
    directory_ = freshTestDirectory("rams-gateway");
    status_port_ = freePort();
  }
  void TearDown() override {
    if (::testing::Test::HasFailure() && gateway_) std::fprintf(stderr, "gateway log:\n%s\n", gateway_->logText().c_str());
    gateway_.reset();
    std::filesystem::remove_all(directory_);
  }
  std::filesystem::path devicePath() const { return directory_ / "ttyRAMS0"; }
  /// url: one server, or a comma-separated list of them.
  void startGateway(const std::string& url, std::vector<std::string> extra = {}) {
    std::vector<std::string> args = {"--server", url,
                                     "--token", "secret",
                                     "--gateway_id", "test-gateway",
                                     "--device", devicePath().string(),
                                     "--outbox", (directory_ / "outbox.sqlite").string(),
                                     "--outbox_sync", "normal",
                                     "--status_listen", "127.0.0.1:" + std::to_string(status_port_),
                                     "--reconnect_min", "50",
                                     "--reconnect_max", "300",
                                     "--device_retry_min", "50",
                                     "--device_retry_max", "200",
                                     "--ack_timeout", "3000",
                                     "--status_interval", "500"};
    args.insert(args.end(), extra.begin(), extra.end());
    gateway_ = std::make_unique<GatewayProcess>(args, directory_ / "gateway.log");
  }
  nlohmann::json status() {
    const std::string body = httpGet(status_port_, "/status");
    auto parsed = nlohmann::json::parse(body, nullptr, false);
    return parsed.is_discarded() ? nlohmann::json::object() : parsed;
  }
  std::int64_t outboxValue(const std::string& key) {
    const auto s = status();
    if (!s.contains("outbox") || !s["outbox"].contains(key) || !s["outbox"][key].is_number()) return -1;
    return s["outbox"][key].get<std::int64_t>();
  }
  std::int64_t deviceValue(const std::string& key) {
    const auto s = status();
    if (!s.contains("devices") || s["devices"].empty() || !s["devices"][0].contains(key) ||
        !s["devices"][0][key].is_number())
      return -1;
    return s["devices"][0][key].get<std::int64_t>();
  }
  std::string uplinkState() {
    const auto s = status();
    return s.contains("uplink") ? s["uplink"].value("state", "") : "";
  }
  bool deviceLink(const std::string& state) {
    const auto s = status();
    return s.contains("devices") && !s["devices"].empty() && s["devices"][0].value("link", "") == state;
  }
  // Every sample 0..n-1 exactly once, in order, and the batch seqs 1..k first arrived in increasing order.
  static void expectExactly(ScriptedServer& server, std::uint64_t n) {
    const auto indices = server.sampleIndices(kSerial);
    std::vector<std::uint64_t> expected(n);
    std::iota(expected.begin(), expected.end(), 0);
    EXPECT_EQ(indices, expected);
    const auto seqs = server.seqsInFirstArrivalOrder(kSerial);
    for (std::size_t i = 0; i < seqs.size(); ++i) ASSERT_EQ(seqs[i], i + 1) << "seq order broken at " << i;
  }

  std::filesystem::path directory_;
  unsigned short status_port_ = 0;
  std::unique_ptr<GatewayProcess> gateway_;
};

}  // namespace rams::host::test
