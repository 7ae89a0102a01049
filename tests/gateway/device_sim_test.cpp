// The real rams-device-sim (the firmware's application on simulated sensors) on a pseudo-terminal, driven by
// the real ramsctl field commands and by the real rams-gateway.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>

#include "fixtures.hpp"

namespace rams::gateway::test {
namespace {

using namespace std::chrono_literals;
const std::array<double, 3> kSimAxis{0.1734, 0.9835, -0.0523};  // rams-device-sim's default hinge axis in B

class DeviceSim : public ::testing::Test {
 protected:
  void SetUp() override {
    directory_ = std::filesystem::temp_directory_path() /
                 ("rams-device-sim-" + std::to_string(::getpid()) + "-" +
                  ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::remove_all(directory_);
    std::filesystem::create_directories(directory_);
    // Stops of 1 s, so a calibration needs a few seconds; the settings flash in a file, like a real board's.
    sim_ = std::make_unique<ChildProcess>(
        RAMS_DEVICE_SIM_BINARY,
        std::vector<std::string>{"--hold", "1", "--settings", (directory_ / "flash.bin").string()},
        directory_ / "sim.log");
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

}  // namespace
}  // namespace rams::gateway::test
