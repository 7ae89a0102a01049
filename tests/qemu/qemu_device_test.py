#!/usr/bin/env python3
"""Boots a RAMS firmware image in QEMU (netduinoplus2) with USART1 on a unix socket and USART2 in a
file, and checks one scenario from the gateway's side of the link:

  boot         a hello with the chip IDs, then valid measurement frames (no CRC or COBS errors)
  ping         ping -> ack + pong with the same nonce, also after line noise
  commands     get_info, bad set_axis (nack invalid_argument), set_config output rate (ack, rate follows),
               a device->host type sent to the device (nack unknown_command), set_zero before calibration
  calibration  a full remote calibration: ack, progress, a proposed result with the true axis (< 1 deg),
               accepted, then measuring with it
  icount       -icount shift=0: instructions per sample of the algorithm (TIM2 counts 1 per instruction),
               measured while calibrating and measuring; fails above --budget (4000)
  reboot       reboot command -> ack, then the test image leaves QEMU through semihosting with status 0

Every wait is bounded; QEMU is killed at the end whatever happened."""
import argparse
import math
import os
import re
import socket
import struct
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.dont_write_bytecode = True  # keep the source tree clean
import rams_frames  # noqa: E402

TRUE_AXIS = (0.1734, 0.9835, -0.0523)  # rams::sim::Mounting default (paper Fig. 11)


class Failure(Exception):
    pass


