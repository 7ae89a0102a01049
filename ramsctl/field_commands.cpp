// Field commands over USB: monitor, zero, invert, info, record (calibrate: calibrate_command.cpp). Each opens
// the device with DeviceSession (the gateway's DeviceLink) and talks the binary protocol directly; no server.
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>

#include "atomic_output.hpp"
#include "csv_format.hpp"
#include "field_common.hpp"
#include "rams/core/types.hpp"
#include "rams/proto/code_names.hpp"

namespace rams::ramsctl {
using namespace std::chrono_literals;
namespace {

// The set bits by their protocol names (proto/code_names.hpp), e.g. "axis_valid,zero_set".
std::string statusText(std::uint16_t status) {
  std::string text;
  for (const auto& entry : proto::kMeasurementStatusBits) {
    if (!(status & entry.bit)) continue;
    if (!text.empty()) text += ',';
    text += entry.name;
  }
  return text.empty() ? "-" : text;
}

nlohmann::json helloJson(const DeviceSession& session) {
  const auto& hello = session.hello();
  nlohmann::json info{{"port", session.port()},
                      {"serial", fieldText(hello.serial_number)},
                      {"firmware_version", fieldText(hello.firmware_version)},
                      {"accel_chip_id", hello.accel_chip_id},
                      {"gyro_chip_id", hello.gyro_chip_id},
                      {"sample_rate_hz", hello.sample_rate_hz},
                      {"output_rate_hz", hello.output_rate_hz},
                      {"raw_streaming", (hello.flags & proto::hello_flags::raw_streaming) != 0},
                      {"invert", (hello.flags & proto::hello_flags::inverted) != 0},
                      {"calibrating", (hello.flags & proto::hello_flags::calibrating) != 0},
                      {"proposal_pending", (hello.flags & proto::hello_flags::proposal_pending) != 0},
                      {"zero_source", nullptr},
                      {"axis", nullptr},
                      {"centre_mps2", nullptr},
                      {"zero_reference_mps2", nullptr}};
  if (hello.flags & proto::hello_flags::axis_valid) {
    info["axis"] = hello.axis;
    info["centre_mps2"] = hello.centre;
  }
  if (hello.flags & proto::hello_flags::zero_valid) {
    info["zero_reference_mps2"] = hello.zero_reference;
    info["zero_source"] = proto::zeroSourceName(hello.zero_source);
  }
  return info;
}

const char* zeroSourceText(proto::ZeroSource source) {
  switch (source) {
    case proto::ZeroSource::calibration: return "a calibration (its first stop)";
    case proto::ZeroSource::remote: return "a remote command (server)";
    case proto::ZeroSource::field_tool: return "the field tool (ramsctl zero)";
    case proto::ZeroSource::unknown: break;
  }
  return "an unknown source";
}

// ---------------------------------------------------------------------------------------------- info
constexpr const char* info_help = R"(usage: ramsctl info <port> [--json] [--timeout S]

Prints what the device says about itself: serial number, firmware, sensor chip IDs (ADXL355 237, BMI088 15
expected), rates, raw streaming, stored hinge axis v in B, circle centre and zero reference.
<port>: a serial device (/dev/ttyACM0, /dev/serial/by-id/...), a pseudo-terminal, or tcp:HOST:PORT.
  --json        one JSON object instead of text
  --timeout S   wait at most S seconds for the device (default 5)
Exit status: 0 done, 1 device not reachable, 2 bad usage.
)";
constexpr OptionSpec info_options[] = {{"json", false}, {"timeout", true}, {"help", false}};

}  // namespace

