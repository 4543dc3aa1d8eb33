"""make eval's car drives (issue 14): simulated drives with the car's own iron, hard and soft,
fixed in the vehicle (maghead-sim --car-iron), scored after the circles as the issue's goal
reads: heading RMSE at most 1 deg, max at most 3 deg, at least 90 % of the undisturbed drive's
magnetometer samples used.

Per drive: ours (a) with the in-vehicle calibration (--calibrate-vehicle: the procedure on the
start of the file, then stage 2 on the whole file, learning while driving on top), ours (b) with
learning while driving only (vehicle mode's default), and VQF. The sensor has no hard iron of its
own (--hard-iron 0,0,0), so stage 1 (the sensor's calibration) is the identity for ours and VQF
alike: both see the magnetometer as it comes, the car's iron in it."""

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import filters
import metrics
import recordings

# Seeds that no test, regression case or tuning used (those use 1 to 14, 21 to 23, 31 to 34, 41, 45,
# 51, 61, 62, 64, 71, 99, 100, 110, 150, 201 to 205, 250, 500 and 7919): the car's iron and the
# route are drawn from the seed, so these are cars nobody chose parameters on.
SEEDS = (901, 902, 903, 904, 905)
# (name, maghead-sim arguments) of each drive, run with every seed.
DRIVES = (
    ("car-park", ["--scenario", "car-park"]),  # circles left and right, then the drive
    ("vehicle", ["--scenario", "vehicle"]),    # the drive alone: learning with GNSS alone
)
COMMON_SIM_ARGS = ["--car-iron", "--hard-iron", "0,0,0"]
GOAL_RMSE_DEG, GOAL_MAX_DEG, GOAL_USED = 1.0, 3.0, 0.9
SETTLED_DEG = 2.0  # a filter has settled from the last scored sample off by more than this on


@dataclass
class Drive:
    rec: recordings.Recording
    args: list               # maghead-sim's arguments
    after_circles_s: float   # where the scored drive starts: the end of the circles and the stop after them
    after: np.ndarray        # (N,) bool, t >= after_circles_s
    undisturbed: np.ndarray  # (N,) bool, the truth's disturbed = 0 (no power line)


def make(sim_binary, work_dir, name, args, seed):
    """One drive of DRIVES with SEED, its phases and truth beside it in WORK_DIR."""
    stem = f"car_{name}_{seed}"
    sim_args = [*args, *COMMON_SIM_ARGS, "--seed", str(seed)]
    phases_path, truth_path = work_dir / f"{stem}.phases.csv", work_dir / f"{stem}.truth.csv"
    rec = recordings.simulate(sim_binary, sim_args, work_dir / f"{stem}.csv", phases_path, truth_path)
    rec.name, rec.label = stem, f"{name} seed {seed}"
    # The circles phases and the stop after them: their end (0 where there are none).
    after_s = max((end for phase, _, end in recordings.read_phases(phases_path) if "circles" in phase), default=0.0)
    names, truth = recordings.read_columns(truth_path)
    truth_path.unlink()  # only its disturbed column is needed, and it is the largest file
    if len(truth) != len(rec):
        raise RuntimeError(f"{truth_path}: {len(truth)} rows for {len(rec)} samples")
    return Drive(rec, sim_args, after_s, rec.t >= after_s, truth[:, names.index("disturbed")] == 0)


@dataclass
class VehicleCalibration:
    """What maghead-offline --calibrate-vehicle printed (tools/maghead-offline/main.cpp)."""
    step: str                # done, failed, collecting (the recording ended first)
    failure: str             # the named failure and its detail, or why it did not finish ('' when done)
    sectors: int
    sector_count: int
    residual_pct: float      # % of the field (nan where not printed)
    residual_nt: float       # nT (nan where not printed)
    predicted_deg: float     # the predicted heading error (nan where not printed)


_CALIBRATION = re.compile(r"vehicle calibration: (\w+)(?: \((\w+): (.*)\))? after [0-9.]+ s, (\d+) of (\d+) sectors")
_QUALITY = re.compile(r"vehicle calibration: residual ([0-9.]+) % of the field \(([0-9.]+) nT\).*"
                      r"predicted heading error ([0-9.]+) deg")
_UNFINISHED = re.compile(r"the recording ends before the vehicle calibration's coverage \((.*)\)")


def parse_vehicle_calibration(log):
    """The in-vehicle calibration's result from maghead-offline's log, or None if it printed none."""
    match = _CALIBRATION.search(log)
    if not match:
        return None
    step, failure, detail, sectors, count = match.groups()
    why = f"{failure}: {detail}" if failure else ""
    if step == "collecting":  # not a failure of the procedure: the recording ended before its coverage
        unfinished = _UNFINISHED.search(log)
        why = "still collecting when the recording ends" + (f", {unfinished.group(1)}" if unfinished else "")
    quality = _QUALITY.search(log)
    residual_pct, residual_nt, predicted = (float(v) for v in quality.groups()) if quality else (np.nan,) * 3
    return VehicleCalibration(step, why, int(sectors), int(count), residual_pct, residual_nt, predicted)


