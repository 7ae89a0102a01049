"""Full chain over TLS: two simulated devices -> pty -> gateway -> wss WebSocket -> server -> SQLite -> REST and live WebSocket.
Checked exactly: rows stored per device == samples the device sent == samples the gateway decoded; stored times
strictly increasing; every live sample equals the stored one with the same time. Remote calibration goes
REST -> server -> gateway -> device and its result comes back (command done with code ok, a proposal stored), and
the proposal is accepted (applied on the device)."""
import asyncio
import json
import math

import websockets

from harness import System, check, log, main, wait_until

DEVICES = ["RAMS-E2E-A", "RAMS-E2E-B"]
AXIS = (0.2588, 0.9659, 0.0)  # hinge axis of device A in its frame B (unit vector; B is 15 deg off the hinge)


async def collect_live(s, token, live):
    async with websockets.connect(s.url("ws", f"/ws/live?token={token}"), ssl=s.client_tls, max_size=2**22) as ws:
        await ws.send(json.dumps({"v": 1, "type": "subscribe", "devices": ["*"], "max_rate_hz": 1000}))
        async for text in ws:
            message = json.loads(text)
            if message.get("type") == "live":
                for batch in message["batches"]:
                    for t, angle in zip(batch["t_ns"], batch["angle_rad"]):
                        live.setdefault(batch["device"], {})[t] = angle
            live.setdefault("_types", set()).add(message.get("type"))


async def test():
    # Over TLS, as a deployment without a proxy runs: the gateway (wss:// with --ca_file), REST (https) and the
    # live WebSocket (wss) all verify the server's certificate; the plain paths are what the other e2e tests use.
    async with System("chain", tls=True) as s:
        await s.start_server(["--live-max-rate", "1000"])
        live = {}
        live_task = asyncio.create_task(collect_live(s, s.viewer, live))
        sims = {DEVICES[0]: s.start_sim(DEVICES[0], seed=3, extra=["--axis", ",".join(map(str, AXIS))]),
                DEVICES[1]: s.start_sim(DEVICES[1], seed=4)}
        gateway = await s.start_gateway("gw-chain", DEVICES)
        for serial in DEVICES:
            await wait_until(f"{serial} at the server", 30,
                             lambda serial=serial: s.http("GET", f"/api/v1/devices/{serial}", token=s.operator)[0] == 200)

        # Remote calibration round trip on the first device (the ground test holds 2 s at 0, 40, -40 deg, ...).
        status, body = s.http("POST", f"/api/v1/devices/{DEVICES[0]}/commands/calibrate",
                              body={"args": {}, "timeout_ms": 60000}, token=s.operator)
        check(status == 202, f"calibrate -> {status} {body!r}")
        command = json.loads(body)
        log(f"calibrate command {command['id']} state {command['state']}")

        def command_finished():
            state = s.get_json(f"/api/v1/commands/{command['id']}")
            return state if state["state"] in ("done", "failed", "timed_out") else None

        final = await wait_until("the calibration to finish", 70, command_finished, interval=0.5)
        check(final["state"] == "done" and final["code"] in ("ok", ""), f"calibration ended {final}")
        # The fit is a proposal until accepted; a weak one needs accept_weak (the dashboard's "Accept anyway").
        proposal = s.get_json(f"/api/v1/devices/{DEVICES[0]}")["proposal"]
        check(proposal is not None, "no proposal waits after the calibration")
        log(f"proposal: weak {proposal['weak']} {proposal['weak_reasons']}")
        status, body = s.http("POST", f"/api/v1/devices/{DEVICES[0]}/commands/accept_calibration",
                              body={"args": {"accept_weak": proposal["weak"]}}, token=s.operator)
        check(status == 202, f"accept_calibration -> {status} {body!r}")
        calibrations = await wait_until("the proposal to be applied", 20, lambda: [
            c for c in s.get_json(f"/api/v1/devices/{DEVICES[0]}/calibrations")["calibrations"] if c["state"] == "applied"],
            interval=0.3)
        axis = calibrations[0]["axis"]
        error = math.degrees(math.acos(min(1.0, abs(sum(a * b for a, b in zip(axis, AXIS))))))
        log(f"calibration stored: axis {axis}, {error:.3f} deg from the true axis")
        check(calibrations[0]["ok"] and error < 0.5, f"calibrated axis {axis} is {error:.2f} deg off {AXIS}")
        status, body = s.http("POST", f"/api/v1/devices/{DEVICES[1]}/commands/calibrate", body={}, token=s.viewer)
        check(status == 403, f"calibrate with a viewer token -> {status}, expected 403")

        await asyncio.sleep(8)  # the ground test moves on to the 15, 60, -25 deg stops
        summaries = {serial: await s.stop_sim(sim) for serial, sim in sims.items()}
        for serial, summary in summaries.items():
            log(f"{serial}: {summary}")
            expected = summary["measurement_samples_sent"]
            check(expected > 500, f"{serial} sent only {expected} samples")
            check(summary["frames_dropped"] == 0, f"{serial} dropped frames: {summary}")
            await s.wait_stored(serial, expected)
            device = next(d for d in s.gateway_status(gateway)["devices"] if d["serial"] == serial)
            check(device["measurements"] == expected,
                  f"{serial}: gateway decoded {device['measurements']} samples, device sent {expected}")
            check(device["crc_errors"] == 0 and device["malformed"] == 0, f"{serial}: decoder errors {device}")
            rows = s.stored_rows(serial)
            s.check_rows_unique_and_ordered(serial, rows)
            angles = [float(r["angle_rad"]) for r in rows]
            check(all(math.isfinite(a) and abs(a) < math.radians(90) for a in angles),
                  f"{serial}: stored angle out of range")
            stored = {int(r["t_ns"]): float(r["angle_rad"]) for r in rows}
            seen = live.get(serial, {})
            check(len(seen) > 100, f"{serial}: only {len(seen)} live samples")
            missing = [t for t in seen if t not in stored]
            check(not missing, f"{serial}: {len(missing)} live samples not stored, e.g. t_ns {missing[:3]}")
            wrong = [t for t, a in seen.items() if abs(stored[t] - a) > 1e-9 * max(1.0, abs(a))]
            check(not wrong, f"{serial}: {len(wrong)} live angles differ from the stored ones")
            log(f"{serial}: {expected} sent = decoded = stored; {len(seen)} live samples equal to stored")
        # After calibration the first device measures the ground test's stops (0, 40, -40, 15, 60, -25, 5 deg).
        degrees = [math.degrees(float(r["angle_rad"])) for r in s.stored_rows(DEVICES[0])]
        check(max(degrees) - min(degrees) > 60, f"angles span only {min(degrees):.1f}..{max(degrees):.1f} deg")
        live_task.cancel()
        status, body = s.http("GET", "/metrics", token=s.operator)
        metrics = dict(line.split(" ", 1) for line in body.decode().splitlines() if line.startswith("rams_tls_"))
        check(float(metrics.get("rams_tls_handshakes_total", 0)) >= 3,  # gateway, live, REST
              f"the chain did not run over TLS: {metrics}")
        check(float(metrics.get("rams_tls_handshake_failures_total", 1)) == 0, f"failed TLS handshakes: {metrics}")
        check(await gateway.stop() == 0, "gateway exit status")
        check(await s.server.stop() == 0, "server exit status")


main(test)
