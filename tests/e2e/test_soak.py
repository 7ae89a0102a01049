"""Every flood at once, for a minute, against a live pipeline of 16 devices behind two gateways: idle sockets,
slowloris clients, subscription floods, stalled CSV downloads, oversized and full-size history queries, and
browsers that subscribe to everything and never read, all from ::1 and restarted as the server cuts them. The
honest side (gateways, a browser, REST, all on 127.0.0.1) must keep working: every sample the devices sent is
stored exactly once, the browser's live data stays fresh, /healthz answers, and the server's RSS stays under
256 MiB throughout. SOAK_SECONDS sets the length (default 60); the peak RSS, the browser's data age and the
latencies are logged for bench/server/README.md."""
import asyncio
import json
import os
import statistics
import time

import websockets

from floods import idle_sockets, slow_reader, slowloris, stalled_downloads, subscribe_flood
from harness import System, check, log, main, wait_until

SECONDS = float(os.environ.get("SOAK_SECONDS", "60"))
# SOAK_FLOODS=idle,slowloris,subscribe,downloads,queries,readers runs only those (to find which one hurts)
FLOODS = set(os.environ.get("SOAK_FLOODS", "idle,slowloris,subscribe,downloads,queries,readers").split(","))
RSS_LIMIT_KIB = 256 * 1024        # the server's RSS bound, for a build without sanitizers
ASAN_GROWTH_LIMIT_KIB = 96 * 1024  # under AddressSanitizer RSS starts near 350 MiB: bound its growth instead
SERIALS = [f"RAMS-SOAK-{i:02d}" for i in range(16)]


class Figures:
    def __init__(self):
        self.rss_kib = []
        self.data_age_ms = []
        self.healthz_ms = []
        self.rest_ms = []
        self.flood_rounds = {}

    def round(self, flood):
        self.flood_rounds[flood] = self.flood_rounds.get(flood, 0) + 1


def percentile(values, q):
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))] if ordered else float("nan")


