"""Reader of the recordings: the interchange CSV (data/README.md), and the same columns in the
project's column files (data/broad/*.cols.xz, read by tools/data/colfile.py):

    t_s,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z,mag_x,mag_y,mag_z,ref_qw,ref_qx,ref_qy,ref_qz,moving

gyro rad/s, accel m/s^2, mag uT, sensor frame; ref quaternion [w x y z] rotating sensor vectors
into ENU aligned with magnetic north (nan where tracking was lost); lines starting with # are
comments. Columns are found by name. simulate() makes one with maghead-sim --csv.
"""

import csv
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "data"))
import colfile  # noqa: E402  (tools/data: the one Python reader of the column files)

COLUMN_FILE_SUFFIX = ".cols.xz"

REQUIRED_COLUMNS = ["t_s", "gyr_x", "gyr_y", "gyr_z", "acc_x", "acc_y", "acc_z", "mag_x", "mag_y", "mag_z",
                    "ref_qw", "ref_qx", "ref_qy", "ref_qz", "moving"]


@dataclass
class Recording:
    name: str
    path: Path
    t: np.ndarray        # (N,) s
    gyr: np.ndarray      # (N, 3) rad/s
    acc: np.ndarray      # (N, 3) m/s^2
    mag: np.ndarray      # (N, 3) uT
    q_ref: np.ndarray    # (N, 4) [w x y z], sensor to ENU
    moving: np.ndarray   # (N,) int
    label: str = ""      # how the table names it, when more than the file name
    # deg, east positive, where the file states it (maghead-sim's header: q_ref is against magnetic
    # north, its GNSS velocity against true north); None when unknown.
    declination_deg: float = None

    @property
    def title(self):
        return self.label or self.name

    @property
    def sample_time(self):
        return float(np.median(np.diff(self.t)))

    def __len__(self):
        return len(self.t)


_DECLINATION = re.compile(r"^#.*\bdeclination (-?[0-9.]+) deg")


def read_declination(path):
    """The declination a CSV's leading # comments state ('declination D deg'), or None."""
    with open(path) as f:
        for line in f:
            if not line.startswith("#"):
                return None
            match = _DECLINATION.match(line)
            if match:
                return float(match.group(1))
    return None


def read_columns(path):
    """The header names and the data of a CSV with # comments, as (names, 2-D float array)."""
    with open(path) as f:
        header_index = 0
        for header_index, line in enumerate(f):
            if not line.startswith("#") and line.strip():
                names = [name.strip() for name in line.strip().split(",")]
                break
        else:
            raise ValueError(f"{path}: no header line")
    # Text columns (maghead-offline's mag_status) read as NaN; only numeric columns are used.
    data = np.atleast_2d(np.genfromtxt(path, delimiter=",", comments="#", skip_header=header_index + 1))
    if data.shape[1] != len(names):
        raise ValueError(f"{path}: {len(names)} column names but {data.shape[1]} columns of data")
    return names, data


def read_text_column(path, name):
    """One column of a CSV with # comments as strings (the text columns read_columns reads as NaN)."""
    with open(path, newline="") as f:
        rows = csv.reader(line for line in f if not line.startswith("#") and line.strip())
        index = next(rows).index(name)
        return np.array([row[index].strip() for row in rows])


def read_phases(path):
    """maghead-sim --phases FILE: [(name, start_s, end_s)] in the scenario's order."""
    with open(path, newline="") as f:
        return [(row["name"], float(row["start_s"]), float(row["end_s"])) for row in csv.DictReader(f)]


def simulate(sim_binary, args, csv_path, phases_path=None, truth_path=None):
    """A drive from maghead-sim ARGS, as fast as it goes, written as an interchange CSV (and its
    phases and truth where paths are given); the Recording. RuntimeError when maghead-sim fails."""
    command = [str(sim_binary), *args, "--fast", "--out", "/dev/null", "--csv", str(csv_path)]
    command += ["--phases", str(phases_path)] if phases_path else []
    command += ["--truth", str(truth_path)] if truth_path else []
    proc = subprocess.run(command, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"`{shlex.join(command)}` failed: {proc.stderr.strip()[:300]}")
    return load(csv_path)


def load(path):
    """A recording from an interchange CSV or a column file (.cols.xz)."""
    path = Path(path)
    if path.name.endswith(COLUMN_FILE_SUFFIX):
        table = colfile.read(path)
        names = table.names
        col = {name: np.asarray(values, dtype=np.float64) for name, values in zip(names, table.columns)}
        name = path.name[:-len(COLUMN_FILE_SUFFIX)]
        declination_deg = None
    else:
        names, data = read_columns(path)
        col = {name: data[:, names.index(name)] for name in names}
        name = path.stem
        declination_deg = read_declination(path)
    missing = [c for c in REQUIRED_COLUMNS if c not in names]
    if missing:
        raise ValueError(f"{path}: missing columns {', '.join(missing)}")

    def stack(*columns):
        return np.ascontiguousarray(np.stack([col[c] for c in columns], axis=1))

    return Recording(
        name=name, path=path, t=col["t_s"],
        gyr=stack("gyr_x", "gyr_y", "gyr_z"), acc=stack("acc_x", "acc_y", "acc_z"),
        mag=stack("mag_x", "mag_y", "mag_z"), q_ref=stack("ref_qw", "ref_qx", "ref_qy", "ref_qz"),
        moving=col["moving"].astype(int), declination_deg=declination_deg)


def write_csv(rec, path):
    """The recording as an interchange CSV (what maghead-offline reads): t_s to the double it is,
    the other columns to 9 significant digits (a float32 reads back to itself), NaN as nan."""
    data = np.column_stack([rec.t, rec.gyr, rec.acc, rec.mag, rec.q_ref, rec.moving])
    np.savetxt(path, data, delimiter=",", header=",".join(REQUIRED_COLUMNS), comments="",
               fmt=["%.17g"] + ["%.9g"] * 13 + ["%d"])
