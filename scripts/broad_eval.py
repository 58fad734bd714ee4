#!/usr/bin/env python3
"""BROAD evaluation: ecompass EKF and UKF against VQF and x-io Fusion, in one run.

Usage (from the repository root):

    pip install numpy vqf imufusion
    python3 scripts/broad_eval.py [--data DIR] [--no-build] [--param key=value ...]
    python3 scripts/broad_eval.py --only ecompass,ekf   # the gyro-less eCompass too (pip install . first)
    python3 scripts/broad_eval.py --ecompass-vs-raw     # the eCompass beside the raw heading, moving and at rest
    python3 scripts/broad_eval.py --ecompass-loto       # leave-one-trial-out over its tunables' grid
    python3 scripts/broad_eval.py --fusion-table        # EKF vs VQF: movement and rest, ratios (issue 16)
    python3 scripts/broad_eval.py --fusion-loto k=a,b [k2=c,d ...]   # leave-one-trial-out over a grid

For each trial in DIR (default ../shared/data/broad relative to the repository, or
/work/shared/data/broad) the script decompresses the gzip CSV, runs the Rust example
`crates/ecompass-core/examples/broad.rs` (EKF and UKF, default settings unless --param is given),
runs VQF 2.1.2 (defaults, 9-D) and imufusion's Ahrs (settings below) on the same samples, and
prints total / heading / inclination RMSE (degrees) per trial and the mean, plus time per sample.

Metrics (BROAD paper): q_err = q_est * q_ref^-1, total = 2 acos|w|, heading = 2 atan|z/w|,
inclination = 2 acos sqrt(w^2 + z^2); RMSE over movement samples with a finite reference.
Every estimator is causal and starts from the first sample.
"""
import argparse
import gzip
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RATE = 2000.0 / 7.0


def find_data():
    for d in (os.path.join(ROOT, "..", "shared", "data", "broad"), "/work/shared/data/broad"):
        if os.path.isdir(d):
            return os.path.abspath(d)
    sys.exit("BROAD data not found; pass --data DIR")


def load(path):
    with gzip.open(path, "rt") as f:
        data = np.genfromtxt(f, delimiter=",", names=True)
    cols = lambda *n: np.column_stack([data[c] for c in n]).astype(np.float64)
    return {
        "gyr": cols("gyr_x", "gyr_y", "gyr_z"),
        "acc": cols("acc_x", "acc_y", "acc_z"),
        "mag": cols("mag_x", "mag_y", "mag_z"),
        "quat": cols("quat_w", "quat_x", "quat_y", "quat_z"),
        "movement": data["movement"] == 1,
    }


def qmul(a, b):
    w1, x1, y1, z1 = a.T
    w2, x2, y2, z2 = b.T
    return np.column_stack([
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ])


def errors(q_est, trial, rest=False):
    """Total, heading and inclination RMSE (degrees) over the movement samples (or, with
    `rest`, over the rest samples, `movement == 0`)."""
    q_ref = trial["quat"]
    phase = ~trial["movement"] if rest else trial["movement"]
    ok = phase & np.all(np.isfinite(q_ref), axis=1)
    q_ref_inv = q_ref[ok] * np.array([1.0, -1.0, -1.0, -1.0])
    e = qmul(q_est[ok], q_ref_inv)
    e /= np.linalg.norm(e, axis=1, keepdims=True)
    w, z = np.abs(e[:, 0]), e[:, 3]
    total = 2.0 * np.arccos(np.clip(w, 0.0, 1.0))
    heading = 2.0 * np.arctan(np.abs(z / np.maximum(w, 1e-12)))
    incl = 2.0 * np.arccos(np.clip(np.sqrt(w ** 2 + z ** 2), 0.0, 1.0))
    rmse = lambda x: float(np.degrees(np.sqrt(np.mean(x ** 2))))
    return rmse(total), rmse(heading), rmse(incl)


def within_2sigma(q_est, diag, trial):
    """Fractions of movement samples whose heading / inclination error is within ±2σ."""
    q_ref = trial["quat"]
    ok = trial["movement"] & np.all(np.isfinite(q_ref), axis=1)
    e = qmul(q_est[ok], q_ref[ok] * np.array([1.0, -1.0, -1.0, -1.0]))
    e /= np.linalg.norm(e, axis=1, keepdims=True)
    w, z = np.abs(e[:, 0]), e[:, 3]
    heading = 2.0 * np.arctan(np.abs(z / np.maximum(w, 1e-12)))
    incl = 2.0 * np.arccos(np.clip(np.sqrt(w ** 2 + z ** 2), 0.0, 1.0))
    return float(np.mean(heading <= 2 * diag[ok, 0])), float(np.mean(incl <= 2 * diag[ok, 1]))


