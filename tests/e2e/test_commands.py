"""Every command kind and argument, REST -> server -> gateway -> simulated device -> ack -> REST, from one table.
Each row POSTs a command and checks how it ends (state and code, from the device's answer) and what the device
reports afterwards in its hello (the server's device view). raw_streaming is set with true, false, 1 and 0 (the
protocol's flags). A second table POSTs arguments outside the ranges of rams/proto/command_limits.hpp and expects
400 at once, with the field and its limit in the message, and nothing sent to the device."""
import json
import math

from harness import System, check, log, main, wait_until

DEVICE = "RAMS-E2E-CMD"
AXIS = (0.2588, 0.9659, 0.0)  # the simulated hinge axis in B (unit vector)


def close(a, b, tolerance=1e-3):
    return all(abs(x - y) < tolerance for x, y in zip(a, b))


# (kind, args, final state, final code, what the device's hello shows afterwards: predicate on the device view)
ACCEPTED = [
    ("set_axis", {"axis": list(AXIS), "centre_mps2": [0, 0, 0], "invert": False}, "done", "ok",
     lambda d: d["info"].get("axis") and close(d["info"]["axis"], AXIS) and d["info"]["invert"] is False),
    ("zero", {}, "done", "ok", lambda d: d["info"].get("zero_source") == "remote"),
    ("set_config", {"raw_streaming": True}, "done", "ok", lambda d: d["info"]["raw_streaming"] is True),
    ("set_config", {"raw_streaming": 0}, "done", "ok", lambda d: d["info"]["raw_streaming"] is False),
    ("set_config", {"raw_streaming": 1}, "done", "ok", lambda d: d["info"]["raw_streaming"] is True),
    ("set_config", {"raw_streaming": False}, "done", "ok", lambda d: d["info"]["raw_streaming"] is False),
    ("set_config", {"output_rate_hz": 50}, "done", "ok", lambda d: d["info"]["output_rate_hz"] == 50),
    ("set_config", {"invert": True}, "done", "ok", lambda d: d["info"]["invert"] is True),
    ("set_config", {"invert": 0}, "done", "ok", lambda d: d["info"]["invert"] is False),
    # the device answers a cancel with nothing running (the device, not the gateway, refuses)
    ("cancel_calibration", {}, "failed", "invalid_argument", None),
    ("discard_calibration", {}, "failed", "no_proposal", None),
]


async def run(s, kind, args, timeout_s=20):
    status, body = s.http("POST", f"/api/v1/devices/{DEVICE}/commands/{kind}", body={"args": args, "timeout_ms": 15000},
                          token=s.operator)
    check(status == 202, f"{kind} {json.dumps(args)} -> {status} {body[:300]!r}, expected 202")
    command = json.loads(body)

    def finished():
        state = s.get_json(f"/api/v1/commands/{command['id']}")
        return state if state["state"] in ("done", "failed", "timed_out") else None

    return await wait_until(f"{kind} {json.dumps(args)} to end", timeout_s, finished, interval=0.2)


async def expect(s, kind, args, state, code, shows=None):
    final = await run(s, kind, args)
    check(final["state"] == state and final["code"] == code,
          f"{kind} {json.dumps(args)} ended {final['state']} {final['code']} ({final.get('message')}), expected {state} {code}")
    if shows is not None:
        await wait_until(f"the device's hello after {kind} {json.dumps(args)}", 10,
                         lambda: shows(s.get_json(f"/api/v1/devices/{DEVICE}")), interval=0.2)
    log(f"{kind} {json.dumps(args)}: {state} {code}")


# (kind, args, words the 400's message must contain: the field and its limit)
REFUSED = [
    ("set_config", {"raw_streaming": 2}, ["args.raw_streaming", "true, false, 0 or 1"]),
    ("set_config", {"raw_streaming": "yes"}, ["args.raw_streaming", "true, false, 0 or 1"]),
    ("set_config", {"invert": -1}, ["args.invert", "true, false, 0 or 1"]),
    ("set_config", {"min_position_separation_rad": 3.2}, ["args.min_position_separation_rad", "<= 3.14159265 rad"]),
    ("set_config", {"min_position_separation_rad": 0}, ["args.min_position_separation_rad", "> 0"]),
    ("set_config", {"output_rate_hz": 0}, ["args.output_rate_hz", "> 0 and <= 1000000 Hz"]),
    ("set_config", {"output_rate_hz": "fast"}, ["args.output_rate_hz", "must be a number"]),
    ("set_config", {"stationary_rate_threshold_radps": 1e4}, ["args.stationary_rate_threshold_radps", "<= 1000 rad/s"]),
    ("set_config", {"stationary_accel_variance_m2ps4": -1}, ["args.stationary_accel_variance_m2ps4", "> 0"]),
    ("set_config", {}, ["at least one of", "raw_streaming"]),
    ("set_axis", {"axis": [0, 0.5, 0.5]}, ["args.axis", "unit vector"]),
    ("set_axis", {}, ["args.axis", "required"]),
    ("set_axis", {"axis": [0, 0, 1], "centre_mps2": [0, 0, 2e3]}, ["args.centre_mps2[2]", "1000"]),
    ("calibrate", {"positions_needed": 2}, ["args.positions_needed", "at least 3"]),
    ("calibrate", {"positions_needed": 256}, ["args.positions_needed", "255"]),
    ("accept_calibration", {"accept_weak": 2}, ["args.accept_weak", "true, false, 0 or 1"]),
    ("accept_calibration", {"reset_zero": "no"}, ["args.reset_zero", "true, false, 0 or 1"]),
]


