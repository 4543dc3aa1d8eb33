"""make eval: ours (maghead-offline), VQF and x-io Fusion on the BROAD recordings and on simulated
drives; heading error per data/README.md; one table, PNG plots in BUILD_DIR/eval/. Then the car
drives of car_drives.py (the car's own iron: ours with and without the in-vehicle calibration, VQF).

Run through tools/eval/run BUILD_DIR, which prepares the virtual environment."""

import argparse
import dataclasses
import os
import shlex
import sys
from pathlib import Path

import numpy as np

import car_drives
import filters
import leave_one_out
import metrics
import recordings

# VQF with default parameters on the ten BROAD trials of data/broad, heading RMSE in deg, as
# measured on the CSVs they were converted from (the data folder this project was developed beside).
PUBLISHED_VQF_RMSE_DEG = {"03": 1.88, "05": 0.92, "07": 1.43, "10": 1.78, "14": 0.61, "15": 2.26, "25": 1.57,
                          "30": 2.25, "32": 7.65, "35": 0.86}
PUBLISHED_DIGITS_TOLERANCE_DEG = 0.005 + 1e-9  # the figures are printed to 0.01 deg


def parse_args():
    here = Path(__file__).resolve().parent
    default_data = os.environ.get("MAGHEAD_DATA_DIR", str(here.parents[1] / "data"))
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--build-dir", required=True, type=Path)
    parser.add_argument("--data-dir", default=default_data, type=Path,
                        help="the project's data/ (default; MAGHEAD_DATA_DIR overrides): BROAD from DATA_DIR/broad")
    parser.add_argument("--no-fusion", action="store_true", help="skip x-io Fusion (its Python loop is the slow part)")
    parser.add_argument("--no-leave-one-out", action="store_true",
                        help="skip the leave-one-out evaluation (81 parameter sets on each BROAD recording)")
    parser.add_argument("--no-car", action="store_true", help="skip the car drives (simulated, with the car's iron)")
    parser.add_argument("--car-only", action="store_true", help="only the car drives (no BROAD, no other drive)")
    parser.add_argument("--instructions", action="store_true",
                        help="also count ours' and VQF's instructions per sample with valgrind (about 30 s a recording)")
    return parser.parse_args()


def simulated_drives(build_dir, work_dir):
    """Recordings from BUILD_DIR/bin/maghead-sim --csv, if that tool exists. Each entry of
    MAGHEAD_EVAL_SIM_ARGS (';'-separated argument lists) is one drive; by default one drive
    with no hard iron."""
    sim = build_dir / "bin" / "maghead-sim"
    if not sim.exists():
        print(f"simulated drives: skipped, {sim} does not exist (branch sim not merged or not built)")
        return []
    arg_sets = [shlex.split(a) for a in os.environ.get("MAGHEAD_EVAL_SIM_ARGS", "").split(";")] or [[]]
    drives = []
    for index, extra in enumerate(arg_sets):
        # A car drive with no hard iron: the filters are compared on motion, not on calibration.
        defaults = ["--scenario", "vehicle", "--hard-iron", "0,0,0"] if not extra else []
        try:
            rec = recordings.simulate(sim, [*defaults, *extra], work_dir / f"sim_drive_{index}.csv")
        except (RuntimeError, ValueError) as error:
            print(f"simulated drive {index}: skipped, {error}")
            continue
        rec.name = f"sim_drive_{index}"
        rec.label = rec.name + (f" ({shlex.join(extra)})" if extra else "")
        drives.append(rec)
    return drives


def fastest_costs(rec, offline, out_dir, mode, costs):
    """COSTS (name -> CostPerSample of the runs already made) with TIMING_ROUNDS - 1 more rounds of
    VQF's and ours' timing runs in turn: each keeps its fastest."""
    in_csv, written = filters.input_csv(rec, out_dir)
    as_csv = dataclasses.replace(rec, path=in_csv)
    try:
        for _ in range(filters.TIMING_ROUNDS - 1):
            again = {"VQF": filters.run_vqf(rec)[1],
                     "ours": filters.run_ours(as_csv, offline, out_dir, mode=mode, name=f"{rec.name}.timing",
                                              timing_runs=filters.TIMING_RUNS)[1]}
            for name, cost in again.items():
                if name in costs and cost.ns < costs[name].ns:
                    costs[name] = cost
    finally:
        if written is not None:
            written.unlink()
    return costs