async def test():
    async with System("soak") as s:
        await s.start_server(["--listen", "::", "--live-max-rate", "1000"])
        port = s.server_port
        sims = [s.start_sim(serial, seed=i + 1) for i, serial in enumerate(SERIALS)]
        # The gateways' own default ack timeout (30 s), not the harness's 5 s for quick failover tests.
        gateways = [await s.start_gateway(name, serials, ["--ack_timeout", "30000"])
                    for name, serials in (("gw-soak-a", SERIALS[:8]), ("gw-soak-b", SERIALS[8:]))]
        await wait_until("rows from all 16 devices", 60,
                         lambda: all(s.stored_count(serial) > 0 for serial in SERIALS), interval=1)
        figures = Figures()
        deadline = time.monotonic() + SECONDS

        def running():
            return time.monotonic() < deadline

        async def watch_rss():
            while running():
                figures.rss_kib.append(s.server.rss_kib())
                check(s.server.running(), "the server died during the soak")
                await asyncio.sleep(0.5)

        async def honest_browser():
            async with websockets.connect(f"ws://127.0.0.1:{port}/ws/live?token={s.viewer}", max_size=2**24) as ws:
                await ws.send(json.dumps({"v": 1, "type": "subscribe", "devices": SERIALS, "max_rate_hz": 25}))
                while running():
                    message = json.loads(await asyncio.wait_for(ws.recv(), 10))
                    if message.get("type") == "live":
                        for batch in message["batches"]:
                            figures.data_age_ms.append((time.time_ns() - batch["t_ns"][-1]) / 1e6)

        async def honest_rest():
            while running():
                for path, bucket, token in (("/healthz", figures.healthz_ms, None),
                                            (f"/api/v1/devices/{SERIALS[0]}/measurements?max_points=2000", figures.rest_ms,
                                             s.viewer)):
                    started = time.monotonic()
                    status, body = await asyncio.to_thread(s.http, "GET", path, None, token, None, 10)
                    check(status == 200, f"{path} answered {status} {body[:200]!r} during the soak")
                    bucket.append((time.monotonic() - started) * 1000)
                await asyncio.sleep(0.25)

        async def flood_idle():
            while running():
                sockets = await idle_sockets(port, 300)
                await asyncio.sleep(3)
                for sock in sockets:
                    sock.close()
                figures.round("300 idle sockets")

        async def flood_slowloris():
            while running():
                await asyncio.gather(*(slowloris(port, 15) for _ in range(10)))
                figures.round("10 slowloris")

        async def flood_subscribe():
            while running():
                await subscribe_flood(port, s.viewer, 20, tag=f"soak-{figures.flood_rounds.get('subscribe', 0)}")
                figures.round("subscribe 5,120 names")
                # A real attacker's CPU is not the server's; on this machine the test's own loop would be, once
                # the server refuses it at accept.
                await asyncio.sleep(0.1)

        async def flood_downloads():
            while running():
                stalled = await stalled_downloads(port, s.viewer, SERIALS[1], 6)
                await asyncio.sleep(5)
                for sock in stalled:
                    sock.close()
                figures.round("6 stalled CSV exports")

        async def flood_queries():
            while running():
                huge, full = await asyncio.gather(
                    asyncio.to_thread(s.http, "GET", f"/api/v1/devices/{SERIALS[2]}/measurements?max_points=1000000",
                                      None, s.viewer, None, 30),
                    asyncio.to_thread(s.http, "GET", f"/api/v1/devices/{SERIALS[3]}/measurements?max_points=20000",
                                      None, s.viewer, None, 30))
                check(huge[0] == 400, f"max_points=1000000 answered {huge[0]}")
                check(full[0] in (200, 503), f"max_points=20000 answered {full[0]} {full[1][:200]!r}")
                figures.round("max_points 1e6 + 2e4 queries")

        stop_readers = asyncio.Event()
        readers = [asyncio.create_task(slow_reader(port, s.viewer, stop_readers, host="::1"))
                   for _ in range(8 if "readers" in FLOODS else 0)]
        floods = {"idle": flood_idle, "slowloris": flood_slowloris, "subscribe": flood_subscribe,
                  "downloads": flood_downloads, "queries": flood_queries}
        started = time.monotonic()
        await asyncio.gather(watch_rss(), honest_browser(), honest_rest(),
                             *(flood() for name, flood in floods.items() if name in FLOODS))
        stop_readers.set()
        await asyncio.gather(*readers, return_exceptions=True)
        log(f"soak: {time.monotonic() - started:.0f} s of floods; rounds: {figures.flood_rounds}")

        peak = max(figures.rss_kib)
        sanitized = s.server.sanitized()
        limit = figures.rss_kib[0] + ASAN_GROWTH_LIMIT_KIB if sanitized else RSS_LIMIT_KIB
        log(f"server RSS{' (AddressSanitizer build)' if sanitized else ''}: start {figures.rss_kib[0]} KiB, "
            f"median {statistics.median(figures.rss_kib):.0f} KiB, peak {peak} KiB (limit {limit} KiB)")
        log(f"honest browser: {len(figures.data_age_ms)} batches, data age p50 {percentile(figures.data_age_ms, 0.5):.0f} ms,"
            f" p99 {percentile(figures.data_age_ms, 0.99):.0f} ms, max {max(figures.data_age_ms):.0f} ms")
        log(f"honest REST: healthz p50 {percentile(figures.healthz_ms, 0.5):.0f} ms, max {max(figures.healthz_ms):.0f} ms;"
            f" measurements p50 {percentile(figures.rest_ms, 0.5):.0f} ms, max {max(figures.rest_ms):.0f} ms")
        check(peak < limit, f"server RSS peaked at {peak} KiB during the soak (limit {limit} KiB)")
        check(len(figures.data_age_ms) > SECONDS, "the honest browser got almost no live data")
        # Live data is what was committed, so its age is the ingest's lag. Under AddressSanitizer on 2 shared cores
        # the server is an order of magnitude slower than a release build: there only a lag that keeps growing
        # (data older than the soak itself) counts as starvation.
        age_limit_ms = SECONDS * 1000 / 2 if sanitized else 2000
        check(percentile(figures.data_age_ms, 0.5) < age_limit_ms,
              f"the honest browser's live data was {percentile(figures.data_age_ms, 0.5):.0f} ms old (limit {age_limit_ms:.0f})")
        check(max(figures.healthz_ms) < 5000, "healthz took over 5 s during the soak")

        for sim, serial in zip(sims, SERIALS):
            summary = await s.stop_sim(sim)
            await s.wait_stored(serial, summary["measurement_samples_sent"])
        log(f"all 16 devices: rows stored = samples sent")
        for gateway in gateways:
            check(await gateway.stop() == 0, "gateway exit status")
        check(await s.server.stop() == 0, "server exit status")


main(test)
