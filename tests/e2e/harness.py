"""Real RAMS processes on loopback for the end-to-end tests: rams-server, rams-gateway, rams-device-sim, and a
TCP proxy between gateway and server that a test can cut. Everything lives in a temporary directory; every
wait has a deadline; every process is killed when the test ends, also on failure.
Over 400 lines: one System and the process wrappers every e2e test shares.

Binaries come from the environment (set by tests/e2e/CMakeLists.txt): RAMS_SERVER, RAMS_GATEWAY, RAMS_DEVICE_SIM.
"""
import asyncio
import csv
import io
import json
import os
import shutil
import signal
import socket
import ssl
import subprocess
import sys
import tempfile
import time
import traceback
import urllib.error
import urllib.request


# The ci preset's programs run under AddressSanitizer, whose quarantine keeps up to 256 MiB of freed memory
# resident by design: a smaller one lets the RSS bounds measure the programs, not the sanitizer.
CHILD_ENVIRONMENT = dict(os.environ)
# A PostgreSQL cluster of the tests' own (tests/server/pg_cluster.sh): when given, each System stores in a new
# database there (rams-server --database URI) instead of SQLite in its data directory.
PG_URI = os.environ.get("RAMS_E2E_PG_URI")
PG_BIN = os.environ.get("PG_BIN", "/usr/lib/postgresql/15/bin")
CHILD_ENVIRONMENT.setdefault("ASAN_OPTIONS", "quarantine_size_mb=16")


class TestFailure(Exception):
    pass


class TestSkipped(Exception):
    pass


def skip(reason):
    """Ends the test as skipped (exit status 77, ctest SKIP_RETURN_CODE): never a silent pass."""
    raise TestSkipped(reason)


def check(condition, message):
    if not condition:
        raise TestFailure(message)


def log(message):
    print(f"[{time.strftime('%H:%M:%S')}] {message}", flush=True)


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


async def wait_until(what, timeout, predicate, interval=0.1):
    """Polls predicate (sync or async) until it returns a true value, which is returned."""
    deadline = time.monotonic() + timeout
    last_error = None
    while time.monotonic() < deadline:
        try:
            value = predicate()
            if asyncio.iscoroutine(value):
                value = await value
            if value:
                return value
        except (OSError, urllib.error.URLError, ValueError, KeyError) as error:
            last_error = error
        await asyncio.sleep(interval)
    raise TestFailure(f"timed out after {timeout} s waiting for {what}" + (f" (last error: {last_error})" if last_error else ""))


