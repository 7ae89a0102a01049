"""Failover time: one gateway with D simulated devices (real time) given two server URLs; R times, kill -9 of the
server it streams to, and the other started at once on the same database (a standby: two live rams-server
processes cannot share the SQLite database, see bench/failover/README.md). Per round, seconds from the kill to:
the standby listening, the gateway connected to it, the standby's first committed batch of the gateway
(streaming again). At the end every device is stopped cleanly and the stored rows must equal the samples sent.

usage: failover.py --build-dir DIR [--results-dir DIR] [--devices 2] [--rounds 5] [--max-streaming-s S]
       (--max-streaming-s makes it a test: exit 1 when a round's streaming time exceeds it)
"""
import argparse
import asyncio
import json
import os
import statistics
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tests", "e2e"))
from harness import System, TestFailure, check, free_port, log, wait_until  # noqa: E402


async def bench(args):
    serials = [f"RAMS-FAILOVER-{index:02d}" for index in range(args.devices)]
    names = ["server-a", "server-b"]
    ports = [free_port(), free_port()]
    async with System("failover") as s:
        urls = [s.url("ws", "/ws/gateway", port=port) for port in ports]
        await s.start_server(name=names[0], port=ports[0])
        sims = [s.start_sim(serial, seed=index + 1) for index, serial in enumerate(serials)]
        gateway = await s.start_gateway("gw-failover", serials, servers=urls)
        await wait_until("rows of every device", 30, lambda: all(s.stored_count(x) > 0 for x in serials), interval=0.3)
        rounds = []
        for round_index in range(args.rounds):
            await asyncio.sleep(args.settle_s)
            standby = (round_index + 1) % 2
            rounds.append(await s.fail_over(gateway, names[standby], ports[standby]))
        await asyncio.sleep(1)
        sent = {serial: (await s.stop_sim(sim))["measurement_samples_sent"] for serial, sim in zip(serials, sims)}
        for serial in serials:
            await s.wait_stored(serial, sent[serial], timeout=60)
            s.check_rows_unique_and_ordered(serial, s.stored_rows(serial))
        uplink = s.gateway_status(gateway)["uplink"]
        check(await gateway.stop() == 0, "gateway exit status")
        check(await s.server.stop() == 0, "server exit status")
    figures = {key: {"median": statistics.median(r[key] for r in rounds), "max": max(r[key] for r in rounds)}
               for key in ("listening_s", "connected_s", "streaming_s")}
    summary = {"devices": args.devices, "rounds": rounds, "figures": figures, "failovers": uplink["failovers"],
               "rows": sum(sent.values()), "lost_or_duplicated": 0}
    lines = [f"failover: {args.devices} devices, {args.rounds} kill -9 rounds, {summary['rows']} rows stored = sent",
             "seconds after kill -9     median    max"]
    for key, label in (("listening_s", "standby listening"), ("connected_s", "gateway connected"),
                       ("streaming_s", "gateway streaming")):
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
    args = parser.parse_args()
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