def run_vqf(trial):
    from vqf import VQF
    t0 = time.perf_counter()
    v = VQF(1.0 / RATE)
    out = v.updateBatch(np.ascontiguousarray(trial["gyr"]), np.ascontiguousarray(trial["acc"]),
                        np.ascontiguousarray(trial["mag"]))
    dt = time.perf_counter() - t0
    return out["quat9D"], dt


def run_ecompass(trial, **tuning):
    # The gyro-less eCompass (accelerometer + magnetometer only) through the installed Python
    # package (`pip install .`), default settings unless `tuning` keywords are given, reference
    # field learned at start-up.
    import ecompass
    t0 = time.perf_counter()
    q = ecompass.ECompass(RATE, "ENU", **tuning).update_batch(trial["acc"], trial["mag"], skip_invalid=True)
    return q, time.perf_counter() - t0


def raw_orientation(acc, mag):
    """The per-sample tilt-compensated orientation (TRIAD: accelerometer up + magnetometer, no
    filter), body FLU to ENU, as scalar-first quaternions."""
    up = acc / np.linalg.norm(acc, axis=1, keepdims=True)
    east = np.cross(mag, up)
    east /= np.linalg.norm(east, axis=1, keepdims=True)
    north = np.cross(up, east)
    r = np.stack([east, north, up], axis=1)  # rows: the earth axes in body coordinates
    # Shepperd's method, branch by the largest of the trace and the diagonal.
    q = np.empty((len(r), 4))
    tr = r[:, 0, 0] + r[:, 1, 1] + r[:, 2, 2]
    cases = np.argmax(np.column_stack([tr, r[:, 0, 0], r[:, 1, 1], r[:, 2, 2]]), axis=1)
    for c in range(4):
        m = cases == c
        rr = r[m]
        if c == 0:
            s = 2.0 * np.sqrt(1.0 + tr[m])
            q[m] = np.column_stack([0.25 * s, (rr[:, 2, 1] - rr[:, 1, 2]) / s,
                                    (rr[:, 0, 2] - rr[:, 2, 0]) / s, (rr[:, 1, 0] - rr[:, 0, 1]) / s])
        else:
            i = c - 1
            j, k = (i + 1) % 3, (i + 2) % 3
            s = 2.0 * np.sqrt(1.0 + rr[:, i, i] - rr[:, j, j] - rr[:, k, k])
            out = np.empty((m.sum(), 4))
            out[:, 0] = (rr[:, k, j] - rr[:, j, k]) / s
            out[:, 1 + i] = 0.25 * s
            out[:, 1 + j] = (rr[:, j, i] + rr[:, i, j]) / s
            out[:, 1 + k] = (rr[:, k, i] + rr[:, i, k]) / s
            q[m] = out
    return q * np.where(q[:, :1] < 0, -1.0, 1.0)


def ecompass_table(data_dir, trials=None, **tuning):
    """The eCompass (defaults or `tuning` keywords, causal from the first sample) beside the raw
    heading on every trial in `data_dir` (or the already loaded `trials`: name → trial): per
    trial, the heading RMSE in movement and at rest, both (degrees)."""
    rows = []
    if trials is None:
        trials = {f.split(".")[0]: load(os.path.join(data_dir, f))
                  for f in sorted(os.listdir(data_dir)) if f.endswith(".csv.gz")}
    for name, trial in trials.items():
        q, _ = run_ecompass(trial, **tuning)
        raw = raw_orientation(trial["acc"], trial["mag"])
        rows.append({
            "trial": name,
            "moving": errors(q, trial)[1], "raw_moving": errors(raw, trial)[1],
            "rest": errors(q, trial, rest=True)[1], "raw_rest": errors(raw, trial, rest=True)[1],
        })
    return rows


