#!/usr/bin/env python3
"""rams-device-sim from the gateway's side: link, commands, calibration, persistence, fault injection.

  link         TCP: hello on connect, ping; pty: get_info answered on the printed path
  calibration  remote calibration finds the --axis given (< 1 deg); reboot command -> hello with the
               stored axis; a new process with the same --settings file still has it
  faults       --stop-sensor accel@T: fault accel_lost raised and no measurement after it; --reboot-at
  noise        --noise-bytes: the line carries garbage, yet pings are answered and measurements flow
"""
import argparse
import math
import os
import socket
import struct
import subprocess
import sys
import tempfile
import time
import tty

sys.dont_write_bytecode = True
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "qemu"))
import rams_frames  # noqa: E402

AXIS = (0.8070, -0.5864, 0.0698)  # paper Table 4, test 3


class Failure(Exception):
    pass


def expect(condition, message):
    if not condition:
        raise Failure(message)


class Sim:
    def __init__(self, binary, *options):
        self.process = subprocess.Popen([binary, *options], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        line = self.process.stdout.readline().decode().split()
        expect(len(line) == 2, f"rams-device-sim did not print its link: {line}")
        self.kind, self.where = line
        self.decoder = rams_frames.Decoder()
        self.sequence = 0
        self.pending = []
        if self.kind == "tcp":
            host, port = self.where.split(":")
            self.sock = socket.create_connection((host, int(port)), timeout=5)
            self.sock.settimeout(0.2)
            self.fd = None
        else:
            self.sock = None
            self.fd = os.open(self.where, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
            tty.setraw(self.fd)

    def close(self):
        if self.sock:
            self.sock.close()
        if self.fd is not None:
            os.close(self.fd)
        if self.process.poll() is None:
            self.process.terminate()
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
        return self.process.stderr.read().decode(errors="replace")

    def send(self, type_name, payload=b""):
        self.sequence += 1
        data = rams_frames.encode_frame(type_name, payload, self.sequence)
        if self.sock:
            self.sock.sendall(data)
        else:
            os.write(self.fd, data)
        return self.sequence

    def receive(self):
        if self.sock:
            try:
                data = self.sock.recv(65536)
            except socket.timeout:
                return []
            expect(data, "link closed by the simulated device")
            return self.decoder.feed(data)
        try:
            return self.decoder.feed(os.read(self.fd, 65536))
        except BlockingIOError:
            time.sleep(0.01)
            return []

    def frames(self, seconds):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            if not self.pending:
                self.pending = self.receive()
                continue
            yield self.pending.pop(0)

    def wait_for(self, predicate, seconds, what):
        for frame in self.frames(seconds):
            if predicate(frame):
                return frame
        raise Failure(f"no {what} within {seconds} s")

    def command(self, type_name, payload=b"", seconds=10):
        sequence = self.send(type_name, payload)
        frame = self.wait_for(lambda f: f.type in ("ack", "nack") and f.fields()["command_sequence"] == sequence,
                              seconds, f"answer to {type_name}")
        return frame.type, frame.fields()


def ping(sim, nonce):
    kind, _ = sim.command("ping", struct.pack("<I", nonce))
    expect(kind == "ack", "ping not acknowledged")
    pong = sim.wait_for(lambda f: f.type == "pong", 10, "pong").fields()
    expect(pong["nonce"] == nonce, "pong nonce")


def scenario_link(binary, workdir):
    sim = Sim(binary, "--tcp", "0", "--speed", "0", "--serial", "RAMS-TEST-42")
    try:
        hello = sim.wait_for(lambda f: f.type == "hello", 10, "hello on connect").fields()
        expect(hello["serial"] == "RAMS-TEST-42", f"serial {hello['serial']}")
        ping(sim, 0xABCDEF01)
    finally:
        sim.close()
    sim = Sim(binary, "--speed", "0")
    try:
        expect(sim.kind == "pty" and sim.where.startswith("/dev/"), f"pty path {sim.where}")
        kind, _ = sim.command("get_info")
        expect(kind == "ack", "get_info on the pty")
        sim.wait_for(lambda f: f.type == "hello", 10, "hello on the pty")
    finally:
        sim.close()
    print("link: tcp hello + ping, pty get_info")


def angle_deg(a, b):
    dot = sum(x * y for x, y in zip(a, b)) / math.sqrt(sum(x * x for x in a) * sum(y * y for y in b))
    return math.degrees(math.acos(max(-1.0, min(1.0, dot))))


def scenario_calibration(binary, workdir):
    settings = os.path.join(workdir, "flash.bin")
    axis = ",".join(str(x) for x in AXIS)
    sim = Sim(binary, "--tcp", "0", "--speed", "0", "--axis", axis, "--settings", settings)
    try:
        sim.wait_for(lambda f: f.type == "hello", 10, "hello")
        expect(sim.command("start_calibration", b"\x00")[0] == "ack", "start_calibration")
        result = sim.wait_for(lambda f: f.type == "calibration_result", 60, "calibration result").fields()
        expect(result["accepted"] == 1, f"rejected: reason {result['reason']}")
        error = angle_deg(result["axis"], AXIS)
        expect(error < 1.0, f"axis {result['axis']} off by {error:.3f} deg")
        expect(sim.command("reboot", struct.pack("<I", 0x544F4252))[0] == "ack", "reboot")
        hello = sim.wait_for(lambda f: f.type == "hello", 10, "hello after reboot").fields()
        expect(hello["flags"] & 1, "axis not valid after reboot")
        expect(angle_deg(hello["axis"], AXIS) < 1.0, "stored axis after reboot")
    finally:
        sim.close()
    sim = Sim(binary, "--tcp", "0", "--speed", "0", "--axis", axis, "--settings", settings)
    try:
        hello = sim.wait_for(lambda f: f.type == "hello", 10, "hello of a new process").fields()
        expect(hello["flags"] & 1 and angle_deg(hello["axis"], AXIS) < 1.0, "axis not persisted in the file")
    finally:
        sim.close()
    print(f"calibration: axis error {error:.3f} deg, persisted across reboot and restart")


def scenario_faults(binary, workdir):
    sim = Sim(binary, "--tcp", "0", "--speed", "0", "--stop-sensor", "accel@3", "--reboot-at", "8")
    try:
        frames = list(sim.frames(4))  # 4 s of wall time is far more than 10 s of device time at --speed 0
        faults = [i for i, f in enumerate(frames) if f.type == "fault" and f.fields()["code"] == 1]
        expect(faults, "no accel_lost fault")
        first = faults[0]
        expect(frames[first].fields()["active"] == 1, "fault not active")
        hellos = [i for i, f in enumerate(frames) if f.type == "hello" and i > first]
        expect(hellos, "no hello after the power cut")
        fault_time = frames[first].device_time_us
        after = [s for f in frames[first:hellos[0]] if f.type == "measurement" for s in f.fields()["samples"]
                 if s["time_us"] > fault_time]
        expect(not after, f"{len(after)} measurements after the accelerometer was lost")
        expect(frames[hellos[0]].fields()["accel_chip_id"] == 0, "a lost ADXL355 reported present after reboot")
    finally:
        sim.close()
    print("faults: accel_lost raised at the cut, no angle without the sensor, reboot reported")


def scenario_noise(binary, workdir):
    sim = Sim(binary, "--tcp", "0", "--speed", "0", "--noise-bytes", "3000")
    try:
        sim.wait_for(lambda f: f.type == "hello", 10, "hello")
        for nonce in range(5):
            ping(sim, 0x1000 + nonce)
        measurements = sum(1 for f in sim.frames(2) if f.type == "measurement")
        expect(measurements > 50, f"only {measurements} measurement frames through the noise")
        expect(sim.decoder.errors > 0, "noise injection had no effect on the line")
    finally:
        sim.close()
    print(f"noise: {sim.decoder.errors} damaged frames discarded, pings answered, {measurements} measurements")


SCENARIOS = {"link": scenario_link, "calibration": scenario_calibration, "faults": scenario_faults,
             "noise": scenario_noise}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--binary", required=True)
    parser.add_argument("--scenario", choices=sorted(SCENARIOS), required=True)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="rams-device-sim-") as workdir:
        try:
            SCENARIOS[args.scenario](args.binary, workdir)
        except Failure as failure:
            print(f"FAIL ({args.scenario}): {failure}", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
