"""Leave-one-out evaluation of the parameters that were chosen on the BROAD recordings.

Free mode's accelerometer window and magnetometer tilt noise were chosen by looking at BROAD
(see the commit messages of core/estimation/heading_filter.hpp). A figure scored on the data its
parameters were chosen on says little about a user's recording, so for each recording R the
parameters are chosen again, from GRID, on the other recordings alone (lowest mean heading RMSE
there), and scored on R. The held-out column is what a user should expect; the in-sample column
is the shipped defaults on every recording, the defaults having been chosen on these recordings.
Every other parameter keeps its default in both columns: nobody tuned it on this data."""

import dataclasses
import itertools
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

import filters
import metrics
import recordings

# The tuned keys (magheadd configuration names) and the values tried; the shipped default is the
# middle value of each.
GRID = {
    "heading.free_acc_std": [0.02, 0.03, 0.045],
    "heading.free_acc_interval_s": [0.3, 0.5, 1.0],
    "heading.free_velocity_std": [0.25, 0.5, 1.0],
    "heading.mag_tilt_noise_rel": [0.02, 0.05, 0.1],
}
DEFAULTS = {key: values[1] for key, values in GRID.items()}


def _config_yaml(values):
    """The configuration file of one grid point: only the keys of GRID, under their sections."""
    sections = {}
    for key, value in values.items():
        section, name = key.split(".")
        sections.setdefault(section, []).append(f"  {name}: {value}")
    return "".join(f"{section}:\n" + "\n".join(lines) + "\n" for section, lines in sections.items())


def _rmse(offline, rec, config, name, work_dir, scored):
    """Ours' heading RMSE on REC (its interchange CSV written once) with CONFIG's keys."""
    quat, _, _ = filters.run_ours(rec, offline, work_dir, mode="free", extra_args=["--config", str(config)],
                                  name=name)
    (Path(work_dir) / f"{name}.maghead.csv").unlink()  # 81 per recording: only the figure is kept
    return metrics.rmse_and_max(metrics.heading_error_deg(quat, rec.q_ref), scored)[0]


def evaluate(recs, offline, work_dir, jobs=2, progress=print):
    """RMSE of every grid point on every recording, then each recording's held-out figure.
    Returns (points, table, results): the grid points (dicts), the RMSE table [point, recording]
    and per recording a dict with in_sample, held_out and chosen (the grid point)."""
    work_dir = Path(work_dir)
    work_dir.mkdir(parents=True, exist_ok=True)
    keys = list(GRID)
    points = [dict(zip(keys, combo)) for combo in itertools.product(*(GRID[k] for k in keys))]
    configs = []
    for index, point in enumerate(points):
        path = work_dir / f"grid_{index:03d}.yaml"
        path.write_text(_config_yaml(point))
        configs.append(path)
    table = np.full((len(points), len(recs)), np.nan)
    for r, rec in enumerate(recs):
        in_csv = work_dir / f"{rec.name}.input.csv"
        recordings.write_csv(rec, in_csv)
        as_csv = dataclasses.replace(rec, path=in_csv)  # run_ours reads an interchange CSV as it is
        scored = metrics.scored_mask(rec.moving, rec.q_ref)
        with ThreadPoolExecutor(max_workers=jobs) as pool:
            futures = [pool.submit(_rmse, offline, as_csv, configs[p], f"{rec.name}.{p:03d}", work_dir, scored)
                       for p in range(len(points))]
            for p, future in enumerate(futures):
                table[p, r] = future.result()
        in_csv.unlink()
        progress(f"leave-one-out: {rec.name}: {len(points)} parameter sets run ({r + 1} of {len(recs)})")
    default_index = points.index(DEFAULTS)
    results = []
    for r in range(len(recs)):
        others = [k for k in range(len(recs)) if k != r]
        chosen = int(np.argmin(table[:, others].mean(axis=1)))
        results.append({"in_sample": table[default_index, r], "held_out": table[chosen, r], "chosen": points[chosen]})
    return points, table, results


def describe(point):
    """The grid point as the keys that differ from the defaults ('defaults' when none does)."""
    changed = [f"{key.split('.')[1]}={value:g}" for key, value in point.items() if value != DEFAULTS[key]]
    return ", ".join(changed) if changed else "defaults"