def print_ecompass_table(rows):
    print(f"{'trial':34s} {'moving':>8s} {'raw':>8s} {'ratio':>6s} {'rest':>7s} {'raw':>7s} {'ratio':>6s}")
    for r in rows:
        print(f"{r['trial']:34s} {r['moving']:8.2f} {r['raw_moving']:8.2f} {r['moving'] / r['raw_moving']:6.3f}"
              f" {r['rest']:7.2f} {r['raw_rest']:7.2f} {r['rest'] / r['raw_rest']:6.3f}")
    mean = lambda k: float(np.mean([r[k] for r in rows]))
    median = float(np.median([r["moving"] / r["raw_moving"] for r in rows]))
    print(f"{'mean':34s} {mean('moving'):8.2f} {mean('raw_moving'):8.2f} {mean('moving') / mean('raw_moving'):6.3f}"
          f" {mean('rest'):7.2f} {mean('raw_rest'):7.2f} {mean('rest') / mean('raw_rest'):6.3f}"
          f"   (per-trial median ratio, moving: {median:.3f})")


# The eCompass tunables the defaults were chosen among, and the values tried.
LOTO_GRID = {
    "rejection_gain": [3.0, 10.0],
    "manoeuvre_threshold": [1.0, 1.3],
    "tolerance_spreads": [2.5, 4.0],
    "turn_rate": [0.55, 1.0],
    "tilt_rate_time": [0.07, 0.1],
}


def ecompass_loto(data_dir):
    """Leave-one-trial-out over LOTO_GRID: for each trial, the grid point with the lowest mean
    movement ratio to the raw heading on the other seven, scored on the held-out trial (movement
    and rest), beside the defaults."""
    import itertools
    trials = {f.split(".")[0]: load(os.path.join(data_dir, f))
              for f in sorted(os.listdir(data_dir)) if f.endswith(".csv.gz")}
    tables = {}
    for values in itertools.product(*LOTO_GRID.values()):
        tuning = dict(zip(LOTO_GRID, values))
        tables[values] = {r["trial"]: r for r in ecompass_table(data_dir, trials, **tuning)}
    default = {r["trial"]: r for r in ecompass_table(data_dir, trials)}
    ratio = lambda table, names, k: sum(table[n][k] for n in names) / sum(table[n]["raw_" + k] for n in names)
    print(f"grid: {LOTO_GRID}")
    print(f"{'held-out trial':34s} {'chosen on the other 7':28s} {'moving':>7s} {'ratio':>6s} {'rest':>6s} {'ratio':>6s}"
          f" | defaults: {'ratio':>6s} {'rest ratio':>10s}")
    held = {}
    for h in trials:
        others = [n for n in trials if n != h]
        best = min(tables, key=lambda v: ratio(tables[v], others, "moving"))
        held[h] = tables[best][h]
        r, d = held[h], default[h]
        print(f"{h:34s} {str(best):28s} {r['moving']:7.2f} {r['moving'] / r['raw_moving']:6.3f}"
              f" {r['rest']:6.2f} {r['rest'] / r['raw_rest']:6.3f} | {d['moving'] / d['raw_moving']:15.3f}"
              f" {d['rest'] / d['raw_rest']:10.3f}")
    names = list(trials)
    med = lambda table: float(np.median([table[n]["moving"] / table[n]["raw_moving"] for n in names]))
    print(f"held-out: moving {ratio(held, names, 'moving'):.3f} (median {med(held):.3f}), rest {ratio(held, names, 'rest'):.3f};"
          f" defaults: moving {ratio(default, names, 'moving'):.3f} (median {med(default):.3f}), rest {ratio(default, names, 'rest'):.3f}")


def run_filter(trial, name, filt="ekf", params=(), tmp=None):
    """The Rust EKF or UKF (`crates/ecompass-core/examples/broad.rs`, built) on `trial`, with
    `params` ("key=value" FusionSettings overrides); quaternions (N, 4)."""
    exe = os.path.join(ROOT, "target", "release", "examples", "broad")
    with tempfile.TemporaryDirectory(dir=tmp) as d:
        raw = os.path.join(d, name + ".f32")
        np.column_stack([trial["gyr"], trial["acc"], trial["mag"]]).astype("<f4").tofile(raw)
        out = os.path.join(d, name + ".out")
        cmd = [exe, raw, str(RATE), "--filter", filt, "--out", out]
        for p in params:
            cmd += ["--param", p]
        subprocess.run(cmd, check=True, capture_output=True, text=True)
        return np.fromfile(out, dtype="<f4").reshape(-1, 4).astype(np.float64)


def measure_mag_delay(trial, max_lag=10):
    """The magnetometer's latency behind the gyroscope, s, measured from the data alone (not from
    any filter's error) by the installed package's `estimate_mag_delay`: the lag at which the gyro
    best predicts how the field turns in the body frame, dm/dt = m × ω."""
    import ecompass
    return ecompass.estimate_mag_delay(trial["gyr"], trial["mag"], RATE, max_lag)