class Device:
    def __init__(self, args, workdir, icount=None):
        self.socket_path = os.path.join(workdir, "usart1.sock")
        self.debug_path = os.path.join(workdir, "usart2.txt")
        command = [args.qemu, "-M", "netduinoplus2", "-nographic", "-monitor", "none", "-no-reboot",
                   "-kernel", args.image,
                   "-serial", f"unix:{self.socket_path},server=on,wait=on",
                   "-serial", f"file:{self.debug_path}",
                   "-semihosting-config", "enable=on,target=native"]
        if icount:
            command += ["-icount", icount]
        self.process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        self.decoder = rams_frames.Decoder()
        self.sequence = 100
        self.pending = []
        deadline = time.monotonic() + 10
        while not os.path.exists(self.socket_path):
            if time.monotonic() > deadline or self.process.poll() is not None:
                raise Failure("QEMU did not open its USART1 socket: " + self.output())
            time.sleep(0.02)
        self.link = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self.link.connect(self.socket_path)
        self.link.settimeout(0.2)

    def output(self):
        if self.process.poll() is None:
            return ""
        return self.process.stdout.read().decode(errors="replace")

    def close(self):
        try:
            self.link.close()
        except OSError:
            pass
        if self.process.poll() is None:
            self.process.kill()
        self.process.wait(timeout=10)

    def send(self, type_name, payload=b""):
        self.sequence = (self.sequence + 1) & 0xFFFF
        self.link.sendall(rams_frames.encode_frame(type_name, payload, self.sequence))
        return self.sequence

    def frames(self, seconds):
        """Every frame that arrives within `seconds`."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            if self.pending:
                yield self.pending.pop(0)
                continue
            try:
                data = self.link.recv(65536)
            except socket.timeout:
                continue
            if not data:
                raise Failure("the device closed the link")
            self.pending += self.decoder.feed(data)

    def wait_for(self, predicate, seconds, what):
        for frame in self.frames(seconds):
            if predicate(frame):
                return frame
        raise Failure(f"no {what} within {seconds} s")

    def answer(self, sequence, seconds=10):
        frame = self.wait_for(lambda f: f.type in ("ack", "nack") and
                              f.fields()["command_sequence"] == sequence, seconds, f"ack/nack for #{sequence}")
        return frame.type, frame.fields()


def angle_between(a, b):
    dot = sum(x * y for x, y in zip(a, b))
    norm = math.sqrt(sum(x * x for x in a)) * math.sqrt(sum(y * y for y in b))
    return math.degrees(math.acos(max(-1.0, min(1.0, dot / norm))))


def expect(condition, message):
    if not condition:
        raise Failure(message)


def scenario_boot(device, args):
    hello = device.wait_for(lambda f: f.type == "hello", 20, "hello").fields()
    print("hello:", hello)
    expect(hello["serial"].startswith("RAMS-"), f"serial number {hello['serial']!r}")
    expect(hello["accel_chip_id"] == 0xED and hello["gyro_chip_id"] == 0x0F, "chip IDs in hello")
    expect(hello["sample_rate_hz"] == 1000, "sample rate")
    if args.firmware_version:
        expect(hello["firmware"] == args.firmware_version,
               f"firmware version {hello['firmware']!r}, project version {args.firmware_version!r}")
    samples = []
    for frame in device.frames(30):
        if frame.type == "measurement":
            samples += frame.fields()["samples"]
        if len(samples) >= 300:
            break
    expect(len(samples) >= 300, f"only {len(samples)} measurement samples")
    times = [s["time_us"] for s in samples]
    expect(all(b > a for a, b in zip(times, times[1:])), "measurement times not increasing")
    step = (times[-1] - times[0]) / (len(times) - 1)
    expect(abs(step - 10000) < 500, f"output period {step} us, expected 10000 (100 Hz)")
    expect(all(math.isfinite(s["angle_rad"]) for s in samples), "non-finite angle")
    expect(device.decoder.errors == 0, f"{device.decoder.errors} invalid frames on the link")
    print(f"boot: {len(samples)} samples at {1e6 / step:.1f} Hz, no invalid frames")


def ping(device, nonce):
    sequence = device.send("ping", struct.pack("<I", nonce))
    kind, fields = device.answer(sequence)
    expect(kind == "ack" and fields["command_type"] == "ping", f"ping answered with {kind} {fields}")
    pong = device.wait_for(lambda f: f.type == "pong", 10, "pong").fields()
    expect(pong["nonce"] == nonce, f"pong nonce {pong['nonce']:#x} != {nonce:#x}")


def scenario_ping(device, args):
    device.wait_for(lambda f: f.type == "hello", 20, "hello")
    ping(device, 0xC0FFEE11)
    device.link.sendall(bytes(range(1, 200)) + b"\x00\x13\x37\x00")  # line noise, then a resync
    ping(device, 0x12345678)
    print("ping: ack + pong, also after line noise")


def scenario_commands(device, args):
    device.wait_for(lambda f: f.type == "hello", 20, "hello")
    sequence = device.send("get_info")
    expect(device.answer(sequence)[0] == "ack", "get_info not acknowledged")
    device.wait_for(lambda f: f.type == "hello", 10, "hello after get_info")

    sequence = device.send("set_axis", struct.pack("<3f3f", 0.5, 0.5, 0.0, 0, 0, 0))
    kind, fields = device.answer(sequence)
    expect(kind == "nack" and fields["result"] == "invalid_argument", f"non-unit axis: {kind} {fields}")

    sequence = device.send("set_zero")
    kind, fields = device.answer(sequence)
    expect(kind == "nack" and fields["result"] == "not_calibrated", f"set_zero without axis: {kind} {fields}")

    sequence = device.send("hello", bytes(79))
    kind, fields = device.answer(sequence)
    expect(kind == "nack" and fields["result"] == "unknown_command", f"hello sent to device: {kind} {fields}")

    sequence = device.send("set_config", struct.pack("<BfBfff", 1, 20.0, 0, 0, 0, 0))
    kind, fields = device.answer(sequence)
    expect(kind == "ack", f"set_config: {kind} {fields}")
    samples = []
    for frame in device.frames(30):
        if frame.type == "measurement" and frame.sequence > 0:
            samples += frame.fields()["samples"]
        if len(samples) >= 60:
            break
    times = [s["time_us"] for s in samples[10:]]
    expect(len(times) >= 20, "too few measurements after set_config")
    step = (times[-1] - times[0]) / (len(times) - 1)
    expect(abs(step - 50000) < 1000, f"output period {step} us after set_config 20 Hz")
    print(f"commands: all answered as expected; output at {1e6 / step:.1f} Hz after set_config")


def calibrate(device):
    device.wait_for(lambda f: f.type == "hello", 20, "hello")
    sequence = device.send("start_calibration", b"\x00")
    kind, fields = device.answer(sequence)
    expect(kind == "ack", f"start_calibration: {kind} {fields}")
    progress = 0
    result = None
    for frame in device.frames(120):
        if frame.type == "calibration_progress":
            progress += 1
        if frame.type == "calibration_result":
            result = frame.fields()
            break
    expect(result is not None, "no calibration result")
    print("calibration result:", result)
    expect(progress >= 3, f"only {progress} progress messages")
    expect(result["accepted"] == 1, f"calibration rejected, reason {result['reason']}")
    expect(result["state"] == "proposed", f"the result is not a proposal: {result}")
    error = angle_between(result["axis"], TRUE_AXIS)
    expect(error < 1.0, f"axis {result['axis']} is {error:.3f} deg from the true axis")
    # Nothing is in use until the operator accepts (flags 0, source remote).
    sequence = device.send("accept_calibration", b"\x00\x02")
    kind, fields = device.answer(sequence)
    expect(kind == "ack", f"accept_calibration: {kind} {fields}")
    applied = device.wait_for(lambda f: f.type == "calibration_result", 10, "applied result").fields()
    expect(applied["state"] == "applied", f"after accept: {applied}")
    return error


def scenario_calibration(device, args):
    error = calibrate(device)
    axis_valid = 0
    for frame in device.frames(30):
        if frame.type == "measurement":
            axis_valid += sum(1 for s in frame.fields()["samples"] if s["status"] & 1)
        if axis_valid >= 100:
            break
    expect(axis_valid >= 100, "measurements do not report a valid axis after calibration")
    print(f"calibration: accepted, axis error {error:.3f} deg, measuring with the new axis")


def scenario_icount(device, args):
    calibrate(device)
    # Let it measure a while, then take the newest cost line from USART2.
    for _ in device.frames(8):
        pass
    deadline = time.monotonic() + 60
    line = None
    while time.monotonic() < deadline:
        with open(device.debug_path, errors="replace") as debug:
            lines = re.findall(r"cost samples=(\d+) mean=(\d+) max=(\d+)", debug.read())
        if lines and int(lines[-1][0]) >= 20000:
            line = lines[-1]
            break
        for _ in device.frames(1):
            pass
    expect(line is not None, "no cost report on USART2")
    samples, mean, peak = (int(x) for x in line)
    print(f"icount: {mean} instructions per sample on average over {samples} samples (max {peak}), "
          f"budget {args.budget}")
    expect(mean <= args.budget, f"mean {mean} instructions per sample exceeds the budget of {args.budget}")


def scenario_reboot(device, args):
    device.wait_for(lambda f: f.type == "hello", 20, "hello")
    sequence = device.send("reboot", struct.pack("<I", 0x544F4252))
    kind, fields = device.answer(sequence)
    expect(kind == "ack", f"reboot: {kind} {fields}")
    try:
        status = device.process.wait(timeout=20)
    except subprocess.TimeoutExpired:
        raise Failure("QEMU still running 20 s after the reboot command")
    expect(status == 0, f"QEMU exited with status {status}")
    print("reboot: acknowledged, image left QEMU with status 0")


SCENARIOS = {"boot": scenario_boot, "ping": scenario_ping, "commands": scenario_commands,
             "calibration": scenario_calibration, "icount": scenario_icount, "reboot": scenario_reboot}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--qemu", default="qemu-system-arm")
    parser.add_argument("--image", required=True)
    parser.add_argument("--scenario", choices=sorted(SCENARIOS), required=True)
    parser.add_argument("--timeout", type=float, default=60, help="s, whole scenario")
    parser.add_argument("--paced", action="store_true", help="image paced by TIM2 (run under icount)")
    parser.add_argument("--firmware-version", help="boot: the version the hello must carry")
    parser.add_argument("--budget", type=int, default=4000, help="instructions per sample (icount)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="rams-qemu-") as workdir:
        # icount makes the instruction count measurable and, with sleep=off, paced images deterministic
        # (idle time is skipped instead of waited for, so a loaded host cannot make the device late).
        icount = "shift=0" if args.scenario == "icount" else ("shift=0,sleep=off" if args.paced else None)
        device = Device(args, workdir, icount=icount)
        started = time.monotonic()
        try:
            SCENARIOS[args.scenario](device, args)
        except Failure as failure:
            print(f"FAIL ({args.scenario}): {failure}", file=sys.stderr)
            if os.path.exists(device.debug_path):
                with open(device.debug_path, errors="replace") as debug:
                    print("USART2:", debug.read()[-2000:], file=sys.stderr)
            return 1
        finally:
            device.close()
        print(f"{args.scenario}: passed in {time.monotonic() - started:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
