#!/usr/bin/env python3
"""Writes the fuzzer's seed inputs (small synthetic Xbus streams) into corpus/.

Each file is one pattern byte (the fuzzer's chunking choice) and a stream: MTData2 messages with
every data id in each precision, replies of the host protocol, errors, and junk between frames.
Run from this folder: python3 make_corpus.py
"""
import os
import struct


def frame(mid, payload=b"", bid=0xFF):
    if len(payload) > 254:
        header = bytes([bid, mid, 0xFF]) + struct.pack(">H", len(payload))
    else:
        header = bytes([bid, mid, len(payload)])
    body = header + payload
    return b"\xFA" + body + bytes([(-sum(body)) & 0xFF])


def real(value, precision):
    if precision == 0:
        return struct.pack(">f", value)
    if precision == 1:
        return struct.pack(">i", int(round(value * 2**20)))
    if precision == 2:
        fixed = int(round(value * 2**32)) & 0xFFFFFFFFFFFF
        return struct.pack(">I", fixed & 0xFFFFFFFF) + struct.pack(">H", fixed >> 32)
    return struct.pack(">d", value)


def packet(data_id, data):
    return struct.pack(">HB", data_id, len(data)) + data


REALS = {0x0810: 1, 0x2010: 4, 0x2020: 9, 0x2030: 3, 0x4010: 3, 0x4020: 3, 0x4030: 3, 0x4040: 3,
         0x5020: 1, 0x5030: 3, 0x5040: 2, 0x8020: 3, 0x8030: 4, 0x8040: 3, 0xC020: 3, 0xD010: 3}


def mtdata2(counter, precision, frame_bits=0):
    p = packet(0x1020, struct.pack(">H", counter))
    p += packet(0x1060, struct.pack(">I", 864000000 - 50 + counter * 100))
    p += packet(0x1010, struct.pack(">IHBBBBBB", 123400000, 2026, 12, 13, 14, 15, 16, 0x07))
    p += packet(0xE020, struct.pack(">I", 0x01800007))
    for data_id, count in REALS.items():
        bits = frame_bits if data_id >> 8 in (0x20, 0xD0) else 0
        p += packet(data_id | precision | bits, b"".join(real(0.5 * (i + 1), precision) for i in range(count)))
    return p


def main():
    os.makedirs("corpus", exist_ok=True)
    seeds = {}
    for precision in range(4):
        stream = b"".join(frame(0x36, mtdata2(c, precision, 4 * (c % 3))) for c in range(3))
        seeds[f"mtdata2_precision{precision}"] = bytes([precision * 5]) + stream
    gnss = packet(0x1020, b"\x00\x07") + packet(0x7010, bytes(range(94))) + packet(0x7020, bytes(8 + 4 * 3))
    gnss += packet(0x3010, struct.pack(">I", 101325)) + packet(0xE010, b"\x05") + packet(0x9990, b"\x01\x02")
    seeds["gnss_and_unknown"] = b"\x03" + frame(0x36, gnss)
    replies = (frame(0x3E) + b"junk" + frame(0x31) + frame(0x01, b"\x03\x70\x03\xF8")
               + frame(0x1D, b"MTi-G-710-2A8G4") + frame(0x13, b"\x01\x08\x02")
               + frame(0xC1, b"\x40\x20\x00\x64") + frame(0x42, b"\x03") + frame(0x42, b"\x28\x01\x02\x03\x04\x05")
               + frame(0x43, b"\x00\x00\x01\x2c") + frame(0x11) + frame(0x19, b"\x80"))
    seeds["replies"] = b"\x01" + replies
    seeds["junk_and_false_headers"] = b"\x00" + b"\xFA\xFF\x36\xFF\x07\xD0" + frame(0x36, mtdata2(1, 0)) + b"\xFA\xFA\xFA"
    for name, data in seeds.items():
        with open(os.path.join("corpus", name), "wb") as f:
            f.write(data)


if __name__ == "__main__":
    main()
