"""A few of the attacks of the server hardening (server/README.md, Security) against one rams-server binary, one
line of outcome each, to compare two builds: python3 bench/server/attacks.py BUILD/server/rams-server
(FLOOD=4000 for the full million subscribed names). Talks to 127.0.0.1 and ::1 only; the server and its temporary
data directory go at the end."""
import asyncio, json, os, shutil, socket, subprocess, sys, tempfile, time, urllib.request, urllib.error
import websockets

BIN = sys.argv[1]
d = tempfile.mkdtemp(prefix="rams-attacks-")
def token(role, name):
    r = subprocess.run([BIN, "token", "add", "--role", role, "--name", name, "--data-dir", d], capture_output=True, text=True)
    return r.stdout.strip().splitlines()[0]
op, viewer = token("operator", "op"), token("viewer", "v")
gw1, gw2 = token("gateway", "gw1"), token("gateway", "gw2")
port = 0
with socket.socket() as s:
    s.bind(("127.0.0.1", 0)); port = s.getsockname()[1]
srv = subprocess.Popen([BIN, "--listen", "::", "--port", str(port), "--data-dir", d, "--web-root", d, "--log-level", "error"],
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
def rss():
    return int(next(l for l in open(f"/proc/{srv.pid}/status") if l.startswith("VmRSS")).split()[1]) // 1024
def http(method, path, body=None, tok=None, ctype="application/json", timeout=5, host="127.0.0.1"):
    req = urllib.request.Request(f"http://{host}:{port}{path}", data=body, method=method)
    if tok: req.add_header("Authorization", f"Bearer {tok}")
    if body is not None: req.add_header("Content-Type", ctype)
    try:
        with urllib.request.urlopen(req, timeout=timeout) as r: return r.status, r.read()
    except urllib.error.HTTPError as e: return e.code, e.read()
    except Exception as e: return 0, str(e).encode()
for _ in range(100):
    if http("GET", "/healthz")[0] == 200: break
    time.sleep(0.1)
out = []
def report(name, result): out.append(f"{name}: {result}"); print(out[-1], flush=True)
T0 = 1765000000000000000
def batch(dev, seq, t0, n):
    return json.dumps({"v": 1, "type": "measurement_batch", "device": dev, "seq": seq, "count": n,
                       "t_ns": [t0 + i * 1000000 for i in range(n)], "angle_rad": [0.1] * n, "sigma_rad": [0.001] * n,
                       "stationary": [1] * n, "bias_radps": [0.0] * n, "status": [0] * n})
async def gateway(gid, tok):
    ws = await websockets.connect(f"ws://127.0.0.1:{port}/ws/gateway", max_size=2**24)
    await ws.send(json.dumps({"v": 1, "type": "gateway_hello", "gateway_id": gid, "token": tok,
                              "software_version": "x", "min_version": 1, "max_version": 1}))
    reply = json.loads(await asyncio.wait_for(ws.recv(), 10))
    if reply.get("type") != "welcome":
        raise RuntimeError(f"refused: {reply.get('message')}")
    return ws
async def until(ws, pred, t=10):
    end = time.monotonic() + t
    while time.monotonic() < end:
        m = json.loads(await asyncio.wait_for(ws.recv(), end - time.monotonic()))
        if pred(m): return m
async def main():
    g1 = await gateway("gw1", gw1)
    for seq in range(1, 101):
        await g1.send(batch("DEV-1", seq, T0 + seq * 10**10, 2000))
    await until(g1, lambda m: m.get("type") == "ack" and m.get("seq") == 100, 60)
    # 1 idle sockets
    idle = [socket.create_connection(("::1", port)) for _ in range(256)]
    await asyncio.sleep(0.5)
    t = time.monotonic(); st = http("GET", "/healthz", timeout=3)[0]
    report("1a 256 idle sockets from ::1, then /healthz from 127.0.0.1", f"{st} in {1000*(time.monotonic()-t):.0f} ms")
    try:
        g2 = await asyncio.wait_for(gateway("gw2", gw2), 3); report("1b a gateway hello meanwhile", "welcomed"); await g2.close()
    except Exception as e: report("1b a gateway hello meanwhile", f"failed ({type(e).__name__})")
    for s in idle: s.close()
    await asyncio.sleep(0.5)
    s = socket.create_connection(("::1", port)); s.setblocking(False); t = time.monotonic(); closed = None
    for b in b"GET /healthz HTTP/1.1\r\nX: " + b"a" * 60:
        try:
            s.send(bytes([b]))
            if s.recv(1) == b"": closed = time.monotonic() - t; break
        except BlockingIOError: pass
        except OSError: closed = time.monotonic() - t; break
        if time.monotonic() - t > 20: break
        await asyncio.sleep(0.25)
    report("1c slowloris, one byte per 0.25 s", f"closed after {closed:.1f} s" if closed else "still open after 20 s")
    s.close()
    # 2 subscribe flood
    before = rss(); sent = 0
    try:
        async with websockets.connect(f"ws://127.0.0.1:{port}/ws/live?token={viewer}", max_size=2**24) as ws:
            for b in range(int(os.environ.get("FLOOD", "400"))):
                await ws.send(json.dumps({"v": 1, "type": "subscribe", "devices": [f"f-{b}-{i}" for i in range(256)]}))
                sent += 256
            await asyncio.sleep(1)
            during = rss()
    except Exception as e: during = rss()
    report(f"2 one /ws/live subscribes {sent} names", f"RSS {before} -> {during} MiB, {rss()} MiB after the socket closed")
    # 3 stalled CSV
    stalled = []
    for _ in range(6):
        c = socket.create_connection(("::1", port))
        c.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        c.sendall(f"GET /api/v1/devices/DEV-1/export.csv?from_ns=0&to_ns=4000000000000000000 HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer {viewer}\r\n\r\n".encode())
        stalled.append(c)
    await asyncio.sleep(1.5)
    t = time.monotonic(); st = http("GET", "/api/v1/devices", tok=viewer, timeout=15)[0]
    report("3 six stalled CSV downloads, then GET /api/v1/devices", f"{st} in {1000*(time.monotonic()-t):.0f} ms")
    for c in stalled: c.close()
    # 4 max_points
    t = time.monotonic(); st, body = http("GET", "/api/v1/devices/DEV-1/measurements?from_ns=0&to_ns=4000000000000000000&max_points=1000000", tok=viewer, timeout=60)
    report("4 max_points=1000000 (200,000 rows)", f"{st}, {len(body)} bytes, RSS {rss()} MiB")
    # 7 CRLF serial
    await g1.send(json.dumps({"v": 1, "type": "device_hello", "device": "X\r\nSet-Cookie: a=1", "firmware_version": "1",
                              "accel_chip_id": 237, "gyro_chip_id": 15, "sample_rate_hz": 1000, "output_rate_hz": 100,
                              "raw_streaming": False, "t_ns": T0}))
    await asyncio.sleep(0.5)
    listed = json.loads(http("GET", "/api/v1/devices", tok=viewer)[1])["devices"]
    report("7 device_hello with serial 'X\\r\\nSet-Cookie: a=1'", "stored" if any("\r" in x["serial"] for x in listed) else "refused")
    # 6 command_result forged by another gateway
    st, body = http("POST", "/api/v1/devices/DEV-1/commands/zero", body=b'{"timeout_ms":20000}', tok=op)
    cid = json.loads(body)["id"]
    g2 = await gateway("gw2", gw2)
    await g2.send(json.dumps({"v": 1, "type": "command_result", "id": str(cid), "device": "DEV-2", "state": "done", "code": "ok", "message": ""}))
    await asyncio.sleep(0.5)
    state = json.loads(http("GET", f"/api/v1/commands/{cid}", tok=viewer)[1])["state"]
    report("6a gw2 sends command_result for gw1's command", f"command state {state}")
    try:
        g1b = await asyncio.wait_for(gateway("gw1", gw2), 3)
        report("6b gw2's token says gateway_id gw1", "welcomed (takes over gw1)")
    except Exception as e: report("6b gw2's token says gateway_id gw1", f"refused ({e})")
    # 8 defaults
    report("8a GET /metrics without token", http("GET", "/metrics")[0])
    report("8b GET /api/v1/devices without token", http("GET", "/api/v1/devices")[0])
    report("8c PATCH ?token= text/plain", http("PATCH", f"/api/v1/devices/DEV-1?token={op}", body=b'{"name":"x"}', ctype="text/plain")[0])
    report("8d POST test start_ns INT64_MAX", http("POST", "/api/v1/tests", body=json.dumps({"name": "t", "start_ns": 2**63 - 1}).encode(), tok=op)[0])
    c = socket.create_connection(("127.0.0.1", port))
    c.sendall(f"GET /ws/live?token={viewer} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\nOrigin: http://evil.example\r\n\r\n".encode())
    c.settimeout(3); report("8e /ws/live with Origin http://evil.example", c.recv(100).split(b"\r\n")[0].decode()); c.close()
    c = socket.create_connection(("127.0.0.1", port))
    c.sendall(b"GET /healthz HTTP/1.1\r\nHost: attacker.example\r\nConnection: close\r\n\r\n")
    c.settimeout(3); report("8f GET /healthz with Host attacker.example (bound to ::)", c.recv(100).split(b"\r\n")[0].decode()); c.close()
    report("final RSS", f"{rss()} MiB")
try:
    asyncio.run(asyncio.wait_for(main(), 240))
finally:
    srv.terminate()
    srv.wait(20)
    shutil.rmtree(d, ignore_errors=True)
