// The real rams-device-sim (the firmware's application on simulated sensors) on a pseudo-terminal, driven by
// the real ramsctl field commands and by the real rams-gateway.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <sstream>

#include "fixtures.hpp"
#include "rams/proto/device_messages.hpp"
#include "test_directory.hpp"

namespace rams::host::test {
namespace {

using namespace std::chrono_literals;
const std::array<double, 3> kSimAxis{0.1734, 0.9835, -0.0523};  // rams-device-sim's default hinge axis in B

class DeviceSim : public ::testing::Test {
 protected:
  void SetUp() override {
    directory_ = freshTestDirectory("rams-device-sim");
    // Stops of 1 s, so a calibration needs a few seconds; the settings flash in a file, like a real board's.
    std::vector<std::string> arguments{"--hold", "1", "--settings", (directory_ / "flash.bin").string()};
    arguments.insert(arguments.end(), scenario_.begin(), scenario_.end());
    sim_ = std::make_unique<ChildProcess>(RAMS_DEVICE_SIM_BINARY, std::move(arguments), directory_ / "sim.log");
    ASSERT_TRUE(waitUntil([&] { return sim_->logText().find("booted") != std::string::npos; }, 10s))
        << sim_->logText();
    std::smatch match;
    const std::string log = sim_->logText();
    ASSERT_TRUE(std::regex_search(log, match, std::regex("pty (\\S+)"))) << log;
    pty_ = match[1];
  }
  void TearDown() override {
    if (::testing::Test::HasFailure() && sim_) std::fprintf(stderr, "device sim log:\n%s\n", sim_->logText().c_str());
    sim_.reset();
    std::filesystem::remove_all(directory_);
  }
  struct Run {
    int status;
    std::string output;
  };
  Run ramsctl(std::vector<std::string> args, std::chrono::milliseconds timeout = 30s) {
    const auto log = directory_ / ("ramsctl-" + std::to_string(runs_++) + ".log");
    ChildProcess process(RAMSCTL_BINARY, std::move(args), log);
    const int status = process.waitExit(timeout);
    return {status, process.logText()};
  }
  nlohmann::json info() {
    const auto run = ramsctl({"info", pty_, "--json"});
    EXPECT_EQ(run.status, 0) << run.output;
    const auto line = run.output.substr(run.output.find('{'));
    return nlohmann::json::parse(line, nullptr, false);
  }
  static std::vector<std::string> lines(const std::filesystem::path& path) {
    std::ifstream in(path);
    std::vector<std::string> out;
    for (std::string line; std::getline(in, line);) out.push_back(line);
    return out;
  }

