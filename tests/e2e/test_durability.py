"""Durability on the full chain, each case ending in exact counts: a full disk at the server and at the gateway
(a file size limit, RLIMIT_FSIZE, set on the running process: no mount, no root), true sample times after five
kill -9s of the gateway, one device_reset event per device restart, an outage under a small
--outbox_max_bytes, the server's PostgreSQL crashing and coming back under ingest, and the server's database
restored from an older backup under ingest (one taken while the device streamed, one from before its first batch).
Usage: test_durability.py server-disk-full|gateway-disk-full|gateway-kill-times|resets|small-outbox|postgres-restart|
       restored-backup|restored-backup-before-device
"""
import asyncio
import json
import os
import resource
import signal
import sqlite3
import subprocess
import sys
import time

from harness import System, check, log, main, wait_until

SERIAL = "RAMS-E2E-D"


def limit_file_size(process, size):
    """RLIMIT_FSIZE of a running process: writes past `size` bytes of any file fail (EFBIG). Only the soft
    limit, so that it can be lifted again without privileges."""
    resource.prlimit(process.pid, resource.RLIMIT_FSIZE, (size, resource.RLIM_INFINITY))
    log(f"{process.name}: file size limit {size} bytes")


def lift_file_size(process):
    infinity = resource.RLIM_INFINITY
    resource.prlimit(process.pid, resource.RLIMIT_FSIZE, (infinity, infinity))
    log(f"{process.name}: file size limit lifted")


def metric(text, name):
    for line in text.splitlines():
        if line.startswith(name + " "):
            return float(line.split()[1])
    return None


def server_metric(s, name):
    status, body = s.http("GET", "/metrics", token=s.operator, timeout=10)
    check(status == 200, f"/metrics -> {status}")
    return metric(body.decode(), name)


def events(s, serial=None, kind=None):
    query = "?limit=1000" + (f"&device={serial}" if serial else "")
    found = s.get_json(f"/api/v1/events{query}")["events"]
    return [e for e in found if kind is None or e["kind"] == kind]


def reported_drops(s, serial):
    return sum(e["detail"].get("count", 0) for e in events(s, serial, "measurements_dropped"))


async def stop_all(s, gateway):
    check(await gateway.stop() == 0, "gateway exit status")
    check(await s.server.stop() == 0, "server exit status")


async def started(s, serials=(SERIAL,), server_extra=(), gateway_extra=(), server_running=False):
    if not server_running:
        await s.start_server(server_extra)
    sims = [s.start_sim(serial, seed=i + 1) for i, serial in enumerate(serials)]
    gateway = await s.start_gateway("gw-durable", list(serials), gateway_extra)
    for serial in serials:
        await wait_until(f"first rows of {serial}", 30, lambda: s.stored_count(serial) > 0, interval=0.3)
    return sims, gateway


async def server_disk_full(s):
    # The reserve would refuse new batches before a real disk fills; here the writes themselves must fail.
    (sim,), gateway = await started(s, server_extra=["--disk-reserve-bytes", "0"])
    await asyncio.sleep(2)
    # The database file cannot grow, so no checkpoint completes and the WAL fills up to the same size: the
    # writes keep failing until the limit is lifted.
    limit_file_size(s.server, os.path.getsize(s.path("server", "rams.db")))
    await wait_until("batch writes to fail", 30, lambda: (server_metric(s, "rams_storage_failures_total") or 0) > 0,
                     interval=0.3)
    await wait_until("/healthz to say storage: failing", 10,
                     lambda: s.get_json("/healthz")["storage"] == "failing", interval=0.1)
    await asyncio.sleep(5)
    failures = server_metric(s, "rams_storage_failures_total")
    lift_file_size(s.server)
    await asyncio.sleep(3)
    summary = await s.stop_sim(sim)
    sent = summary["measurement_samples_sent"]
    await s.wait_stored(SERIAL, sent, timeout=60)
    s.check_rows_unique_and_ordered(SERIAL, s.stored_rows(SERIAL))
    recorded = events(s, kind="storage_failed")
    check(len(recorded) >= 1, f"no storage_failed event: {events(s)}")
    check(s.get_json("/healthz")["storage"] == "ok", "storage still failing after space came back")
    log(f"RESULT server-disk-full sent={sent} stored={sent} duplicates=0 missing=0 "
        f"failed_batch_writes={int(failures)} storage_failed_events={len(recorded)}")
    await stop_all(s, gateway)


