"""bench/scale: the multi-instance figures in one table (bench/scale/README.md), each beside its target:

  1. ingest through the PostgreSQL backend against raw COPY into the same table, same run   (rams-store-bench)
  2. ingest, two rams-server instances on one PostgreSQL database against one instance, same load
     (rams-server-bench ingest --database URI --instances 1|2; rounds alternate the two, each in a new database)
  3. live latency gateway (on A) -> browser (on B) across instances, 64 devices x 100 Hz
     (rams-server-bench latency --nats)
  4. failover: kill -9 of the instance a gateway streams to, both live on one PostgreSQL database, until the gateway
     streams to the other; exact counts at the end (bench/failover/failover.py --postgres)
  5. bytes per measurement row on PostgreSQL and on SQLite                                     (rams-store-bench)

It starts a PostgreSQL cluster (tests/server/pg_cluster.sh, durable: fsync on) and a 3-node NATS cluster
(tests/server/nats_cluster.sh) of its own in a temporary directory and removes them at the end, unless given
--postgres and --nats-cluster (ctest's fixtures). --smoke: figures 2 and 4 only, short, with loose bounds (a failed
bound or an inexact count exits 1).

usage: scale.py --build-dir DIR [--results-dir DIR] [--rounds 3] [--ingest-seconds 20] [--latency-seconds 30]
                [--failover-rounds 5] [--store-rows 1000000] [--postgres CLUSTER_URI] [--nats-cluster DIR]
                [--smoke]
"""
import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
SOURCE = os.path.normpath(os.path.join(HERE, "..", ".."))
PG_BIN = os.environ.get("PG_BIN", "/usr/lib/postgresql/15/bin")
PYTHON = "/usr/bin/python3" if os.access("/usr/bin/python3", os.X_OK) else sys.executable

# The targets, in one place (the table and the smoke's checks read them).
TARGET_BACKEND_VS_COPY = 0.5
TARGET_TWO_VS_ONE = 1.3
TARGET_LATENCY_P99_MS = 50.0
TARGET_FAILOVER_S = 5.0
# The smoke's loose bounds: the ci preset's ASan build on a loaded 2-core machine.
SMOKE_TWO_VS_ONE = 0.6   # two instances may not ingest much slower than one
SMOKE_FAILOVER_S = 10.0


def log(message):
    print(f"[scale {time.strftime('%H:%M:%S')}] {message}", file=sys.stderr, flush=True)


def run(command, timeout, env=None):
    """Runs a command; returns its stdout. Fails with its output on a non-zero exit."""
    log(" ".join(command))
    result = subprocess.run(command, capture_output=True, text=True, timeout=timeout, env=env)
    if result.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} exited with {result.returncode}:\n{result.stdout}\n{result.stderr}")
    return result.stdout


def psql(cluster, sql):
    run([os.path.join(PG_BIN, "psql"), cluster, "-qc", sql], 60)


def database_uri(cluster, name):
    head, _, query = cluster.partition("?")
    return head[: head.rindex("/") + 1] + name + ("?" + query if query else "")


def load_average():
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


class Clusters:
    """PostgreSQL and NATS: the ones given, or of its own (started here, stopped and removed by close())."""

    def __init__(self, args):
        self.directory = tempfile.mkdtemp(prefix="rams-bench-scale-")
        os.chmod(self.directory, 0o755)  # the postmaster runs as nobody when we are root (pg_cluster.sh)
        self.started = []
        try:
            self.start(args)
        except BaseException:
            self.close()
            raise

    def start(self, args):
        self.postgres = args.postgres
        if not self.postgres:
            script = os.path.join(SOURCE, "tests", "server", "pg_cluster.sh")
            where = os.path.join(self.directory, "pg")
            self.started.append((script, where))
            self.postgres = run([script, "start", where], 120,
                                env=dict(os.environ, PG_CLUSTER_DURABLE="1")).strip().splitlines()[-1]
        where = args.nats_cluster
        if not where:
            script = os.path.join(SOURCE, "tests", "server", "nats_cluster.sh")
            where = os.path.join(self.directory, "nats")
            self.started.append((script, where))
            run([script, "start", where], 60)
        # nats_cluster.sh's files: the client URLs (rams-server --nats) and each node's pid (for the CPU reports).
        with open(os.path.join(where, "urls")) as f:
            self.nats = f.read().strip()
        self.nats_pids = []
        for k in (1, 2, 3):
            with open(os.path.join(where, f"n{k}.pid")) as f:
                self.nats_pids.append(f.read().strip())

    def close(self):
        for script, where in reversed(self.started):
            subprocess.run([script, "stop", where], capture_output=True, timeout=60)
        shutil.rmtree(self.directory, ignore_errors=True)


def parse_ingest(output):
    """rate and CPU notes of rams-server-bench ingest's table row."""
    row = next(line for line in output.splitlines() if line.startswith("| ingest |"))
    rate = float(re.search(r"\| (\d+) measurements/s", row).group(1))
    cpu = re.search(r"CPU cores over the run: (.*) \|$", row).group(1)
    return {"rate": rate, "cpu": cpu, "row": row}


