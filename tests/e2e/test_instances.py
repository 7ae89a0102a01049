"""Two rams-server instances on one 3-node NATS cluster (--nats), each on its own SQLite database: a gateway with
two simulated devices streams to instance A; a browser on instance B sees both devices held (device_update link
up, on A's gateway) and receives their live samples, the same values A's browser gets, though B stores none of
them. kill -9 of the NATS node B is connected to: B reconnects to another node and the live samples keep coming.
kill -9 of instance A: B shows both devices down once their presence is no longer refreshed.
Prints the extra latency of the hop between instances (arrival at B's browser minus arrival at A's, per sample).

The cluster is the ctest fixture's (RAMS_NATS_CLUSTER, tests/server/nats_cluster.sh); run alone, the test starts
its own. The killed node is started again at the end, so the fixture stays whole."""
import asyncio
import json
import os
import signal
import statistics
import subprocess
import time
import urllib.request

import websockets

from harness import System, check, log, main, wait_until

DEVICES = ["RAMS-NATS-A", "RAMS-NATS-B"]
SCRIPT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "server", "nats_cluster.sh")
PRESENCE_EXPIRY_S = 3.0  # ClusterLink::kPresenceExpiry


def cluster_script(*args):
    result = subprocess.run([SCRIPT, *args], capture_output=True, text=True, timeout=60)
    check(result.returncode == 0, f"nats_cluster.sh {' '.join(args)} failed: {result.stderr}")
    return result.stdout.strip()


class Browser:
    """A /ws/live client subscribed to every device (or to some): arrival time of each live sample, the latest
    device_update, the phases of each command_update."""

    def __init__(self, s, name, port=None, devices=("*",)):
        """port: the instance's HTTP port (default: the server the System started last)."""
        self.s, self.name, self.port, self.subscribe_to = s, name, port, list(devices)
        self.subscribed_at = None  # monotonic time the subscribe was sent
        self.arrivals = {}   # (device, t_ns) -> (monotonic arrival, angle)
        self.devices = {}    # device -> its last device_update
        self.commands = {}   # command id -> its phases in the order they arrived
        self.task = asyncio.create_task(self.run())

    async def run(self):
        url = self.s.url("ws", f"/ws/live?token={self.s.viewer}", port=self.port)
        async with websockets.connect(url, max_size=2**22) as ws:
            await ws.send(json.dumps({"v": 1, "type": "subscribe", "devices": self.subscribe_to, "max_rate_hz": 1000}))
            self.subscribed_at = time.monotonic()
            async for text in ws:
                now = time.monotonic()
                message = json.loads(text)
                if message.get("type") == "live":
                    for batch in message["batches"]:
                        for t, angle in zip(batch["t_ns"], batch["angle_rad"]):
                            self.arrivals.setdefault((batch["device"], t), (now, angle))
                elif message.get("type") == "device_update":
                    self.devices[message["device"]] = message
                elif message.get("type") == "command_update":
                    self.commands.setdefault(message["id"], []).append(message["phase"])

    def samples_after(self, device, when):
        return sum(1 for (d, _), (arrived, _) in self.arrivals.items() if d == device and arrived > when)

    def first_arrival(self, device):
        """The monotonic arrival of the device's first live sample, or None."""
        return min((arrived for (d, _), (arrived, _) in self.arrivals.items() if d == device), default=None)

    def held(self, device, gateway):
        update = self.devices.get(device, {})
        return update.get("link") == "up" and update.get("gateway_id") == gateway

    def check_alive(self):
        if self.task.done():
            raise self.task.exception() or AssertionError(f"{self.name}'s live socket closed")


def instance_id(server):
    """The instance id a server logged at start (server_started's nats field)."""
    with open(server.stderr_path) as f:
        for line in f:
            if '"server_started"' in line:
                return json.loads(line)["nats"]
    return None


def node_of(cluster, instance):
    """The node (1..3) the instance's connection is on, from the nodes' /connz, or None."""
    with open(os.path.join(cluster, "monitor_list")) as f:
        ports = f.read().split()
    for k, port in enumerate(ports, 1):
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/connz", timeout=2) as response:
                names = [c.get("name", "") for c in json.load(response).get("connections", [])]
        except OSError:
            continue
        if f"rams-server {instance}" in names:
            return k
    return None


async def kill_node_of(cluster, server, name):
    """kill -9 of the NATS node the server's connection is on; returns the node's number (1..3)."""
    instance = instance_id(server)
    check(instance, f"{name} logged no instance id")
    node = await wait_until(f"{name}'s node in the cluster's /connz", 10, lambda: node_of(cluster, instance))
    with open(os.path.join(cluster, f"n{node}.pid")) as f:
        os.kill(int(f.read()), signal.SIGKILL)
    log(f"killed NATS node n{node} ({name}'s)")
    return node


