"""The filters under comparison, each run on one Recording with default parameters. Each returns
(quaternions [N, 4] [w x y z] rotating sensor vectors into ENU, cost) where cost is a
CostPerSample or None; ours adds an OursOutput."""

import re
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import metrics
import recordings

STANDARD_GRAVITY = 9.80665


@dataclass
class CostPerSample:
    ns: float
    how: str  # what was timed


# Fresh runs timed per recording, for VQF and for ours alike; the fastest counts (the others met
# a busy machine).
TIMING_RUNS = 3
# Rounds of those runs per recording, VQF's and ours' in turn, so that both meet the machine's
# quiet and busy minutes alike; the fastest of all rounds counts.
TIMING_ROUNDS = 3


def run_vqf(rec, repeats=TIMING_RUNS):
    """VQF 9-D (gyr + acc + mag). Its quaternion already rotates sensor vectors into ENU with y
    towards magnetic north. updateBatch loops over the samples in VQF's C++ code, so the time
    of the call over the sample count is the C++ core's cost (best of `repeats` fresh runs)."""
    from vqf import VQF

    best = float("inf")
    quat = None
    for _ in range(repeats):
        vqf = VQF(rec.sample_time)
        start = time.perf_counter()
        out = vqf.updateBatch(rec.gyr, rec.acc, rec.mag)
        best = min(best, time.perf_counter() - start)
        quat = out["quat9D"]
    return quat, CostPerSample(best / len(rec) * 1e9, f"VQF C++ core: updateBatch time / samples, best of {repeats}")


def run_fusion(rec):
    """x-io Fusion AHRS, default settings at the recording's rate. It takes gyro in deg/s and
    accel in g, and its default convention is NWU (x north, y west, z up); a turn of +90 deg
    about the vertical takes NWU coordinates into ENU. Called from a Python loop, so its time
    says nothing about its C code: no cost is reported."""
    import imufusion

    ahrs = imufusion.Ahrs()
    settings = imufusion.AhrsSettings()
    settings.sample_rate = 1.0 / rec.sample_time
    ahrs.set_settings(settings)
    ahrs.set_sample_period(rec.sample_time)
    gyr_deg = np.degrees(rec.gyr)
    acc_g = rec.acc / STANDARD_GRAVITY
    quat = np.empty((len(rec), 4))
    for i in range(len(rec)):
        ahrs.update(gyr_deg[i], acc_g[i], rec.mag[i])
        quat[i] = ahrs.get_quaternion()
    nwu_to_enu = metrics.about_z(np.radians(90.0))
    return metrics.multiply(nwu_to_enu, quat), None


_TIMING = re.compile(r"([0-9]+(?:\.[0-9]+)?)\s*(ns|us|µs)\s*(?:/|per)\s*sample", re.IGNORECASE)


@dataclass
class OursOutput:
    heading_std: np.ndarray  # (N,) the published heading 1-sigma, deg (None when the column is missing)
    mag_status: np.ndarray   # (N,) maghead-offline's mag_status column, strings ('used', 'rejected_norm', ...)
    log: str                 # what maghead-offline printed (its stderr)


class OursFailed(RuntimeError):
    """maghead-offline exited with an error; log is what it printed (e.g. the in-vehicle
    calibration's failure)."""

    def __init__(self, message, log):
        super().__init__(message)
        self.log = log


def input_csv(rec, out_dir):
    """(the CSV maghead-offline reads, the file written for it or None): a column file (data/broad)
    is written out as one, for the caller to remove after the run."""
    in_csv = Path(rec.path)
    if in_csv.suffix == ".csv":
        return in_csv, None
    written = Path(out_dir) / f"{rec.name}.input.csv"
    recordings.write_csv(rec, written)
    return written, written


def _ours_command(rec, offline_binary, in_csv, out_csv, mode, mag_unit, extra_args):
    declination = [] if rec.declination_deg is None else ["--declination-deg", repr(rec.declination_deg)]
    command = [str(offline_binary), "--csv", str(in_csv), "--mag-unit", mag_unit, "--frame", "enu",
               "--mode", mode, *declination, *extra_args, "--out", str(out_csv)]
    # MAGHEAD_EVAL_OURS_ARGS: more maghead-offline options for every recording (e.g. --config
    # FILE with tuning keys), for experiments; the table then says so.
    return command + shlex.split(os.environ.get("MAGHEAD_EVAL_OURS_ARGS", ""))


