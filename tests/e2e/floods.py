"""The floods of an attacker on the same network, as coroutines that the e2e tests (bad_input, soak) run against a
live server. They connect from ::1 while the honest gateways and browsers use 127.0.0.1, so the server's
per-address cap can tell them apart."""
import asyncio
import json
import socket
import time

import websockets

from harness import check


def connect_attacker(port):
    return socket.create_connection(("::1", port), timeout=5)


async def slowloris(port, stop_after_s):
    """One header byte every 0.5 s: returns the seconds until the server closed the connection."""
    sock = await asyncio.to_thread(connect_attacker, port)
    sock.setblocking(False)
    started = time.monotonic()
    try:
        for byte in b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: " + b"a" * 100:
            try:
                sock.send(bytes([byte]))
                if sock.recv(1) == b"":
                    break
            except BlockingIOError:
                pass
            except (BrokenPipeError, ConnectionResetError):
                break
            if time.monotonic() - started > stop_after_s:
                break
            await asyncio.sleep(0.5)
        return time.monotonic() - started
    finally:
        sock.close()


async def slow_reader(port, token, stop, host="127.0.0.1"):
    """Subscribes to everything and never reads: the server must bound what it queues for this client."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # before connect: a small TCP window
    sock.setblocking(False)
    await asyncio.get_running_loop().sock_connect(sock, (host, port))
    reader, writer = await asyncio.open_connection(sock=sock)
    key = "dGhlIHNhbXBsZSBub25jZQ=="
    writer.write((f"GET /ws/live?token={token} HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\n"
                  f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n").encode())
    response = await asyncio.wait_for(reader.readuntil(b"\r\n\r\n"), 10)
    check(response.startswith(b"HTTP/1.1 101"), f"slow reader handshake: {response[:80]!r}")
    payload = json.dumps({"v": 1, "type": "subscribe", "devices": ["*"], "max_rate_hz": 1000}).encode()
    mask = b"\x01\x02\x03\x04"
    frame = bytes([0x81, 0x80 | len(payload)]) + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
    writer.write(frame)
    await writer.drain()
    await stop.wait()
    writer.close()


async def idle_sockets(port, count):
    """Opens `count` TCP connections from ::1 that never send a byte; returns them (the caller closes them)."""
    sockets = []
    for _ in range(count):
        try:
            sockets.append(await asyncio.to_thread(connect_attacker, port))
        except OSError:
            break  # the listen backlog is full: as many as the server let in
    return sockets


async def subscribe_flood(port, token, batches, names_per_batch=256, tag="flood", while_open=None):
    """Subscribes one socket to batches x names_per_batch distinct device names, then awaits while_open() (if
    given) before closing; returns (names sent, close reason or None when the server kept the socket)."""
    sent = 0
    try:
        async with websockets.connect(f"ws://[::1]:{port}/ws/live?token={token}", max_size=2**24,
                                      open_timeout=10, close_timeout=2) as ws:
            for batch in range(batches):
                await ws.send(json.dumps({"v": 1, "type": "subscribe",
                                          "devices": [f"{tag}-{batch}-{i}" for i in range(names_per_batch)]}))
                sent += names_per_batch
            await asyncio.sleep(0.5)
            if while_open:
                await while_open()
    except websockets.ConnectionClosed as closed:
        return sent, (closed.rcvd.reason if closed.rcvd else "no close frame")
    except (OSError, websockets.exceptions.WebSocketException, asyncio.TimeoutError) as refused:
        return sent, f"refused: {refused}"
    return sent, None


async def stalled_downloads(port, token, serial, count):
    """Starts `count` whole-history CSV exports that are never read; returns the sockets (the caller closes them)."""
    stalled = []
    for _ in range(count):
        try:
            sock = await asyncio.to_thread(connect_attacker, port)
            sock.sendall((f"GET /api/v1/devices/{serial}/export.csv?from_ns=0&to_ns=4000000000000000000 HTTP/1.1\r\n"
                          f"Host: 127.0.0.1\r\nAuthorization: Bearer {token}\r\n\r\n").encode())
            stalled.append(sock)
        except OSError:
            break
    return stalled
