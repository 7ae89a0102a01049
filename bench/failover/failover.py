"""Failover time: one gateway with D simulated devices (real time) given two server URLs; R times, kill -9 of the
server it streams to. By default the other is started at once on the same SQLite database (a standby: two live
rams-server processes cannot share the SQLite database, see bench/failover/README.md). With --postgres both
instances run from the start on one PostgreSQL database (and on --nats, when given), so the other is already live;
the killed one is started again once the gateway streams to the survivor, ready for the next round. Per round,
seconds from the kill to: the standby listening (standby mode only), the gateway connected to the other, the
other's first committed batch of the gateway (streaming again). At the end every device is stopped cleanly and
the stored rows must equal the samples sent.

usage: failover.py --build-dir DIR [--results-dir DIR] [--devices 2] [--rounds 5] [--max-streaming-s S]
                   [--postgres CLUSTER_URI [--nats URLS]]
       (--max-streaming-s makes it a test: exit 1 when a round's streaming time exceeds it; --postgres: a libpq
       URI of a cluster, in which the bench makes a database of its own, as the e2e harness does)
"""
import argparse
import asyncio
import json
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tests", "e2e"))
import harness  # noqa: E402
from harness import System, TestFailure, check, free_port, log, wait_until  # noqa: E402


async def fail_over_live(s, gateway, names, ports, victim, poll=0.02):
    """kill -9 of instance `victim`, which the gateway streams to, while the other one is live on the same database.
    Returns the seconds from the kill to the gateway connected to the other and to the other's first committed
    batch of it; then starts the victim again (not timed) and waits until it listens."""
    survivor = 1 - victim
    uplink = s.gateway_status(gateway)["uplink"]
    check(uplink["url"] == s.url("ws", "/ws/gateway", port=ports[victim]) and uplink["state"] == "connected",
          f"the gateway does not stream to {names[victim]}: {uplink}")
    before = s.server_metric("rams_ingest_batches_total", port=ports[survivor])
    killed = next(p for p in s.processes if p.name == names[victim])
    start = time.monotonic()
    killed.kill9()
    connected_s, streaming_s = await s.wait_streaming_to(gateway, ports[survivor], before, start, poll)
    log(f"fail-over to the live {names[survivor]}: gateway connected {connected_s:.2f} s, streaming "
        f"{streaming_s:.2f} s after the kill -9 of {names[victim]}")
    await s.start_server(name=names[victim], port=ports[victim])
    return {"connected_s": connected_s, "streaming_s": streaming_s}


async def bench(args):
    serials = [f"RAMS-FAILOVER-{index:02d}" for index in range(args.devices)]
    names = ["server-a", "server-b"]
    ports = [free_port(), free_port()]
    live = args.postgres is not None
    if live:
        harness.PG_URI = args.postgres  # System makes a database of its own in that cluster
    extra = ["--nats", args.nats] if args.nats else []
    async with System("failover") as s:
        urls = [s.url("ws", "/ws/gateway", port=port) for port in ports]
        await s.start_server(extra, name=names[0], port=ports[0])
        if live:
            await s.start_server(extra, name=names[1], port=ports[1])
        sims = [s.start_sim(serial, seed=index + 1) for index, serial in enumerate(serials)]
        gateway = await s.start_gateway("gw-failover", serials, servers=urls)
        await wait_until("rows of every device", 30, lambda: all(s.stored_count(x) > 0 for x in serials), interval=0.3)
        rounds = []
        for round_index in range(args.rounds):
            await asyncio.sleep(args.settle_s)
            standby = (round_index + 1) % 2
            if live:
                rounds.append(await fail_over_live(s, gateway, names, ports, 1 - standby))
            else:
                rounds.append(await s.fail_over(gateway, names[standby], ports[standby]))
        await asyncio.sleep(1)
        sent = {serial: (await s.stop_sim(sim))["measurement_samples_sent"] for serial, sim in zip(serials, sims)}
        for serial in serials:
            await s.wait_stored(serial, sent[serial], timeout=60)
            s.check_rows_unique_and_ordered(serial, s.stored_rows(serial))
        uplink = s.gateway_status(gateway)["uplink"]
        check(await gateway.stop() == 0, "gateway exit status")
        for name in names:
            server = next((p for p in s.processes if p.name == name), None)
            if server and server.running():
                check(await server.stop() == 0, f"{name} exit status")
    measured = (("connected_s", "gateway connected"), ("streaming_s", "gateway streaming"))
    if not live:
        measured = (("listening_s", "standby listening"),) + measured
    figures = {key: {"median": statistics.median(r[key] for r in rounds), "max": max(r[key] for r in rounds)}
               for key, _ in measured}
    mode = "both instances live on one PostgreSQL database" if live else "standby started on the same database"
    summary = {"devices": args.devices, "mode": mode, "rounds": rounds, "figures": figures,
               "failovers": uplink["failovers"], "rows": sum(sent.values()), "lost_or_duplicated": 0}
    lines = [f"failover ({mode}): {args.devices} devices, {args.rounds} kill -9 rounds, "
             f"{summary['rows']} rows stored = sent, none twice",
             "seconds after kill -9     median    max"]
    for key, label in measured:
        lines.append(f"  {label:<22} {figures[key]['median']:7.2f} {figures[key]['max']:7.2f}")
    print("\n".join(lines), flush=True)
    if args.results_dir:
        os.makedirs(args.results_dir, exist_ok=True)
        with open(os.path.join(args.results_dir, "failover.json"), "w") as f:
            json.dump(summary, f, indent=2)
        with open(os.path.join(args.results_dir, "failover.txt"), "w") as f:
            f.write("\n".join(lines) + "\n")
    if args.max_streaming_s is not None:
        check(figures["streaming_s"]["max"] <= args.max_streaming_s,
              f"streaming again {figures['streaming_s']['max']:.2f} s after a kill -9, bound {args.max_streaming_s} s")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--build-dir", required=True)
    parser.add_argument("--results-dir")
    parser.add_argument("--devices", type=int, default=2)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--settle-s", type=float, default=2.0, help="streaming time before each kill")
    parser.add_argument("--max-streaming-s", type=float)
    parser.add_argument("--postgres", metavar="CLUSTER_URI",
                        help="both instances live on one PostgreSQL database, made in this cluster")
    parser.add_argument("--nats", metavar="URLS",
                        help="with --postgres: the instances' NATS cluster (rams-server --nats)")
    args = parser.parse_args()
    if args.nats and not args.postgres:
        parser.error("--nats needs --postgres (the standby mode runs one instance at a time)")
    build = os.path.abspath(args.build_dir)
    for key, path in (("RAMS_SERVER", "server/rams-server"), ("RAMS_GATEWAY", "gateway/rams-gateway"),
                      ("RAMS_DEVICE_SIM", "device/sim/device/rams-device-sim")):
        os.environ.setdefault(key, os.path.join(build, path))
        if not os.access(os.environ[key], os.X_OK):
            sys.exit(f"failover: {os.environ[key]} not built (./rams build release)")
    try:
        asyncio.run(asyncio.wait_for(bench(args), 60 + args.rounds * 30))
    except TestFailure as failure:
        print(f"FAIL: {failure}", flush=True)
        sys.exit(1)


main()
