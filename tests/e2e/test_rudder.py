"""The demo's rudder (hinge axis (0, 0.7071, 0.7071) in B: v_x = 0, where the paper's sign rule v_x >= 0 is
decided by noise) for 5 minutes of device time (about 12 rounds of its 7 stops) through the real gateway and
server: calibrated remotely and accepted, then every sample-to-sample change while stationary stays below 0.5 deg
(a sign flip is 2 theta), no stored sample carries step_detected, and every stop reads the ground test's angle
with one sign."""
import asyncio
import math

from harness import System, check, log, main, wait_until

SERIAL = "RAMS-RUDDER"
STATUS_AXIS_VALID = 1 << 0
STATUS_AWAITING_STOP = 1 << 10
STATUS_STEP = 1 << 11
SPEED = 10             # device time runs 10 x: 300 s of it in about 30 s
DEVICE_SECONDS = 300
STOPS_DEG = (0, 40, -40, 15, 60, -25, 25)  # the ground test (device/sim/feed/include/rams/sim/ground_test.hpp)


async def test():
    async with System("rudder") as s:
        await s.start_server()
        sim = s.start_sim(SERIAL, seed=44, speed=SPEED, extra=["--axis", "0,0.7071,0.7071"])
        gateway = await s.start_gateway("gw-rudder", [SERIAL])
        await wait_until(f"{SERIAL} at the server", 30,
                         lambda: s.http("GET", f"/api/v1/devices/{SERIAL}", token=s.operator)[0] == 200)
        status, body = s.http("POST", f"/api/v1/devices/{SERIAL}/commands/calibrate",
                              body={"args": {}, "timeout_ms": 60000}, token=s.operator)
        check(status == 202, f"calibrate -> {status} {body!r}")

        def proposed():
            device = s.get_json(f"/api/v1/devices/{SERIAL}")
            proposal = device.get("proposal")
            return proposal if proposal and proposal.get("state") == "proposed" else None

        proposal = await wait_until("a proposed axis", 60, proposed, interval=0.5)
        check(not proposal.get("weak"), f"the ground test gave a weak calibration: {proposal}")
        status, body = s.http("POST", f"/api/v1/devices/{SERIAL}/commands/accept_calibration",
                              body={"args": {}}, token=s.operator)
        check(status == 202, f"accept_calibration -> {status} {body!r}")
        await wait_until("the axis in use", 20,
                         lambda: s.get_json(f"/api/v1/devices/{SERIAL}")["info"].get("axis") is not None, interval=0.5)
        started = asyncio.get_running_loop().time()
        await asyncio.sleep(DEVICE_SECONDS / SPEED)
        summary = await s.stop_sim(sim)
        await s.wait_stored(SERIAL, summary["measurement_samples_sent"], timeout=90)
        rows = s.stored_rows(SERIAL)
        log(f"{len(rows)} rows over {asyncio.get_running_loop().time() - started:.0f} s of wall time")

        measured = [r for r in rows if int(r["status"]) & STATUS_AXIS_VALID and
                    not int(r["status"]) & STATUS_AWAITING_STOP]
        check(len(measured) > 0.8 * DEVICE_SECONDS * 100, f"only {len(measured)} measured samples")
        steps = [r for r in measured if int(r["status"]) & STATUS_STEP]
        check(not steps, f"{len(steps)} samples flagged step_detected, first at t_ns {steps[0]['t_ns'] if steps else ''}")
        worst, pairs = 0.0, 0
        for a, b in zip(measured, measured[1:]):
            if a["stationary"] in ("1", "true") and b["stationary"] in ("1", "true"):
                jump = abs(math.degrees(math.remainder(float(b["angle_rad"]) - float(a["angle_rad"]), 2 * math.pi)))
                worst = max(worst, jump)
                pairs += 1
        log(f"{pairs} stationary sample pairs, largest step {worst:.4f} deg")
        check(pairs > 0.5 * DEVICE_SECONDS * 100, f"only {pairs} stationary pairs")
        check(worst < 0.5, f"a stationary reading jumped {worst:.3f} deg in one sample")

        # Every stop reads a ground-test angle relative to the zero (one of the stops), all with one sign: with the
        # sign flipped a reading would be -(stop - zero), which fits no stop for most of them.
        stationary = [math.degrees(float(r["angle_rad"])) for r in measured if r["stationary"] in ("1", "true")]

        def misfits(zero, sign):
            return [a for a in stationary if min(abs(sign * a - (stop - zero)) for stop in STOPS_DEG) > 1.0]

        zero, sign = min(((z, g) for z in STOPS_DEG for g in (1, -1)), key=lambda zg: len(misfits(*zg)))
        wrong = misfits(zero, sign)
        log(f"zero at the {zero} deg stop, positive {'with' if sign > 0 else 'against'} the ground test's direction")
        check(len(wrong) < 0.01 * len(stationary), f"{len(wrong)} stationary readings fit no stop, e.g. {wrong[:5]}")
        check(await gateway.stop() == 0, "gateway exit status")
        check(await s.server.stop() == 0, "server exit status")


main(test)