def percentile(values, p):
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(p / 100 * (len(ordered) - 1))))]


async def test():
    async with System("instances-a") as a, System("instances-b") as b:
        cluster = os.environ.get("RAMS_NATS_CLUSTER")
        own_cluster = not cluster
        if own_cluster:
            cluster = a.path("nats")
            cluster_script("start", cluster)
        killed_node = None
        browsers = []
        try:
            with open(os.path.join(cluster, "urls")) as f:
                urls = f.read().strip()
            nats = ["--nats", urls, "--live-max-rate", "1000"]
            await a.start_server(nats, name="server-a")
            await b.start_server(nats, name="server-b")
            for seed, serial in enumerate(DEVICES, 1):
                a.start_sim(serial, seed=seed)
            await a.start_gateway("gw-nats", DEVICES)
            browser_a, browser_b = Browser(a, "A"), Browser(b, "B")
            browsers += [browser_a, browser_b]

            # B shows A's devices held by A's gateway and gets their live samples.
            await wait_until("B's browser to see both devices held by gw-nats", 30,
                             lambda: all(browser_b.held(d, "gw-nats") for d in DEVICES))
            await wait_until("B's browser to get live samples of both devices", 30,
                             lambda: all(browser_b.samples_after(d, 0) >= 200 for d in DEVICES))
            browser_a.check_alive()
            browser_b.check_alive()
            # The same samples with the same values: the one wire format, through A's store and NATS.
            common = set(browser_a.arrivals) & set(browser_b.arrivals)
            check(len(common) >= 200, f"A's and B's browsers share only {len(common)} samples")
            check(all(browser_a.arrivals[k][1] == browser_b.arrivals[k][1] for k in common),
                  "a live sample's angle differs between A's and B's browsers")
            # B stores nothing of it: A's database holds the rows.
            check(b.stored_count(DEVICES[0]) == 0, "instance B stored rows of a device streaming to A")
            check(a.stored_count(DEVICES[0]) > 0, "instance A stored no rows")
            check(a.server_metric("rams_nats_published_total") > 0, "A published nothing on NATS")
            check(b.server_metric("rams_nats_received_total") > 0, "B received nothing from NATS")
            check(b.server_metric("rams_nats_dropped_total") == 0, "B dropped NATS messages")
            check(b.server_metric("rams_nats_refused_total") == 0, "B refused NATS messages")
            extra_ms = [(browser_b.arrivals[k][0] - browser_a.arrivals[k][0]) * 1e3 for k in common]
            log(f"cross-instance hop (B's browser minus A's, {len(extra_ms)} samples): "
                f"p50 {percentile(extra_ms, 50):.1f} ms, p99 {percentile(extra_ms, 99):.1f} ms, "
                f"mean {statistics.fmean(extra_ms):.1f} ms")

            # kill -9 of the NATS node B is on: B moves to another node, live data keeps flowing to B.
            killed_node = await kill_node_of(cluster, b.server, "B")
            killed_at = time.monotonic()
            await wait_until("B to reconnect to another NATS node", 15,
                             lambda: b.server_metric("rams_nats_reconnects_total") >= 1 and
                             b.server_metric("rams_nats_connected") == 1)
            await wait_until("live samples at B after the node's kill", 15,
                             lambda: all(browser_b.samples_after(d, killed_at) >= 100 for d in DEVICES))
            around = sorted(arrived for arrived, _ in browser_b.arrivals.values() if killed_at - 1 < arrived)
            gap = max(later - earlier for earlier, later in zip(around, around[1:]))
            log(f"longest pause of live data at B around the kill -9 of n{killed_node}: {gap * 1e3:.0f} ms")
            check(gap < 3.0, f"live data at B paused {gap:.1f} s around the node's kill")
            browser_b.check_alive()

            # kill -9 of A: nothing refreshes its devices' presence, B shows them down.
            a.server.kill9()
            stopped_at = time.monotonic()
            await wait_until("B to show both devices down", PRESENCE_EXPIRY_S + 5,
                             lambda: all(browser_b.devices.get(d, {}).get("link") == "down" for d in DEVICES))
            log(f"B showed A's devices down {time.monotonic() - stopped_at:.2f} s after A's kill -9")
            # B stops cleanly within its bounded NATS drain (ClusterLink::kCloseTimeout), sanitizers silent.
            status = await b.server.stop(timeout=10)
            check(status == 0, f"B exited with {status} on SIGTERM: {b.server.stderr_tail()}")
        finally:
            for browser in browsers:
                browser.task.cancel()
            await asyncio.gather(*(browser.task for browser in browsers), return_exceptions=True)
            if own_cluster:
                cluster_script("stop", cluster)
            elif killed_node:
                cluster_script("restart", cluster, str(killed_node))


if __name__ == "__main__":
    main(test)
