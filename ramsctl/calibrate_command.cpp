// `ramsctl calibrate`: the guided calibration over USB, answered like the dashboard answers it (accept,
// accept anyway for a weak result, retry, discard).
#include <poll.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <string>

#include "field_common.hpp"
#include "rams/proto/code_names.hpp"

namespace rams::ramsctl {
using namespace std::chrono_literals;

namespace {
constexpr const char* calibrate_help = R"(usage: ramsctl calibrate <port> [--positions N] [--reset-zero] [--yes] [--accept-weak] [--attempts N] [--timeout S]

Guided calibration (Algorithm A1 of Wang et al. 2022): rotate the surface to a position and hold it still
until the position is captured, then to a new position, until N positions (default: the device's, 3) are in.
The device then fits the hinge axis and PROPOSES it with its quality; it keeps measuring with the axis and zero
it had until you answer. Accept puts the new axis into use and stores it; retry calibrates again; discard (or
Ctrl-C, or a timeout) keeps the previous axis and zero. A weak result (merged stops, small spread, gyroscope
axis, steep axis, uncertain axis) is explained and needs "accept anyway".
The zero stays where it was unless --reset-zero is given (or the device had none): then 0 deg is the first
calibration stop. The positive direction is the way the surface turned first (ramsctl invert flips it), or, for
a recalibration, the one the previous axis had.
  --positions N  positions to capture (>= 3; default the device's setting)
  --reset-zero   accepting also sets the zero at the first calibration stop
  --yes          accept a sound result without asking; retry a rejected or weak one up to --attempts times
  --accept-weak  with --yes: accept a weak result too
  --attempts N   calibrations to try with --yes (default 1)
  --timeout S    give up a calibration after S seconds (default 600)
Exit status: 0 axis accepted and in use, 1 rejected / discarded / cancelled / device not reachable, 2 bad usage.
)";
constexpr OptionSpec calibrate_options[] = {{"positions", true}, {"reset-zero", false}, {"yes", false},
                                            {"accept-weak", false}, {"attempts", true}, {"timeout", true},
                                            {"help", false}};

// One calibration run: progress printed as it comes; returns the device's verdict (rejected or proposed), or
// nullopt (timed out / interrupted: the calibration is cancelled, the device keeps its previous axis).
std::optional<proto::CalibrationResult> calibrateOnce(DeviceSession& session, std::uint8_t positions, double timeout_s) {
  std::optional<proto::CalibrationResult> result;
  proto::CalibrationProgress shown{};
  bool first = true;
  session.onFrame([&](const proto::DecodedFrame& frame) {
    if (frame.header.type == proto::MessageType::calibration_result) {
      proto::CalibrationResult decoded;
      // The end of this run; a "discarded" one is the previous proposal that starting again dropped.
      if (proto::decodePayload(frame, decoded) && (decoded.state == proto::CalibrationState::rejected ||
                                                   decoded.state == proto::CalibrationState::proposed))
        result = decoded;
      return;
    }
    proto::CalibrationProgress progress;
    if (frame.header.type != proto::MessageType::calibration_progress || !proto::decodePayload(frame, progress)) return;
    const bool stationary = (progress.flags & proto::progress_flags::stationary) != 0;
    if (!first && progress.positions_captured == shown.positions_captured && progress.flags == shown.flags) return;
    if (progress.positions_captured > shown.positions_captured) {
      std::printf("position %u of %u captured\n", progress.positions_captured, progress.positions_needed);
      if (progress.positions_captured < progress.positions_needed)
        std::printf("rotate to a new position and hold still ...\n");
    } else if (first) {
      std::printf("rotate to position 1 of %u and hold still ...\n", progress.positions_needed);
    } else if (stationary && !(shown.flags & proto::progress_flags::stationary)) {
      std::printf("  holding still, capturing ...\n");
    }
    std::fflush(stdout);
    first = false;
    shown = progress;
  });
  proto::StartCalibration start;
  start.positions_needed = positions;
  const auto answer = session.command(start, kCommandTimeout);
  if (!answer.ok) {
    session.onFrame({});
    fail("calibrate", "the device did not start the calibration: " + answer.describe());
    return std::nullopt;
  }
  session.runUntil(millis(timeout_s), [&] { return result.has_value(); });
  session.onFrame({});
  if (!result) {
    session.command(proto::CancelCalibration{}, kCommandTimeout);
    fail("calibrate", std::string(session.interrupted() ? "interrupted"
                                                        : "no result within " + std::to_string(static_cast<int>(timeout_s)) + " s") +
                          "; calibration cancelled, the device keeps its previous axis and zero");
  }
  return result;
}

void printResult(const proto::CalibrationResult& result) {
  if (!result.accepted) {
    std::printf("calibration rejected: %s (%s)\n", proto::rejectionName(result.reason), proto::describe(result.reason));
    return;
  }
  std::printf("proposed hinge axis v (B)  %s\n", vectorText(result.axis, 5).c_str());
  std::printf("circle centre          %s m/s^2\n", vectorText(result.centre, 4).c_str());
  std::printf("axis 1-sigma           %.4f deg\n", result.axis_sigma_rad * kDegPerRad);
  std::printf("plane residual (RMS)   %.5f m/s^2\n", result.plane_residual_mps2);
  std::printf("spread of positions    %.2f deg\n", result.spread_rad * kDegPerRad);
  std::printf("axis elevation         %.2f deg above horizontal\n", result.elevation_rad * kDegPerRad);
  if (result.gyro_axis_angle_rad >= 0)
    std::printf("gyro axis agreement    %.3f deg\n", result.gyro_axis_angle_rad * kDegPerRad);
  else
    std::printf("gyro axis agreement    not available\n");
  std::printf("positions used         %u\n", result.positions_used);
  for (int i = 0; i < proto::calibration_warnings::kCount; ++i) {
    const auto bit = static_cast<std::uint16_t>(1u << i);
    if (result.warnings & bit) std::printf("%s: %s\n", (bit & proto::calibration_warnings::weak) ? "WEAK" : "note",
                                           proto::describeCalibrationWarning(bit));
  }
  if (proto::isWeakCalibration(result.warnings))
    std::printf("this is a weak result: accept it only if you know why (\"accept anyway\")\n");
}

// Asks on the terminal while the device keeps being read: a device whose output nobody reads fills its
// transmit buffer, and then even the ack of the next command is lost.
char ask(DeviceSession& session, const char* question, const char* choices) {
  for (;;) {
    std::printf("%s ", question);
    std::fflush(stdout);
    while (std::cin.rdbuf()->in_avail() <= 0) {
      pollfd input{0, POLLIN, 0};
      const int ready = ::poll(&input, 1, 0);
      if (ready > 0) break;
      if (ready < 0 && errno != EINTR) return 0;
      if (session.interrupted()) return 0;
      session.runUntil(20ms, [] { return false; });
    }
    std::string line;
    if (!std::getline(std::cin, line)) return 0;
    if (!line.empty() && std::string_view(choices).find(static_cast<char>(std::tolower(line[0]))) != std::string_view::npos)
      return static_cast<char>(std::tolower(line[0]));
  }
}

// Waits for the device to confirm what an answer did (calibration_result applied / discarded).
std::optional<proto::CalibrationResult> answerProposal(DeviceSession& session, bool accept, std::uint8_t flags,
                                                       std::string& problem) {
  std::optional<proto::CalibrationResult> outcome;
  session.onFrame([&](const proto::DecodedFrame& frame) {
    proto::CalibrationResult decoded;
    if (frame.header.type == proto::MessageType::calibration_result && proto::decodePayload(frame, decoded) &&
        decoded.state != proto::CalibrationState::proposed && decoded.state != proto::CalibrationState::rejected)
      outcome = decoded;
  });
  const auto answer = accept ? session.command(proto::AcceptCalibration{flags, proto::ZeroSource::field_tool}, kCommandTimeout)
                             : session.command(proto::DiscardCalibration{}, kCommandTimeout);
  if (answer.ok) session.runUntil(kCommandTimeout, [&] { return outcome.has_value(); });
  session.onFrame({});
  if (!answer.ok) problem = answer.describe();
  else if (!outcome) problem = "the device acknowledged but did not confirm";
  return answer.ok ? outcome : std::nullopt;
}
}  // namespace

int runCalibrate(std::span<const std::string_view> arguments) {
  auto parsed = parseField("calibrate", calibrate_help, arguments, calibrate_options);
  if (parsed.exit_now) return *parsed.exit_now;
  const auto& options = *parsed.options;
  const auto timeout = seconds("calibrate", options, "timeout", 600);
  if (!timeout) return exit_bad_input;
  std::uint8_t positions = 0;
  if (const auto text = options.value("positions")) {
    const auto value = parseNumber(*text);
    if (!value || *value < 3 || *value > 255 || *value != std::floor(*value))
      return fail("calibrate", "--positions needs a whole number 3..255", exit_bad_input);
    positions = static_cast<std::uint8_t>(*value);
  }
  int attempts = 1;
  if (const auto text = options.value("attempts")) {
    const auto value = parseNumber(*text);
    if (!value || *value < 1 || *value > 100) return fail("calibrate", "--attempts needs 1..100", exit_bad_input);
    attempts = static_cast<int>(*value);
  }
  const bool yes = options.has("yes");
  const bool accept_weak = options.has("accept-weak");
  if (accept_weak && !yes) return fail("calibrate", "--accept-weak goes with --yes", exit_bad_input);
  const std::uint8_t reset_zero = options.has("reset-zero") ? proto::accept_flags::reset_zero : 0;
  DeviceSession session(parsed.port);
  if (const int status = openOrFail("calibrate", session, 5)) return status;
  std::printf("calibrating %s; it keeps measuring with its present axis and zero until you accept\n",
              fieldText(session.hello().serial_number).c_str());
  for (int attempt = 1; !session.interrupted(); ++attempt) {
    const auto result = calibrateOnce(session, positions, *timeout);
    if (!result) return exit_failure;
    printResult(*result);
    const bool weak = proto::isWeakCalibration(result->warnings);
    char choice = 0;
    if (yes) {
      const bool acceptable = result->accepted && (!weak || accept_weak);
      choice = acceptable ? (weak ? 'w' : 'a') : (attempt < attempts ? 'r' : 'd');
    } else if (!result->accepted) {
      choice = ask(session, "[r]etry or [n]o?", "rn");
    } else if (weak) {
      choice = ask(session, "[w] accept anyway, [r]etry, or [d]iscard (keep the previous axis)?", "wrd");
    } else {
      choice = ask(session, "[a]ccept, [r]etry, or [d]iscard (keep the previous axis)?", "ard");
    }
    if (choice == 'r') {
      std::printf("retrying (attempt %d)\n", attempt + 1);
      continue;  // starting again discards the proposal on the device
    }
    if (!result->accepted) return exit_failure;
    std::string problem;
    if (choice == 'a' || choice == 'w') {
      const std::uint8_t flags = static_cast<std::uint8_t>(reset_zero | (choice == 'w' ? proto::accept_flags::accept_weak : 0));
      const auto applied = answerProposal(session, true, flags, problem);
      if (!applied) {
        fail("calibrate", "the device did not take the axis: " + problem + "; discarding it");
        answerProposal(session, false, 0, problem);
        return exit_failure;
      }
      session.refreshHello(kCommandTimeout);
      std::printf("axis accepted, in use and stored on the device; %s\n",
                  applied->zero_action == proto::ZeroAction::set_at_first_position
                      ? "zero set at the first calibration stop (0.000 deg there)"
                      : "zero kept (a position reads as before)");
      return exit_ok;
    }
    // Discard, Ctrl-C or end of input at the prompt: the previous axis and zero stay.
    if (!answerProposal(session, false, 0, problem))
      return fail("calibrate", "could not discard the proposal: " + problem + " (it expires on the device by itself)");
    session.refreshHello(kCommandTimeout);
    std::printf("discarded: the device keeps its previous axis and zero\n");
    return exit_failure;
  }
  return exit_failure;
}

}  // namespace rams::ramsctl