class Process:
    """One child process; stdout and stderr go to files in the test directory."""

    def __init__(self, name, args, directory, env=None):
        self.name = name
        self.args = [str(a) for a in args]
        self.stdout_path = os.path.join(directory, f"{name}.out")
        self.stderr_path = os.path.join(directory, f"{name}.log")
        self.env = env
        self.popen = None
        self.returncode = None

    def start(self):
        self.returncode = None
        with open(self.stdout_path, "ab") as out, open(self.stderr_path, "ab") as err:
            self.popen = subprocess.Popen(self.args, stdout=out, stderr=err, stdin=subprocess.DEVNULL,
                                          env=self.env, start_new_session=True)
        log(f"started {self.name} (pid {self.popen.pid}): {' '.join(self.args)}")
        return self

    @property
    def pid(self):
        return self.popen.pid

    def running(self):
        return self.popen is not None and self.popen.poll() is None

    def stdout(self):
        with open(self.stdout_path, errors="replace") as f:
            return f.read()

    def stderr_tail(self, lines=30):
        try:
            with open(self.stderr_path, errors="replace") as f:
                return "".join(f.readlines()[-lines:])
        except OSError:
            return ""

    def signal(self, sig):
        if self.running():
            self.popen.send_signal(sig)

    async def stop(self, timeout=20):
        """SIGTERM, wait; SIGKILL (and fail) if it does not stop in time. Returns the exit status."""
        if self.popen is None:
            return None
        if self.running():
            self.popen.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + timeout
        while self.running() and time.monotonic() < deadline:
            await asyncio.sleep(0.05)
        if self.running():
            self.popen.kill()
            self.popen.wait()
            raise TestFailure(f"{self.name} did not stop within {timeout} s of SIGTERM")
        self.returncode = self.popen.wait()
        log(f"{self.name} exited with status {self.returncode}")
        return self.returncode

    def kill9(self):
        if self.running():
            self.popen.kill()
            self.popen.wait()
            log(f"kill -9 {self.name}")

    def sanitized(self):
        """True when the program runs under AddressSanitizer (its shadow memory and quarantine inflate RSS)."""
        with open(f"/proc/{self.pid}/maps") as f:
            return any("libasan" in line for line in f)

    def rss_kib(self):
        with open(f"/proc/{self.pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
        raise TestFailure(f"no VmRSS for {self.name}")


class Proxy:
    """TCP proxy 127.0.0.1:port -> target, in this process's event loop. cut() stops forwarding: open
    connections are held silent (like a dead radio link: no FIN, no RST) and new ones are accepted and held too;
    restore() drops the held connections and forwards again."""

    def __init__(self):
        self.target_port = None
        self.port = None
        self.cut_now = False
        self.connections = set()
        self.server = None

    async def start(self):
        self.server = await asyncio.start_server(self._serve, "127.0.0.1", 0)
        self.port = self.server.sockets[0].getsockname()[1]
        return self

    async def _serve(self, reader, writer):
        task = asyncio.current_task()
        self.connections.add(task)
        upstream_writer = None
        try:
            while self.cut_now or self.target_port is None:
                await asyncio.sleep(3600)
            up_reader, upstream_writer = await asyncio.open_connection("127.0.0.1", self.target_port)

            async def pump(source, sink):
                while True:
                    data = await source.read(65536)
                    if not data:
                        break
                    while self.cut_now:
                        await asyncio.sleep(3600)
                    sink.write(data)
                    await sink.drain()
                sink.close()

            await asyncio.gather(pump(reader, upstream_writer), pump(up_reader, writer))
        except (OSError, asyncio.CancelledError):
            pass
        finally:
            self.connections.discard(task)
            writer.close()
            if upstream_writer:
                upstream_writer.close()

    def cut(self):
        self.cut_now = True

    def restore(self):
        self.cut_now = False
        for task in list(self.connections):
            task.cancel()

    async def close(self):
        self.server.close()
        self.restore()


class System:
    """A test's processes and helpers. Use as `async with System("name") as s:`."""

    def __init__(self, name, tls=False):
        """tls: the server serves HTTPS/wss with a certificate from a throwaway CA; the gateway, REST and live
        helpers connect through TLS and verify it."""
        self.name = name
        self.tls = tls
        self.client_tls = None
        self.binaries = {key: os.environ[key] for key in ("RAMS_SERVER", "RAMS_GATEWAY", "RAMS_DEVICE_SIM")}
        self.directory = tempfile.mkdtemp(prefix=f"rams-e2e-{name}-")
        self.database = None
        if PG_URI:
            name_in_cluster = f"e2e_{os.getpid()}_{time.monotonic_ns()}"
            created = subprocess.run([os.path.join(PG_BIN, "psql"), PG_URI, "-qc", f"CREATE DATABASE {name_in_cluster}"],
                                     capture_output=True, text=True, timeout=60)
            check(created.returncode == 0, f"CREATE DATABASE failed: {created.stderr}")
            head, _, query = PG_URI.partition("?")
            self.database = head[: head.rindex("/") + 1] + name_in_cluster + ("?" + query if query else "")
        self.processes = []
        self.proxy = None
        self.server = None
        self.server_port = None
        self.sims = {}

    async def __aenter__(self):
        log(f"test {self.name} in {self.directory}")
        if self.tls:
            self.make_certificates()
        return self

    def make_certificates(self):
        """A CA and a server certificate for 127.0.0.1/localhost, made with openssl in the test directory."""
        def openssl(*args):
            result = subprocess.run(["openssl", *args], capture_output=True, text=True, timeout=60)
            check(result.returncode == 0, f"openssl {args[0]} failed: {result.stderr}")
        ca_key, self.ca_cert = self.path("ca.key"), self.path("ca.crt")
        self.server_key, self.server_cert = self.path("server.key"), self.path("server.crt")
        openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "2", "-subj", "/CN=RAMS e2e CA",
                "-addext", "basicConstraints=critical,CA:TRUE", "-addext", "keyUsage=critical,keyCertSign",
                "-keyout", ca_key, "-out", self.ca_cert)
        openssl("req", "-newkey", "rsa:2048", "-nodes", "-subj", "/CN=127.0.0.1", "-keyout", self.server_key,
                "-out", self.path("server.csr"))
        with open(self.path("server.ext"), "w") as f:
            f.write("subjectAltName=IP:127.0.0.1,DNS:localhost\nextendedKeyUsage=serverAuth\n")
        openssl("x509", "-req", "-in", self.path("server.csr"), "-CA", self.ca_cert, "-CAkey", ca_key,
                "-CAcreateserial", "-days", "2", "-extfile", self.path("server.ext"), "-out", self.server_cert)
        self.client_tls = ssl.create_default_context(cafile=self.ca_cert)

    def url(self, scheme, path, port=None):
        """http/ws URL of the server (https/wss when the system runs TLS)."""
        secure = {"http": "https", "ws": "wss"}[scheme] if self.tls else scheme
        return f"{secure}://127.0.0.1:{port or self.server_port}{path}"

    async def __aexit__(self, kind, value, tb):
        for process in reversed(self.processes):
            if process.running():
                process.popen.kill()
                process.popen.wait()
        if self.proxy:
            await self.proxy.close()
        if kind is None or issubclass(kind, TestSkipped):
            shutil.rmtree(self.directory, ignore_errors=True)
        else:
            for process in self.processes:
                tail = process.stderr_tail()
                if tail:
                    print(f"--- last lines of {process.name}'s log ({process.stderr_path}):\n{tail}", flush=True)
            print(f"(test directory kept: {self.directory})", flush=True)
        return False

    def path(self, *parts):
        return os.path.join(self.directory, *parts)

    def add(self, name, args):
        process = Process(name, args, self.directory, env=CHILD_ENVIRONMENT)
        self.processes.append(process)
        return process

    # --- server ---
    def server_args(self, extra=(), port=0):
        tls = ["--tls-cert", self.server_cert, "--tls-key", self.server_key] if self.tls else []
        database = ["--database", self.database] if self.database else []
        return [self.binaries["RAMS_SERVER"], "--listen", "127.0.0.1", "--port", port, "--data-dir", self.path("server"),
                "--web-root", self.path("no-web"), "--io-threads", "2", "--reader-threads", "2", *database, *tls, *extra]

    def token(self, role, name):
        where = ["--db", self.database] if self.database else ["--data-dir", self.path("server")]
        result = subprocess.run([self.binaries["RAMS_SERVER"], "token", "add", "--role", role, "--name", name, *where],
                                capture_output=True, text=True, timeout=60)
        check(result.returncode == 0, f"token add failed: {result.stderr}")
        return result.stdout.strip().splitlines()[0]

    async def start_server(self, extra=(), name="server", port=0):
        """Starts (or restarts) the server process `name` on the test's database; another name is another process
        on the same data directory (a standby, see fail_over). The REST helpers talk to the one started last."""
        os.makedirs(self.path("server"), exist_ok=True)
        if not hasattr(self, "operator"):
            self.operator = self.token("operator", "e2e-operator")
            self.viewer = self.token("viewer", "e2e-viewer")
            self.gateway_tokens = {}
        existing = next((p for p in self.processes if p.name == name), None)
        self.server = existing or self.add(name, self.server_args(extra, port))
        # a restart appends to the same stdout file: look only at what this start printed
        offset = os.path.getsize(self.server.stdout_path) if os.path.exists(self.server.stdout_path) else 0
        self.server.start()

        def listening():
            with open(self.server.stdout_path) as f:
                f.seek(offset)
                for line in f:
                    if line.startswith("rams-server listening on"):
                        return int(line.rsplit(":", 1)[1])
            check(self.server.running(), f"server exited: {self.server.stderr_tail()}")
            return None

        self.server_port = await wait_until("the server to listen", 60, listening)
        if self.proxy:
            self.proxy.target_port = self.server_port
        log(f"server on 127.0.0.1:{self.server_port}")

    # --- gateway ---
    def gateway_token_file(self, gateway_id):
        """The token file of a gateway id (a gateway token speaks for the id it is named after), made on first use."""
        path = self.path(f"{gateway_id}.token")
        if gateway_id not in self.gateway_tokens:
            self.gateway_tokens[gateway_id] = self.token("gateway", gateway_id)
            with open(path, "w") as f:
                f.write(self.gateway_tokens[gateway_id] + "\n")
        return path

    async def fail_over(self, gateway, standby, standby_port, poll=0.02):
        """kill -9 of the server `gateway` streams to, then `standby` started at once on the same database at
        standby_port (one of the gateway's --server URLs). Returns the seconds from the kill to: the standby
        listening, the gateway connected to it, the standby's first ack (the gateway streams to it again)."""
        killed = self.server
        urls = self.gateway_status(gateway)["uplink"]["servers"]
        check(self.server.running() and any(f":{self.server_port}/" in url for url in urls),
              f"the gateway's servers {urls} do not include the running one ({self.server_port})")
        start = time.monotonic()
        killed.kill9()
        await self.start_server(name=standby, port=standby_port)
        listening = time.monotonic() - start
        # Streaming: the standby committed a batch (it counts from zero at its start; one gateway in these tests).
        connected, streaming = await self.wait_streaming_to(gateway, standby_port, 0, start, poll)
        log(f"fail-over to {standby}: listening {listening:.2f} s, gateway connected {connected:.2f} s, "
            f"streaming {streaming:.2f} s after the kill -9")
        return {"listening_s": listening, "connected_s": connected, "streaming_s": streaming}

    async def wait_streaming_to(self, gateway, port, batches_before, start, poll=0.02):
        """Waits until `gateway` is connected to the server on port, then until that server's
        rams_ingest_batches_total exceeds batches_before (it committed a batch of the gateway). Returns the seconds
        from `start` (time.monotonic()) to each."""
        target = self.url("ws", "/ws/gateway", port=port)

        def uplink():
            status = self.gateway_status(gateway)["uplink"]
            return status if status["url"] == target and status["state"] == "connected" else None

        await wait_until(f"{gateway.name} to connect to {target}", 30, uplink, interval=poll)
        connected = time.monotonic() - start
        await wait_until(f"{gateway.name} to stream to {target}", 30,
                         lambda: self.server_metric("rams_ingest_batches_total", port=port) > batches_before,
                         interval=poll)
        return connected, time.monotonic() - start

    async def start_gateway(self, name, devices, extra=(), servers=None):
        """servers: the --server list (default: the server, through the proxy a test can cut)."""
        if servers is None and self.proxy is None:
            self.proxy = await Proxy().start()
            self.proxy.target_port = self.server_port
        status_port = free_port()
        tls = ["--ca_file", self.ca_cert] if self.tls else []
        server = ",".join(servers) if servers else self.url("ws", "/ws/gateway", port=self.proxy.port)
        args = [self.binaries["RAMS_GATEWAY"], "--gateway_id", name, "--server",
                server, *tls, "--token_file", self.gateway_token_file(name),
                "--outbox", self.path(f"{name}.outbox.sqlite"), "--outbox_sync", "normal",
                "--status_listen", f"127.0.0.1:{status_port}", "--reconnect_min", "100", "--reconnect_max", "1000",
                "--idle_timeout", "4000", "--ack_timeout", "5000", "--device_retry_max", "500", *extra]
        for device in devices:
            args += ["--device", self.path("dev", device)]
        existing = next((p for p in self.processes if p.name == name), None)
        process = existing or self.add(name, args)
        process.status_port = status_port
        process.args = args
        process.start()
        await wait_until(f"{name} /status", 30, lambda: self.gateway_status(process))
        return process

    def gateway_status(self, gateway):
        with urllib.request.urlopen(f"http://127.0.0.1:{gateway.status_port}/status", timeout=5) as response:
            return json.load(response)

    # --- device simulator ---
    def start_sim(self, serial, extra=(), seed=1, speed=1):
        os.makedirs(self.path("dev"), exist_ok=True)
        args = [self.binaries["RAMS_DEVICE_SIM"], "--serial", serial, "--seed", seed, "--speed", speed,
                "--pty-link", self.path("dev", serial), "--settings", self.path("dev", f"{serial}.settings"), *extra]
        name = f"sim-{serial}"
        boots = self.sims.setdefault(serial, [])
        process = self.add(f"{name}-{len(boots)}", args)
        boots.append(process)
        return process.start()

    async def stop_sim(self, process):
        """Clean stop; returns the summary line's fields as ints/floats."""
        status = await process.stop(timeout=20)
        check(status == 0, f"{process.name} exited with {status}: {process.stderr_tail()}")
        for line in process.stdout().splitlines():
            if line.startswith("summary "):
                fields = dict(item.split("=", 1) for item in line.split()[1:])
                return {k: (float(v) if "." in v else int(v)) for k, v in fields.items()}
        raise TestFailure(f"{process.name} printed no summary line: {process.stdout()!r}")

    # --- REST ---
    def http(self, method, path, body=None, token=None, headers=None, timeout=30, port=None):
        """Returns (status, bytes). Never raises for HTTP error statuses."""
        url = self.url("http", path, port=port)
        data = body if isinstance(body, (bytes, type(None))) else json.dumps(body).encode()
        request = urllib.request.Request(url, data=data, method=method)
        if token:
            request.add_header("Authorization", f"Bearer {token}")
        if data is not None:
            request.add_header("Content-Type", "application/json")
        for key, value in (headers or {}).items():
            request.add_header(key, value)
        try:
            with urllib.request.urlopen(request, timeout=timeout, context=self.client_tls) as response:
                return response.status, response.read()
        except urllib.error.HTTPError as error:
            return error.code, error.read()

    def get_json(self, path, token=None):
        status, body = self.http("GET", path, token=token or self.operator)
        check(status == 200, f"GET {path} -> {status} {body[:300]!r}")
        return json.loads(body)

    def stored_rows(self, serial):
        """Every stored measurement of a device, from the REST CSV export: list of dict rows."""
        status, body = self.http("GET", f"/api/v1/devices/{serial}/export.csv?from_ns=0&to_ns=4611686018427387903",
                                 token=self.operator, timeout=60)
        if status == 404:
            return []
        check(status == 200, f"export.csv of {serial} -> {status} {body[:300]!r}")
        return list(csv.DictReader(io.StringIO(body.decode())))

    def stored_count(self, serial):
        return len(self.stored_rows(serial))

    async def wait_stored(self, serial, expected, timeout=60):
        """Waits until the server holds exactly `expected` rows of the device and still does 1.5 s later."""
        seen = [None]

        def done():
            seen[0] = self.stored_count(serial)
            check(seen[0] <= expected, f"{serial}: server stored {seen[0]} rows, more than the {expected} sent")
            return seen[0] == expected

        try:
            await wait_until(f"{expected} rows of {serial}", timeout, done, interval=0.5)
        except TestFailure as failure:
            if seen[0] is None:
                raise
            raise TestFailure(f"{serial}: server holds {seen[0]} rows, expected exactly {expected} ({failure}); "
                              f"gateways: {self.gateway_view(serial)}; server: {self.server_ingest_metrics()}")
        await asyncio.sleep(1.5)
        again = self.stored_count(serial)
        check(again == expected, f"{serial}: {again} rows 1.5 s after reaching {expected}")
        return expected

    def server_metric(self, name, port=None):
        """The value of one metric of the server's /metrics (the first series of it); port: another instance's."""
        status, body = self.http("GET", "/metrics", token=self.viewer, timeout=5, port=port)
        check(status == 200, f"/metrics -> {status}")
        for line in body.decode().splitlines():
            if line.startswith(name + " ") or line.startswith(name + "{"):
                return float(line.rsplit(" ", 1)[1])
        raise TestFailure(f"no metric {name}")

    def server_ingest_metrics(self):
        try:
            status, body = self.http("GET", "/metrics", token=self.viewer, timeout=5)
            return [l for l in body.decode().splitlines() if l.startswith(("rams_ingest", "rams_writer_failed"))]
        except OSError as error:
            return str(error)

    def gateway_view(self, serial):
        """What each running gateway says about a device (for failure messages)."""
        views = []
        for process in self.processes:
            if getattr(process, "status_port", None) and process.running():
                try:
                    status = self.gateway_status(process)
                    device = [d for d in status["devices"] if d["serial"] == serial]
                    views.append({"gateway": process.name, "outbox": status["outbox"], "uplink": status["uplink"],
                                  "device": device})
                except (OSError, ValueError) as error:
                    views.append({"gateway": process.name, "error": str(error)})
        return views

    def check_rows_unique_and_ordered(self, serial, rows):
        times = [int(r["t_ns"]) for r in rows]
        check(all(a < b for a, b in zip(times, times[1:])), f"{serial}: stored t_ns not strictly increasing")


def main(test):
    """Runs `async def test()` with a hard timeout from E2E_TIMEOUT (s); exit status 0 pass, 1 fail, 77 skip."""
    timeout = float(os.environ.get("E2E_TIMEOUT", "170"))
    try:
        asyncio.run(asyncio.wait_for(test(), timeout))
    except TestFailure as failure:
        print(f"FAIL: {failure}", flush=True)
        sys.exit(1)
    except TestSkipped as skipped:
        print(f"SKIPPED: {skipped}", flush=True)
        sys.exit(77)
    except asyncio.TimeoutError:
        traceback.print_exc()
        print(f"FAIL: the test took longer than {timeout} s", flush=True)
        sys.exit(1)
    print("PASS", flush=True)