@dataclass
class Score:
    rmse: float       # deg, moving samples with a reference after the circles
    max: float
    used: float       # share of the undisturbed drive's magnetometer samples after the circles used
    whole: tuple      # (RMSE, max) over the whole drive, circles included
    settled_s: float  # s after the circles from which every scored error is within SETTLED_DEG (nan: never)
    coverage: tuple = (float("nan"), float("nan"))  # whole drive: (share within 3 sigma, median sigma deg)

    @property
    def goal_met(self):
        return self.rmse <= GOAL_RMSE_DEG and self.max <= GOAL_MAX_DEG and self.used >= GOAL_USED


def score(drive, quat, mag_status=None, heading_std=None):
    """The figures of one filter's quaternions on DRIVE; used from maghead-offline's mag_status
    (nan without one): of the samples after the circles, off the power lines and with a
    magnetometer sample, those the filter used; with its published heading_std, whether that
    covers the error over the whole drive (the car's iron before it is learnt included)."""
    error = metrics.heading_error_deg(quat, drive.rec.q_ref)
    scored = metrics.scored_mask(drive.rec.moving, drive.rec.q_ref)
    used = np.nan
    if mag_status is not None:
        counted = drive.after & drive.undisturbed & (mag_status != "no_sample")
        used = float(np.mean(mag_status[counted] == "used")) if np.any(counted) else np.nan
    counted = scored & drive.after
    off = np.flatnonzero(counted & (np.abs(error) > SETTLED_DEG))
    t, start = drive.rec.t, drive.rec.t[0] + drive.after_circles_s
    if off.size == 0:
        settled_s = 0.0
    elif off[-1] == np.flatnonzero(counted)[-1]:
        settled_s = np.nan  # off at the end
    else:
        settled_s = float(t[off[-1] + 1] - start)
    coverage = (float("nan"), float("nan"))
    if heading_std is not None:
        coverage = metrics.sigma_coverage(error, heading_std, scored)
    return Score(*metrics.rmse_and_max(error, counted), used, metrics.rmse_and_max(error, scored), settled_s,
                 coverage), error


@dataclass
class Result:
    drive: Drive
    calibration: VehicleCalibration  # None when maghead-offline printed none
    ours_a: Score                    # None when the in-vehicle calibration did not finish
    ours_b: Score
    vqf: Score
    errors: dict                     # filter -> (N,) heading error, deg, for the plot


def run(drive, offline_binary, work_dir):
    """Ours (a) and (b) and VQF on one drive."""
    rec = drive.rec
    errors = {}
    try:
        quat, _, out = filters.run_ours(rec, offline_binary, work_dir, mode="vehicle",
                                        extra_args=["--calibrate-vehicle"], name=rec.name + ".a")
        ours_a, errors["ours (a)"] = score(drive, quat, out.mag_status, out.heading_std)
        log = out.log
    except filters.OursFailed as failure:  # the in-vehicle calibration did not finish: no run (a)
        if parse_vehicle_calibration(failure.log) is None:
            raise
        ours_a, log = None, failure.log
    quat, _, out = filters.run_ours(rec, offline_binary, work_dir, mode="vehicle", name=rec.name + ".b")
    ours_b, errors["ours (b)"] = score(drive, quat, out.mag_status, out.heading_std)
    quat, _ = filters.run_vqf(rec, repeats=1)
    vqf, errors["VQF"] = score(drive, quat)
    return Result(drive, parse_vehicle_calibration(log), ours_a, ours_b, vqf, errors)


def _pair(pair):
    return f"{'-':>5} {'-':>6}" if pair is None else f"{pair[0]:5.2f} {pair[1]:6.2f}"


def _figures(s, with_used=True):
    """RMSE, max (and used) after the circles; dashes where the run did not happen."""
    if s is None:
        return _pair(None) + (f" {'-':>7}" if with_used else "")
    return _pair((s.rmse, s.max)) + (f" {100.0 * s.used:5.1f} %" if with_used else "")


def _calibration_text(c):
    if c is None:
        return "no report"
    text = f"{'not finished' if c.step == 'collecting' else c.step}, {c.sectors} of {c.sector_count} sectors"
    if np.isfinite(c.residual_pct):
        text += f", residual {c.residual_pct:.2f} % ({c.residual_nt:.0f} nT), predicted {c.predicted_deg:.2f} deg"
    return text + (f" ({c.failure})" if c.failure else "")