async def test():
    async with System("commands") as s:
        await s.start_server()
        s.start_sim(DEVICE, seed=5, extra=["--axis", ",".join(map(str, AXIS))])
        await s.start_gateway("gw-commands", [DEVICE])
        await wait_until(f"{DEVICE} at the server", 30,
                         lambda: s.http("GET", f"/api/v1/devices/{DEVICE}", token=s.operator)[0] == 200)

        for kind, args, state, code, shows in ACCEPTED:
            await expect(s, kind, args, state, code, shows)

        before = len(s.get_json(f"/api/v1/devices/{DEVICE}/commands")["commands"])
        for kind, args, words in REFUSED:
            status, body = s.http("POST", f"/api/v1/devices/{DEVICE}/commands/{kind}", body={"args": args},
                                  token=s.operator)
            text = body.decode(errors="replace")
            check(status == 400, f"{kind} {json.dumps(args)} -> {status} {text[:300]}, expected 400")
            for word in words:
                check(word in text, f"{kind} {json.dumps(args)}: 400 without '{word}': {text[:300]}")
        log(f"{len(REFUSED)} out-of-range argument sets answered 400 with the field and the limit")
        after = len(s.get_json(f"/api/v1/devices/{DEVICE}/commands")["commands"])
        check(after == before, f"refused commands were stored: {before} -> {after}")

        # calibrate, then cancel it: the running calibrate ends done cancelled (README, command outcomes)
        status, body = s.http("POST", f"/api/v1/devices/{DEVICE}/commands/calibrate",
                              body={"args": {"positions_needed": 3}, "timeout_ms": 60000}, token=s.operator)
        check(status == 202, f"calibrate -> {status} {body!r}")
        calibrate = json.loads(body)
        await wait_until("the calibration to start", 10,
                         lambda: s.get_json(f"/api/v1/commands/{calibrate['id']}")["state"] == "acknowledged")
        await expect(s, "cancel_calibration", {}, "done", "ok")
        cancelled = await wait_until("the cancelled calibrate to end", 10, lambda: (
            lambda c: c if c["state"] in ("done", "failed", "timed_out") else None)(
                s.get_json(f"/api/v1/commands/{calibrate['id']}")))
        check(cancelled["state"] == "done" and cancelled["code"] == "cancelled", f"cancelled calibrate ended {cancelled}")

        # a full calibration (the ground test's stops), accepted with 0/1 flags: accept_weak 1 reaches the device
        final = await run(s, "calibrate", {"positions_needed": 3}, timeout_s=70)
        check(final["state"] == "done" and final["code"] == "ok", f"calibrate ended {final}")
        await expect(s, "accept_calibration", {"accept_weak": 1, "reset_zero": 1}, "done", "ok",
                     lambda d: d["info"].get("zero_source") == "calibration")
        calibrations = s.get_json(f"/api/v1/devices/{DEVICE}/calibrations")["calibrations"]
        check(any(c["state"] == "applied" for c in calibrations), f"no applied calibration: {calibrations}")
        await expect(s, "discard_calibration", {}, "failed", "no_proposal")

        # the engine thresholds (a fresh engine; the calibration stays), up to the half turn
        await expect(s, "set_config", {"stationary_rate_threshold_radps": 0.02, "stationary_accel_variance_m2ps4": 0.02,
                                       "min_position_separation_rad": math.pi}, "done", "ok")
        resets = lambda: [e for e in s.get_json(f"/api/v1/events?device={DEVICE}&limit=1000")["events"]
                          if e["kind"] == "device_reset"]
        resets_before = len(resets())
        await expect(s, "reboot", {}, "done", "ok")
        await wait_until(f"{DEVICE} to restart after the reboot (a device_reset event)", 20,
                         lambda: len(resets()) > resets_before, interval=0.3)


if __name__ == "__main__":
    main(test)
