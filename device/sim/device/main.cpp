// rams-device-sim: the device application of the firmware, built for the host, with the real drivers
// reading register-level chip models fed by rams::sim. It speaks exactly the device's USB byte stream
// on a pseudo-terminal (default) or a TCP port, so the gateway cannot tell it from a board. Samples are
// decided like on the board: the chip models' data-ready lines (polled at each 1 ms tick; the host has no
// EXTI) go through the application's SampleScheduler, so a sensor that stops shows as a dead line.
#include <Eigen/Geometry>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <optional>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "host_link.hpp"
#include "rams/host/log.hpp"
#include "rams/host/options.hpp"
#include "rams/app/application.hpp"
#include "rams/sim/ground_test.hpp"
#include "rams/sim/sensor_feed.hpp"
#include "rams/sim/motion_profile.hpp"

namespace {
using namespace rams;

// One number in printf's format, for the log's sentences.
std::string deviceText(const char* format, double value) {
  char text[64];
  std::snprintf(text, sizeof text, format, value);
  return text;
}

volatile std::sig_atomic_t g_stop = 0;
void onSignal(int) { g_stop = 1; }

constexpr const char* kUsage = R"(usage: rams-device-sim [options]

The RAMS device firmware running on the host with simulated ADXL355 + BMI088 sensors. Speaks the binary
device protocol (proto/README.md section 1) on a pseudo-terminal (its path is printed on stdout as
"pty /dev/pts/N") or on a TCP port on 127.0.0.1 ("tcp 127.0.0.1:PORT").

)";

constexpr const char* kEpilogue = R"(
Fault injection times (--stop-sensor, --freeze-sensor, --reboot-at) are device seconds since start.

Output: stdout's first line is the link ("pty /dev/pts/N" or "tcp 127.0.0.1:PORT"). On SIGTERM/SIGINT or at
--duration the device stops, flushes what it queued (up to 2 s; on a pty until the reader has read it)
and prints on stdout one line
  summary measurements_sent=N measurement_samples_sent=N frames_dropped=N corrupted_bytes=N bytes_unsent=N
          reboots=N device_seconds=S
measurements_sent counts measurement frames whose last byte reached the pty/socket (all boots together);
a batch not yet full at the stop is never sent. frames_dropped: frames not queued for want of buffer space.
bytes_unsent: bytes still queued (or, on a pty, unread) when the flush gave up.
Logs go to stderr. Exit status 0 after a clean stop, 1 if the link cannot be opened, 2 for bad options.
)";

struct Options {
  bool tcp = false;
  uint16_t port = 0;
  std::string pty_link;
  double corrupt_fraction = 0;
  std::string serial = "RAMS-SIM-0001";
  std::string settings_path;
  std::string scenario = "ground-test";
  double hold = 2;
  bool loop = true;
  bool no_loop = false;  // --no-loop: the same as --loop false
  Eigen::Vector3d axis{0.1734, 0.9835, -0.0523};
  double elevation_deg = 0;
  uint64_t seed = 1;
  double speed = 1;
  double duration = 0;
  double noise_rate = 0;
  struct SensorFault {
    bool accel = true;
    double at = -1;
  } stop_fault, freeze_fault;
  double reboot_at = -1;
};

host::Result<void> parseSensorFault(const std::string& value, Options::SensorFault& fault) {
  const size_t at = value.find('@');
  const std::string which = value.substr(0, at);
  if (at == std::string::npos || (which != "accel" && which != "gyro"))
    return host::Error{"expected accel@T or gyro@T, got '" + value + "'"};
  auto time = host::parseReal(value.substr(at + 1), 0, 1e9);
  if (!time) return host::Error{"the time after @: " + time.error()};
  fault.accel = which == "accel";
  fault.at = *time;
  return {};
}

