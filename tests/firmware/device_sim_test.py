#!/usr/bin/env python3
"""rams-device-sim from the gateway's side: link, commands, calibration, persistence, fault injection.

  link         TCP: hello on connect, ping; pty: get_info answered on the printed path
  calibration  remote calibration finds the --axis given (< 1 deg); reboot command -> hello with the
               stored axis; a new process with the same --settings file still has it
  faults       --stop-sensor accel@T: fault accel_lost (dead data-ready line) raised within 10 ms and no
               measurement after it; --reboot-at
  noise        --noise-bytes: the line carries garbage, yet pings are answered and measurements flow
  summary      the summary line at SIGTERM and at --duration: measurements_sent equals, exactly, the measurement
               frames (and samples) a reader decoded from the pty, across a --reboot-at
  corrupt      --corrupt-bytes 0.01: about 1 % of the bytes carry a flipped bit, the frames they hit fail their
               check, the summary counts them; --corrupt-bytes 0 changes nothing
  replug       --pty-link: the symlink points at the pty, a stale one (kill -9) is replaced by the next start,
               a clean stop removes it, a regular file in its place is refused
"""
import argparse
import math
import os
import socket
import struct
import subprocess
import sys
import signal
import tempfile
import termios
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
            tty.setraw(self.fd, termios.TCSANOW)  # TCSAFLUSH would discard what the sim already sent

    def stop_and_drain(self, stop_signal=signal.SIGTERM):
        """Signals the sim (None: it stops by itself), reads the line until it exits; returns (frames, summary)."""
        if stop_signal is not None:
            self.process.send_signal(stop_signal)
        frames = list(self.pending)
        self.pending = []
        deadline = time.monotonic() + 60
        while self.process.poll() is None and time.monotonic() < deadline:
            frames += self.receive()
        expect(self.process.poll() is not None, "rams-device-sim did not stop within 60 s")
        if self.fd is not None:
            while True:  # what was still on its way when the process exited
                try:
                    data = os.read(self.fd, 65536)
                except (BlockingIOError, OSError):
                    break
                if not data:
                    break
                frames += self.decoder.feed(data)
        lines = self.process.stdout.read().decode().splitlines()
        summaries = [line for line in lines if line.startswith("summary ")]
        expect(len(summaries) == 1, f"expected one summary line on stdout, got {lines}")
        summary = dict(item.split("=", 1) for item in summaries[0].split()[1:])
        expect(self.process.returncode == 0, f"exit status {self.process.returncode}")
        return frames, {key: float(value) for key, value in summary.items()}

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


EXPECTED_FIRMWARE_VERSION = None  # --firmware-version: the version the hello must carry (link scenario)


def scenario_link(binary, workdir):
    sim = Sim(binary, "--tcp", "0", "--speed", "0", "--serial", "RAMS-TEST-42")
    try:
        hello = sim.wait_for(lambda f: f.type == "hello", 10, "hello on connect").fields()
        expect(hello["serial"] == "RAMS-TEST-42", f"serial {hello['serial']}")
        if EXPECTED_FIRMWARE_VERSION:
            expect(hello["firmware"] == EXPECTED_FIRMWARE_VERSION,
                   f"firmware version {hello['firmware']!r}, project version {EXPECTED_FIRMWARE_VERSION!r}")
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
        expect(result["accepted"] == 1 and result["state"] == "proposed", f"rejected: reason {result['reason']}")
        error = angle_deg(result["axis"], AXIS)
        expect(error < 1.0, f"axis {result['axis']} off by {error:.3f} deg")
        # Proposed only: nothing is stored until it is accepted.
        expect(not sim.wait_for(lambda f: f.type == "hello", 10, "hello after the proposal").fields()["flags"] & 1,
               "a proposed axis was put into use")
        expect(sim.command("accept_calibration", b"\x00\x02")[0] == "ack", "accept_calibration")
        applied = sim.wait_for(lambda f: f.type == "calibration_result", 10, "applied result").fields()
        expect(applied["state"] == "applied", f"after accept: {applied}")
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
    sim = Sim(binary, "--tcp", "0", "--speed", "0", "--stop-sensor", "accel@3.1", "--reboot-at", "8")
    try:
        frames = list(sim.frames(4))  # 4 s of wall time is far more than 10 s of device time at --speed 0
        faults = [i for i, f in enumerate(frames) if f.type == "fault" and f.fields()["code"] == 1]
        expect(faults, "no accel_lost fault")
        first = faults[0]
        expect(frames[first].fields()["active"] == 1, "fault not active")
        # The silent chip raises no data-ready edges: found by the dead line (detail 6 = no_data_ready) in 5 ms
        # (3.1 s: off the identity check every 250 samples, which would find it first with detail 4).
        expect(frames[first].fields()["detail"] == 6, f"detail {frames[first].fields()['detail']}, not no_data_ready")
        expect(3_100_000 < frames[first].device_time_us <= 3_110_000, f"lost only at {frames[first].device_time_us} us")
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


def measurement_counts(frames):
    measurements = [f for f in frames if f.type == "measurement"]
    return len(measurements), sum(len(f.fields()["samples"]) for f in measurements)