def format_pair(pair):
    rmse, worst = pair
    return f"{rmse:6.2f} {worst:7.2f}" if np.isfinite(rmse) else f"{'-':>6} {'-':>7}"


def plot(rec, errors, scored, out_png):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(11, 4.2), constrained_layout=True)
    t = rec.t - rec.t[0]
    # Shade what the metric does not score (at rest, or no reference).
    unscored = ~scored
    edges = np.flatnonzero(np.diff(np.concatenate([[0], unscored.astype(int), [0]])))
    for start, stop in zip(edges[::2], edges[1::2]):
        ax.axvspan(t[start], t[min(stop, len(t) - 1)], color="0.92", lw=0)
    # ours drawn on top; the car drives have ours with (a) and without (b) the in-vehicle calibration
    styles = {"VQF": ("tab:orange", 1.0), "ours (b)": ("tab:green", 1.0), "ours": ("tab:blue", 1.1),
              "ours (a)": ("tab:blue", 1.1)}
    worst_scored = 1.0
    for name, (color, width) in styles.items():
        if name not in errors:
            continue
        worst_scored = max(worst_scored, float(np.nanmax(np.abs(errors[name][scored]), initial=0.0)))
        error = np.where(np.all(np.isfinite(rec.q_ref), axis=1), errors[name], np.nan)
        rmse, worst = metrics.rmse_and_max(errors[name], scored)
        ax.plot(t, error, color=color, lw=width, label=f"{name}: RMSE {rmse:.2f} deg, max {worst:.2f} deg")
    ax.axhline(0.0, color="0.5", lw=0.6)
    # Scale to the scored samples, so that a filter still converging before the first move does
    # not squash the part that counts.
    ax.set_ylim(-1.1 * worst_scored, 1.1 * worst_scored)
    ax.set_xlabel("time since start (s)")
    ax.set_ylabel("heading error (deg)")
    ax.set_title(f"{rec.title}: heading error against the reference (grey: not scored)")
    ax.set_xlim(t[0], t[-1])
    ax.grid(alpha=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, frameon=False)
    fig.savefig(out_png, dpi=110)
    plt.close(fig)


def print_leave_one_out(recs, offline, work_dir, vqf_rmse):
    """The held-out figures beside the in-sample ones (leave_one_out.py says what each means)."""
    print()
    grid = ", ".join(f"{k} {'/'.join(f'{v:g}' for v in vs)}" for k, vs in leave_one_out.GRID.items())
    print(f"Leave-one-out over the tuned free-mode parameters ({grid}):")
    print("for each recording, the set with the lowest mean RMSE on the other nine, scored on it")
    _, _, results = leave_one_out.evaluate(recs, offline, work_dir, progress=lambda line: print("  " + line))
    header = f"  {'recording':<46} | {'in-sample':>9} | {'held-out':>8} | {'VQF':>5} | chosen on the others"
    print(header)
    print("  " + "-" * (len(header) - 2))
    for rec, result in zip(recs, results):
        vqf = vqf_rmse.get(rec.name, np.nan)
        print(f"  {rec.title[:46]:<46} | {result['in_sample']:9.2f} | {result['held_out']:8.2f} | {vqf:5.2f} | "
              f"{leave_one_out.describe(result['chosen'])}")
    in_sample = np.mean([r["in_sample"] for r in results])
    held_out = np.mean([r["held_out"] for r in results])
    vqf_mean = np.mean([vqf_rmse[rec.name] for rec in recs]) if all(rec.name in vqf_rmse for rec in recs) else np.nan
    print(f"  {'mean RMSE':<46} | {in_sample:9.2f} | {held_out:8.2f} | {vqf_mean:5.2f} |")