int runInfo(std::span<const std::string_view> arguments) {
  auto parsed = parseField("info", info_help, arguments, info_options);
  if (parsed.exit_now) return *parsed.exit_now;
  const auto timeout = seconds("info", *parsed.options, "timeout", 5);
  if (!timeout) return exit_bad_input;
  DeviceSession session(parsed.port);
  if (const int status = openOrFail("info", session, *timeout)) return status;
  const auto info = helloJson(session);
  if (parsed.options->has("json")) {
    std::printf("%s\n", info.dump().c_str());
    return exit_ok;
  }
  const auto& hello = session.hello();
  std::printf("port              %s\n", parsed.port.c_str());
  std::printf("serial            %s\n", fieldText(hello.serial_number).c_str());
  std::printf("firmware          %s\n", fieldText(hello.firmware_version).c_str());
  std::printf("accelerometer     ADXL355 part id %u%s\n", hello.accel_chip_id, hello.accel_chip_id == 0xED ? " (ok)" : " (expected 237)");
  std::printf("gyroscope         BMI088 chip id %u%s\n", hello.gyro_chip_id, hello.gyro_chip_id == 0x0F ? " (ok)" : " (expected 15)");
  std::printf("sample rate       %g Hz\n", hello.sample_rate_hz);
  std::printf("output rate       %g Hz\n", hello.output_rate_hz);
  std::printf("raw streaming     %s\n", (hello.flags & proto::hello_flags::raw_streaming) ? "on" : "off");
  if (hello.flags & proto::hello_flags::axis_valid) {
    std::printf("hinge axis v (B)  %s\n", vectorText(hello.axis, 5).c_str());
    std::printf("circle centre     %s m/s^2\n", vectorText(hello.centre, 4).c_str());
  } else {
    std::printf("hinge axis v (B)  not calibrated (run ramsctl calibrate)\n");
  }
  std::printf("positive direction %s\n", (hello.flags & proto::hello_flags::inverted)
                                             ? "inverted (left-handed about v; ramsctl invert <port> off)"
                                             : "right-handed about v (ramsctl invert <port> on flips it)");
  if (hello.flags & proto::hello_flags::zero_valid) {
    std::printf("zero reference    %s m/s^2, set by %s\n", vectorText(hello.zero_reference, 4).c_str(),
                zeroSourceText(hello.zero_source));
  } else {
    std::printf("zero reference    none (first stationary position is zero; ramsctl zero sets one)\n");
  }
  if (hello.flags & proto::hello_flags::calibrating) std::printf("calibration       running\n");
  if (hello.flags & proto::hello_flags::proposal_pending)
    std::printf("calibration       a result waits for accept/discard (the axis above stays in use until then)\n");
  return exit_ok;
}

// ---------------------------------------------------------------------------------------------- zero
namespace {
constexpr const char* zero_help = R"(usage: ramsctl zero <port> [--timeout S]

Makes the current position of the surface the zero of the angle (stored on the device). Hold the surface
still at the reference position first. Needs a calibrated axis.
  --timeout S   wait at most S seconds for the device (default 5)
Exit status: 0 zero set, 1 the device refused (reason printed) or is not reachable, 2 bad usage.
)";
constexpr OptionSpec zero_options[] = {{"timeout", true}, {"help", false}};
}  // namespace

int runZero(std::span<const std::string_view> arguments) {
  auto parsed = parseField("zero", zero_help, arguments, zero_options);
  if (parsed.exit_now) return *parsed.exit_now;
  const auto timeout = seconds("zero", *parsed.options, "timeout", 5);
  if (!timeout) return exit_bad_input;
  DeviceSession session(parsed.port);
  if (const int status = openOrFail("zero", session, *timeout)) return status;
  const auto answer = session.command(proto::SetZero{proto::ZeroSource::field_tool}, kCommandTimeout);
  if (!answer.ok) {
    const bool uncalibrated = answer.answered && answer.result == static_cast<std::uint8_t>(proto::ResultCode::not_calibrated);
    return fail("zero", "the device did not set the zero: " + answer.describe() +
                            (uncalibrated ? " (run ramsctl calibrate first)" : ""));
  }
  std::printf("zero set on %s: this position is now 0.000 deg\n", fieldText(session.hello().serial_number).c_str());
  return exit_ok;
}

// ---------------------------------------------------------------------------------------------- invert
namespace {
constexpr const char* invert_help = R"(usage: ramsctl invert <port> on|off [--timeout S]

Sets which way the angle is positive, stored on the device with its axis: off = right-handed about the hinge
axis v (after a calibration: the way the surface turned first), on = the other way. The zero stays; every
reading changes sign. ramsctl info shows the setting.
  --timeout S   wait at most S seconds for the device (default 5)
Exit status: 0 set, 1 the device refused (reason printed) or is not reachable, 2 bad usage.
)";
constexpr OptionSpec invert_options[] = {{"timeout", true}, {"help", false}};
}  // namespace

