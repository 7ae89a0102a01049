"""Faults on the full chain, each followed by an exact count: the rows the server stored for the device equal the
samples the device sent (or, with corrupted serial bytes, the samples the gateway decoded), stored times strictly
increasing (nothing duplicated). Usage: test_faults.py server-kill|gateway-kill|link-cut|replug|corrupt|failover"""
import asyncio
import os
import signal
import sys

from harness import System, check, free_port, log, main, skip, wait_until

SERIAL = "RAMS-E2E-F"


def device_status(s, gateway):
    return next(d for d in s.gateway_status(gateway)["devices"] if d["serial"] == SERIAL)


async def started(s, extra=()):
    await s.start_server()
    sim = s.start_sim(SERIAL, extra=extra)
    gateway = await s.start_gateway("gw-fault", [SERIAL])
    await wait_until("first rows at the server", 30, lambda: s.stored_count(SERIAL) > 0, interval=0.3)
    return sim, gateway


async def finish(s, gateway, expected):
    await s.wait_stored(SERIAL, expected, timeout=60)
    s.check_rows_unique_and_ordered(SERIAL, s.stored_rows(SERIAL))
    log(f"{SERIAL}: exactly {expected} rows stored")
    check(await gateway.stop() == 0, "gateway exit status")
    check(await s.server.stop() == 0, "server exit status")


async def server_kill(s):
    sim, gateway = await started(s)
    await asyncio.sleep(3)
    before = s.stored_count(SERIAL)
    s.server.kill9()
    await asyncio.sleep(2)
    await s.start_server()
    await asyncio.sleep(3)
    summary = await s.stop_sim(sim)
    check(before > 0, "nothing stored before the kill")
    await finish(s, gateway, summary["measurement_samples_sent"])


async def gateway_kill(s):
    sim, gateway = await started(s)
    await asyncio.sleep(2)
    # Hold the uplink so the outbox has unacknowledged batches, pause the device so every byte it wrote has been
    # read and committed (a kill -9 loses what was read in the last 20 ms: gateway/README.md), then kill -9.
    s.proxy.cut()
    await asyncio.sleep(2)
    sim.signal(signal.SIGSTOP)
    await asyncio.sleep(0.5)
    held = s.gateway_status(gateway)["outbox"]["measurements"]
    check(held > 50, f"the outbox holds only {held} measurements before the kill")
    gateway.kill9()
    await s.start_gateway("gw-fault", [SERIAL])
    sim.signal(signal.SIGCONT)
    s.proxy.restore()
    await asyncio.sleep(3)
    summary = await s.stop_sim(sim)
    log(f"outbox held {held} unacknowledged measurements at the kill")
    await finish(s, gateway, summary["measurement_samples_sent"])


async def link_cut(s):
    sim, gateway = await started(s)
    await asyncio.sleep(2)
    connects = s.gateway_status(gateway)["uplink"].get("connects", 0)
    s.proxy.cut()
    log("link cut for 30 s")
    await asyncio.sleep(30)
    held = s.gateway_status(gateway)["outbox"]["measurements"]
    s.proxy.restore()
    await asyncio.sleep(3)
    summary = await s.stop_sim(sim)
    check(held > 2000, f"the outbox held only {held} measurements after 30 s without link")
    reconnects = s.gateway_status(gateway)["uplink"].get("connects", 0)
    check(reconnects > connects, f"gateway connects {connects} -> {reconnects}: it never reconnected")
    await finish(s, gateway, summary["measurement_samples_sent"])


async def replug(s):
    sim, gateway = await started(s)
    await asyncio.sleep(3)
    first = await s.stop_sim(sim)
    await wait_until("the gateway to see the device gone", 15, lambda: device_status(s, gateway)["link"] == "down")
    await asyncio.sleep(1)
    sim = s.start_sim(SERIAL)
    await wait_until("the gateway to reopen the device", 20, lambda: device_status(s, gateway)["link"] == "up")
    await asyncio.sleep(3)
    second = await s.stop_sim(sim)
    check(device_status(s, gateway)["opens"] >= 2, f"gateway opens: {device_status(s, gateway)}")
    await finish(s, gateway, first["measurement_samples_sent"] + second["measurement_samples_sent"])