def ingest_rounds(args, clusters, bench, nats):
    """Alternates one and two instances (1, 2 then 2, 1, ...), each run in a new database of the cluster."""
    runs = {1: [], 2: []}
    for round_index in range(args.rounds):
        order = (1, 2) if round_index % 2 == 0 else (2, 1)
        for instances in order:
            name = f"scale_ingest_{os.getpid()}_{round_index}_{instances}{'_nats' if nats else ''}"
            psql(clusters.postgres, f"CREATE DATABASE {name}")
            try:
                command = [bench, "ingest", "--seconds", str(args.ingest_seconds), "--database",
                           database_uri(clusters.postgres, name), "--instances", str(instances)]
                if nats:
                    command += ["--nats", clusters.nats]
                    command += ["--nats-pids", ",".join(clusters.nats_pids)]
                figures = parse_ingest(run(command, args.ingest_seconds + 120))
                figures["load"] = load_average()
                runs[instances].append(figures)
                log(f"round {round_index + 1}, {instances} instance(s){' with NATS' if nats else ''}: "
                    f"{figures['rate']:.0f} rows/s; {figures['cpu']}")
            finally:
                psql(clusters.postgres, f"DROP DATABASE IF EXISTS {name} WITH (FORCE)")
    one = statistics.median(r["rate"] for r in runs[1])
    two = statistics.median(r["rate"] for r in runs[2])
    # Per round: each round's two runs had the same machine load, so their ratio is the fairer spread.
    ratios = [b["rate"] / a["rate"] for a, b in zip(runs[1], runs[2])]
    return {"one": one, "two": two, "ratio": two / one, "round_ratios": ratios, "runs": runs}


def parse_store(output):
    values = {}
    for label, key in (("ingest through the PostgreSQL backend", "backend"), ("raw COPY", "copy"),
                       ("PostgreSQL bytes per", "pg_bytes"), ("SQLite bytes per", "sqlite_bytes"),
                       ("ingest through the SQLite backend", "sqlite_rate")):
        line = next((line for line in output.splitlines() if label in line), None)
        if line is None:
            raise RuntimeError(f"rams-store-bench printed no '{label}' row:\n{output}")
        values[key] = float(re.search(r"\| ([\d ]+(?:\.\d+)?) (?:rows/s|B)", line).group(1).replace(" ", ""))
    return values


def parse_latency(output):
    row = next(line for line in output.splitlines() if line.startswith("| live latency"))
    p50, p99 = (float(x) for x in re.search(r"p50 ([\d.]+) ms, p99 ([\d.]+) ms", row).groups())
    return {"p50": p50, "p99": p99, "row": row}


def failover(args, clusters, rounds, settle):
    results = tempfile.mkdtemp(prefix="rams-bench-scale-failover-")
    command = [PYTHON, os.path.join(SOURCE, "bench", "failover", "failover.py"), "--build-dir", args.build_dir,
               "--results-dir", results, "--rounds", str(rounds), "--devices", "2", "--settle-s", str(settle),
               "--postgres", clusters.postgres, "--nats", clusters.nats]
    try:
        run(command, 120 + rounds * 40)
        with open(os.path.join(results, "failover.json")) as f:
            return json.load(f)
    finally:
        subprocess.run(["rm", "-rf", results])