def scenario_summary(binary, workdir):
    sim = Sim(binary, "--speed", "0")
    try:
        time.sleep(1.0)
        frames, summary = sim.stop_and_drain(signal.SIGTERM)
    finally:
        sim.close()
    frame_count, sample_count = measurement_counts(frames)
    expect(frame_count > 100, f"only {frame_count} measurement frames in 1 s at --speed 0")
    expect(summary["measurements_sent"] == frame_count,
           f"summary says {summary['measurements_sent']:.0f} measurement frames, the reader decoded {frame_count}")
    expect(summary["measurement_samples_sent"] == sample_count,
           f"summary says {summary['measurement_samples_sent']:.0f} samples, the reader decoded {sample_count}")
    expect(summary["bytes_unsent"] == 0 and summary["corrupted_bytes"] == 0, f"summary {summary}")
    expect(sim.decoder.errors == 0, f"{sim.decoder.errors} damaged frames on a clean line")
    sigterm_frames = frame_count

    sim = Sim(binary, "--speed", "0", "--duration", "6", "--reboot-at", "3")
    try:
        frames, summary = sim.stop_and_drain(None)
    finally:
        sim.close()
    frame_count, sample_count = measurement_counts(frames)
    expect(summary["reboots"] == 1, f"reboots {summary['reboots']}")
    expect(abs(summary["device_seconds"] - 6.0) < 0.01, f"device_seconds {summary['device_seconds']}")
    expect(summary["measurements_sent"] == frame_count and summary["measurement_samples_sent"] == sample_count,
           f"summary {summary} vs decoded {frame_count} frames / {sample_count} samples")
    expect(sum(1 for f in frames if f.type == "hello") >= 2, "no hello after the reboot")
    print(f"summary: SIGTERM {sigterm_frames} frames, --duration 6 with a reboot {frame_count} frames "
          f"({sample_count} samples), counts exact")


def scenario_corrupt(binary, workdir):
    sim = Sim(binary, "--speed", "0", "--duration", "20", "--corrupt-bytes", "0.01", "--seed", "7")
    total_bytes = 0
    try:
        original_feed = sim.decoder.feed

        def counting_feed(data):
            nonlocal total_bytes
            total_bytes += len(data)
            return original_feed(data)

        sim.decoder.feed = counting_feed
        frames, summary = sim.stop_and_drain(None)
    finally:
        sim.close()
    corrupted = summary["corrupted_bytes"]
    expect(total_bytes > 30000, f"only {total_bytes} bytes on the line")
    fraction = corrupted / total_bytes
    expect(0.007 < fraction < 0.013, f"{corrupted:.0f} of {total_bytes} bytes corrupted ({fraction:.4f}), want ~0.01")
    frame_count, _ = measurement_counts(frames)
    lost = summary["measurements_sent"] - frame_count
    expect(lost > 0 and sim.decoder.errors > 0, f"corruption lost no frames ({lost}, errors {sim.decoder.errors})")
    expect(lost <= corrupted, f"{lost:.0f} frames lost to {corrupted:.0f} corrupted bytes")

    clean = Sim(binary, "--speed", "0", "--duration", "2", "--corrupt-bytes", "0")
    try:
        frames, summary = clean.stop_and_drain(None)
    finally:
        clean.close()
    expect(summary["corrupted_bytes"] == 0 and clean.decoder.errors == 0, "--corrupt-bytes 0 corrupted something")
    expect(summary["measurements_sent"] == measurement_counts(frames)[0], "clean line lost frames")
    print(f"corrupt: {corrupted:.0f} of {total_bytes} bytes ({100 * fraction:.2f} %), {lost:.0f} measurement frames "
          f"and {sim.decoder.errors} frames in all rejected by their check")


def scenario_replug(binary, workdir):
    link = os.path.join(workdir, "rams-by-id")
    os.symlink("/dev/pts/does-not-exist", link)  # what a crashed simulator leaves behind
    sim = Sim(binary, "--speed", "0", "--pty-link", link)
    try:
        expect(os.readlink(link) == sim.where, f"{link} -> {os.readlink(link)}, the pty is {sim.where}")
        sim.process.kill()  # unplugged: the link stays, pointing at a pty that is gone
        sim.process.wait(timeout=10)
    finally:
        sim.close()
    expect(os.path.islink(link), "kill -9 cannot have removed the link")
    sim = Sim(binary, "--speed", "0", "--pty-link", link)
    try:
        expect(os.readlink(link) == sim.where, "a restarted simulator did not take the link over")
        os.close(sim.fd)
        sim.fd = os.open(link, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)  # the gateway opens the stable name
        tty.setraw(sim.fd, termios.TCSANOW)
        expect(sim.command("get_info")[0] == "ack", "get_info through the stable link")
        sim.stop_and_drain(signal.SIGINT)
    finally:
        sim.close()
    expect(not os.path.lexists(link), "a clean stop left the link behind")

    with open(link, "w") as regular:
        regular.write("not a link\n")
    refused = subprocess.run([binary, "--pty-link", link], capture_output=True, timeout=30)
    expect(refused.returncode == 1 and b"not a symlink" in refused.stderr, f"regular file: {refused}")
    with open(link) as regular:
        expect(regular.read() == "not a link\n", "the regular file was touched")
    bad = subprocess.run([binary, "--tcp", "0", "--pty-link", link], capture_output=True, timeout=30)
    expect(bad.returncode == 2, "--pty-link with --tcp accepted")
    print("replug: stale link replaced, works through the link, removed at a clean stop, files left alone")


SCENARIOS = {"link": scenario_link, "calibration": scenario_calibration, "faults": scenario_faults,
             "noise": scenario_noise, "summary": scenario_summary, "corrupt": scenario_corrupt,
             "replug": scenario_replug}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--binary", required=True)
    parser.add_argument("--scenario", choices=sorted(SCENARIOS), required=True)
    parser.add_argument("--firmware-version", help="link: the version the hello must carry")
    args = parser.parse_args()
    global EXPECTED_FIRMWARE_VERSION
    EXPECTED_FIRMWARE_VERSION = args.firmware_version
    with tempfile.TemporaryDirectory(prefix="rams-device-sim-") as workdir:
        try:
            SCENARIOS[args.scenario](args.binary, workdir)
        except Failure as failure:
            print(f"FAIL ({args.scenario}): {failure}", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
