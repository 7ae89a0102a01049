"""Hostile input against a running server while a device streams through a gateway: malformed and oversized
WebSocket messages (gateway and live endpoints), wrong tokens, bad HTTP paths, parameters and huge bodies, and a
live client that subscribes to everything and never reads; then floods (idle sockets, slowloris, a million
subscribed names, stalled CSV downloads, huge queries) from another address (::1; the honest clients use
127.0.0.1). The server must answer each with a clear error, keep serving (healthz stays fast, the device's rows
arrive exactly), and its RSS must stay bounded."""
import asyncio
import json
import socket
import time

import websockets

from floods import idle_sockets, slow_reader, slowloris, stalled_downloads, subscribe_flood
from harness import System, TestFailure, check, log, main, wait_until

SERIAL = "RAMS-E2E-BAD"
MAX_MESSAGE = 65536


async def expect_closed(uri, messages, what, error_answer_enough=False):
    """Sends messages on a WebSocket; the server must close the connection (or reject the handshake), or, with
    error_answer_enough, at least answer with an `error` message naming the problem."""
    try:
        async with websockets.connect(uri, max_size=2**24, open_timeout=10, close_timeout=5) as ws:
            for message in messages:
                await ws.send(message)
            while True:
                answer = json.loads(await asyncio.wait_for(ws.recv(), 10))
                if error_answer_enough and answer.get("type") == "error":
                    log(f"{what}: answered error {answer.get('code')}: {answer.get('message')}")
                    return
    except websockets.ConnectionClosed as closed:
        log(f"{what}: closed ({closed.rcvd.code if closed.rcvd else 'no close frame'})")
        return
    except websockets.InvalidStatusCode as refused:
        log(f"{what}: handshake refused with HTTP {refused.status_code}")
        return
    except asyncio.TimeoutError:
        raise TestFailure(f"{what}: the server neither answered nor closed within 10 s")


def raw_http(port, data, timeout=10):
    """Writes raw bytes, returns what the server answered before closing (or b'' on reset)."""
    with socket.create_connection(("127.0.0.1", port), timeout=timeout) as sock:
        try:
            sock.sendall(data)
        except (BrokenPipeError, ConnectionResetError):
            pass
        chunks = []
        try:
            while True:
                chunk = sock.recv(65536)
                if not chunk:
                    break
                chunks.append(chunk)
        except (ConnectionResetError, socket.timeout):
            pass
        return b"".join(chunks)


