"""Load run: D simulated devices (rams-device-sim, real time, 100 Hz output each) behind G gateways, one server,
one browser subscribed to every device. Measures over a window of S seconds: measurements stored per second
(server's rams_ingest_rows_total), end-to-end latency sample -> browser (live message arrival minus the sample's
UTC time, p50/p99), server and gateway CPU and RSS. At the end every device is stopped cleanly and the stored
rows must equal the samples sent, device by device (nothing lost under load).

usage: load.py --build-dir DIR --results-dir DIR [--devices 64] [--gateways 4] [--seconds 60]
               [--min-rate R] [--max-p99-ms L] [--max-server-rss-mib M]   (bounds make it a test: exit 1 if missed)
"""
import argparse
import asyncio
import json
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tests", "e2e"))
import websockets  # noqa: E402

from harness import System, TestFailure, check, log, wait_until  # noqa: E402

TICKS = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid):
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS


def memory_kib(pid, key):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1])
    return 0


async def browser(port, token, latencies, measuring):
    async with websockets.connect(f"ws://127.0.0.1:{port}/ws/live?token={token}", max_size=2**24) as ws:
        await ws.send(json.dumps({"v": 1, "type": "subscribe", "devices": ["*"], "max_rate_hz": 1000}))
        async for text in ws:
            now = time.time_ns()
            if not measuring.is_set():
                continue
            message = json.loads(text)
            if message.get("type") == "live":
                for batch in message["batches"]:
                    latencies.extend((now - t) / 1e6 for t in batch["t_ns"])


def percentile(values, fraction):
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(fraction * len(ordered)))]