  std::vector<std::string> scenario_;  // extra rams-device-sim arguments
  std::filesystem::path directory_;
  std::unique_ptr<ChildProcess> sim_;
  std::string pty_;
  int runs_ = 0;
};

TEST_F(DeviceSim, RamsctlInfoCalibrateZeroMonitorRecord) {
  auto before = info();
  ASSERT_FALSE(before.is_discarded());
  EXPECT_EQ(before["serial"], "RAMS-SIM-0001");
  EXPECT_EQ(before["accel_chip_id"], 237);
  EXPECT_TRUE(before["axis"].is_null());

  const auto uncalibrated_zero = ramsctl({"zero", pty_});
  EXPECT_EQ(uncalibrated_zero.status, 1) << uncalibrated_zero.output;
  EXPECT_NE(uncalibrated_zero.output.find("not_calibrated"), std::string::npos) << uncalibrated_zero.output;

  const auto calibrate = ramsctl({"calibrate", pty_, "--yes", "--attempts", "3", "--timeout", "40"}, 130s);
  ASSERT_EQ(calibrate.status, 0) << calibrate.output;
  EXPECT_NE(calibrate.output.find("position 2 of 3 captured"), std::string::npos) << calibrate.output;
  EXPECT_NE(calibrate.output.find("rotate to a new position and hold still"), std::string::npos) << calibrate.output;
  EXPECT_NE(calibrate.output.find("axis 1-sigma"), std::string::npos) << calibrate.output;

  // The axis is stored on the device (a new process sees it) and is the simulated one within 0.5 degree.
  const auto after = info();
  ASSERT_TRUE(after["axis"].is_array()) << after.dump();
  double dot = 0;
  for (std::size_t i = 0; i < 3; ++i) dot += after["axis"][i].get<double>() * kSimAxis[i];
  EXPECT_GT(std::abs(dot) / std::hypot(kSimAxis[0], kSimAxis[1], kSimAxis[2]), std::cos(0.5 * M_PI / 180)) << after.dump();

  const auto zero = ramsctl({"zero", pty_});
  EXPECT_EQ(zero.status, 0) << zero.output;
  EXPECT_FALSE(info()["zero_reference_mps2"].is_null());

  const auto monitor = ramsctl({"monitor", pty_, "--duration", "1", "--interval", "0.25"});
  EXPECT_EQ(monitor.status, 0) << monitor.output;
  EXPECT_TRUE(std::regex_search(monitor.output, std::regex("angle +[-+][0-9]+\\.[0-9]{3} deg .*(stationary|moving)")))
      << monitor.output;

  const auto csv = directory_ / "record.csv";
  const auto record = ramsctl({"record", pty_, "--csv", csv.string(), "--raw", "--duration", "2"});
  ASSERT_EQ(record.status, 0) << record.output;
  const auto rows = lines(csv);
  const auto raw = lines(directory_ / "record.raw.csv");
  ASSERT_GT(rows.size(), 100u);  // 100 Hz output for 2 s
  ASSERT_GT(raw.size(), 1000u);  // 1 kHz raw for 2 s
  EXPECT_EQ(rows[0], "t,angle_deg,stationary,angle_unwrapped_deg,sigma_deg,bias_along_axis_deg_s,status");
  EXPECT_EQ(raw[0], "t,ax,ay,az,gx,gy,gz");
  double previous = -1;
  for (std::size_t i = 1; i < raw.size(); ++i) {
    const double t = std::stod(raw[i]);
    ASSERT_GT(t, previous) << "raw time not increasing at line " << i + 1;
    previous = t;
  }
  // Raw streaming is back off, and no temporary file is left behind.
  EXPECT_FALSE(info()["raw_streaming"].get<bool>());
  for (const auto& entry : std::filesystem::directory_iterator(directory_))
    EXPECT_EQ(entry.path().string().find(".tmp-"), std::string::npos) << entry.path();
}

// Stops 8 degrees apart: the result is weak (the gyroscope's axis) and is explained; --yes alone
// does not take it (the device keeps having no axis), --yes --accept-weak does.
class DeviceSimCloseStops : public DeviceSim {
 protected:
  DeviceSimCloseStops() { scenario_ = {"--scenario", "close-stops"}; }
};

TEST_F(DeviceSimCloseStops, RamsctlCalibrateNeedsAcceptAnywayForAWeakResult) {
  const auto refused = ramsctl({"calibrate", pty_, "--yes", "--timeout", "40"}, 60s);
  EXPECT_EQ(refused.status, 1) << refused.output;
  EXPECT_NE(refused.output.find("WEAK: "), std::string::npos) << refused.output;
  EXPECT_NE(refused.output.find(proto::describeCalibrationWarning(proto::calibration_warnings::gyro_axis_used)),
            std::string::npos) << refused.output;
  EXPECT_NE(refused.output.find("discarded: the device keeps its previous axis and zero"), std::string::npos)
      << refused.output;
  auto state = info();
  EXPECT_TRUE(state["axis"].is_null()) << state.dump();
  EXPECT_FALSE(state["proposal_pending"].get<bool>()) << state.dump();

  const auto accepted = ramsctl({"calibrate", pty_, "--yes", "--accept-weak", "--timeout", "40"}, 60s);
  EXPECT_EQ(accepted.status, 0) << accepted.output;
  EXPECT_NE(accepted.output.find("axis accepted, in use and stored on the device"), std::string::npos)
      << accepted.output;
  state = info();
  EXPECT_TRUE(state["axis"].is_array()) << state.dump();
  EXPECT_EQ(state["zero_source"], "calibration") << state.dump();
}

TEST_F(DeviceSim, RamsctlSaysWhatIsWrong) {
  const auto missing = ramsctl({"info", (directory_ / "no-such-port").string(), "--timeout", "0.5"});
  EXPECT_EQ(missing.status, 1);
  EXPECT_NE(missing.output.find("cannot open"), std::string::npos) << missing.output;
  const auto usage = ramsctl({"record", pty_});
  EXPECT_EQ(usage.status, 2);
  EXPECT_NE(usage.output.find("--csv FILE is required"), std::string::npos) << usage.output;
  const auto help = ramsctl({"calibrate", "--help"});
  EXPECT_EQ(help.status, 0);
  EXPECT_NE(help.output.find("Algorithm A1"), std::string::npos);
}

// The gateway reads the real device over the pty; every measurement it read reaches the (scripted) server
// exactly once through a server outage; the device's hello carries the axis after a calibration command.
TEST_F(DeviceSim, GatewayRelaysTheRealDeviceThroughAnOutage) {
  ScriptedServer server;
  const auto status_port = freePort();
  GatewayProcess gateway({"--server", server.url(), "--token", "secret", "--gateway_id", "sim-gateway", "--device", pty_,
                          "--outbox", (directory_ / "outbox.sqlite").string(), "--outbox_sync", "normal",
                          "--status_listen", "127.0.0.1:" + std::to_string(status_port), "--reconnect_min", "50",
                          "--reconnect_max", "300", "--status_interval", "500"},
                         directory_ / "gateway.log");
  auto status = [&] { return nlohmann::json::parse(httpGet(status_port, "/status"), nullptr, false); };
  auto received = [&]() -> std::int64_t {
    const auto s = status();
    if (s.is_discarded() || s["devices"].empty()) return -1;
    return s["devices"][0]["measurements"].get<std::int64_t>();
  };
  ASSERT_TRUE(waitUntil([&] { return server.uniqueSamples("RAMS-SIM-0001") > 100; }, 10s)) << gateway.logText();
  // The gateway holds the port: a second RAMS program is refused instead of stealing its bytes.
  const auto second = ramsctl({"info", pty_, "--timeout", "1"});
  EXPECT_EQ(second.status, 1);
  EXPECT_NE(second.output.find("in use by another program"), std::string::npos) << second.output;
  server.stop();
  std::this_thread::sleep_for(1500ms);
  server.start();
  ASSERT_TRUE(waitUntil([&] { return server.uniqueSamples("RAMS-SIM-0001") > 400; }, 15s));
  sim_->terminate();  // the device goes away; what the gateway read must all arrive
  ASSERT_TRUE(waitUntil([&] {
    const auto s = status();
    return !s.is_discarded() && s["devices"][0]["link"] == "down" && s["outbox"]["measurements"] == 0;
  }, 10s)) << status().dump();
  EXPECT_EQ(static_cast<std::int64_t>(server.uniqueSamples("RAMS-SIM-0001")), received());
  EXPECT_EQ(server.duplicateBatches(), 0u);
  EXPECT_GE(server.helloCount(), 2u);
  const auto sent_seqs = server.seqsInFirstArrivalOrder("RAMS-SIM-0001");
  for (std::size_t i = 0; i < sent_seqs.size(); ++i) ASSERT_EQ(sent_seqs[i], i + 1);
  // Device time mapped to UTC without a clamped drift estimate.
  EXPECT_LT(std::abs(status()["devices"][0]["clock_drift_ppm"].get<double>()), 499.0);
  EXPECT_EQ(gateway.terminate(), 0);
}


#ifdef RAMS_SERVER_BINARY
// HTTP/1.1 chunked body -> plain body.
std::string dechunk(const std::string& body) {
  std::string out;
  std::size_t at = 0;
  while (at < body.size()) {
    const std::size_t line_end = body.find("\r\n", at);
    if (line_end == std::string::npos) break;
    const std::size_t size = std::stoul(body.substr(at, line_end - at), nullptr, 16);
    if (size == 0) break;
    out.append(body, line_end + 2, size);
    at = line_end + 2 + size + 2;
  }
  return out;
}

// The whole chain with the real programs: rams-device-sim -> rams-gateway -> rams-server (SQLite), with a
// server restart in the middle. Every measurement the gateway read is stored exactly once.
TEST_F(DeviceSim, ExactCountsIntoTheRealServerThroughItsRestart) {
  const auto data = directory_ / "server";
  std::filesystem::create_directories(data);
  ChildProcess token_add(RAMS_SERVER_BINARY, {"token", "add", "--role", "gateway", "--name", "sim-gw", "--data-dir", data.string()},
                         directory_ / "token.log");
  ASSERT_EQ(token_add.waitExit(30s), 0) << token_add.logText();
  std::smatch match;
  const std::string token_log = token_add.logText();
  ASSERT_TRUE(std::regex_search(token_log, match, std::regex("(rams_[0-9a-f]+)"))) << token_log;
  const std::string token = match[1];
  const auto port = freePort();
  // Anonymous viewing on: the export below is read without a token.
  const std::vector<std::string> server_args{"--port", std::to_string(port), "--listen", "127.0.0.1", "--data-dir", data.string(),
                                             "--allow-anonymous-view"};
  auto server = std::make_unique<ChildProcess>(RAMS_SERVER_BINARY, server_args, directory_ / "server.log");
  ASSERT_TRUE(waitUntil([&] { return !httpGet(port, "/healthz").empty(); }, 30s)) << server->logText();
  const auto status_port = freePort();
  GatewayProcess gateway({"--server", "ws://127.0.0.1:" + std::to_string(port) + "/ws/gateway", "--token", token,
                          "--gateway_id", "sim-gw", "--device", pty_, "--outbox", (directory_ / "outbox.sqlite").string(),
                          "--outbox_sync", "normal", "--status_listen", "127.0.0.1:" + std::to_string(status_port),
                          "--reconnect_min", "50", "--reconnect_max", "300"},
                         directory_ / "gateway.log");
  auto status = [&] { return nlohmann::json::parse(httpGet(status_port, "/status"), nullptr, false); };
  auto received = [&]() -> std::int64_t {
    const auto s = status();
    return s.is_discarded() || s["devices"].empty() ? -1 : s["devices"][0]["measurements"].get<std::int64_t>();
  };
  ASSERT_TRUE(waitUntil([&] { return received() > 200; }, 20s)) << gateway.logText();
  EXPECT_EQ(server->terminate(), 0);
  const auto during_outage = received();
  std::this_thread::sleep_for(1500ms);
  server = std::make_unique<ChildProcess>(RAMS_SERVER_BINARY, server_args, directory_ / "server2.log");
  ASSERT_TRUE(waitUntil([&] { return received() > during_outage + 300; }, 20s));
  sim_->terminate();
  ASSERT_TRUE(waitUntil([&] {
    const auto s = status();
    return !s.is_discarded() && s["devices"][0]["link"] == "down" && s["outbox"]["measurements"] == 0 &&
           s["uplink"]["state"] == "connected";
  }, 20s)) << status().dump() << gateway.logText();
  const std::string csv = dechunk(httpGet(port, "/api/v1/devices/RAMS-SIM-0001/export.csv"));
  std::int64_t rows = 0;
  std::set<std::string> times;
  std::istringstream lines(csv);
  for (std::string line; std::getline(lines, line);) {
    if (line.rfind("RAMS-SIM-0001,", 0) != 0) continue;
    ++rows;
    times.insert(line.substr(14, line.find(',', 14) - 14));
  }
  EXPECT_EQ(rows, received()) << csv.substr(0, 300);
  EXPECT_EQ(static_cast<std::int64_t>(times.size()), rows) << "duplicate rows";
  EXPECT_EQ(gateway.terminate(), 0);
  EXPECT_EQ(server->terminate(), 0);
}
#endif

}  // namespace
}  // namespace rams::host::test