int runInvert(std::span<const std::string_view> arguments) {
  const bool has_state = arguments.size() >= 2 && (arguments[1] == "on" || arguments[1] == "off");
  std::vector<std::string_view> rest(arguments.begin(), arguments.end());
  if (has_state) rest.erase(rest.begin() + 1);
  auto parsed = parseField("invert", invert_help, rest, invert_options);
  if (parsed.exit_now) return *parsed.exit_now;
  if (!has_state) return fail("invert", "say on or off after the port (see ramsctl invert --help)", exit_bad_input);
  const auto timeout = seconds("invert", *parsed.options, "timeout", 5);
  if (!timeout) return exit_bad_input;
  DeviceSession session(parsed.port);
  if (const int status = openOrFail("invert", session, *timeout)) return status;
  proto::SetConfig config;
  config.fields = proto::config_fields::invert;
  config.invert = arguments[1] == "on" ? 1 : 0;
  const auto answer = session.command(config, kCommandTimeout);
  if (!answer.ok) return fail("invert", "the device did not change the direction: " + answer.describe());
  std::printf("%s: positive direction %s\n", fieldText(session.hello().serial_number).c_str(),
              config.invert ? "inverted" : "right-handed about the axis");
  return exit_ok;
}

// ---------------------------------------------------------------------------------------------- monitor
namespace {
constexpr const char* monitor_help = R"(usage: ramsctl monitor <port> [--duration S] [--interval S] [--timeout S]

Shows the live rotation angle about the hinge axis, in degrees, with its 1-sigma, the stationary flag and the
status bits, one line per interval; faults and calibration progress as they come. Ctrl-C ends it.
  --duration S  stop after S seconds (default 0 = until Ctrl-C)
  --interval S  seconds between lines (default 0.2)
  --timeout S   wait at most S seconds for the device to open (default 5)
Status bits by their protocol names (proto/README.md, status bits): axis_valid, zero_set, calibrating,
slip_suspected (re-calibrate), saturated, gap, input_rejected, axis_steep, gyro_axis_used, centre_estimated,
awaiting_stop (no angle until the next stop), step_detected (the angle jumped while still: check the mounting),
proposal_pending (a calibration result waits for accept/discard), accel_refused, zero_rate_refused,
onset_rolled_back.
Exit status: 0 done, 1 device not reachable, 2 bad usage.
)";
constexpr OptionSpec monitor_options[] = {{"duration", true}, {"interval", true}, {"timeout", true}, {"help", false}};
}  // namespace

int runMonitor(std::span<const std::string_view> arguments) {
  auto parsed = parseField("monitor", monitor_help, arguments, monitor_options);
  if (parsed.exit_now) return *parsed.exit_now;
  const auto duration = seconds("monitor", *parsed.options, "duration", 0);
  const auto interval = seconds("monitor", *parsed.options, "interval", 0.2);
  const auto timeout = seconds("monitor", *parsed.options, "timeout", 5);
  if (!duration || !interval || !timeout) return exit_bad_input;
  DeviceSession session(parsed.port);
  if (const int status = openOrFail("monitor", session, *timeout)) return status;
  std::printf("monitoring %s (%s); Ctrl-C to stop\n", fieldText(session.hello().serial_number).c_str(),
              parsed.port.c_str());
  std::optional<proto::MeasurementSample> last;
  double last_t = 0;
  std::uint64_t samples = 0;
  session.onFrame([&](const proto::DecodedFrame& frame) {
    if (frame.header.type == proto::MessageType::measurement) {
      proto::Measurement measurement;
      if (!proto::decodePayload(frame, measurement) || measurement.count == 0) return;
      last = measurement.samples[measurement.count - 1];
      last_t = deviceSeconds(frame, last->time_offset_us);
      samples += measurement.count;
    } else if (frame.header.type == proto::MessageType::fault) {
      proto::Fault fault;
      if (proto::decodePayload(frame, fault))
        std::printf("FAULT %s %s (count %u)\n", proto::faultName(fault.code), fault.active ? "raised" : "cleared",
                    fault.count);
    } else if (frame.header.type == proto::MessageType::calibration_progress) {
      proto::CalibrationProgress progress;
      if (proto::decodePayload(frame, progress))
        std::printf("calibration: %u of %u positions captured\n", progress.positions_captured, progress.positions_needed);
    }
  });
  const auto end = std::chrono::steady_clock::now() + millis(*duration);
  while (!session.interrupted() && (*duration == 0 || std::chrono::steady_clock::now() < end)) {
    session.runUntil(millis(*interval), [] { return false; });
    if (!session.linkUp()) {
      std::printf("device link down; waiting for it to come back\n");
    } else if (last && !(last->status & proto::measurement_status::axis_valid)) {
      std::printf("t=%10.3f s  no axis: run `ramsctl calibrate %s`  %-10s  status %s\n", last_t, parsed.port.c_str(),
                  (last->flags & proto::kMeasurementStationary) ? "stationary" : "moving", statusText(last->status).c_str());
    } else if (last && (last->status & proto::measurement_status::awaiting_stop)) {
      std::printf("t=%10.3f s  angle unknown until the surface stops  %-10s  status %s\n", last_t,
                  (last->flags & proto::kMeasurementStationary) ? "stationary" : "moving", statusText(last->status).c_str());
    } else if (last) {
      std::printf("t=%10.3f s  angle %+9.3f deg  sigma %6.3f deg  %-10s  status %s\n", last_t,
                  last->angle_rad * kDegPerRad, last->sigma_rad * kDegPerRad,
                  (last->flags & proto::kMeasurementStationary) ? "stationary" : "moving", statusText(last->status).c_str());
    } else {
      std::printf("no measurements yet\n");
    }
    std::fflush(stdout);
  }
  const auto& stats = session.stats();
  std::printf("%llu measurements; frames %llu, CRC errors %llu\n", static_cast<unsigned long long>(samples),
              static_cast<unsigned long long>(stats.frames), static_cast<unsigned long long>(stats.crc_errors));
  return exit_ok;
}