// The options of rams-device-sim on the options layer every host program shares (rams/host/options.hpp).
void describe(host::OptionTable& table, Options& options) {
  table
      .value("tcp", "PORT", "listen on 127.0.0.1:PORT instead of a pty (0 = any free port)",
             [&options](const std::string& text) -> host::Result<void> {
               auto port = host::parseInteger(text, 0, 65535);
               if (!port) return host::Error{port.error()};
               options.tcp = true;
               options.port = static_cast<uint16_t>(*port);
               return {};
             })
      .text("pty-link", "PATH", &options.pty_link,
            "also make PATH a symlink to the pty (a stale one is replaced, removed at exit), so a restarted "
            "simulator (\"unplugged and replugged\") reappears at the same path",
            [](const std::string& path) -> host::Result<void> {
              if (path.empty()) return host::Error{"needs a path"};
              return {};
            })
      .text("serial", "TEXT", &options.serial, "serial number in hello (default RAMS-SIM-0001, at most 16 characters)",
            [](const std::string& serial) -> host::Result<void> {
              if (serial.empty() || serial.size() > 16) return host::Error{"must be 1..16 characters"};
              for (char c : serial)
                if (c < 0x20 || c > 0x7E) return host::Error{"must be printable ASCII"};
              return {};
            })
      .text("settings", "FILE", &options.settings_path,
            "keep the settings flash in FILE (default: in memory, lost at exit)")
      .text("scenario", "NAME", &options.scenario,
            "ground-test (default: looped stops 0,40,-40,15,60,-25,25 deg), close-stops (looped "
            "0,8,16,24,32,24,16,8 deg: a calibration from it is weak), section5, section7 (the paper's protocols)",
            [](const std::string& name) -> host::Result<void> {
              if (name != "ground-test" && name != "section5" && name != "section7" && name != "close-stops")
                return host::Error{"must be ground-test, close-stops, section5 or section7"};
              return {};
            })
      .number("hold", "S", &options.hold, 0.2, 3600.0, "hold time per stop of the ground test, s (default 2)")
      .boolean("loop", "true|false", &options.loop, "repeat the scenario forever (default true)", true)
      .boolean("no-loop", "true|false", &options.no_loop, "play the scenario once (the same as --loop false)", true)
      .value("axis", "X,Y,Z", "hinge axis in the IMU frame B (default 0.1734,0.9835,-0.0523)",
             [&options](const std::string& text) -> host::Result<void> {
               double x, y, z;
               char rest;
               if (std::sscanf(text.c_str(), "%lf,%lf,%lf%c", &x, &y, &z, &rest) != 3 ||
                   !(Eigen::Vector3d(x, y, z).norm() >= 1e-6) || !Eigen::Vector3d(x, y, z).allFinite())
                 return host::Error{"expected X,Y,Z (a non-zero vector), got '" + text + "'"};
               options.axis = {x, y, z};
               return {};
             })
      .number("elevation", "DEG", &options.elevation_deg, -90.0, 90.0,
              "hinge axis elevation above horizontal, degrees (default 0)")
      .number("seed", "N", &options.seed, uint64_t{0}, std::numeric_limits<uint64_t>::max(),
              "random seed of the sensor errors (default 1)")
      .number("speed", "FACTOR", &options.speed, 0.0, 1000.0,
              "device seconds per wall second (default 1 = real time; 0 = as fast as possible)")
      .number("duration", "S", &options.duration, 0.0, 1e9,
              "stop after S device seconds (default 0 = run until SIGTERM/SIGINT)")
      .number("noise-bytes", "RATE", &options.noise_rate, 0.0, 100000.0,
              "random bytes per second written onto the line between/into frames (default 0)")
      .number("corrupt-bytes", "FRACTION", &options.corrupt_fraction, 0.0, 1.0,
              "flip one random bit in this fraction (0..1) of the bytes the device sends (seeded by --seed; the "
              "count is in the summary line)")
      .value("stop-sensor", "accel|gyro@T",
             "the chip stops answering at T (MISO floats high, no data-ready edges: reported as fault "
             "accel_lost/gyro_lost with detail 6, data-ready line dead)",
             [&options](const std::string& text) { return parseSensorFault(text, options.stop_fault); })
      .value("freeze-sensor", "accel|gyro@T", "the chip keeps answering but its data freezes at T",
             [&options](const std::string& text) { return parseSensorFault(text, options.freeze_fault); })
      .number("reboot-at", "T", &options.reboot_at, 0.0, 1e9,
              "the device reboots at T (like a power cut: the settings flash survives)")
      .logging(host::LogFormat::text);
}

