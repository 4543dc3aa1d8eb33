"""Reader of the interchange CSV (shared/data/README.md):

    t_s,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z,mag_x,mag_y,mag_z,ref_qw,ref_qx,ref_qy,ref_qz,moving

gyro rad/s, accel m/s^2, mag uT, sensor frame; ref quaternion [w x y z] rotating sensor vectors
into ENU aligned with magnetic north (nan where tracking was lost); lines starting with # are
comments. Columns are found by name.
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np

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

    @property
    def title(self):
        return self.label or self.name

    @property
    def sample_time(self):
        return float(np.median(np.diff(self.t)))

    def __len__(self):
        return len(self.t)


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


def load(path):
    path = Path(path)
    names, data = read_columns(path)
    missing = [c for c in REQUIRED_COLUMNS if c not in names]
    if missing:
        raise ValueError(f"{path}: missing columns {', '.join(missing)}")
    col = {name: data[:, names.index(name)] for name in names}

    def stack(*columns):
        return np.ascontiguousarray(np.stack([col[c] for c in columns], axis=1))

    return Recording(
        name=path.stem, path=path, t=col["t_s"],
        gyr=stack("gyr_x", "gyr_y", "gyr_z"), acc=stack("acc_x", "acc_y", "acc_z"),
        mag=stack("mag_x", "mag_y", "mag_z"), q_ref=stack("ref_qw", "ref_qx", "ref_qy", "ref_qz"),
        moving=col["moving"].astype(int))
