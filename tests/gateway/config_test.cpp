#include "rams/gateway/options.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

namespace rams::gateway {
namespace {

// The error sentence, or nullopt with `config` set.
std::optional<std::string> parse(std::vector<const char*> args, host::GatewayConfig& config) {
  args.insert(args.begin(), "rams-gateway");
  auto parsed = parseOptions(static_cast<int>(args.size()), args.data());
  if (!parsed) return parsed.error();
  config = parsed->config;
  return std::nullopt;
}

TEST(GatewayConfig, FlagsInBothFormsAndRepeatedDevices) {
  host::GatewayConfig config;
  const auto error = parse({"--server", "ws://127.0.0.1:9000/gateway", "--token=abc", "--device", "/dev/ttyACM0",
                            "--device=tcp:127.0.0.1:4000", "--outbox_max_bytes", "2048", "--ack_timeout=1500"},
                           config);
  ASSERT_FALSE(error) << *error;
  EXPECT_EQ(config.uplink.servers, std::vector<std::string>{"ws://127.0.0.1:9000/gateway"});
  EXPECT_EQ(config.uplink.token, "abc");
  EXPECT_EQ(config.devices, (std::vector<std::string>{"/dev/ttyACM0", "tcp:127.0.0.1:4000"}));
  EXPECT_EQ(config.outbox_max_bytes, 2048u);
  EXPECT_EQ(config.uplink.ack_timeout, std::chrono::milliseconds(1500));
}

TEST(GatewayConfig, FileThenFlagsOverride) {
  const auto path = std::filesystem::temp_directory_path() / ("rams-gateway-config-" + std::to_string(::getpid()));
  {
    std::ofstream out(path);
    out << "# comment\nserver = wss://example.org/gw\ntoken=from-file  # trailing comment\ndevice=/dev/a\n";
  }
  host::GatewayConfig config;
  const std::string config_arg = "--config=" + path.string();
  const auto error = parse({config_arg.c_str(), "--token", "from-flag"}, config);
  std::filesystem::remove(path);
  ASSERT_FALSE(error) << *error;
  EXPECT_EQ(config.uplink.servers, std::vector<std::string>{"wss://example.org/gw"});
  EXPECT_EQ(config.uplink.token, "from-flag");
  EXPECT_EQ(config.devices, std::vector<std::string>{"/dev/a"});
}

TEST(GatewayConfig, BadValuesAreNamed) {
  host::GatewayConfig config;
  auto error = parse({"--write_timeout", "soon"}, config);
  ASSERT_TRUE(error);
  EXPECT_NE(error->find("write_timeout"), std::string::npos);
  error = parse({"--server", "http://x"}, config);
  ASSERT_TRUE(error);
  EXPECT_NE(error->find("server"), std::string::npos);
  error = parse({"--colour", "red"}, config);
  ASSERT_TRUE(error);
  EXPECT_NE(error->find("colour"), std::string::npos);
  host::GatewayConfig fresh;
  error = parse({"--server", "ws://127.0.0.1:1/"}, fresh);
  ASSERT_TRUE(error);
  EXPECT_NE(error->find("token"), std::string::npos);
}

TEST(GatewayConfig, ServersRepeatedAndCommaListedInOrder) {
  host::GatewayConfig config;
  auto error = parse({"--token", "t", "--server", "ws://a:1/gw, wss://[::1]:8443/gw", "--server=ws://c/gw"}, config);
  ASSERT_FALSE(error) << *error;
  EXPECT_EQ(config.uplink.servers,
            (std::vector<std::string>{"ws://a:1/gw", "wss://[::1]:8443/gw", "ws://c/gw"}));
}

TEST(GatewayConfig, ServerListsInTheFileAndFlagsReplacingThem) {
  const auto path = std::filesystem::temp_directory_path() / ("rams-gateway-servers-" + std::to_string(::getpid()));
  {
    std::ofstream out(path);
    out << "token = t\nserver = ws://a:1/gw,ws://b:2/gw\nserver = ws://c:3/gw  # the third\n";
  }
  const std::string config_arg = "--config=" + path.string();
  host::GatewayConfig from_file;
  auto error = parse({config_arg.c_str()}, from_file);
  ASSERT_FALSE(error) << *error;
  EXPECT_EQ(from_file.uplink.servers, (std::vector<std::string>{"ws://a:1/gw", "ws://b:2/gw", "ws://c:3/gw"}));
  // A flag replaces the file's list, as flags override the file's other keys.
  host::GatewayConfig overridden;
  error = parse({config_arg.c_str(), "--server", "ws://d:4/gw"}, overridden);
  std::filesystem::remove(path);
  ASSERT_FALSE(error) << *error;
  EXPECT_EQ(overridden.uplink.servers, std::vector<std::string>{"ws://d:4/gw"});
}

TEST(GatewayConfig, ABadServerInAListIsNamed) {
  struct Case {
    std::vector<const char*> args;
    const char* named;
  };
  for (const auto& [args, named] : std::vector<Case>{
           {{"--server", "ws://a:1/gw,http://b:2/gw"}, "'http://b:2/gw'"},
           {{"--server", "ws://a:1/gw", "--server", "ws://b:port/gw"}, "'ws://b:port/gw'"},
           {{"--server", "ws://a:1/gw,,ws://c/gw"}, "empty item"},
           {{"--server", "ws://a:1/gw", "--server", "ws://a:1/gw"}, "'ws://a:1/gw' given twice"},
           {{"--server", "ws://:1/gw"}, "'ws://:1/gw'"},
       }) {
    host::GatewayConfig config;
    std::vector<const char*> all = {"--token", "t"};
    all.insert(all.end(), args.begin(), args.end());
    const auto error = parse(all, config);
    ASSERT_TRUE(error) << named;
    EXPECT_NE(error->find("option '--server'"), std::string::npos) << *error;
    EXPECT_NE(error->find(named), std::string::npos) << *error;
  }
}

TEST(GatewayConfig, HelpMentionsEveryOption) {
  for (const char* key : {"config", "gateway_id", "token", "token_file", "server", "ca_file", "insecure", "device",
                          "baud", "outbox", "outbox_max_bytes", "outbox_sync", "status_listen", "inflight_batches",
                          "max_batch_measurements", "connect_timeout", "handshake_timeout", "write_timeout",
                          "idle_timeout", "ack_timeout", "reconnect_min", "reconnect_max", "device_retry_min",
                          "device_retry_max", "command_timeout", "status_interval", "log-level", "log-format"}) {
    EXPECT_NE(optionHelp().find(std::string("--") + key + " "), std::string::npos) << key;
  }
}

}  // namespace
}  // namespace rams::gateway