sim::MotionProfile profileFor(const Options& options) {
  sim::MotionProfile profile = options.scenario == "section5"   ? sim::MotionProfile::section5()
                               : options.scenario == "section7" ? sim::MotionProfile::section7()
                               : options.scenario == "close-stops" ? sim::closeStopsProfile(options.hold)
                                                                : sim::groundTestProfile(options.hold);
  profile.loop = options.loop;
  return profile;
}

class HostPlatform final : public app::Platform {
 public:
  uint64_t now_us = 0;  // device clock since the last boot
  app::ResetCause cause = app::ResetCause::power_on;
  uint64_t nowMicroseconds() override { return now_us; }
  void kickWatchdog() override {}
  void reboot() override {}  // the main loop sees rebootRequested() and boots a fresh application
  app::ResetCause resetCause() const override { return cause; }
};

}  // namespace

int main(int argc, char** argv) {
  Options options;
  host::OptionTable table(kUsage, kEpilogue, 26);
  describe(table, options);
  const auto parsed = table.parse(argc, argv);
  if (parsed && *parsed) {
    std::fputs(table.help().c_str(), stdout);
    return 0;
  }
  if (!parsed || (options.tcp && !options.pty_link.empty())) {
    std::fprintf(stderr, "rams-device-sim: %s\n",
                 parsed ? "option '--pty-link' is for the pty, not with --tcp (see --help)" : parsed.error().c_str());
    return 2;
  }
  table.applyLogging();
  if (options.no_loop) options.loop = false;
  std::signal(SIGTERM, onSignal);
  std::signal(SIGINT, onSignal);
  std::signal(SIGPIPE, SIG_IGN);

  device_sim::HostLink link;
  std::string error;
  if (!(options.tcp ? link.listenTcp(options.port, error) : link.openPty(options.pty_link, error))) {
    host::logError("device_sim", "cannot open the link: " + error);
    return 1;
  }
  std::printf("%s %s\n", options.tcp ? "tcp" : "pty", link.path().c_str());
  std::fflush(stdout);
  if (!options.pty_link.empty())
    host::logInfo("device_sim", options.pty_link + " -> " + link.path());
  // Its own stream (seed + 1): adding corruption leaves the sensor errors and the noise as they were.
  link.corruptBytes(options.corrupt_fraction, options.seed + 1);

  device_sim::FileFlash flash(options.settings_path);
  drivers::models::SimulatedSpiBus bus;
  sim::Mounting mounting;
  mounting.axis_in_body = options.axis;
  mounting.axis_elevation = options.elevation_deg * sim::degree;
  sim::SensorFeed feed(bus, profileFor(options), mounting, options.seed);
  HostPlatform platform;
  const app::DeviceIdentity identity{options.serial.c_str(), RAMS_FIRMWARE_VERSION};
  std::optional<app::Application> application;
  // Per boot, like the application: its clock starts again at 0.
  std::optional<app::SampleScheduler> scheduler;
  app::DataReadyPoller data_ready;
  application.emplace(platform, link, bus, flash, identity);
  application->boot();
  scheduler.emplace();
  host::logInfo("device_sim", options.serial + " booted (scenario " + options.scenario + ", speed " +
                                  deviceText("%g", options.speed) + ")");

  std::mt19937 random(static_cast<uint32_t>(options.seed));
  double noise_credit = 0;
  bool stop_done = false, freeze_done = false, reboot_done = false;
  const auto wall_start = std::chrono::steady_clock::now();
  uint64_t sim_us = 0;      // simulated time since start (continues across reboots)
  uint64_t boot_sim_us = 0; // sim_us at the last boot
  std::vector<uint8_t> noise;
  app::OutputCounts noted{};  // the current boot's counts already passed to the link
  uint32_t reboots = 0, dropped_frames = 0;
  while (!g_stop) {
    sim_us += app::Application::kSamplePeriodUs;
    const double t = static_cast<double>(sim_us) * 1e-6;
    if (options.duration > 0 && t > options.duration) break;
    if (!stop_done && options.stop_fault.at >= 0 && t >= options.stop_fault.at) {
      stop_done = true;
      if (options.stop_fault.accel) bus.adxl355.setFault(drivers::models::Adxl355Model::Fault::silent);
      else bus.bmi088.setFault(drivers::models::Bmi088Model::Fault::silent);
      host::logInfo("device_sim", deviceText("t=%.3f s: ", t) + (options.stop_fault.accel ? "ADXL355" : "BMI088") +
                                      " stops answering");
    }
    if (!freeze_done && options.freeze_fault.at >= 0 && t >= options.freeze_fault.at) {
      freeze_done = true;
      if (options.freeze_fault.accel) bus.adxl355.setFault(drivers::models::Adxl355Model::Fault::frozen);
      else bus.bmi088.setFault(drivers::models::Bmi088Model::Fault::frozen);
      host::logInfo("device_sim", deviceText("t=%.3f s: ", t) + (options.freeze_fault.accel ? "ADXL355" : "BMI088") +
                                      " data frozen");
    }
    const bool power_cut = !reboot_done && options.reboot_at >= 0 && t >= options.reboot_at;
    if (power_cut || application->rebootRequested()) {
      reboot_done = reboot_done || power_cut;
      host::logInfo("device_sim", deviceText("t=%.3f s: ", t) + (power_cut ? "power cut, rebooting" : "reboot command"));
      platform.cause = power_cut ? app::ResetCause::power_on : app::ResetCause::software;
      boot_sim_us = sim_us;
      platform.now_us = 0;
      ++reboots;
      dropped_frames += application->droppedFrames();
      noted = {};
      application.emplace(platform, link, bus, flash, identity);
      application->boot();
      scheduler.emplace();
    }
    platform.now_us = sim_us - boot_sim_us;
    feed.step(sim_us);
    data_ready.poll(*scheduler, bus.accelDataReadyEdges(), bus.gyroDataReadyEdges(), platform.now_us);
    app::SampleTiming timing;
    if (scheduler->due(platform.now_us, timing)) application->sample(timing);
    application->poll();
    const app::OutputCounts& counts = application->outputCounts();
    link.noteMeasurements(counts.measurement_frames - noted.measurement_frames,
                          counts.measurement_samples - noted.measurement_samples);
    noted = counts;

    noise.clear();
    noise_credit += options.noise_rate * 1e-3;
    while (noise_credit >= 1) {
      noise.push_back(static_cast<uint8_t>(random()));
      noise_credit -= 1;
    }
    link.pump(noise);
    if (link.takeNewConnection()) application->onLinkConnected();

    if (options.speed > 0 && sim_us % 10000 == 0) {
      const auto due = wall_start + std::chrono::microseconds(static_cast<int64_t>(static_cast<double>(sim_us) / options.speed));
      std::this_thread::sleep_until(due);
    }
  }
  const size_t unsent = link.flush(2000);
  dropped_frames += application->droppedFrames();
  const double device_seconds = static_cast<double>(sim_us) * 1e-6;
  host::logInfo("device_sim", deviceText("stopped at t=%.3f s", device_seconds) + " (frames dropped " +
                                  std::to_string(dropped_frames) + ", bytes nobody read " +
                                  std::to_string(link.droppedBytes() + unsent) + ")");
  const device_sim::HostLink::Delivery& delivery = link.delivery();
  std::printf("summary measurements_sent=%llu measurement_samples_sent=%llu frames_dropped=%u corrupted_bytes=%llu "
              "bytes_unsent=%zu reboots=%u device_seconds=%.3f\n",
              static_cast<unsigned long long>(delivery.measurement_frames),
              static_cast<unsigned long long>(delivery.measurement_samples), dropped_frames,
              static_cast<unsigned long long>(delivery.corrupted_bytes), unsent, reboots, device_seconds);
  std::fflush(stdout);
  return 0;
}
