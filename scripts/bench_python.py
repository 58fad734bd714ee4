#!/usr/bin/env python3
"""Speed of the Python bindings on the 8 BROAD trials, side by side in one run.

    pip install . vqf==2.1.2 imufusion==1.3.3
    python3 scripts/bench_python.py [--data DIR] [--repeat 3]

Per trial and estimator: the best of `--repeat` interleaved runs over the whole trial, divided by
its samples. Compared: `ecompass.Ekf.update_batch` (9-D) vs `vqf.VQF.updateBatch` (C++, 9-D), and
`ecompass.ECompass.update_batch` vs a Python loop over `imufusion.compass` (x-io Fusion's
tilt-compensated compass, which has no batch form), the ECompass also with `threads=1` (by
default a long log runs on two threads where there are two cores). Ratios are of the summed
times.
"""
import argparse
import os
import sys
import time

import numpy as np

import ecompass
from ecompass.io import read_log

RATE = 2000.0 / 7.0
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def best(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default=os.path.join(ROOT, "..", "shared", "data", "broad"))
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    import imufusion
    import vqf

    files = sorted(f for f in os.listdir(args.data) if f.endswith(".csv.gz"))
    if not files:
        sys.exit(f"no BROAD trials in {args.data}")
    totals = {k: 0.0 for k in ("ekf", "ukf", "vqf", "ecompass", "ecompass1", "imufusion")}
    samples = 0
    print(f"{'trial':<36} {'N':>7} {'Ekf':>8} {'Ukf':>8} {'VQF':>8} {'ECompass':>9} {'(1 thread)':>10} {'imufusion loop':>15}   [ns/sample]")
    for name in files:
        log = read_log(os.path.join(args.data, name))
        gyr, acc, mag = (np.ascontiguousarray(log[k]) for k in ("gyr", "acc", "mag"))
        n = len(gyr)
        runs = {
            "ekf": lambda: ecompass.Ekf(RATE, "ENU").update_batch(gyr, acc, mag, skip_invalid=True),
            "ukf": lambda: ecompass.Ukf(RATE, "ENU").update_batch(gyr, acc, mag, skip_invalid=True),
            "vqf": lambda: vqf.VQF(1.0 / RATE).updateBatch(gyr, acc, mag),
            "ecompass": lambda: ecompass.ECompass(RATE, "ENU").update_batch(acc, mag, skip_invalid=True),
            "ecompass1": lambda: ecompass.ECompass(RATE, "ENU").update_batch(acc, mag, skip_invalid=True, threads=1),
            "imufusion": lambda: [imufusion.compass(a, m) for a, m in zip(acc, mag)],
        }
        row = {}
        for key, fn in runs.items():
            row[key] = best(fn, args.repeat)
            totals[key] += row[key]
        samples += n
        ns = {k: 1e9 * v / n for k, v in row.items()}
        print(f"{name[:-7]:<36} {n:>7} {ns['ekf']:>8.0f} {ns['ukf']:>8.0f} {ns['vqf']:>8.0f} {ns['ecompass']:>9.0f} {ns['ecompass1']:>10.0f} {ns['imufusion']:>15.0f}")
    ns = {k: 1e9 * v / samples for k, v in totals.items()}
    print(f"{'all trials':<36} {samples:>7} {ns['ekf']:>8.0f} {ns['ukf']:>8.0f} {ns['vqf']:>8.0f} {ns['ecompass']:>9.0f} {ns['ecompass1']:>10.0f} {ns['imufusion']:>15.0f}")
    print()
    print(f"Ekf.update_batch / VQF.updateBatch time per sample: {totals['ekf'] / totals['vqf']:.2f} (≤ 1 means no slower)")
    print(f"python loop over imufusion.compass / ECompass.update_batch: {totals['imufusion'] / totals['ecompass']:.1f}× (goal ≥ 20×; "
          f"{os.cpu_count()} cores; with threads=1: {totals['imufusion'] / totals['ecompass1']:.1f}×)")


if __name__ == "__main__":
    main()
