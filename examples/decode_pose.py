#!/usr/bin/env python3
"""Reference decoder for the landfix UDP pose packet, version 1 (docs/udp-pose-protocol.md).

Python standard library only. Usage:

    python3 examples/decode_pose.py 127.0.0.1:5600     # listen and print one line per packet
    python3 examples/decode_pose.py --hex 4c465850...  # decode one packet given as hex
    python3 examples/decode_pose.py --file pkt.bin     # decode one packet from a file

Each decoded packet is printed as one JSON object (keys as in the byte table).
Exit status 1 if a --hex/--file packet does not verify.
"""
import json
import socket
import struct
import sys
import zlib

MAGIC = b"LFXP"
V1_LEN = 152
# Byte 0..16: magic, version, status, length, sequence, gps_week, health_mask, flags.
HEADER = struct.Struct("<4sBBHIHBB")
F64_NAMES = ["tow_s", "t_mono_s", "lat_deg", "lon_deg", "height_m", "east_m", "north_m", "up_m"]
F32_NAMES = [
    "speed_mps", "accel_mps2", "heading_deg", "yaw_rate_radps", "pitch_rad", "roll_rad",
    "sigma_east_m", "sigma_north_m", "sigma_up_m", "sigma_speed_mps", "sigma_accel_mps2",
    "sigma_heading_rad", "sigma_yaw_rate_radps", "sigma_pitch_rad", "sigma_roll_rad",
    "outage_s", "cov_en_m2",
]
BODY = struct.Struct("<" + "d" * len(F64_NAMES) + "f" * len(F32_NAMES))
STATUS = {0: "gps_aided", 1: "dead_reckoning", 2: "degraded", 3: "invalid"}
SENSORS = ["gnss", "fog", "imu", "odometer", "heading"]
FLAGS = {1: "gps_time_valid", 2: "input_overflow", 4: "recording_fault", 8: "stale", 16: "stored_state"}


class PacketError(ValueError):
    pass


def decode(data: bytes) -> dict:
    """Verify and decode one datagram; raises PacketError."""
    if len(data) < V1_LEN:
        raise PacketError(f"too short: {len(data)} bytes")
    magic, version, status, length, seq, week, health, flags = HEADER.unpack_from(data, 0)
    if magic != MAGIC:
        raise PacketError(f"bad magic {magic!r}")
    if version == 0 or length < V1_LEN or len(data) < length:
        raise PacketError(f"bad version {version} / length {length}")
    (stored,) = struct.unpack_from("<I", data, length - 4)
    computed = zlib.crc32(data[: length - 4]) & 0xFFFFFFFF
    if stored != computed:
        raise PacketError(f"CRC mismatch {stored:08x} != {computed:08x}")
    values = BODY.unpack_from(data, HEADER.size)
    out = {
        "version": version,
        "status": STATUS.get(status, "invalid"),
        "status_code": status,
        "sequence": seq,
        "gps_week": week,
        "health_mask": health,
        "healthy": [s for i, s in enumerate(SENSORS) if health >> i & 1],
        "flags": flags,
        "flag_names": [n for b, n in FLAGS.items() if flags & b],
    }
    out.update(zip(F64_NAMES + F32_NAMES, values))
    # JSON has no NaN; report unknown values as null.
    return {k: (None if isinstance(v, float) and v != v else v) for k, v in out.items()}


def listen(addr: str) -> None:
    host, port = addr.rsplit(":", 1)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((host, int(port)))
    last = None
    while True:
        data, _ = sock.recvfrom(2048)
        try:
            p = decode(data)
        except PacketError as e:
            print(json.dumps({"error": str(e)}), flush=True)
            continue
        if last is not None and (p["sequence"] - last) % 2**32 > 1:
            p["gap"] = (p["sequence"] - last) % 2**32 - 1
        last = p["sequence"]
        print(json.dumps(p), flush=True)


def main(argv) -> int:
    if len(argv) == 3 and argv[1] in ("--hex", "--file"):
        data = bytes.fromhex(argv[2]) if argv[1] == "--hex" else open(argv[2], "rb").read()
        try:
            print(json.dumps(decode(data)))
        except PacketError as e:
            print(json.dumps({"error": str(e)}))
            return 1
        return 0
    if len(argv) == 2:
        listen(argv[1])
        return 0
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv))