async def run(options):
    os.environ.setdefault("RAMS_SERVER", os.path.join(options.build_dir, "server", "rams-server"))
    os.environ.setdefault("RAMS_GATEWAY", os.path.join(options.build_dir, "gateway", "rams-gateway"))
    os.environ.setdefault("RAMS_DEVICE_SIM", os.path.join(options.build_dir, "device", "sim", "device", "rams-device-sim"))
    for key in ("RAMS_SERVER", "RAMS_GATEWAY", "RAMS_DEVICE_SIM"):
        check(os.access(os.environ[key], os.X_OK), f"{os.environ[key]} not built (./rams build release)")
    async with System("load") as s:
        await s.start_server(["--live-max-rate", "1000", "--live-queue", "4096", "--log-level", "warn"])
        serials = [f"RAMS-LOAD-{i:03d}" for i in range(options.devices)]
        sims = {serial: s.start_sim(serial, seed=i + 1) for i, serial in enumerate(serials)}
        gateways = []
        for g in range(options.gateways):
            group = serials[g::options.gateways]
            gateways.append(await s.start_gateway(f"gw-load-{g}", group, ["--outbox_sync", "normal"]))
        latencies = []
        measuring = asyncio.Event()
        live = asyncio.create_task(browser(s.server_port, s.viewer, latencies, measuring))

        def all_seen():
            return len(s.get_json("/api/v1/devices")["devices"]) == options.devices

        await wait_until(f"all {options.devices} devices at the server", 60, all_seen, interval=0.5)
        await asyncio.sleep(2)
        processes = [s.server.pid] + [g.pid for g in gateways]
        cpu0 = {pid: cpu_seconds(pid) for pid in processes}
        rows0, wall0 = s.server_metric("rams_ingest_rows_total"), time.monotonic()
        measuring.set()
        rss_peak = {pid: 0 for pid in processes}
        while time.monotonic() - wall0 < options.seconds:
            await asyncio.sleep(1)
            for pid in processes:
                rss_peak[pid] = max(rss_peak[pid], memory_kib(pid, "VmRSS"))
        measuring.clear()
        elapsed = time.monotonic() - wall0
        rows1 = s.server_metric("rams_ingest_rows_total")
        cpu = {pid: (cpu_seconds(pid) - cpu0[pid]) / elapsed * 100 for pid in processes}
        live.cancel()

        sent = {}
        for serial, sim in sims.items():
            sim.signal(15)
        for serial, sim in sims.items():
            sent[serial] = (await s.stop_sim(sim))["measurement_samples_sent"]
        for serial in serials:
            await s.wait_stored(serial, sent[serial], timeout=120)

        rate = (rows1 - rows0) / elapsed
        check(latencies, "the browser received no live samples")
        p50, p99 = percentile(latencies, 0.5), percentile(latencies, 0.99)
        gateway_cpu = [cpu[g.pid] for g in gateways]
        gateway_rss = [rss_peak[g.pid] / 1024 for g in gateways]
        lines = [
            f"load: {options.devices} devices x 100 Hz, {options.gateways} gateways, 1 server, 1 browser "
            f"(subscribed to all), {elapsed:.0f} s window, {os.cpu_count()} CPUs, server {os.environ['RAMS_SERVER']}",
            "",
            "| figure | value |",
            "|---|---|",
            f"| measurements stored per second | {rate:.0f} (offered {options.devices * 100}) |",
            f"| latency sample -> browser, p50 | {p50:.1f} ms |",
            f"| latency sample -> browser, p99 | {p99:.1f} ms |",
            f"| live samples received by the browser | {len(latencies)} |",
            f"| server CPU | {cpu[s.server.pid]:.1f} % of one core |",
            f"| server RSS, peak | {rss_peak[s.server.pid] / 1024:.1f} MiB |",
            f"| gateway CPU, mean of {len(gateways)} | {statistics.mean(gateway_cpu):.1f} % of one core |",
            f"| gateway RSS, peak of {len(gateways)} | {max(gateway_rss):.1f} MiB |",
            f"| rows stored = samples sent, every device | yes ({sum(sent.values())} in total) |",
        ]
        table = "\n".join(lines)
        print(table, flush=True)
        if options.results_dir:
            os.makedirs(options.results_dir, exist_ok=True)
            with open(os.path.join(options.results_dir, "load.md"), "w") as f:
                f.write(table + "\n")
            with open(os.path.join(options.results_dir, "load.json"), "w") as f:
                json.dump({"devices": options.devices, "gateways": options.gateways, "window_s": elapsed,
                           "stored_per_s": rate, "latency_p50_ms": p50, "latency_p99_ms": p99,
                           "server_cpu_percent": cpu[s.server.pid], "server_rss_peak_mib": rss_peak[s.server.pid] / 1024,
                           "gateway_cpu_percent": gateway_cpu, "gateway_rss_peak_mib": gateway_rss,
                           "samples_sent": sum(sent.values())}, f, indent=1)
        if options.min_rate is not None:
            check(rate >= options.min_rate, f"stored {rate:.0f}/s, bound {options.min_rate}/s")
        if options.max_p99_ms is not None:
            check(p99 <= options.max_p99_ms, f"p99 latency {p99:.1f} ms, bound {options.max_p99_ms} ms")
        if options.max_server_rss_mib is not None:
            peak = rss_peak[s.server.pid] / 1024
            check(peak <= options.max_server_rss_mib, f"server RSS {peak:.0f} MiB, bound {options.max_server_rss_mib}")
        for g in gateways:
            check(await g.stop() == 0, f"{g.name} exit status")
        check(await s.server.stop() == 0, "server exit status")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--build-dir", required=True)
    parser.add_argument("--results-dir")
    parser.add_argument("--devices", type=int, default=64)
    parser.add_argument("--gateways", type=int, default=4)
    parser.add_argument("--seconds", type=float, default=60)
    parser.add_argument("--min-rate", type=float)
    parser.add_argument("--max-p99-ms", type=float)
    parser.add_argument("--max-server-rss-mib", type=float)
    options = parser.parse_args()
    try:
        asyncio.run(asyncio.wait_for(run(options), options.seconds + 300))
    except TestFailure as failure:
        print(f"FAIL: {failure}", flush=True)
        sys.exit(1)


main()