async def gateway_disk_full(s):
    (sim,), gateway = await started(s)
    await asyncio.sleep(1)
    # The server is away, so everything goes into the outbox, which then cannot grow any more.
    s.proxy.cut()
    await asyncio.sleep(2)
    # The limit applies to the WAL too: appends fail once the WAL reaches the database file's size.
    limit_file_size(gateway, os.path.getsize(s.path("gw-durable.outbox.sqlite")) + 16 * 1024)
    await wait_until("outbox appends to fail", 40,
                     lambda: s.gateway_status(gateway)["outbox"]["append_failing"], interval=0.3)
    await asyncio.sleep(3)
    dropped_while_full = s.gateway_status(gateway)["outbox"]["dropped_measurements"]
    check(dropped_while_full > 0, "no measurement counted as dropped while appends failed")
    # Upload must not need free disk: the link comes back while the limit still holds.
    s.proxy.restore()
    await asyncio.sleep(3)
    lift_file_size(gateway)
    await asyncio.sleep(2)
    summary = await s.stop_sim(sim)
    sent = summary["measurement_samples_sent"]
    await asyncio.sleep(1)
    status = s.gateway_status(gateway)["outbox"]
    dropped = status["dropped_measurements"]
    check(not status["append_failing"], f"appends still failing: {status}")

    def settled():
        stored = s.stored_count(SERIAL)
        return stored + reported_drops(s, SERIAL) == sent and stored == sent - dropped

    await wait_until(f"stored + reported drops = {sent}", 60, settled, interval=0.5)
    stored = s.stored_count(SERIAL)
    s.check_rows_unique_and_ordered(SERIAL, s.stored_rows(SERIAL))
    log(f"RESULT gateway-disk-full sent={sent} stored={stored} duplicates=0 missing={sent - stored} "
        f"reported_drops={reported_drops(s, SERIAL)} gateway_dropped={dropped}")
    await stop_all(s, gateway)


async def gateway_kill_times(s):
    (sim,), gateway = await started(s)
    for kill in range(5):
        await asyncio.sleep(3)
        gateway.kill9()
        # The device goes on measuring: what it sends meanwhile waits in the serial link and arrives in one burst.
        await asyncio.sleep(1.5)
        await s.start_gateway("gw-durable", [SERIAL])
    await asyncio.sleep(4)
    summary = await s.stop_sim(sim)
    sent = summary["measurement_samples_sent"]
    await asyncio.sleep(3)
    rows = s.stored_rows(SERIAL)
    s.check_rows_unique_and_ordered(SERIAL, rows)
    times = [int(r["t_ns"]) for r in rows]
    steps = [b - a for a, b in zip(times, times[1:])]
    period = 10_000_000
    close = [d for d in steps if d < period // 2]
    off = [d for d in steps if abs(d - period) > 1_000_000 and d < 2 * period - 1_000_000]
    gaps = [d for d in steps if d >= 2 * period - 1_000_000]
    log(f"RESULT gateway-kill-times sent={sent} stored={len(rows)} steps={len(steps)} closer_than_5ms={len(close)} "
        f"outside_10ms_pm_1ms={len(off)} gaps={len(gaps)} largest_gap_ms={max(steps) / 1e6:.1f}")
    check(not close, f"{len(close)} samples closer than 5 ms to the one before (a burst stamped at read time): "
                     f"{sorted(close)[:10]}")
    # A kill loses what was read but not committed (gateway/README.md), so a few gaps; anything else is 10 +- 1 ms.
    check(len(gaps) <= 10, f"{len(gaps)} gaps of 20 ms or more: {sorted(gaps)[-10:]}")
    check(not off, f"{len(off)} steps outside 10 ms +- 1 ms (not gaps): {sorted(off)[:10]}")
    check(len(rows) <= sent, f"{len(rows)} rows stored of {sent} sent")
    await stop_all(s, gateway)


async def resets(s):
    (sim,), gateway = await started(s)
    restarts = 0
    for target in (1, 3, 10):
        while restarts < target:
            await s.stop_sim(sim)
            if restarts % 2 == 1:
                s.proxy.cut()  # some resets are reported across a reconnect
            sim = s.start_sim(SERIAL)
            restarts += 1
            await wait_until(f"restart {restarts} seen by the gateway", 20,
                             lambda: next(d for d in s.gateway_status(gateway)["devices"]
                                          if d["serial"] == SERIAL)["resets"] >= restarts)
            s.proxy.restore()
        await wait_until(f"{target} device_reset events at the server", 30,
                         lambda: len(events(s, SERIAL, "device_reset")) >= target, interval=0.3)
        await asyncio.sleep(1.5)
        found = len(events(s, SERIAL, "device_reset"))
        log(f"RESULT resets N={target} device_reset_events={found}")
        check(found == target, f"{target} device restarts, {found} device_reset events at the server")
    await s.stop_sim(sim)
    await stop_all(s, gateway)


async def small_outbox(s):
    serials = [f"{SERIAL}{i}" for i in range(3)]
    limit = 300_000
    sims, gateway = await started(s, serials, gateway_extra=["--outbox_max_bytes", str(limit)])
    await asyncio.sleep(1)
    s.proxy.cut()
    outage_started = time.monotonic()
    # The outage lasts until the full outbox has been evicting for 5 s (at most 40 s at 100 Hz, three devices):
    # long enough that eviction, not the first overflow, is what the counts below check.
    largest, evicting_since = 0, None
    for _ in range(80):
        await asyncio.sleep(0.5)
        outbox = s.gateway_status(gateway)["outbox"]
        largest = max(largest, outbox["bytes"])
        if outbox["dropped_measurements"] > 0 and evicting_since is None:
            evicting_since = time.monotonic()
        if evicting_since is not None and time.monotonic() - evicting_since >= 5:
            break
    log(f"outage of {time.monotonic() - outage_started:.1f} s, the outbox evicting for the last "
        f"{time.monotonic() - evicting_since if evicting_since else 0:.1f} s")
    s.proxy.restore()
    await asyncio.sleep(2)
    sent = {}
    for serial, sim in zip(serials, sims):
        sent[serial] = (await s.stop_sim(sim))["measurement_samples_sent"]
    await asyncio.sleep(1)
    # A batch evicted while it was on the wire (sent, not yet acknowledged) is reported dropped although the
    # server may still commit it: the drop count can overstate by the batches in flight, never understate.
    in_flight_slack = 64
    for serial in serials:
        await wait_until(f"{serial}: stored + reported drops = sent (or overstated by batches in flight)", 60,
                         lambda: 0 <= s.stored_count(serial) + reported_drops(s, serial) - sent[serial] <= in_flight_slack,
                         interval=0.5)
        await asyncio.sleep(1.5)
        stored = s.stored_count(serial)
        check(0 <= stored + reported_drops(s, serial) - sent[serial] <= in_flight_slack,
              f"{serial}: stored {stored} + reported drops {reported_drops(s, serial)} against {sent[serial]} sent")
        check(stored <= sent[serial], f"{serial}: {stored} rows stored of {sent[serial]} sent")
        log(f"RESULT small-outbox {serial} sent={sent[serial]} stored={stored} missing={sent[serial] - stored} "
            f"reported_drops={reported_drops(s, serial)} overstated_by={stored + reported_drops(s, serial) - sent[serial]} "
            f"largest_outbox_bytes={largest}")
        check(stored < sent[serial], f"{serial}: nothing dropped, the outage did not fill the outbox")
    check(largest <= limit, f"the outbox held {largest} bytes, over its {limit}-byte limit")
    await stop_all(s, gateway)


PG_CLUSTER = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "server", "pg_cluster.sh")