async def corrupt(s):
    sim, gateway = await started(s, ["--corrupt-bytes", "0.01"])
    await asyncio.sleep(8)
    summary = await s.stop_sim(sim)
    await asyncio.sleep(1)  # the gateway reads what the device flushed at its stop
    device = device_status(s, gateway)
    decoded = device["measurements"]
    errors = device["crc_errors"] + device["malformed"]
    log(f"device {summary}; gateway {device}")
    check(summary["corrupted_bytes"] > 0, "the device corrupted no bytes")
    check(errors > 0, "the gateway's decoder counted no bad frames")
    check(decoded < summary["measurement_samples_sent"], "no sample was lost to corruption: the corruption did nothing")
    check(decoded > summary["measurement_samples_sent"] // 3, f"only {decoded} samples decoded")
    # Every frame the device sent was either decoded or counted as bad (a flipped delimiter bit can split one
    # frame into two bad pieces, never hide one).
    check(device["frames"] + errors >= summary["measurements_sent"],
          f"{summary['measurements_sent']} frames sent, {device['frames']} decoded + {errors} counted bad")
    await finish(s, gateway, decoded)


async def failover(s):
    """Two devices behind one gateway given two servers; kill -9 of the one it streams to during ingest. Two live
    rams-server processes cannot share the SQLite database (each keeps the committed seqs it read at its start in
    its ingest ledger, so the second would refuse every batch after the first's commits as a gap): the second is a
    standby started on the same database when the first dies, at the gateway's other URL."""
    serials = [SERIAL + "1", SERIAL + "2"]
    ports = [free_port(), free_port()]
    urls = [s.url("ws", "/ws/gateway", port=port) for port in ports]
    await s.start_server(name="server-a", port=ports[0])
    sims = [s.start_sim(serial, seed=index + 1) for index, serial in enumerate(serials)]
    gateway = await s.start_gateway("gw-failover", serials, servers=urls)
    for serial in serials:
        await wait_until(f"first rows of {serial}", 30, lambda serial=serial: s.stored_count(serial) > 0, interval=0.3)
    await asyncio.sleep(2)
    timing = await s.fail_over(gateway, "server-b", ports[1])
    await asyncio.sleep(2)
    sent = {serial: (await s.stop_sim(sim))["measurement_samples_sent"] for serial, sim in zip(serials, sims)}
    for serial in serials:
        await s.wait_stored(serial, sent[serial], timeout=60)
        rows = s.stored_rows(serial)
        s.check_rows_unique_and_ordered(serial, rows)
        log(f"{serial}: exactly {sent[serial]} rows stored, none twice")
    uplink = s.gateway_status(gateway)["uplink"]
    check(uplink["url"] == urls[1] and uplink["failovers"] >= 1, f"gateway uplink after the fail-over: {uplink}")
    with open(gateway.stderr_path) as f:
        check(f"switching to server {urls[1]} after: " in f.read(), "the gateway log does not name the switch")
    check(timing["streaming_s"] < 15, f"streaming to the standby {timing['streaming_s']:.1f} s after the kill")
    check(await gateway.stop() == 0, "gateway exit status")
    check(await s.server.stop() == 0, "server exit status")


CASES = {"server-kill": server_kill, "gateway-kill": gateway_kill, "link-cut": link_cut, "replug": replug,
         "corrupt": corrupt, "failover": failover}


async def run():
    case = CASES[sys.argv[1]]
    async with System(sys.argv[1]) as s:
        await case(s)


if len(sys.argv) != 2 or sys.argv[1] not in CASES:
    sys.exit(f"usage: {sys.argv[0]} {'|'.join(CASES)}")
main(run)