// ---------------------------------------------------------------------------------------------- record
namespace {
constexpr const char* record_help = R"(usage: ramsctl record <port> --csv FILE [--raw] [--duration S] [--timeout S]

Records the device's measurements into FILE, in the format ramsctl replay writes:
  t,angle_deg,stationary,angle_unwrapped_deg,sigma_deg,bias_along_axis_deg_s,status
(t = device time in s since boot; angles in degrees, the angle unwrapped across +-180 deg here; bias along the
axis in deg/s; status = rams::core AngleStatus bits). With --raw the device is switched to raw streaming for
the recording (and back afterwards) and its raw IMU samples go to FILE with ".raw.csv" in place of ".csv"
(FILE.raw.csv if FILE does not end in .csv), in the input format of ramsctl replay: t,ax,ay,az,gx,gy,gz
(s, m/s^2, rad/s in B), so `ramsctl replay --input FILE.raw.csv` replays it. Files are written to temporary
names and renamed when the recording ends (Ctrl-C, --duration): a file is complete or absent.
  --csv FILE    measurement file to write (required)
  --raw         also record raw IMU samples
  --duration S  stop after S seconds (default 0 = until Ctrl-C)
  --timeout S   wait at most S seconds for the device to open (default 5)
Exit status: 0 recorded, 1 device not reachable or a file could not be written, 2 bad usage.
)";
constexpr OptionSpec record_options[] = {
    {"csv", true}, {"raw", false}, {"duration", true}, {"timeout", true}, {"help", false}};

std::string rawPathFor(const std::string& path) {
  const std::string suffix = ".csv";
  if (path.size() > suffix.size() && path.compare(path.size() - suffix.size(), suffix.size(), suffix) == 0)
    return path.substr(0, path.size() - suffix.size()) + ".raw.csv";
  return path + ".raw.csv";
}
}  // namespace