def _settled(s):
    if s is None:
        return f"{'-':>7}"
    return f"{'never':>7}" if np.isnan(s.settled_s) else f"{s.settled_s:7.1f}"


def _coverage(s):
    if s is None or not np.isfinite(s.coverage[0]):
        return f"{'-':>7} {'-':>6}"
    return f"{100.0 * s.coverage[0]:5.1f} % {s.coverage[1]:6.2f}"


def _goal(s):
    return "-" if s is None else ("met" if s.goal_met else "missed")


def print_table(results):
    """The section of make eval's output: the in-vehicle calibration, then the figures."""
    print(f"  {'drive':<20} in-vehicle calibration (ours (a), --calibrate-vehicle)")
    for r in results:
        print(f"  {r.drive.rec.title:<20} {_calibration_text(r.calibration)}")
    print()
    print("  after the circles: heading RMSE and max (deg) over moving samples with a reference; used: the share of "
          "the undisturbed drive's magnetometer samples used")
    print(f"  goal: RMSE <= {GOAL_RMSE_DEG:g}, max <= {GOAL_MAX_DEG:g}, used >= {100 * GOAL_USED:.0f} %")
    header = (f"  {'drive':<20} {'after s':>7} | {'ours (a) RMSE max used':>22} | {'ours (b) RMSE max used':>22} | "
              f"{'VQF RMSE max':>12} | goal (a) / (b)")
    print(header)
    print("  " + "-" * (len(header) - 2))
    for r in results:
        print(f"  {r.drive.rec.title:<20} {r.drive.after_circles_s:7.1f} | {_figures(r.ours_a):>22} | "
              f"{_figures(r.ours_b):>22} | {_figures(r.vqf, False):>12} | {_goal(r.ours_a)} / {_goal(r.ours_b)}")
    for label, pick in (("(a)", lambda r: r.ours_a), ("(b)", lambda r: r.ours_b)):
        ran = [pick(r) for r in results if pick(r) is not None]
        print(f"  goal met by ours {label} on {sum(s.goal_met for s in ran)} of {len(ran)} drives it ran on")
    print()
    print(f"  settled: s after the circles from which every scored error stays within {SETTLED_DEG:g} deg")
    for r in results:
        cells = " | ".join(f"{name} {_settled(s)}" for name, s in (("ours (a)", r.ours_a), ("ours (b)", r.ours_b),
                                                                   ("VQF", r.vqf)))
        print(f"  {r.drive.rec.title:<20} {cells}")
    print()
    print("  whole drive, circles included: heading RMSE and max (deg)")
    for r in results:
        cells = " | ".join(f"{name} {_pair(s and s.whole)}"
                           for name, s in (("ours (a)", r.ours_a), ("ours (b)", r.ours_b), ("VQF", r.vqf)))
        print(f"  {r.drive.rec.title:<20} {cells}")
    print()
    print("  is ours' heading_std_deg honest? whole drive: share of scored samples with |error| <= 3 sigma, "
          "median sigma (deg)")
    for r in results:
        cells = " | ".join(f"{name} {_coverage(s)}" for name, s in (("ours (a)", r.ours_a), ("ours (b)", r.ours_b)))
        print(f"  {r.drive.rec.title:<20} {cells}")


# A car that reverses out of its parking space first (maghead-sim --reverse-first-s): it backs out
# turning by 90 deg, reverses REVERSE_S straight at 5 m/s (fast enough for a GNSS course, far longer
# than a car reverses), stops, then drives the seed's route. The IMU feels the reversing as it is.
REVERSE_S = 15.0


def run_reversed(sim_binary, name, args, seed, offline_binary, work_dir):
    """Ours (b) on the drive NAME of SEED reversing out of its parking space first: its Score."""
    drive = make(sim_binary, work_dir, name + "-reversing", [*args, "--reverse-first-s", f"{REVERSE_S:g}"], seed)
    quat, _, out = filters.run_ours(drive.rec, offline_binary, work_dir, mode="vehicle", name=drive.rec.name)
    Path(drive.rec.path).unlink()
    return score(drive, quat, out.mag_status, out.heading_std)[0]


def print_reversing(results, reversed_scores):
    """Ours (b) on each drive alone as driven and reversing out of its parking space first."""
    print()
    print(f"  reversing out of the parking space first ({REVERSE_S:g} s at 5 m/s after backing out): ours (b), "
          "whole drive RMSE and max (deg), share within 3 sigma")
    for r in results:
        if r.drive.rec.name not in reversed_scores:
            continue
        s = reversed_scores[r.drive.rec.name]
        print(f"  {r.drive.rec.title:<20} {_pair(s.whole)} {100 * s.coverage[0]:5.1f} % | "
              f"as driven {_pair(r.ours_b.whole)} {100 * r.ours_b.coverage[0]:5.1f} %")