def print_car_drives(build_dir, offline, work_dir):
    """The car drives of car_drives.py: the in-vehicle calibration, ours with and without it, VQF."""
    print()
    sim = build_dir / "bin" / "maghead-sim"
    seeds = ", ".join(str(seed) for seed in car_drives.SEEDS)
    print(f"Car drives, the car's own iron in them (maghead-sim {' '.join(car_drives.COMMON_SIM_ARGS)}: stage 1 "
          f"the identity for ours and VQF), seeds {seeds} (used by no test or tuning):")
    missing = [str(p) for p in (sim, offline) if not p.exists()]
    if missing:
        print(f"  skipped, {' and '.join(missing)} missing")
        return
    work_dir.mkdir(parents=True, exist_ok=True)
    results, reversed_scores = [], {}
    for name, args in car_drives.DRIVES:
        for seed in car_drives.SEEDS:
            try:
                drive = car_drives.make(sim, work_dir, name, args, seed)
                result = car_drives.run(drive, offline, work_dir)
                if drive.after_circles_s == 0.0:  # a drive alone: it may start by reversing
                    reversed_scores[drive.rec.name] = car_drives.run_reversed(sim, name, args, seed, offline,
                                                                              work_dir)
            except (RuntimeError, ValueError) as error:
                print(f"  {name} seed {seed}: skipped, {error}")
                continue
            results.append(result)
            scored = metrics.scored_mask(drive.rec.moving, drive.rec.q_ref) & drive.after
            plot(drive.rec, result.errors, scored, work_dir / f"{drive.rec.name}_heading_error.png")
    car_drives.print_table(results)
    car_drives.print_reversing(results, reversed_scores)
    print(f"  Plots: {work_dir}/*_heading_error.png (grey: the circles, rests and no reference)")