int runRecord(std::span<const std::string_view> arguments) {
  auto parsed = parseField("record", record_help, arguments, record_options);
  if (parsed.exit_now) return *parsed.exit_now;
  const auto& options = *parsed.options;
  const auto csv = options.value("csv");
  if (!csv || csv->empty()) return fail("record", "--csv FILE is required (see ramsctl record --help)", exit_bad_input);
  const auto duration = seconds("record", options, "duration", 0);
  const auto timeout = seconds("record", options, "timeout", 5);
  if (!duration || !timeout) return exit_bad_input;
  const bool raw = options.has("raw");

  AtomicOutputFile measurements{std::string(*csv)};
  if (!measurements.isOpen()) return fail("record", "cannot create " + std::string(*csv));
  std::optional<AtomicOutputFile> raw_file;
  if (raw) {
    raw_file.emplace(rawPathFor(std::string(*csv)));
    if (!raw_file->isOpen()) return fail("record", "cannot create " + raw_file->path());
  }
  DeviceSession session(parsed.port);
  if (const int status = openOrFail("record", session, *timeout)) return status;
  const bool was_streaming = (session.hello().flags & proto::hello_flags::raw_streaming) != 0;
  if (raw && !was_streaming) {
    proto::SetConfig config;
    config.fields = proto::config_fields::raw_streaming;
    config.raw_streaming = 1;
    const auto answer = session.command(config, kCommandTimeout);
    if (!answer.ok) return fail("record", "the device did not turn raw streaming on: " + answer.describe());
  }
  measurements.write("t,angle_deg,stationary,angle_unwrapped_deg,sigma_deg,bias_along_axis_deg_s,status\n");
  if (raw_file) raw_file->write("t,ax,ay,az,gx,gy,gz\n");
  std::uint64_t measurement_rows = 0, raw_rows = 0;
  std::optional<double> previous_angle;
  double unwrapped = 0;
  std::string line;
  session.onFrame([&](const proto::DecodedFrame& frame) {
    if (frame.header.type == proto::MessageType::measurement) {
      proto::Measurement measurement;
      if (!proto::decodePayload(frame, measurement)) return;
      for (std::size_t i = 0; i < measurement.count; ++i) {
        const auto& sample = measurement.samples[i];
        const double angle = sample.angle_rad;
        unwrapped += previous_angle ? std::remainder(angle - *previous_angle, 2 * 3.14159265358979323846) : angle;
        previous_angle = angle;
        line.clear();
        appendNumber(line, deviceSeconds(frame, sample.time_offset_us), 12);
        line.push_back(',');
        appendNumber(line, angle * kDegPerRad, 9);
        line += (sample.flags & proto::kMeasurementStationary) ? ",1," : ",0,";
        appendNumber(line, unwrapped * kDegPerRad, 9);
        line.push_back(',');
        appendNumber(line, sample.sigma_rad * kDegPerRad, 4);
        line.push_back(',');
        appendNumber(line, sample.bias_radps * kDegPerRad, 5);
        line.push_back(',');
        appendInteger(line, sample.status);
        line.push_back('\n');
        measurements.write(line);
        ++measurement_rows;
      }
    } else if (raw_file && frame.header.type == proto::MessageType::raw_imu) {
      proto::RawImu imu;
      if (!proto::decodePayload(frame, imu)) return;
      for (std::size_t i = 0; i < imu.count; ++i) {
        core::ImuSample<double> sample;
        sample.t = deviceSeconds(frame, imu.samples[i].time_offset_us);
        for (int axis = 0; axis < 3; ++axis) {
          sample.accel[axis] = imu.samples[i].accel[static_cast<std::size_t>(axis)];
          sample.gyro[axis] = imu.samples[i].gyro[static_cast<std::size_t>(axis)];
        }
        line.clear();
        appendImuFields(line, sample);
        line.push_back('\n');
        raw_file->write(line);
        ++raw_rows;
      }
    }
  });
  std::fprintf(stderr, "recording %s to %s%s; Ctrl-C to stop\n", fieldText(session.hello().serial_number).c_str(),
               measurements.path().c_str(), raw_file ? (" and " + raw_file->path()).c_str() : "");
  const auto end = std::chrono::steady_clock::now() + millis(*duration);
  while (!session.interrupted() && (*duration == 0 || std::chrono::steady_clock::now() < end)) {
    session.runUntil(200ms, [] { return false; });
  }
  session.onFrame({});
  if (raw && !was_streaming) {
    proto::SetConfig config;
    config.fields = proto::config_fields::raw_streaming;
    config.raw_streaming = 0;
    if (!session.command(config, kCommandTimeout).ok)
      std::fprintf(stderr, "ramsctl record: warning: could not turn raw streaming off again\n");
  }
  if (!measurements.commit()) return fail("record", "writing " + measurements.path() + " failed");
  if (raw_file && !raw_file->commit()) return fail("record", "writing " + raw_file->path() + " failed");
  std::printf("recorded %llu measurements to %s", static_cast<unsigned long long>(measurement_rows),
              measurements.path().c_str());
  if (raw_file) std::printf(" and %llu raw IMU samples to %s", static_cast<unsigned long long>(raw_rows), raw_file->path().c_str());
  std::printf("\n");
  return exit_ok;
}

}  // namespace rams::ramsctl
