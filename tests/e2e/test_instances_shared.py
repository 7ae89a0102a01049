"""Two rams-server instances on one PostgreSQL database and one 3-node NATS cluster, as deploy/README.md's
multi-instance topology: gateway gw-1 (devices 1, 2) streams to instance A first, gw-2 (devices 3, 4) to B
first, each given both URLs. While no browser watches a device, its holder publishes its batches as their summary
alone, and the other instance's REST live field still follows it. A browser on B that subscribes to one device
behind A gets its samples within INTEREST_BOUND_S (B announces the interest on NATS), while the devices nobody
watches stay summary-only (counted by rams_nats_live_whole_total and _summary_total). A browser on A sees all four
devices live, two of them through NATS. A calibrate
posted to B for a device behind A's gateway is relayed on JetStream and started by the device, then cancelled the
same way; B's browser sees every phase A set, and the shared database holds them. kill -9 of the NATS node A is
on: A reconnects to another node, live data keeps reaching B's browser, and a command posted to B still reaches
the device (the JetStream stream has 3 replicas). The node is started again. kill -9 of A during ingest: gw-1 fails over to B (its welcome reads the committed seqs A stored), B's browser keeps all four
live, and at the end the database holds exactly the samples each device sent, none twice.

Needs the ctest fixtures' PostgreSQL cluster (RAMS_E2E_PG_URI: the test gets a database of its own in it) and
NATS cluster (RAMS_NATS_CLUSTER)."""
import asyncio
import json
import os
import time

from harness import System, check, free_port, log, main, wait_until
from test_instances import Browser, cluster_script, kill_node_of

DEVICES = ["RAMS-SHARED-1", "RAMS-SHARED-2", "RAMS-SHARED-3", "RAMS-SHARED-4"]
# A browser that starts watching a device another instance holds gets its first sample within this (cluster_link.hpp,
# rams.interest: the announcement at once, then the holder's next committed batch, 20 ms apart from rams-gateway).
INTEREST_BOUND_S = 1.0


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
        # No browser yet: each instance takes the live field of the other's devices from each batch's summary
        # header, without parsing the batch (proto/README.md section 3); it must read as the holder's own.
        await wait_until("each instance's REST live field to show the other's latest sample of its devices", 40,
                         lambda: all(same_live(s, ports, d) for d in DEVICES), interval=0.05)
        check(all(s.server_metric("rams_nats_refused_total", port=p) == 0 for p in ports.values()),
              "an instance refused NATS messages")
        # Nobody watches anything: no batch went out whole, every one as its summary alone.
        for k, p in ports.items():
            whole, summary = live_published(s, p)
            check(whole == 0 and summary > 0, f"{k.upper()} published {whole} batches whole and {summary} as summaries "
                  "while no browser watched")
        browser_one = Browser(s, "B-one", port=ports["b"], devices=[DEVICES[0]])
        browser_a = browser_b = None
        killed_node = None
        try:
            await watch_one(s, ports, browser_one)
            browser_a = Browser(s, "A", port=ports["a"])
            browser_b = Browser(s, "B", port=ports["b"])
            await wait_until("A's browser to get live samples of all four devices", 40,
                             lambda: all(browser_a.samples_after(d, 0) >= 100 for d in DEVICES))
            check(all(browser_a.held(d, "gw-1") for d in DEVICES[:2]) and
                  all(browser_a.held(d, "gw-2") for d in DEVICES[2:]), f"A's devices: {browser_a.devices}")
            check(s.gateway_status(gw1)["uplink"]["url"] == urls["a"], "gw-1 does not stream to A")
            await relay_commands(s, browser_a, browser_b)

            # kill -9 of A's NATS node: A moves to another node; live data and commands go on.
            killed_node = await kill_node_of(cluster, server_a, "A")
            node_killed_at = time.monotonic()
            await wait_until("live samples of A's devices at B after the node's kill", 20,
                             lambda: all(browser_b.samples_after(d, node_killed_at + 0.5) >= 50 for d in DEVICES[:2]))
            discard = post_command(s, DEVICES[0], "discard_calibration", {})
            ended = await wait_until("a command posted to B after the node's kill to end", 30,
                                     lambda: final(s, discard), interval=0.1)
            # The device itself answers: nothing waits to be discarded after the cancelled calibration.
            check(ended["state"] == "failed" and ended["code"] == "no_proposal", f"discard_calibration ended {ended}")
            log(f"with NATS node n{killed_node} down: live data at B, and a command relayed and answered by the "
                f"device {time.monotonic() - node_killed_at:.2f} s after the kill")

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
            browsers = [b for b in (browser_one, browser_a, browser_b) if b]
            for browser in browsers:
                browser.task.cancel()
            await asyncio.gather(*(browser.task for browser in browsers), return_exceptions=True)
            if killed_node:
                cluster_script("restart", cluster, str(killed_node))


def live_published(s, port):
    """(batches published whole, batches published as their summary alone) by the instance on the port."""
    return (s.server_metric("rams_nats_live_whole_total", port=port),
            s.server_metric("rams_nats_live_summary_total", port=port))