def table(figures):
    """The issue's table, measured, each figure beside its target."""
    def met(ok):
        return "met" if ok else "**missed**"
    lines = ["| figure | measured | target | |", "|---|---|---|---|"]
    store = figures.get("store")
    if store:
        ratio = store["backend"] / store["copy"]
        lines.append(f"| ingest, one instance, PostgreSQL backend, same row shape | {store['backend']:,.0f} rows/s "
                     f"vs raw COPY {store['copy']:,.0f} rows/s into the same table, same run: {ratio:.2f}x | "
                     f">= {TARGET_BACKEND_VS_COPY}x | {met(ratio >= TARGET_BACKEND_VS_COPY)} |")
    for key, label in (("ingest", "ingest, two instances on one PostgreSQL"),
                       ("ingest_nats", "ingest, two instances on one PostgreSQL, with NATS between them")):
        ingest = figures.get(key)
        if ingest:
            spread = ", ".join(f"{r:.2f}" for r in ingest["round_ratios"])
            lines.append(f"| {label} | {ingest['two']:,.0f} vs {ingest['one']:,.0f} rows/s (one instance), median "
                         f"of {len(ingest['round_ratios'])} alternated runs each: {ingest['ratio']:.2f}x "
                         f"(per round {spread}) | >= {TARGET_TWO_VS_ONE}x one instance | "
                         f"{met(ingest['ratio'] >= TARGET_TWO_VS_ONE)} |")
    latency = figures.get("latency")
    if latency:
        lines.append(f"| live latency sample -> browser across instances (gateways on A, browsers on B), 64 devices "
                     f"x 100 Hz | p50 {latency['p50']:.1f} ms, p99 {latency['p99']:.1f} ms | p99 <= "
                     f"{TARGET_LATENCY_P99_MS:.0f} ms | {met(latency['p99'] <= TARGET_LATENCY_P99_MS)} |")
    fo = figures.get("failover")
    if fo:
        streaming = fo["figures"]["streaming_s"]
        lines.append(f"| failover: kill -9 of the instance a gateway streams to, the other live on the same "
                     f"PostgreSQL | streaming to the other after median {streaming['median']:.2f} s, max "
                     f"{streaming['max']:.2f} s ({len(fo['rounds'])} rounds); {fo['rows']:,} rows stored = sent, "
                     f"none twice | <= {TARGET_FAILOVER_S:.0f} s, nothing lost | "
                     f"{met(streaming['max'] <= TARGET_FAILOVER_S)} |")
    if store:
        lines.append(f"| storage per measurement row | PostgreSQL {store['pg_bytes']:.1f} B, SQLite "
                     f"{store['sqlite_bytes']:.1f} B | printed | |")
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--build-dir", required=True)
    parser.add_argument("--results-dir")
    parser.add_argument("--rounds", type=int, default=3, help="ingest rounds, each one and two instances")
    parser.add_argument("--ingest-seconds", type=float, default=20)
    parser.add_argument("--latency-seconds", type=float, default=30)
    parser.add_argument("--failover-rounds", type=int, default=5)
    parser.add_argument("--store-rows", type=int, default=1_000_000)
    parser.add_argument("--postgres", metavar="CLUSTER_URI", help="a running cluster (the bench makes databases in it)")
    parser.add_argument("--nats-cluster", metavar="DIR", help="a running NATS cluster's directory (nats_cluster.sh)")
    parser.add_argument("--smoke", action="store_true",
                        help="figures 2 and 4 only, short, failing on loose bounds (ctest bench.scale_smoke)")
    args = parser.parse_args()
    args.build_dir = os.path.abspath(args.build_dir)
    server_bench = os.path.join(args.build_dir, "bench", "server", "rams-server-bench")
    store_bench = os.path.join(args.build_dir, "bench", "store", "rams-store-bench")
    for program in [server_bench] + ([] if args.smoke else [store_bench]):
        if not os.access(program, os.X_OK):
            sys.exit(f"bench/scale: {program} not built (ninja -C {args.build_dir} rams-server-bench rams-store-bench "
                     f"rams-server rams-gateway rams-device-sim)")
    started = time.monotonic()
    figures = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "load_at_start": load_average()}
    clusters = Clusters(args)
    try:
        if not args.smoke:
            figures["store"] = parse_store(run([store_bench, "--rows", str(args.store_rows)], 1800))
        figures["ingest"] = ingest_rounds(args, clusters, server_bench, nats=False)
        if not args.smoke:
            figures["ingest_nats"] = ingest_rounds(args, clusters, server_bench, nats=True)
            figures["latency"] = parse_latency(run([server_bench, "latency", "--seconds", str(args.latency_seconds),
                                                    "--nats", clusters.nats], args.latency_seconds + 120))
        figures["failover"] = failover(args, clusters, args.failover_rounds, 1.0 if args.smoke else 2.0)
    finally:
        clusters.close()
    figures["load_at_end"] = load_average()
    text = (f"bench/scale, {figures['date']}, load average {figures['load_at_start']} at the start, "
            f"{figures['load_at_end']} at the end, {time.monotonic() - started:.0f} s\n\n{table(figures)}\n")
    for key in ("ingest", "ingest_nats"):
        for instances, runs in figures.get(key, {}).get("runs", {}).items():
            for r in runs:
                text += f"\n{key}, {instances} instance(s), load {r['load']}: {r['rate']:,.0f} rows/s; {r['cpu']}"
    print(text, flush=True)
    if args.results_dir:
        os.makedirs(args.results_dir, exist_ok=True)
        with open(os.path.join(args.results_dir, "scale.md"), "w") as f:
            f.write(text + "\n")
        with open(os.path.join(args.results_dir, "scale.json"), "w") as f:
            json.dump(figures, f, indent=2)
    if args.smoke:
        failures = []
        if figures["ingest"]["ratio"] < SMOKE_TWO_VS_ONE:
            failures.append(f"two instances ingest {figures['ingest']['ratio']:.2f}x one instance, bound "
                            f"{SMOKE_TWO_VS_ONE}x")
        streaming = figures["failover"]["figures"]["streaming_s"]["max"]
        if streaming > SMOKE_FAILOVER_S:
            failures.append(f"failover took {streaming:.2f} s to streaming, bound {SMOKE_FAILOVER_S} s")
        if failures:
            print("FAIL: " + "; ".join(failures), flush=True)
            sys.exit(1)


main()
