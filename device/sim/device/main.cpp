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
#include <optional>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "host_link.hpp"
#include "rams/app/application.hpp"
#include "rams/sim/ground_test.hpp"
#include "rams/sim/sensor_feed.hpp"
#include "rams/sim/motion_profile.hpp"

namespace {
using namespace rams;

volatile std::sig_atomic_t g_stop = 0;
void onSignal(int) { g_stop = 1; }

constexpr const char* kUsage = R"(usage: rams-device-sim [options]

The RAMS device firmware running on the host with simulated ADXL355 + BMI088 sensors. Speaks the binary
device protocol (proto/README.md section 1) on a pseudo-terminal (its path is printed on stdout as
"pty /dev/pts/N") or on a TCP port on 127.0.0.1 ("tcp 127.0.0.1:PORT").

Link:
  --tcp PORT              listen on 127.0.0.1:PORT instead of a pty (0 = any free port)
  --pty-link PATH         also make PATH a symlink to the pty (a stale one is replaced, removed at exit),
                          so a restarted simulator ("unplugged and replugged") reappears at the same path
  --serial TEXT           serial number in hello (default RAMS-SIM-0001, at most 16 characters)
  --settings FILE         keep the settings flash in FILE (default: in memory, lost at exit)
Motion and mounting:
  --scenario NAME         ground-test (default: looped stops 0,40,-40,15,60,-25,25 deg), close-stops (looped
                          0,8,16,24,32,24,16,8 deg: a calibration from it is weak), section5, section7
  --hold S                hold time per stop of the ground test, s (default 2)
  --loop / --no-loop      repeat the scenario forever (default: loop)
  --axis X,Y,Z            hinge axis in the IMU frame B (default 0.1734,0.9835,-0.0523)
  --elevation DEG         hinge axis elevation above horizontal, degrees (default 0)
  --seed N                random seed of the sensor errors (default 1)
Time:
  --speed FACTOR          device seconds per wall second (default 1 = real time; 0 = as fast as possible)
  --duration S            stop after S device seconds (default 0 = run until SIGTERM/SIGINT)
Fault injection (times in device seconds since start):
  --noise-bytes RATE      random bytes per second written onto the line between/into frames (default 0)
  --corrupt-bytes FRACTION  flip one random bit in this fraction (0..1) of the bytes the device sends
                          (seeded by --seed; the count is in the summary line)
  --stop-sensor accel|gyro@T   the chip stops answering at T (MISO floats high, no data-ready edges:
                          reported as fault accel_lost/gyro_lost with detail 6, data-ready line dead)
  --freeze-sensor accel|gyro@T the chip keeps answering but its data freezes at T
  --reboot-at T           the device reboots at T (like a power cut: the settings flash survives)
  --help                  this text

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

bool parseNumber(const char* text, double& value) {
  char* end = nullptr;
  value = std::strtod(text, &end);
  return end != text && *end == '\0' && std::isfinite(value);
}

bool parseSensorFault(const char* text, Options::SensorFault& fault) {
  const std::string value = text;
  const size_t at = value.find('@');
  if (at == std::string::npos) return false;
  const std::string which = value.substr(0, at);
  if (which != "accel" && which != "gyro") return false;
  fault.accel = which == "accel";
  return parseNumber(value.c_str() + at + 1, fault.at) && fault.at >= 0;
}

// Returns an error message, empty when the options are good.
std::string parse(int argc, char** argv, Options& options) {
  for (int i = 1; i < argc; ++i) {
    const std::string flag = argv[i];
    auto value = [&](const char*& out) {
      if (i + 1 >= argc) return false;
      out = argv[++i];
      return true;
    };
    const char* text = nullptr;
    double number = 0;
    if (flag == "--help" || flag == "-h") return "help";
    if (flag == "--loop") {
      options.loop = true;
    } else if (flag == "--no-loop") {
      options.loop = false;
    } else if (!value(text)) {
      return "unknown option or missing value: " + flag;
    } else if (flag == "--tcp") {
      if (!parseNumber(text, number) || number < 0 || number > 65535) return "--tcp needs a port 0..65535";
      options.tcp = true;
      options.port = static_cast<uint16_t>(number);
    } else if (flag == "--pty-link") {
      options.pty_link = text;
      if (options.pty_link.empty()) return "--pty-link needs a path";
    } else if (flag == "--corrupt-bytes") {
      if (!parseNumber(text, options.corrupt_fraction) || options.corrupt_fraction < 0 || options.corrupt_fraction > 1)
        return "--corrupt-bytes needs a fraction 0..1";
    } else if (flag == "--serial") {
      options.serial = text;
      if (options.serial.empty() || options.serial.size() > 16) return "--serial must be 1..16 characters";
      for (char c : options.serial)
        if (c < 0x20 || c > 0x7E) return "--serial must be printable ASCII";
    } else if (flag == "--settings") {
      options.settings_path = text;
    } else if (flag == "--scenario") {
      options.scenario = text;
      if (options.scenario != "ground-test" && options.scenario != "section5" && options.scenario != "section7" &&
          options.scenario != "close-stops")
        return "--scenario must be ground-test, close-stops, section5 or section7";
    } else if (flag == "--hold") {
      if (!parseNumber(text, options.hold) || options.hold < 0.2 || options.hold > 3600) return "--hold: 0.2..3600 s";
    } else if (flag == "--axis") {
      double x, y, z;
      if (std::sscanf(text, "%lf,%lf,%lf", &x, &y, &z) != 3 || Eigen::Vector3d(x, y, z).norm() < 1e-6)
        return "--axis needs X,Y,Z (a non-zero vector)";
      options.axis = {x, y, z};
    } else if (flag == "--elevation") {
      if (!parseNumber(text, options.elevation_deg) || std::abs(options.elevation_deg) > 90)
        return "--elevation: -90..90 degrees";
    } else if (flag == "--seed") {
      if (!parseNumber(text, number) || number < 0) return "--seed needs a non-negative integer";
      options.seed = static_cast<uint64_t>(number);
    } else if (flag == "--speed") {
      if (!parseNumber(text, options.speed) || options.speed < 0 || options.speed > 1000) return "--speed: 0..1000";
    } else if (flag == "--duration") {
      if (!parseNumber(text, options.duration) || options.duration < 0) return "--duration must be >= 0 s";
    } else if (flag == "--noise-bytes") {
      if (!parseNumber(text, options.noise_rate) || options.noise_rate < 0 || options.noise_rate > 100000)
        return "--noise-bytes: 0..100000 per second";
    } else if (flag == "--stop-sensor") {
      if (!parseSensorFault(text, options.stop_fault)) return "--stop-sensor needs accel@T or gyro@T";
    } else if (flag == "--freeze-sensor") {
      if (!parseSensorFault(text, options.freeze_fault)) return "--freeze-sensor needs accel@T or gyro@T";
    } else if (flag == "--reboot-at") {
      if (!parseNumber(text, options.reboot_at) || options.reboot_at < 0) return "--reboot-at needs T >= 0 s";
    } else {
      return "unknown option: " + flag;
    }
  }
  if (options.tcp && !options.pty_link.empty()) return "--pty-link is for the pty, not with --tcp";
  return {};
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
  const std::string problem = parse(argc, argv, options);
  if (problem == "help") {
    std::fputs(kUsage, stdout);
    return 0;
  }
  if (!problem.empty()) {
    std::fprintf(stderr, "rams-device-sim: %s (see --help)\n", problem.c_str());
    return 2;
  }
  std::signal(SIGTERM, onSignal);
  std::signal(SIGINT, onSignal);
  std::signal(SIGPIPE, SIG_IGN);

  device_sim::HostLink link;
  std::string error;
  if (!(options.tcp ? link.listenTcp(options.port, error) : link.openPty(options.pty_link, error))) {
    std::fprintf(stderr, "rams-device-sim: %s\n", error.c_str());
    return 1;
  }
  std::printf("%s %s\n", options.tcp ? "tcp" : "pty", link.path().c_str());
  std::fflush(stdout);
  if (!options.pty_link.empty())
    std::fprintf(stderr, "rams-device-sim: %s -> %s\n", options.pty_link.c_str(), link.path().c_str());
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
  std::fprintf(stderr, "rams-device-sim: %s booted (scenario %s, speed %g)\n", options.serial.c_str(),
               options.scenario.c_str(), options.speed);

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
      std::fprintf(stderr, "rams-device-sim: t=%.3f s: %s stops answering\n", t, options.stop_fault.accel ? "ADXL355" : "BMI088");
    }
    if (!freeze_done && options.freeze_fault.at >= 0 && t >= options.freeze_fault.at) {
      freeze_done = true;
      if (options.freeze_fault.accel) bus.adxl355.setFault(drivers::models::Adxl355Model::Fault::frozen);
      else bus.bmi088.setFault(drivers::models::Bmi088Model::Fault::frozen);
      std::fprintf(stderr, "rams-device-sim: t=%.3f s: %s data frozen\n", t, options.freeze_fault.accel ? "ADXL355" : "BMI088");
    }
    const bool power_cut = !reboot_done && options.reboot_at >= 0 && t >= options.reboot_at;
    if (power_cut || application->rebootRequested()) {
      reboot_done = reboot_done || power_cut;
      std::fprintf(stderr, "rams-device-sim: t=%.3f s: %s\n", t, power_cut ? "power cut, rebooting" : "reboot command");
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
  std::fprintf(stderr, "rams-device-sim: stopped at t=%.3f s (frames dropped %u, bytes nobody read %llu)\n",
               device_seconds, dropped_frames, static_cast<unsigned long long>(link.droppedBytes() + unsent));
  const device_sim::HostLink::Delivery& delivery = link.delivery();
  std::printf("summary measurements_sent=%llu measurement_samples_sent=%llu frames_dropped=%u corrupted_bytes=%llu "
              "bytes_unsent=%zu reboots=%u device_seconds=%.3f\n",
              static_cast<unsigned long long>(delivery.measurement_frames),
              static_cast<unsigned long long>(delivery.measurement_samples), dropped_frames,
              static_cast<unsigned long long>(delivery.corrupted_bytes), unsent, reboots, device_seconds);
  std::fflush(stdout);
  return 0;
}