def run_ours(rec, offline_binary, out_dir, mode="free", mag_unit="uT", extra_args=(), name=None, timing_runs=1):
    """maghead-offline on the recording's CSV, with extra_args after the common options: quaternion
    sensor to ENU against magnetic north, cost, and an OursOutput. A recording that states its
    declination (a simulated drive, whose GNSS velocity is against true north) gives it to ours, as
    magheadd's magnetic model would, and ours' true heading is turned back to magnetic for the score. Its output
    goes to OUT_DIR/NAME.maghead.csv (NAME: the recording's name by default). Cost: the figure
    maghead-offline prints itself ('N ns/sample' or 'N us per sample'; the best of TIMING_RUNS fresh
    estimators, as VQF's is the best of its runs), else its wall time over the sample count, said so. Raises OursFailed when maghead-offline fails."""
    out_csv = Path(out_dir) / f"{name or rec.name}.maghead.csv"
    in_csv, written = input_csv(rec, out_dir)
    if written is not None and timing_runs > 1:
        os.sync()  # its 10 MB written back now, not on the other core while ours is timed
    command = _ours_command(rec, offline_binary, in_csv, out_csv, mode, mag_unit,
                            ["--timing-runs", str(timing_runs), *extra_args])
    start = time.perf_counter()
    proc = subprocess.run(command, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if written is not None:
        written.unlink()
    if proc.returncode != 0:
        raise OursFailed(f"{' '.join(command)} failed ({proc.returncode}):\n{proc.stderr.strip()}", proc.stderr)
    names, data = recordings.read_columns(out_csv)
    try:
        quat = data[:, [names.index(c) for c in ("qw", "qx", "qy", "qz")]]
    except ValueError:
        raise RuntimeError(f"{out_csv}: no qw,qx,qy,qz columns (got {','.join(names)})")
    if len(quat) != len(rec):
        raise RuntimeError(f"{out_csv}: {len(quat)} rows for {len(rec)} input samples (one per sample expected)")
    if rec.declination_deg is not None:
        # True to magnetic ENU: magnetic north lies D east of true north, a turn of +D about up.
        quat = metrics.multiply(metrics.about_z(np.radians(rec.declination_deg)), quat)
    # The heading's published 1-sigma, deg, for the consistency figures.
    heading_std = data[:, names.index("heading_std_deg")] if "heading_std_deg" in names else None
    mag_status = recordings.read_text_column(out_csv, "mag_status") if "mag_status" in names else None
    match = _TIMING.search(proc.stdout + "\n" + proc.stderr)
    if match:
        value, unit = float(match.group(1)), match.group(2).lower()
        ns = value if unit == "ns" else value * 1e3
        cost = CostPerSample(ns, f"maghead-offline's own timing of its estimator loop, best of {timing_runs}")
    else:
        cost = CostPerSample(wall / len(rec) * 1e9, "maghead-offline wall time / samples (includes start-up and file I/O)")
    return quat, cost, OursOutput(heading_std, mag_status, proc.stderr)


def valgrind_found():
    return shutil.which("valgrind") is not None


def _callgrind_instructions(command, function, work_dir):
    """Instructions executed inside FUNCTION (and what it calls) while COMMAND runs, counted by
    valgrind's callgrind: the same on a busy machine as on a quiet one."""
    with tempfile.NamedTemporaryFile(dir=work_dir, suffix=".callgrind") as out:
        proc = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out.name}",
                               f"--toggle-collect={function}", *command], capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"valgrind {' '.join(command)} failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
        for line in Path(out.name).read_text().splitlines():
            if line.startswith("summary:"):
                return int(line.split()[1])
    raise RuntimeError(f"valgrind {' '.join(command)}: no summary line in its output")


_VQF_BATCH = """
import sys
import numpy as np
from vqf import VQF
d = np.load(sys.argv[1])
VQF(float(d["sample_time"])).updateBatch(d["gyr"], d["acc"], d["mag"])
"""


def instructions_per_sample(rec, offline_binary, out_dir, mode="free"):
    """(ours, VQF): instructions per sample inside ours' Estimator::update and VQF's updateBatch
    (its C++ loop over the samples) on REC, the same options as run_ours and run_vqf."""
    out_dir = Path(out_dir)
    arrays = out_dir / f"{rec.name}.vqf-input.npz"
    np.savez(arrays, gyr=np.ascontiguousarray(rec.gyr), acc=np.ascontiguousarray(rec.acc),
             mag=np.ascontiguousarray(rec.mag), sample_time=rec.sample_time)
    try:
        vqf = _callgrind_instructions([sys.executable, "-c", _VQF_BATCH, str(arrays)], "VQF::updateBatch(*", out_dir)
    finally:
        arrays.unlink()
    in_csv, written = input_csv(rec, out_dir)
    command = _ours_command(rec, offline_binary, in_csv, out_dir / f"{rec.name}.counted.maghead.csv", mode, "uT", [])
    try:
        ours = _callgrind_instructions(command, "maghead::estimation::Estimator::update(*", out_dir)
    finally:
        if written is not None:
            written.unlink()
    return ours / len(rec), vqf / len(rec)