async def test():
    async with System("bad-input") as s:
        # On :: as well, so that the floods can come from ::1 and the per-address cap tell them apart.
        await s.start_server(["--max-message-bytes", str(MAX_MESSAGE), "--max-body-bytes", "65536",
                              "--live-max-rate", "1000", "--live-queue", "64", "--listen", "::"])
        port = s.server_port
        sim = s.start_sim(SERIAL)
        gateway = await s.start_gateway("gw-bad", [SERIAL])
        await wait_until("first rows", 30, lambda: s.stored_count(SERIAL) > 0, interval=0.3)
        # 1000 samples/s instead of 100: more for the slow readers to not read
        status, body = s.http("POST", f"/api/v1/devices/{SERIAL}/commands/set_config",
                              body={"args": {"output_rate_hz": 1000}}, token=s.operator)
        check(status == 202, f"set_config -> {status} {body!r}")
        stop_slow = asyncio.Event()
        slow = [asyncio.create_task(slow_reader(port, s.viewer, stop_slow)) for _ in range(4)]
        await asyncio.sleep(1)
        rss_start = s.server.rss_kib()

        gw = f"ws://127.0.0.1:{port}/ws/gateway"
        hello = {"v": 1, "type": "gateway_hello", "gateway_id": "intruder", "software_version": "e2e",
                 "min_version": 1, "max_version": 1}
        for round_number in range(3):
            await expect_closed(gw, ["{not json"], "gateway: malformed JSON")
            await expect_closed(gw, [json.dumps({**hello, "token": "rams_" + "0" * 64})], "gateway: wrong token")
            await expect_closed(gw, [json.dumps({**hello, "token": s.operator})], "gateway: operator token")
            await expect_closed(gw, [json.dumps({"v": 1, "type": "measurement_batch", "device": SERIAL, "seq": 1})],
                                "gateway: batch before hello")
            await expect_closed(gw, ["x" * (MAX_MESSAGE * 4)], "gateway: oversized message")
            await expect_closed(gw, [b"\x00\xff" * 100], "gateway: binary garbage", error_answer_enough=True)
            await expect_closed(f"ws://127.0.0.1:{port}/ws/live?token=wrong", [], "live: wrong token")
            await expect_closed(f"ws://127.0.0.1:{port}/ws/live?token={s.viewer}", ["y" * (MAX_MESSAGE * 4)],
                                "live: oversized message")

            def status_of(method, path, body=None, token=s.operator, headers=None):
                return s.http(method, path, body=body, token=token, headers=headers)[0]

            check(status_of("GET", "/api/v1/devices", token="rams_wrong") == 401, "REST wrong token is not 401")
            check(status_of("POST", f"/api/v1/devices/{SERIAL}/commands/zero", body={}, token=s.viewer) == 403,
                  "viewer may send commands")
            check(status_of("GET", "/api/v1/nothing-here") == 404, "unknown API path is not 404")
            check(status_of("GET", "/api/v1/devices/NO-SUCH-DEVICE") == 404, "unknown device is not 404")
            check(status_of("GET", "/%2e%2e/%2e%2e/etc/passwd") in (400, 403, 404), "path traversal not refused")
            check(status_of("GET", "/../../etc/passwd") in (400, 403, 404), "path traversal not refused")
            for query in ("from_ns=abc", "max_points=-1", "to_ns=1e999", "max_points=99999999999999999999",
                          "from_ns=5&to_ns=1"):
                code = status_of("GET", f"/api/v1/devices/{SERIAL}/measurements?{query}")
                check(code == 400, f"measurements?{query} -> {code}, expected 400")
            check(status_of("POST", f"/api/v1/devices/{SERIAL}/commands/no_such_kind", body={}) in (400, 404),
                  "unknown command kind accepted")
            check(status_of("PATCH", f"/api/v1/devices/{SERIAL}", body=b"{\"name\": ") == 400, "broken JSON not 400")
            check(status_of("PATCH", f"/api/v1/devices/{SERIAL}", body={"name": "n" * 1000}) == 400,
                  "over-long name not 400")
            huge = await asyncio.to_thread(raw_http, port, (
                f"POST /api/v1/tests HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer {s.operator}\r\n"
                f"Content-Type: application/json\r\nContent-Length: {8 * 1024 * 1024}\r\n\r\n").encode()
                + b"[" * (1024 * 1024))
            check(huge.startswith(b"HTTP/1.1 413"), f"8 MiB body answered {huge[:60]!r}, expected 413")
            garbage = await asyncio.to_thread(raw_http, port, b"\x16\x03\x01\x00\xa5garbage\r\n\r\n")
            check(garbage == b"" or garbage.startswith(b"HTTP/1.1 400"), f"garbage request answered {garbage[:60]!r}")
            long_header = await asyncio.to_thread(raw_http, port, b"GET / HTTP/1.1\r\nX: " + b"a" * 200000 + b"\r\n\r\n")
            check(long_header == b"" or long_header[:12] in (b"HTTP/1.1 400", b"HTTP/1.1 413", b"HTTP/1.1 431"),
                  f"200 kB header answered {long_header[:60]!r}")
            started = time.monotonic()
            check(status_of("GET", "/healthz", token=None) == 200, "healthz failed during the attack")
            check(time.monotonic() - started < 2, "healthz took more than 2 s during the attack")
            log(f"round {round_number + 1}: server RSS {s.server.rss_kib()} KiB")

        # Floods from ::1, each bounded to seconds, while the device keeps streaming from 127.0.0.1.
        def healthz_ms():
            started = time.monotonic()
            check(status_of("GET", "/healthz", token=None) == 200, "healthz failed during a flood")
            return (time.monotonic() - started) * 1000

        idle = await idle_sockets(port, 300)
        check(len(idle) == 300, f"only {len(idle)} of 300 idle sockets connected")
        await asyncio.sleep(0.5)
        ms = healthz_ms()
        check(ms < 2000, f"healthz took {ms:.0f} ms behind 300 idle sockets")
        check(status_of("GET", "/api/v1/devices", token=s.viewer) == 200, "REST refused behind 300 idle sockets")
        log(f"flood: 300 idle sockets from ::1, healthz {ms:.0f} ms")
        for sock in idle:
            sock.close()
        await asyncio.sleep(0.5)
        closes = await asyncio.gather(*(slowloris(port, 15) for _ in range(10)))
        check(max(closes) < 8, f"slowloris connections held for {max(closes):.1f} s")
        check(min(closes) > 3, f"slowloris closed after {min(closes):.1f} s: refused, not timed out")
        log(f"flood: 10 slowloris clients closed after {min(closes):.1f}-{max(closes):.1f} s")

        def subscribed_names():
            _, text = s.http("GET", "/metrics", token=s.viewer)
            return next(float(l.split()[1]) for l in text.decode().splitlines() if l.startswith("rams_subscribed_names "))

        held = [0]

        async def count_held():
            held[0] = subscribed_names()

        # 40 x 256 distinct names, ten times the cap, bounded in time (this build takes ~75 ms per refused subscribe
        # under load; a million names once cost 226 MB, bench/server/attacks.py FLOOD=4000 sends them)
        names, cut = await subscribe_flood(port, s.viewer, 40, while_open=count_held)
        if cut:
            log(f"flood: the subscriber was cut after {names} names ({cut})")
        held = held[0]
        check(held <= 1024, f"{held:.0f} names subscribed after a flood of {names}")
        log(f"flood: {names} subscribed names sent, {held:.0f} held, {subscribed_names():.0f} after the socket closed")

        stalled = await stalled_downloads(port, s.viewer, SERIAL, 6)
        check(len(stalled) == 6, f"only {len(stalled)} of 6 stalled downloads connected")
        await asyncio.sleep(1)
        started = time.monotonic()
        check(status_of("GET", "/api/v1/devices", token=s.viewer) == 200, "REST refused behind stalled downloads")
        ms = (time.monotonic() - started) * 1000
        check(ms < 2000, f"REST took {ms:.0f} ms behind 6 stalled downloads")
        log(f"flood: 6 stalled CSV downloads, REST {ms:.0f} ms")
        codes = await asyncio.gather(*(asyncio.to_thread(status_of, "GET",
                                      f"/api/v1/devices/{SERIAL}/measurements?from_ns=0&max_points=1000000")
                                      for _ in range(4)))
        check(all(code == 400 for code in codes), f"max_points=1000000 answered {codes}")
        for sock in stalled:
            sock.close()

        # Meanwhile a normal browser still gets fresh live data. (The slow readers' data first fills the loopback
        # socket buffers, about 4 MiB each, before the server's per-browser queue has to drop: more than this
        # test's time at this rate; server/tests cover the drop path.)
        async with websockets.connect(f"ws://127.0.0.1:{port}/ws/live?token={s.viewer}") as ws:
            await ws.send(json.dumps({"v": 1, "type": "subscribe", "devices": [SERIAL]}))
            deadline = time.monotonic() + 10
            while True:
                check(time.monotonic() < deadline, "a normal browser got no live data within 10 s")
                message = json.loads(await asyncio.wait_for(ws.recv(), 10))
                if message.get("type") == "live" and message["batches"]:
                    age_ms = (time.time_ns() - message["batches"][-1]["t_ns"][-1]) / 1e6
                    check(age_ms < 2000, f"live data {age_ms:.0f} ms old during the attack")
                    log(f"normal browser: live data {age_ms:.0f} ms old")
                    break
        status, metrics = s.http("GET", "/metrics", token=s.viewer)
        queued = [l for l in metrics.decode().splitlines() if l.startswith(("rams_live_queued_bytes", "rams_live_dropped"))]
        log(f"server metrics: {queued}")
        rss_end = s.server.rss_kib()
        log(f"server RSS {rss_start} KiB at the start, {rss_end} KiB after the attack")
        check(rss_end - rss_start < 64 * 1024, f"server RSS grew by {rss_end - rss_start} KiB")
        check(s.server.running(), "server died")
        stop_slow.set()
        await asyncio.gather(*slow, return_exceptions=True)

        summary = await s.stop_sim(sim)
        await s.wait_stored(SERIAL, summary["measurement_samples_sent"])
        log(f"{SERIAL}: all {summary['measurement_samples_sent']} samples stored despite the attack")
        check(await gateway.stop() == 0, "gateway exit status")
        check(await s.server.stop() == 0, "server exit status")


main(test)
