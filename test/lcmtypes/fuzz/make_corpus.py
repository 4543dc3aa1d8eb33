#!/usr/bin/env python3
"""Writes the seeds of fuzz_lcm into test/lcmtypes/fuzz/corpus: one well-formed message of each
type (selector byte, then the encoding without its fingerprint, which the target puts back), and
the 29-byte command_t that once killed magheadd. Run after a build, from the project root:

    PYTHONPATH=build/lcmtypes/python python3 test/lcmtypes/fuzz/make_corpus.py
"""
import pathlib
import struct

from maghead import applied_t, calibration_t, command_t, heading_t, imu_sample_t, raw_t, status_t

here = pathlib.Path(__file__).resolve().parent / "corpus"
here.mkdir(exist_ok=True)

command = command_t()
command.command = command_t.CMD_SAVE_CALIBRATION
command.argument = "/var/lib/magheadd/calibration.yaml"
command.mac = bytes(32)  # lcm-gen starts a byte array as str, which encode() refuses
status = status_t()
status.product_code, status.firmware, status.device = "MTi-G-710-2A8G4", "1.8.2", "/dev/ttyUSB0"
calibration = calibration_t()
calibration.message = "hold the x axis up and keep still"
raw = raw_t()
raw.device, raw.phase = "/dev/ttyUSB0", raw_t.PHASE_MEASURING
raw.data = bytes([0xFA, 0xFF, 0x36, 0x00, 0xCB])  # an empty MTData2 frame
raw.length = len(raw.data)
applied = applied_t()
applied.action = applied_t.ACTION_START_CALIBRATION
applied.argument = "three-axis"
seeds = {"command": (0, command), "status": (1, status), "calibration": (2, calibration),
         "heading": (3, heading_t()), "imu_sample": (4, imu_sample_t()),
         "raw": (5, raw), "applied": (6, applied)}
for name, (selector, message) in seeds.items():
    (here / name).write_bytes(bytes([selector]) + message.encode()[8:])
# utime, device_id, command, then a string length of 0 and nothing after it.
killer = struct.pack(">qqbi", 0, 0, command_t.CMD_SAVE_CALIBRATION, 0)
(here / "command_length_zero").write_bytes(bytes([0]) + killer)
# A raw_t whose length says more bytes than follow (and more than MAX_CHUNK).
raw_lie = struct.pack(">qqqib", 0, 0, 0, 0, 1) + struct.pack(">i", 1) + b"\0" + struct.pack(">i", 100000)
(here / "raw_length_past_end").write_bytes(bytes([5]) + raw_lie)