async def watch_one(s, ports, browser):
    """The browser on B subscribes to DEVICES[0] (behind A): its samples come within INTEREST_BOUND_S, A publishes
    that device's batches whole and goes on publishing DEVICES[1]'s as summaries, and B, whose devices nobody on A
    watches, still publishes none whole."""
    first = await wait_until("B's one-device browser to get a live sample of a device behind A", 20,
                             lambda: browser.first_arrival(DEVICES[0]), interval=0.02)
    took = first - browser.subscribed_at
    log(f"first live sample at B {took * 1e3:.0f} ms after its browser subscribed to {DEVICES[0]} (behind A)")
    check(took <= INTEREST_BOUND_S, f"B's browser got its first sample of {DEVICES[0]} {took:.2f} s after subscribing, "
          f"over the bound of {INTEREST_BOUND_S} s")
    check(s.server_metric("rams_nats_interested_instances", port=ports["a"]) == 1, "A does not know B's interest")
    whole_a, summary_a = live_published(s, ports["a"])
    check(whole_a > 0, "A published no batch whole for B's browser")
    await wait_until("A to go on publishing the unwatched device's batches as summaries", 10,
                     lambda: live_published(s, ports["a"])[1] > summary_a, interval=0.05)
    await wait_until("each instance's REST live field of the unwatched device to agree", 20,
                     lambda: same_live(s, ports, DEVICES[1]), interval=0.05)
    check(live_published(s, ports["b"])[0] == 0, "B published batches whole though nobody on A watches its devices")
    check(browser.samples_after(DEVICES[1], 0) == 0, "B's one-device browser got samples of a device it did not name")
    browser.check_alive()


def live_field(s, serial, port):
    status, body = s.http("GET", f"/api/v1/devices/{serial}", token=s.viewer, timeout=5, port=port)
    check(status in (200, 404), f"GET /api/v1/devices/{serial} -> {status}")
    return json.loads(body).get("live", {}) if status == 200 else {}


def same_live(s, ports, serial):
    """Both instances' live field of the device shows a sample, the same one (read one after the other)."""
    a, b = live_field(s, serial, ports["a"]), live_field(s, serial, ports["b"])
    return a.get("last_t_ns", 0) > 0 and all(a[k] == b.get(k) for k in ("last_t_ns", "last_angle_rad", "stationary"))


def post_command(s, serial, kind, args, timeout_ms=15000):
    """POSTs a command to B (the server the REST helpers talk to); returns its id."""
    status, body = s.http("POST", f"/api/v1/devices/{serial}/commands/{kind}",
                          body={"args": args, "timeout_ms": timeout_ms}, token=s.operator)
    check(status == 202, f"{kind} on B -> {status} {body[:300]!r}")
    return str(json.loads(body)["id"])


def final(s, command_id):
    state = s.get_json(f"/api/v1/commands/{command_id}")
    return state if state["state"] in ("done", "failed", "timed_out") else None


async def relay_commands(s, browser_a, browser_b):
    """A calibrate and its cancel, both posted to B for DEVICES[0], which gw-1 on A holds."""
    started = time.monotonic()
    calibrate = post_command(s, DEVICES[0], "calibrate", {"positions_needed": 3}, timeout_ms=60000)
    await wait_until("the calibrate posted to B to start on the device behind A", 15,
                     lambda: s.get_json(f"/api/v1/commands/{calibrate}")["state"] == "acknowledged", interval=0.1)
    log(f"calibrate {calibrate} posted to B acknowledged by the device behind A after "
        f"{time.monotonic() - started:.2f} s")
    cancel = post_command(s, DEVICES[0], "cancel_calibration", {})
    ended = await wait_until("the cancel posted to B to end", 15, lambda: final(s, cancel), interval=0.1)
    check(ended["state"] == "done" and ended["code"] == "ok", f"cancel_calibration ended {ended}")
    ended = await wait_until("the cancelled calibrate to end", 15, lambda: final(s, calibrate), interval=0.1)
    check(ended["state"] == "done" and ended["code"] == "cancelled", f"calibrate ended {ended}")
    # Every phase reaches B's browser, once and in order: pending from B, the rest from A (A's browser the same).
    expected = ["pending", "sent", "acknowledged", "done"]
    for browser in (browser_b, browser_a):
        await wait_until(f"{browser.name}'s browser to see the commands end", 10,
                         lambda: browser.commands.get(calibrate, [])[-1:] == ["done"] and
                         browser.commands.get(cancel, [])[-1:] == ["done"], interval=0.1)
        check(browser.commands[calibrate] == expected, f"{browser.name} saw calibrate {browser.commands[calibrate]}")
        check(browser.commands[cancel] in (expected, ["pending", "sent", "done"]),
              f"{browser.name} saw cancel_calibration {browser.commands[cancel]}")
    check(s.server_metric("rams_commands_relayed_total") == 2, "B did not relay both commands")
    log(f"RESULT relayed-commands calibrate={browser_b.commands[calibrate]} cancel={browser_b.commands[cancel]} "
        f"in {time.monotonic() - started:.2f} s")


if __name__ == "__main__":
    main(test)