def fusion_table(trials, params=(), filt="ekf", vqf_cache=None):
    """Per trial: the filter's and VQF's total / heading / inclination RMSE in movement and at
    rest (degrees). `vqf_cache` (name → rows) avoids re-running VQF."""
    rows = []
    for name, trial in trials.items():
        q = run_filter(trial, name, filt, params)
        if vqf_cache is not None and name in vqf_cache:
            v = vqf_cache[name]
        else:
            qv, _ = run_vqf(trial)
            v = {"vqf": errors(qv, trial), "vqf_rest": errors(qv, trial, rest=True)}
            if vqf_cache is not None:
                vqf_cache[name] = v
        rows.append(dict(trial=name, ours=errors(q, trial), ours_rest=errors(q, trial, rest=True), **v))
    return rows


def fusion_summary(rows):
    """Mean total / heading / inclination (movement), the per-trial median ratio of the total
    to VQF's, the trials behind VQF, and the rest means."""
    mean = lambda k, i: float(np.mean([r[k][i] for r in rows]))
    ratios = [r["ours"][0] / r["vqf"][0] for r in rows]
    return {
        "ours": [mean("ours", i) for i in range(3)], "vqf": [mean("vqf", i) for i in range(3)],
        "ours_rest": mean("ours_rest", 0), "vqf_rest": mean("vqf_rest", 0),
        "median_ratio": float(np.median(ratios)), "behind": sum(x > 1.0 for x in ratios),
    }


