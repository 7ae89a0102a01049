"""rams-server --device: a simulated device on a pseudo-terminal read by the server itself (the gateway's device
link in-process), no separate gateway. Checked: the device appears (gateway "local"), every sample the
device sent is stored exactly once, a REST calibrate command reaches the device and finishes done (a proposal,
then accepted), the accepted axis shows in the device list, and the server exits cleanly on SIGTERM. Uses the e2e harness (tests/e2e)."""
import asyncio
import json
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "e2e"))
from harness import System, check, log, main, wait_until  # noqa: E402

SERIAL = "RAMS-LOCAL-1"


async def test():
    async with System("local-device") as s:
        sim = s.start_sim(SERIAL, seed=7)
        await wait_until("the simulator's pty", 20, lambda: os.path.exists(s.path("dev", SERIAL)))
        await s.start_server(["--device", s.path("dev", SERIAL)])

        def connected():
            status, _ = s.http("GET", f"/api/v1/devices/{SERIAL}", token=s.operator)
            if status != 200:
                return None
            device = s.get_json(f"/api/v1/devices/{SERIAL}")
            return device if device["live"]["connected"] else None

        device = await wait_until(f"{SERIAL} at the server", 30, connected)
        check(device["gateway_id"] == "local", f"device held by {device['gateway_id']!r}, expected 'local'")

        status, body = s.http("POST", f"/api/v1/devices/{SERIAL}/commands/calibrate",
                              body={"args": {}, "timeout_ms": 60000}, token=s.operator)
        check(status == 202, f"calibrate -> {status} {body!r}")
        command_id = json.loads(body)["id"]

        def finished():
            state = s.get_json(f"/api/v1/commands/{command_id}")
            return state if state["state"] in ("done", "failed", "timed_out") else None

        final = await wait_until("the calibration to finish", 70, finished, interval=0.5)
        check(final["state"] == "done", f"calibration ended {final}")
        # The fit is a proposal: accepting it (anyway, when weak) applies it on the device.
        proposal = s.get_json(f"/api/v1/devices/{SERIAL}")["proposal"]
        check(proposal is not None, "no proposal waits after the calibration")
        status, body = s.http("POST", f"/api/v1/devices/{SERIAL}/commands/accept_calibration",
                              body={"args": {"accept_weak": proposal["weak"]}}, token=s.operator)
        check(status == 202, f"accept_calibration -> {status} {body!r}")

        def applied():
            listed = next(d for d in s.get_json("/api/v1/devices")["devices"] if d["serial"] == SERIAL)
            return listed if listed["proposal"] is None and listed["info"].get("axis") else None

        listed = await wait_until("the proposal to be applied", 20, applied, interval=0.3)
        axis = listed["info"].get("axis")
        check(isinstance(axis, list) and len(axis) == 3, f"device list shows axis {axis!r} after calibration")
        log(f"calibrated through the local link: axis {axis}")

        await asyncio.sleep(2)
        summary = await s.stop_sim(sim)
        expected = summary["measurement_samples_sent"]
        check(expected > 500 and summary["frames_dropped"] == 0, f"simulator summary {summary}")
        await s.wait_stored(SERIAL, expected)
        s.check_rows_unique_and_ordered(SERIAL, s.stored_rows(SERIAL))
        log(f"{expected} samples sent = stored")
        check(await s.server.stop() == 0, "server exit status")


main(test)