def pg_cluster(action, directory):
    # Durable (fsync, synchronous commit): with the tests' fast settings a crash loses the last commits, batches
    # the server has acknowledged and the gateway has let go.
    result = subprocess.run([PG_CLUSTER, action, directory], capture_output=True, text=True, timeout=90,
                            env={**os.environ, "PG_CLUSTER_DURABLE": "1"})
    check(result.returncode == 0, f"pg_cluster.sh {action} failed: {result.stderr}")
    return result.stdout.strip()


async def postgres_restart(s):
    # A cluster of the test's own (outside the test directory, which only root may enter; the postmaster runs as
    # nobody), so that crashing it disturbs no other test.
    cluster = f"/tmp/rams-pg-e2e-{os.getpid()}"
    s.database = pg_cluster("start", cluster)
    try:
        serials = (SERIAL, SERIAL + "2")
        sims, gateway = await started(s, serials=serials)
        await asyncio.sleep(2)
        # The postmaster dies at once, as in a crash: every connection of the server ends mid-ingest.
        pg_cluster("halt", cluster)
        await wait_until("/healthz to say storage: failing", 30,
                         lambda: s.get_json("/healthz")["storage"] == "failing", interval=0.2)
        await asyncio.sleep(3)
        failures = server_metric(s, "rams_storage_failures_total")
        pg_cluster("resume", cluster)
        await wait_until("/healthz to say storage: ok again", 30,
                         lambda: s.get_json("/healthz")["storage"] == "ok", interval=0.2)
        await asyncio.sleep(2)
        sent = {}
        for serial, sim in zip(serials, sims):
            sent[serial] = (await s.stop_sim(sim))["measurement_samples_sent"]
        for serial in serials:
            await s.wait_stored(serial, sent[serial], timeout=60)
            s.check_rows_unique_and_ordered(serial, s.stored_rows(serial))
        check(len(events(s, kind="storage_failed")) >= 1, f"no storage_failed event: {events(s)}")
        log(f"RESULT postgres-restart sent={sum(sent.values())} stored={sum(sent.values())} duplicates=0 missing=0 "
            f"failed_batch_writes={int(failures or 0)}")
        await stop_all(s, gateway)
    finally:
        pg_cluster("stop", cluster)