def main():
    args = parse_args()
    metrics.self_check()
    build_dir = args.build_dir.resolve()
    out_dir = build_dir / "eval"
    out_dir.mkdir(parents=True, exist_ok=True)
    offline = build_dir / "bin" / "maghead-offline"
    if args.car_only:
        print_car_drives(build_dir, offline, out_dir / "car")
        return
    broad_dir = args.data_dir / "broad"
    paths = sorted(broad_dir.glob("*" + recordings.COLUMN_FILE_SUFFIX))
    if not paths:
        sys.exit(f"no BROAD recordings in {broad_dir}")

    if not offline.exists():
        print(f"ours: skipped, {offline} does not exist (branch estimation not merged or not built)")
    items = [(recordings.load(p), "free") for p in paths]
    items += [(rec, "vehicle") for rec in simulated_drives(build_dir, out_dir)]

    filter_names = ["ours", "VQF"] + ([] if args.no_fusion else ["Fusion"])
    rows = []
    costs = {}
    rec_costs = {}  # recording -> filter -> ns per sample, measured one after the other
    consistency = {}  # recording -> (share within 3 sigma, median sigma) of ours
    rec_instructions = {}  # recording -> (ours, VQF) instructions per sample
    for rec, mode in items:
        scored = metrics.scored_mask(rec.moving, rec.q_ref)
        errors, results = {}, {}
        runners = {"VQF": lambda: filters.run_vqf(rec)}
        if not args.no_fusion:
            runners["Fusion"] = lambda: filters.run_fusion(rec)
        if offline.exists():
            runners["ours"] = lambda: filters.run_ours(rec, offline, out_dir, mode=mode,
                                                      timing_runs=filters.TIMING_RUNS)
        measured = {}
        for name, run in runners.items():
            try:
                quat, cost, *rest = run()
            except RuntimeError as error:
                print(f"{name} on {rec.title}: failed: {error}")
                continue
            errors[name] = metrics.heading_error_deg(quat, rec.q_ref)
            if name == "ours" and rest[0].heading_std is not None:
                consistency[rec.name] = metrics.sigma_coverage(errors[name], rest[0].heading_std, scored)
            results[name] = metrics.rmse_and_max(errors[name], scored)
            if cost is not None:
                measured[name] = cost
        if "ours" in measured and "VQF" in measured:
            measured = fastest_costs(rec, offline, out_dir, mode, measured)
        for name, cost in measured.items():
            costs.setdefault(name, []).append((cost, len(rec)))
            rec_costs.setdefault(rec.title, {})[name] = cost.ns
        if args.instructions and offline.exists():
            if filters.valgrind_found():
                rec_instructions[rec.title] = filters.instructions_per_sample(rec, offline, out_dir, mode=mode)
            else:
                print("instructions: valgrind not found (Debian: apt-get install valgrind)")
        rows.append((rec, int(scored.sum()), results))
        png = out_dir / f"{rec.name}_heading_error.png"
        plot(rec, errors, scored, png)

    # The table.
    header = f"{'recording':<46} {'scored':>7} " + " ".join(f"| {n + ' RMSE max':>14}" for n in filter_names)
    print()
    print("Heading error (deg), e = q_est * inverse(q_ref) about the vertical, over moving samples with a reference")
    print(header)
    print("-" * len(header))
    for rec, n_scored, results in rows:
        cells = " ".join(f"| {format_pair(results.get(n, (np.nan, np.nan))):>14}" for n in filter_names)
        print(f"{rec.title[:46]:<46} {n_scored:>7} {cells}")
    broad_rows = [r for r in rows if r[0].path.parent == broad_dir]
    means = []
    for n in filter_names:
        values = [r[2][n][0] for r in broad_rows if n in r[2]]
        means.append(f"{np.mean(values):6.2f} {'':>7}" if len(values) == len(broad_rows) else f"{'-':>6} {'':>7}")
    print(f"{'mean RMSE over the BROAD recordings':<46} {'':>7} " + " ".join(f"| {m:>14}" for m in means))

    print()
    print("Is ours' heading_std_deg honest? Share of scored samples with |error| <= 3 sigma, and the median sigma")
    for rec, _, _ in rows:
        if rec.name in consistency:
            share, median = consistency[rec.name]
            print(f"  {rec.title[:46]:<46} {100.0 * share:6.1f} % within 3 sigma, median sigma {median:6.2f} deg")

    if not args.no_car:
        print_car_drives(build_dir, offline, out_dir / "car")

    if offline.exists() and not args.no_leave_one_out:
        print_leave_one_out([r[0] for r in broad_rows], offline, out_dir / "leave-one-out",
                            {r[0].name: r[2]["VQF"][0] for r in broad_rows if "VQF" in r[2]})

    print()
    print("Cost per sample, measured in this run:")
    for name, entries in costs.items():
        total_samples = sum(n for _, n in entries)
        mean_ns = sum(c.ns * n for c, n in entries) / total_samples
        print(f"  {name:<6} {mean_ns / 1000:8.3f} us  ({entries[0][0].how}; mean over {total_samples} samples)")
    if "ours" not in costs:
        print("  ours   -        (maghead-offline not available)")
    else:
        print(f"  per recording, ours and VQF timed in turn, {filters.TIMING_ROUNDS} rounds (ns; ours / VQF):")
        for title, by_filter in rec_costs.items():
            if "ours" in by_filter and "VQF" in by_filter:
                print(f"    {title[:46]:<46} {by_filter['ours']:8.1f} {by_filter['VQF']:8.1f}  "
                      f"{by_filter['ours'] / by_filter['VQF']:5.2f}")
    if not args.no_fusion:
        print("  Fusion -        (run from a Python loop: its time would measure Python, not Fusion)")
    if rec_instructions:
        print("  instructions per sample inside ours' Estimator::update and VQF's updateBatch (valgrind"
              " callgrind; ours, VQF, ours / VQF):")
        for title, (ours, vqf) in rec_instructions.items():
            print(f"    {title[:46]:<46} {ours:8.0f} {vqf:8.0f}  {ours / vqf:5.2f}")
        broad = [rec_instructions[r[0].title] for r in broad_rows if r[0].title in rec_instructions]
        if broad:
            ours_mean, vqf_mean = np.mean([o for o, _ in broad]), np.mean([v for _, v in broad])
            print(f"    {'mean over the BROAD recordings':<46} {ours_mean:8.0f} {vqf_mean:8.0f}  "
                  f"{ours_mean / vqf_mean:5.2f}")

    # VQF against the published figures: a mismatch means frames, units or quaternion order are off.
    print()
    mismatches = []
    for rec, _, results in broad_rows:
        published = PUBLISHED_VQF_RMSE_DEG.get(rec.name[:2])
        if published is None or "VQF" not in results:
            continue
        if abs(results["VQF"][0] - published) > PUBLISHED_DIGITS_TOLERANCE_DEG:
            mismatches.append(f"{rec.name}: {results['VQF'][0]:.3f} vs published {published:.2f}")
    if mismatches:
        print("WARNING: VQF does not reproduce the published figures (check frames, units, quaternion order):")
        for m in mismatches:
            print("  " + m)
    else:
        checked = [rec.name[:2] for rec, _, results in broad_rows if rec.name[:2] in PUBLISHED_VQF_RMSE_DEG and "VQF" in results]
        figures = " / ".join(f"{PUBLISHED_VQF_RMSE_DEG[k]:.2f}" for k in checked)
        print(f"VQF reproduces the published BROAD figures ({figures} deg RMSE) to 0.01 deg.")
    print(f"Plots: {out_dir}/*_heading_error.png")


if __name__ == "__main__":
    main()
