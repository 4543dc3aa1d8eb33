"""Heading RMSE / max and inclination max of maghead-offline on every BROAD recording, scored as
evaluate.py does (moving = 1 and a valid reference).

    build/eval-venv/bin/python tools/eval/score_broad.py --build-dir build [--tag NAME] [-- offline args]
"""

import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import metrics  # noqa: E402
import recordings  # noqa: E402


def inclination_error_deg(q_est, q_ref):
    """The tilt part of e = q_est * inverse(q_ref): the angle between the estimated and the
    reference vertical, in deg."""
    e = metrics.multiply(q_est, metrics.conjugate(q_ref))
    # The angle by which e moves the vertical: e = twist(z) * swing; swing angle from e's x, y.
    w, x, y, z = np.moveaxis(e, -1, 0)
    return np.degrees(2.0 * np.arctan2(np.hypot(x, y), np.hypot(w, z)))


def main():
    here = Path(__file__).resolve().parent
    parser = argparse.ArgumentParser()
    parser.add_argument("--build-dir", type=Path, default=Path("build"))
    parser.add_argument("--data-dir", type=Path, default=here.parents[1] / "data",
                        help="the project's data/ (BROAD as column files in data/broad)")
    parser.add_argument("--only", default="", help="comma-separated recording prefixes")
    parser.add_argument("--keep", action="store_true", help="keep per-recording outputs with inclination")
    parser.add_argument("--out-dir", type=Path, help="where the outputs go (default BUILD_DIR/score)")
    parser.add_argument("--vqf", action="store_true", help="score VQF 2.1.2 instead")
    parser.add_argument("extra", nargs="*", help="more maghead-offline arguments (after --)")
    args = parser.parse_args()
    offline = args.build_dir / "bin" / "maghead-offline"
    out_dir = args.out_dir or args.build_dir / "score"
    out_dir.mkdir(parents=True, exist_ok=True)
    only = [s for s in args.only.split(",") if s]
    rmses = []
    for path in sorted((args.data_dir / "broad").glob("*" + recordings.COLUMN_FILE_SUFFIX)):
        if only and not any(path.name.startswith(o) for o in only):
            continue
        rec = recordings.load(path)
        if args.vqf:
            import filters
            q, _ = filters.run_vqf(rec, repeats=1)
        else:
            out = out_dir / f"{rec.name}.csv"
            in_csv = out_dir / f"{rec.name}.input.csv"  # maghead-offline reads CSV, as a user's recording is
            recordings.write_csv(rec, in_csv)
            cmd = [str(offline), "--csv", str(in_csv), "--mag-unit", "uT", "--frame", "enu", "--mode", "free",
                   "--out", str(out), *args.extra]
            subprocess.run(cmd, check=True, capture_output=True)
            in_csv.unlink()
            names, data = recordings.read_columns(out)
            q = data[:, [names.index(c) for c in ("qw", "qx", "qy", "qz")]]
        mask = metrics.scored_mask(rec.moving, rec.q_ref)
        head = metrics.heading_error_deg(q, rec.q_ref)
        incl = inclination_error_deg(q, rec.q_ref)
        rmse, worst = metrics.rmse_and_max(head, mask)
        valid = np.all(np.isfinite(rec.q_ref), axis=1)
        incl_all = float(np.nanmax(np.where(valid, incl, np.nan)))
        rmses.append(rmse)
        print(f"{rec.name[:34]:<34} heading RMSE {rmse:6.2f} max {worst:6.2f} | inclination max "
              f"{float(np.max(incl[mask])):5.2f} (all valid samples {incl_all:5.2f}) deg", flush=True)
        if args.keep:
            np.save(out_dir / f"{rec.name}.err.npy", np.stack([rec.t, head, incl, mask], axis=1))
    if rmses:
        print(f"{'mean':<34} heading RMSE {np.mean(rmses):6.2f}")


if __name__ == "__main__":
    main()
