"""A small, independent Python implementation of the RAMS device framing (proto/README.md section 1):
header (version u8, type u8, sequence u16, device_time_us u64) + payload + CRC-32C, COBS, 0x00 delimiter.
Used by the QEMU tests to talk to the firmware the way the gateway does; it cross-checks the C++ codec."""
import struct

TYPES = {
    "hello": 0x01, "measurement": 0x02, "raw_imu": 0x03, "calibration_progress": 0x04,
    "calibration_result": 0x05, "ack": 0x06, "nack": 0x07, "fault": 0x08, "pong": 0x09,
    "start_calibration": 0x41, "cancel_calibration": 0x42, "set_zero": 0x43, "set_axis": 0x44,
    "set_config": 0x45, "get_info": 0x46, "reboot": 0x47, "ping": 0x48, "accept_calibration": 0x49,
    "discard_calibration": 0x4A,
}
NAMES = {value: name for name, value in TYPES.items()}
RESULTS = {0: "ok", 1: "unknown_command", 2: "malformed", 3: "invalid_argument", 4: "busy",
           5: "not_calibrated", 6: "storage_error", 7: "not_supported", 8: "needs_confirmation", 9: "no_proposal"}
CALIBRATION_STATES = {0: "rejected", 1: "proposed", 2: "applied", 3: "discarded", 4: "expired"}


def _crc_table():
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0x82F63B78 if crc & 1 else crc >> 1
        table.append(crc)
    return table


_TABLE = _crc_table()


def crc32c(data):
    crc = 0xFFFFFFFF
    for byte in data:
        crc = _TABLE[(crc ^ byte) & 0xFF] ^ (crc >> 8)
    return crc ^ 0xFFFFFFFF


assert crc32c(b"123456789") == 0xE3069283


def cobs_encode(data):
    out = bytearray()
    block = bytearray()
    for byte in data:
        if byte == 0:
            out.append(len(block) + 1)
            out += block
            block.clear()
        else:
            block.append(byte)
            if len(block) == 254:
                out.append(255)
                out += block
                block.clear()
    out.append(len(block) + 1)
    out += block
    return bytes(out)


def cobs_decode(data):
    out = bytearray()
    i = 0
    while i < len(data):
        code = data[i]
        if code == 0 or i + code > len(data) + (0 if code == 1 else 0):
            raise ValueError("bad COBS block")
        block = data[i + 1:i + code]
        if len(block) != code - 1:
            raise ValueError("COBS block cut short")
        out += block
        i += code
        if code != 255 and i < len(data):
            out.append(0)
    return bytes(out)


def encode_frame(type_name, payload=b"", sequence=0, device_time_us=0):
    raw = struct.pack("<BBHQ", 1, TYPES[type_name], sequence, device_time_us) + payload
    raw += struct.pack("<I", crc32c(raw))
    return cobs_encode(raw) + b"\x00"


class Frame:
    def __init__(self, type_code, sequence, device_time_us, payload):
        self.type = NAMES.get(type_code, f"0x{type_code:02x}")
        self.sequence = sequence
        self.device_time_us = device_time_us
        self.payload = payload

    def fields(self):
        """The payload as a dict for the message types the tests look at."""
        p = self.payload
        if self.type == "hello":
            values = struct.unpack_from("<16s16sBBBff3f3f3f", p)
            return {"serial": values[0].rstrip(b"\0").decode(), "firmware": values[1].rstrip(b"\0").decode(),
                    "accel_chip_id": values[2], "gyro_chip_id": values[3], "flags": values[4],
                    "sample_rate_hz": values[5], "output_rate_hz": values[6], "axis": values[7:10]}
        if self.type == "measurement":
            count, size = p[0], p[1]
            samples = []
            for i in range(count):
                offset, angle, sigma, bias, status, flags = struct.unpack_from("<IfffHB", p, 2 + i * size)
                samples.append({"time_us": self.device_time_us + offset, "angle_rad": angle, "sigma_rad": sigma,
                                "bias_radps": bias, "status": status, "stationary": bool(flags & 1)})
            return {"samples": samples}
        if self.type in ("ack", "nack"):
            sequence, command, result = struct.unpack_from("<HBB", p)
            return {"command_sequence": sequence, "command_type": NAMES.get(command, command),
                    "result": RESULTS.get(result, result)}
        if self.type == "pong":
            return {"nonce": struct.unpack_from("<I", p)[0]}
        if self.type == "calibration_progress":
            return {"positions_captured": p[0], "positions_needed": p[1], "stationary": bool(p[2] & 1),
                    "active": bool(p[2] & 2)}
        if self.type == "calibration_result":
            values = struct.unpack_from("<BBBH3f3f5f", p)
            state, zero_action = struct.unpack_from("<BB", p, 49) if len(p) >= 51 else (0, 0)
            return {"accepted": values[0], "reason": values[1], "positions_used": values[2], "warnings": values[3],
                    "axis": values[4:7], "centre": values[7:10], "plane_residual_mps2": values[10],
                    "spread_rad": values[11], "elevation_rad": values[12],
                    "state": CALIBRATION_STATES.get(state, state), "zero_action": zero_action}
        if self.type == "fault":
            code, active, count, detail = struct.unpack_from("<BBII", p)
            return {"code": code, "active": active, "count": count, "detail": detail}
        return {}


class Decoder:
    """Incremental: feed bytes, get complete valid frames; counts what it had to throw away."""

    def __init__(self):
        self.buffer = bytearray()
        self.errors = 0

    def feed(self, data):
        frames = []
        for byte in data:
            if byte != 0:
                self.buffer.append(byte)
                continue
            if not self.buffer:
                continue
            chunk, self.buffer = bytes(self.buffer), bytearray()
            try:
                raw = cobs_decode(chunk)
            except ValueError:
                self.errors += 1
                continue
            if len(raw) < 16 or crc32c(raw[:-4]) != struct.unpack("<I", raw[-4:])[0] or raw[0] != 1:
                self.errors += 1
                continue
            _, type_code, sequence, time_us = struct.unpack_from("<BBHQ", raw)
            frames.append(Frame(type_code, sequence, time_us, raw[12:-4]))
        return frames