def sqlite_value(path, query, *args):
    with sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=10) as db:
        return db.execute(query, args).fetchone()[0]


async def restored_backup(s, before_device=False):
    # The server's database goes back to a backup taken seconds earlier: the batches the gateway sent since, had
    # acknowledged and has deleted are not in it. The gateway sends those seqs again empty, after one batches_lost
    # event, and goes on: every sample outside them is stored, once (before, the device stayed behind a gap).
    # before_device: the backup is older than the device's first batch, so the restored database does not know
    # the device at all; the server starts its stream at the gateway's oldest batch and records the event itself.
    database, backup = s.path("server", "rams.db"), s.path("rams-backup.db")

    def take_backup():
        with sqlite3.connect(database, timeout=10) as source, sqlite3.connect(backup) as target:
            source.backup(target)

    if before_device:
        await s.start_server()
        s.gateway_token_file("gw-durable")  # the gateway's token is in the backup, as a real one's would be
        take_backup()
        (sim,), gateway = await started(s, server_running=True)
        await asyncio.sleep(2)
        kept_seq = 0
    else:
        (sim,), gateway = await started(s)
        await asyncio.sleep(2)
        take_backup()
        kept_seq = sqlite_value(backup, "SELECT last_batch_seq FROM devices WHERE serial=?", SERIAL)
    await asyncio.sleep(3)  # acknowledged after the backup: lost with the restore
    s.proxy.cut()
    await asyncio.sleep(1)
    acked_seq = s.gateway_status(gateway)["devices"][0]["last_ack_seq"]
    committed_seq = s.get_json(f"/api/v1/devices/{SERIAL}")["last_batch_seq"]
    stored_before = s.stored_count(SERIAL)
    check(acked_seq > kept_seq, f"nothing acknowledged after the backup (seq {kept_seq}, acked {acked_seq})")
    check(await s.server.stop() == 0, "server exit status")
    for suffix in ("-wal", "-shm"):
        if os.path.exists(database + suffix):
            os.remove(database + suffix)
    os.replace(backup, database)
    await s.start_server()
    stored_in_backup = s.stored_count(SERIAL)
    # Committed by the server but not acknowledged (the ack was held by the cut): still in the outbox, sent again.
    unacked_rows = sqlite_value(s.path("gw-durable.outbox.sqlite"),
                                "SELECT coalesce(sum(measurements), 0) FROM batches WHERE device=? AND seq>? AND seq<=?",
                                SERIAL, acked_seq, committed_seq)
    lost_rows = stored_before - stored_in_backup - unacked_rows
    s.proxy.restore()
    lost = await wait_until("a batches_lost event", 30, lambda: events(s, SERIAL, "batches_lost"), interval=0.3)
    await asyncio.sleep(2)
    sent = (await s.stop_sim(sim))["measurement_samples_sent"]
    await s.wait_stored(SERIAL, sent - lost_rows, timeout=60)
    s.check_rows_unique_and_ordered(SERIAL, s.stored_rows(SERIAL))
    check(len(lost) == 1 and lost[0]["detail"]["count"] == acked_seq - kept_seq
          and lost[0]["detail"]["code"] == "not_in_server_database",
          f"batches_lost for seqs {kept_seq + 1}..{acked_seq}: {lost}")
    check(s.get_json(f"/api/v1/devices/{SERIAL}")["last_batch_seq"] > acked_seq, "the device's seqs did not go on")
    log(f"RESULT restored-backup{'-before-device' if before_device else ''} sent={sent} stored={sent - lost_rows} "
        f"lost_rows={lost_rows} "
        f"lost_batches={acked_seq - kept_seq} (seqs {kept_seq + 1}..{acked_seq}) duplicates=0")
    await stop_all(s, gateway)


CASES = {"server-disk-full": server_disk_full, "gateway-disk-full": gateway_disk_full,
         "gateway-kill-times": gateway_kill_times, "resets": resets, "small-outbox": small_outbox,
         "postgres-restart": postgres_restart, "restored-backup": restored_backup,
         "restored-backup-before-device": lambda s: restored_backup(s, before_device=True)}


async def run():
    case = CASES[sys.argv[1]]
    async with System(sys.argv[1]) as s:
        await case(s)


if __name__ == "__main__":
    if len(sys.argv) != 2 or sys.argv[1] not in CASES:
        sys.exit(f"usage: {sys.argv[0]} {'|'.join(CASES)}")
    main(run)
