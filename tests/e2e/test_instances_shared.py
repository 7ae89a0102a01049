"""Two rams-server instances on one PostgreSQL database and one 3-node NATS cluster, as deploy/README.md's
multi-instance topology: gateway gw-1 (devices 1, 2) streams to instance A first, gw-2 (devices 3, 4) to B
first, each given both URLs. A browser on A sees all four devices live, two of them through NATS. kill -9 of A
during ingest: gw-1 fails over to B (its welcome reads the committed seqs A stored), B's browser keeps all four
live, and at the end the database holds exactly the samples each device sent, none twice.

Needs the ctest fixtures' PostgreSQL cluster (RAMS_E2E_PG_URI: the test gets a database of its own in it) and
NATS cluster (RAMS_NATS_CLUSTER)."""
import asyncio
import os
import time

from harness import System, check, free_port, log, main, wait_until
from test_instances import Browser

DEVICES = ["RAMS-SHARED-1", "RAMS-SHARED-2", "RAMS-SHARED-3", "RAMS-SHARED-4"]


async def test():
    check(os.environ.get("RAMS_E2E_PG_URI"), "RAMS_E2E_PG_URI is not set: the test needs the PostgreSQL fixture")
    cluster = os.environ.get("RAMS_NATS_CLUSTER")
    check(cluster, "RAMS_NATS_CLUSTER is not set: the test needs the NATS fixture")
    async with System("instances-shared") as s:
        with open(os.path.join(cluster, "urls")) as f:
            nats = ["--nats", f.read().strip(), "--live-max-rate", "1000"]
        ports = {"a": free_port(), "b": free_port()}
        urls = {k: s.url("ws", "/ws/gateway", port=p) for k, p in ports.items()}
        await s.start_server(nats, name="server-a", port=ports["a"])
        server_a = s.server
        await s.start_server(nats, name="server-b", port=ports["b"])  # the REST helpers now talk to B
        sims = {serial: s.start_sim(serial, seed=i + 1) for i, serial in enumerate(DEVICES)}
        gw1 = await s.start_gateway("gw-1", DEVICES[:2], servers=[urls["a"], urls["b"]])
        gw2 = await s.start_gateway("gw-2", DEVICES[2:], servers=[urls["b"], urls["a"]])
        browser_a = Browser(s, "A", port=ports["a"])
        browser_b = Browser(s, "B", port=ports["b"])
        try:
            await wait_until("A's browser to get live samples of all four devices", 40,
                             lambda: all(browser_a.samples_after(d, 0) >= 100 for d in DEVICES))
            check(all(browser_a.held(d, "gw-1") for d in DEVICES[:2]) and
                  all(browser_a.held(d, "gw-2") for d in DEVICES[2:]), f"A's devices: {browser_a.devices}")
            check(s.gateway_status(gw1)["uplink"]["url"] == urls["a"], "gw-1 does not stream to A")
            await asyncio.sleep(2)

            server_a.kill9()
            killed_at = time.monotonic()
            stored_at_kill = s.stored_count(DEVICES[0])
            # Streaming to B means B stores gw-1's rows: 20 more than the shared database held at the kill.
            await wait_until("gw-1 to stream to B", 20,
                             lambda: s.gateway_status(gw1)["uplink"]["url"] == urls["b"] and
                             s.stored_count(DEVICES[0]) > stored_at_kill + 20, interval=0.1)
            log(f"gw-1 streams to B, its rows stored again, {time.monotonic() - killed_at:.2f} s after A's kill -9")
            await wait_until("B's browser to get live samples of all four devices after the kill", 20,
                             lambda: all(browser_b.samples_after(d, killed_at + 1) >= 100 for d in DEVICES))
            browser_b.check_alive()

            sent = {serial: (await s.stop_sim(sim))["measurement_samples_sent"] for serial, sim in sims.items()}
            for serial in DEVICES:
                await s.wait_stored(serial, sent[serial], timeout=60)
                s.check_rows_unique_and_ordered(serial, s.stored_rows(serial))
            log(f"RESULT instances-shared sent={sum(sent.values())} stored={sum(sent.values())} duplicates=0 "
                f"missing=0 (per device {sent})")
            for gateway in (gw1, gw2):
                check(await gateway.stop() == 0, f"{gateway.name} exit status")
            check(await s.server.stop(timeout=10) == 0, f"B's exit status: {s.server.stderr_tail()}")
        finally:
            for browser in (browser_a, browser_b):
                browser.task.cancel()
            await asyncio.gather(browser_a.task, browser_b.task, return_exceptions=True)


if __name__ == "__main__":
    main(test)