def print_fusion_table(rows, label="EKF"):
    print(f"| trial | {label} moving (total / heading / incl) | VQF moving | ratio | {label} rest | VQF rest |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        f = lambda t: " / ".join(f"{x:.2f}" for x in t)
        print(f"| {r['trial']} | {f(r['ours'])} | {f(r['vqf'])} | {r['ours'][0] / r['vqf'][0]:.3f} "
              f"| {r['ours_rest'][0]:.2f} | {r['vqf_rest'][0]:.2f} |")
    s = fusion_summary(rows)
    f = lambda t: " / ".join(f"{x:.2f}" for x in t)
    print(f"| **mean** | **{f(s['ours'])}** | **{f(s['vqf'])}** | **{s['ours'][0] / s['vqf'][0]:.3f}** "
          f"| **{s['ours_rest']:.2f}** | **{s['vqf_rest']:.2f}** |")
    print(f"\nper-trial median ratio {s['median_ratio']:.3f}; behind VQF on {s['behind']} of {len(rows)}; "
          f"inclination {s['ours'][2]:.2f} vs {s['vqf'][2]:.2f}; rest {s['ours_rest']:.2f} vs {s['vqf_rest']:.2f}")


def fusion_loto(data_dir, grid, filt="ekf"):
    """Leave-one-trial-out over `grid` (name → values): for each trial, the grid point with the
    lowest mean movement total on the other seven, scored on the held-out trial."""
    import itertools
    trials = {f.split(".")[0]: load(os.path.join(data_dir, f))
              for f in sorted(os.listdir(data_dir)) if f.endswith(".csv.gz")}
    cache = {}
    tables = {}
    for values in itertools.product(*grid.values()):
        params = [f"{k}={v}" for k, v in zip(grid, values)]
        tables[values] = {r["trial"]: r for r in fusion_table(trials, params, filt, cache)}
        s = fusion_summary(list(tables[values].values()))
        print(f"{params}: mean {s['ours'][0]:.3f} vs VQF {s['vqf'][0]:.3f}, median ratio {s['median_ratio']:.3f}, "
              f"incl {s['ours'][2]:.3f}, rest {s['ours_rest']:.3f}, behind {s['behind']}", file=sys.stderr)
    held = []
    for h in trials:
        others = [n for n in trials if n != h]
        best = min(tables, key=lambda v: np.mean([tables[v][n]["ours"][0] for n in others]))
        held.append(tables[best][h])
        print(f"{h:36s} chosen {best}: {tables[best][h]['ours'][0]:.2f} vs VQF {tables[best][h]['vqf'][0]:.2f}")
    print("held-out scores:")
    print_fusion_table(held, "held-out")


def run_fusion(trial):
    # x-io Fusion (imufusion 1.3.3) at the trial's rate with the settings of Fusion's own
    # examples: ENU, gain 0.5, gyroscope range 2000 °/s (the aktos-t's full scale), acceleration
    # and magnetic rejection 10°, rejection timeout 5 s; Fusion's gyroscope bias algorithm
    # (stationary threshold 3 °/s, period 3 s: its defaults) runs first. Units: °/s, g, µT.
    import imufusion
    n = len(trial["gyr"])
    gyr = np.degrees(trial["gyr"])
    acc = trial["acc"] / 9.80665
    mag = trial["mag"]
    t0 = time.perf_counter()
    bias_settings = imufusion.BiasSettings()
    bias_settings.sample_rate = RATE
    bias = imufusion.Bias()
    bias.set_settings(bias_settings)
    # Set attribute by attribute: imufusion 1.3.3's AhrsSettings(...) constructor silently ignores
    # its `convention` keyword (checked: it stays NWU, a 90° heading offset in ENU).
    settings = imufusion.AhrsSettings()
    settings.sample_rate = RATE
    settings.convention = imufusion.CONVENTION_ENU
    settings.gain = 0.5
    settings.gyroscope_range = 2000.0
    settings.acceleration_rejection = 10.0
    settings.magnetic_rejection = 10.0
    settings.rejection_timeout = 5.0
    assert settings.convention == imufusion.CONVENTION_ENU
    ahrs = imufusion.Ahrs()
    ahrs.set_settings(settings)
    out = np.empty((n, 4))
    for i in range(n):
        g = bias.update(gyr[i])
        ahrs.update(g, acc[i], mag[i])
        out[i] = ahrs.get_quaternion()
    dt = time.perf_counter() - t0
    return out, dt


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default=None)
    ap.add_argument("--no-build", action="store_true", help="use the already built example")
    ap.add_argument("--param", action="append", default=[],
                    help="override a setting: key=value (FusionSettings; with --ecompass-vs-raw an ECompass keyword)")
    ap.add_argument("--only", default="ekf,ukf,vqf,fusion",
                    help="comma list of estimators (also: ecompass, the gyro-less eCompass, from the installed package)")
    ap.add_argument("--sigma", action="store_true",
                    help="also report how often the EKF/UKF error is within ±2σ (heading, inclination)")
    ap.add_argument("--ecompass-vs-raw", action="store_true",
                    help="only the eCompass beside the raw heading, movement and rest (issue 14's table)")
    ap.add_argument("--ecompass-loto", action="store_true",
                    help="leave-one-trial-out over the eCompass tunables' grid (LOTO_GRID)")
    ap.add_argument("--fusion-table", action="store_true",
                    help="only the EKF (--filter ukf: the UKF) beside VQF, movement and rest, ratios")
    ap.add_argument("--fusion-loto", nargs="+", metavar="KEY=V1,V2",
                    help="leave-one-trial-out of the EKF over a grid of FusionSettings overrides")
    ap.add_argument("--filter", default="ekf", choices=["ekf", "ukf"])
    ap.add_argument("--measured-mag-delay", action="store_true",
                    help="with --fusion-table: set mag_delay to the magnetometer latency measured from the "
                         "trials (the median over them), the one sensor property the defaults cannot know")
    args = ap.parse_args()
    data_dir = args.data or find_data()
    if args.fusion_table or args.fusion_loto:
        if not args.no_build:
            subprocess.run(["cargo", "build", "--release", "-q", "-p", "ecompass-core", "--example", "broad"],
                           cwd=ROOT, check=True)
        if args.fusion_loto:
            grid = {k: v.split(",") for k, v in (a.split("=", 1) for a in args.fusion_loto)}
            fusion_loto(data_dir, grid, args.filter)
        else:
            trials = {f.split(".")[0]: load(os.path.join(data_dir, f))
                      for f in sorted(os.listdir(data_dir)) if f.endswith(".csv.gz")}
            params = list(args.param)
            if args.measured_mag_delay:
                delays = {n: measure_mag_delay(t) for n, t in trials.items()}
                delay = float(np.median(list(delays.values())))
                print("magnetometer latency measured: " + ", ".join(f"{n[:2]} {1e3 * d:.1f} ms" for n, d in delays.items())
                      + f"; median {1e3 * delay:.1f} ms")
                params.append(f"mag_delay={delay}")
            print_fusion_table(fusion_table(trials, params, args.filter), args.filter.upper())
        return
    if args.ecompass_loto:
        ecompass_loto(data_dir)
        return
    if args.ecompass_vs_raw:
        tuning = {k: float(v) for k, v in (p.split("=", 1) for p in args.param)}
        print_ecompass_table(ecompass_table(data_dir, **tuning))
        return
    only = args.only.split(",")
    trials = sorted(f for f in os.listdir(data_dir) if f.endswith(".csv.gz"))

    exe = os.path.join(ROOT, "target", "release", "examples", "broad")
    if not args.no_build:
        subprocess.run(["cargo", "build", "--release", "-q", "-p", "ecompass-core", "--example", "broad"],
                       cwd=ROOT, check=True)

    results = {}  # name -> list of (total, heading, incl)
    sigmas = {}  # name -> list of (heading fraction, inclination fraction) within 2σ
    times = {}  # name -> (seconds, samples)
    with tempfile.TemporaryDirectory() as tmp:
        for name in trials:
            trial = load(os.path.join(data_dir, name))
            short = name.split(".")[0]
            n = len(trial["gyr"])
            ests = {}
            if "ekf" in only or "ukf" in only:
                raw = os.path.join(tmp, short + ".f32")
                np.column_stack([trial["gyr"], trial["acc"], trial["mag"]]).astype("<f4").tofile(raw)
                cmd = [exe, raw, str(RATE)] + [a for p in args.param for a in ("--param", p)]
                for f in ("ekf", "ukf"):
                    if f not in only:
                        continue
                    outp = os.path.join(tmp, f"{short}_{f}.out")
                    diag = os.path.join(tmp, f"{short}_{f}.diag")
                    extra = ["--diag", diag] if args.sigma else []
                    res = subprocess.run(cmd + ["--filter", f, "--out", outp] + extra, check=True,
                                         capture_output=True, text=True)
                    secs = float(res.stdout.split()[0])
                    q = np.fromfile(outp, dtype="<f4").reshape(-1, 4).astype(np.float64)
                    ests[f.upper()] = (q, secs)
                    if args.sigma:
                        d = np.fromfile(diag, dtype="<f4").reshape(-1, 8).astype(np.float64)
                        sigmas.setdefault(f.upper(), []).append(within_2sigma(q, d, trial))
            if "vqf" in only:
                ests["VQF"] = run_vqf(trial)
            if "ecompass" in only:
                ests["ECompass"] = run_ecompass(trial)
            if "fusion" in only:
                ests["Fusion"] = run_fusion(trial)
            for k, (q, secs) in ests.items():
                results.setdefault(k, []).append(errors(q, trial))
                s, c = times.get(k, (0.0, 0))
                times[k] = (s + secs, c + n)
            print(short, "  ".join(f"{k}: {results[k][-1][0]:.2f}" for k in ests), file=sys.stderr)

    names = list(results)
    short_names = [t.split(".")[0] for t in trials]
    print("\nRMSE in degrees: total / heading / inclination\n")
    print("| trial | " + " | ".join(names) + " |")
    print("|---|" + "---|" * len(names))
    for i, t in enumerate(short_names):
        cells = [f"{results[k][i][0]:.2f} / {results[k][i][1]:.2f} / {results[k][i][2]:.2f}" for k in names]
        print(f"| {t} | " + " | ".join(cells) + " |")
    means = {k: np.mean(np.array(results[k]), axis=0) for k in names}
    print("| **mean** | " + " | ".join(f"**{m[0]:.2f} / {m[1]:.2f} / {m[2]:.2f}**" for m in means.values()) + " |")
    print("| time per sample | " + " | ".join(f"{1e9 * times[k][0] / times[k][1]:.0f} ns" for k in names) + " |")
    if sigmas:
        print("\nError within ±2σ (heading / inclination), % of movement samples\n")
        print("| trial | " + " | ".join(sigmas) + " |")
        print("|---|" + "---|" * len(sigmas))
        for i, t in enumerate(short_names):
            print(f"| {t} | " + " | ".join(f"{100 * v[i][0]:.1f} / {100 * v[i][1]:.1f}" for v in sigmas.values()) + " |")
        print("| **mean** | " + " | ".join(
            f"**{100 * np.mean([x[0] for x in v]):.1f} / {100 * np.mean([x[1] for x in v]):.1f}**"
            for v in sigmas.values()) + " |")
    if "VQF" in means:
        for k in ("EKF", "UKF"):
            if k in means:
                print(f"\n{k} mean total / VQF mean total = {means[k][0] / means['VQF'][0]:.3f}")


if __name__ == "__main__":
    main()
