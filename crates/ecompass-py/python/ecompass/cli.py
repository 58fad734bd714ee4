"""The ``ecompass`` command line (also ``python -m ecompass``)."""

from __future__ import annotations

import argparse
import datetime
import json
import sys
from typing import Any, Dict, List, Optional

import numpy as np



from . import _ecompass
from .io import Log, read_log, write_csv


class Progress:
    """A progress bar on stderr, shown only for long inputs and only on a terminal or when forced."""

    def __init__(self, total: int, label: str, enabled: Optional[bool] = None) -> None:
        self.total = max(total, 1)
        self.label = label
        self.enabled = (total >= 200_000 and sys.stderr.isatty()) if enabled is None else enabled
        self.last = -1

    def update(self, done: int) -> None:
        if not self.enabled:
            return
        percent = int(100 * done / self.total)
        if percent != self.last:
            self.last = percent
            bar = "#" * (percent // 4)
            sys.stderr.write(f"\r{self.label} [{bar:<25}] {percent:3d}%")
            if done >= self.total:
                sys.stderr.write("\n")
            sys.stderr.flush()


def _cmd_simulate(args: argparse.Namespace) -> int:
    log = _ecompass.simulate(
        args.motion,
        duration=args.duration,
        sample_rate=args.rate,
        seed=args.seed,
        frame=args.frame,
        intensity=args.intensity,
        inclination=args.inclination,
        declination=args.declination,
        hard_iron=args.hard_iron,
        mag_noise=args.mag_noise,
        acc_noise=args.acc_noise,
        gyr_noise=args.gyr_noise,
    )
    write_csv(
        sys.stdout,
        {
            "t_s": log["t"],
            "gyr": log["gyr"],
            "acc": log["acc"],
            "mag": log["mag"],
            "quat": log["quat"],
            "heading_deg": log["heading"],
        },
    )
    return 0


FILTERS = ("ecompass", "ekf", "ukf")


def _run_filter(name: str, log: Log, rate: float, frame: str, chunk: int = 50_000) -> Dict[str, Any]:
    """Runs one estimator over a log in chunks (state carries over), with a progress bar."""
    needed = ("acc", "mag") if name == "ecompass" else ("gyr", "acc")
    missing = [g for g in needed if g not in log]
    if missing:
        raise ValueError(f"--filter {name} needs {' and '.join(g + '_*' for g in needed)} columns; missing {', '.join(missing)}")
    progress = Progress(log.n, f"{name}")
    parts: List[Dict[str, Any]] = []
    if name == "ecompass":
        compass = _ecompass.ECompass(rate, frame)
        for start in range(0, log.n, chunk):
            stop = min(start + chunk, log.n)
            parts.append(compass.update_batch(log["acc"][start:stop], log["mag"][start:stop], skip_invalid=True, details=True))
            progress.update(stop)
    else:
        fusion = (_ecompass.Ekf if name == "ekf" else _ecompass.Ukf)(rate, frame)
        mag = log.get("mag")
        for start in range(0, log.n, chunk):
            stop = min(start + chunk, log.n)
            parts.append(
                fusion.update_batch(
                    log["gyr"][start:stop], log["acc"][start:stop], None if mag is None else mag[start:stop], skip_invalid=True, details=True
                )
            )
            progress.update(stop)
    return {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}


def _cmd_heading(args: argparse.Namespace) -> int:
    log = read_log(args.log)
    rate = args.rate or log.sample_rate()
    if rate is None:
        raise ValueError("the log has no t_s column: give --rate")
    out = _run_filter(args.filter, log, rate, args.frame)
    t = log["t"] if "t" in log else np.arange(log.n) / rate
    columns = {
        "t_s": t,
        "quat": out["quat"],
        "heading_deg": out["heading"],
        "heading_sigma_deg": out["heading_sigma"],
        "roll_deg": out["roll"],
        "pitch_deg": out["pitch"],
        "magnetic_disturbance": out["magnetic_disturbance" if args.filter == "ecompass" else "mag_disturbed"].astype(np.float64),
    }
    if args.out:
        with open(args.out, "w", encoding="utf-8") as f:
            write_csv(f, columns)
    else:
        write_csv(sys.stdout, columns)
    return 0


def _cmd_calibrate(args: argparse.Namespace) -> int:
    log = read_log(args.log)
    if "mag" not in log:
        raise ValueError(f"{args.log}: no mag_x, mag_y, mag_z columns")
    known = tuple(args.known_field) if args.known_field else None
    calib = _ecompass.calibrate(log["mag"], args.model, known_field=known, frame=args.frame)
    streamed = _ecompass.MagCalibrator(frame=args.frame)
    streamed.add(log["mag"])
    result = {
        "model": calib.model,
        "hard_iron_uT": [float(v) for v in calib.hard_iron],
        "soft_iron": [[float(v) for v in row] for row in calib.soft_iron],
        "field_strength_uT": calib.field_strength,
        "fit_error_percent": calib.fit_error,
        "samples": int(log.n),
        "coverage": streamed.coverage,
        "missing": streamed.gaps,
        "record_hex": calib.to_bytes().hex(),
    }
    print(f"model          {calib.model}")
    print("hard iron      [" + ", ".join(f"{v:+.2f}" for v in calib.hard_iron) + "] µT")
    for i, row in enumerate(calib.soft_iron):
        print(("soft iron      " if i == 0 else "               ") + "[" + ", ".join(f"{v:+.4f}" for v in row) + "]")
    print(f"field strength {calib.field_strength:.2f} µT")
    print(f"fit error      {calib.fit_error:.2f} %")
    print(f"coverage       {100 * streamed.coverage:.0f} % of directions" + (f"; still missing: {', '.join(streamed.gaps)}" if streamed.gaps else ""))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(result, f, indent=2)
            f.write("\n")
    if args.plot:
        from . import plot

        fig = plot.calibration(log["mag"], calib)
        fig.savefig(args.plot, dpi=110)
    return 0


def _cmd_declination(args: argparse.Namespace) -> int:
    year = _decimal_year(args.date)
    field = _ecompass.magnetic_field(args.lat, args.lon, args.height, year)
    print(f"position     {args.lat:.4f}°, {args.lon:.4f}°, {args.height:g} km, {year:.3f}")
    print(f"declination  {field.declination:+.2f}°  (true heading = magnetic heading + declination)")
    print(f"inclination  {field.inclination:+.2f}°")
    print(f"intensity    F {field.total_intensity:.0f} nT, H {field.horizontal_intensity:.0f} nT")
    print(f"components   N {field.north:.0f} nT, E {field.east:.0f} nT, D {field.down:.0f} nT")
    if field.warning:
        print(f"warning      {field.warning} zone: a magnetic compass is unreliable here")
    return 0


def _decimal_year(date: Optional[str]) -> float:
    """``YYYY-MM-DD`` or a decimal year; today when None."""
    if date is None:
        day = datetime.date.today()
    else:
        try:
            return float(date)
        except ValueError:
            pass
        try:
            day = datetime.date.fromisoformat(date)
        except ValueError:
            raise ValueError(f"--date must be YYYY-MM-DD or a decimal year, got {date!r}") from None
    start = datetime.date(day.year, 1, 1)
    length = (datetime.date(day.year + 1, 1, 1) - start).days
    return day.year + (day - start).days / length


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ecompass", description=__doc__)
    parser.add_argument("--version", action="version", version=f"ecompass {_ecompass.__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    sim = sub.add_parser("simulate", help="write a simulated log (CSV) to stdout")
    sim.add_argument("--motion", default="tumble", choices=["static", "tumble", "turntable", "walk", "vehicle"])
    sim.add_argument("--duration", type=float, default=60.0, help="s")
    sim.add_argument("--rate", type=float, default=100.0, help="sample rate, Hz")
    sim.add_argument("--seed", type=int, default=0)
    sim.add_argument("--frame", default="NED", choices=["NED", "ENU"])
    sim.add_argument("--intensity", type=float, default=50.0, help="field, µT")
    sim.add_argument("--inclination", type=float, default=66.0, help="dip, degrees")
    sim.add_argument("--declination", type=float, default=0.0, help="degrees, east positive")
    sim.add_argument("--hard-iron", type=float, nargs=3, metavar=("X", "Y", "Z"), help="µT")
    sim.add_argument("--mag-noise", type=float, default=0.3, help="σ, µT")
    sim.add_argument("--acc-noise", type=float, default=0.02, help="σ, m/s²")
    sim.add_argument("--gyr-noise", type=float, default=0.003, help="σ, rad/s")
    sim.set_defaults(func=_cmd_simulate)

    cal = sub.add_parser("calibrate", help="fit a magnetometer calibration to a log")
    cal.add_argument("log", help="CSV log with mag_x, mag_y, mag_z columns (µT); .gz accepted")
    cal.add_argument("--model", default="auto", choices=["auto", "hard_iron", "axis_aligned", "full", "planar"])
    cal.add_argument("--known-field", type=float, nargs=2, metavar=("UT", "DIP_DEG"), help="field intensity and inclination (planar fits)")
    cal.add_argument("--frame", default="NED", choices=["NED", "ENU"])
    cal.add_argument("--json", help="write the calibration as JSON (incl. the flash record in hex)")
    cal.add_argument("--plot", help="write a PNG of the raw and calibrated cloud with the fit")
    cal.set_defaults(func=_cmd_calibrate)

    head = sub.add_parser("heading", help="filter a log and write orientation and heading (CSV)")
    head.add_argument("log", help="CSV log with acc_*, mag_* (and gyr_*) columns; .gz accepted")
    head.add_argument("--filter", default="ecompass", choices=FILTERS)
    head.add_argument("--frame", default="NED", choices=["NED", "ENU"])
    head.add_argument("--rate", type=float, help="sample rate, Hz (default: from t_s)")
    head.add_argument("--out", help="output CSV (default: stdout)")
    head.set_defaults(func=_cmd_heading)

    decl = sub.add_parser("declination", help="World Magnetic Model 2025 at a position and date")
    decl.add_argument("--lat", type=float, required=True, help="degrees north")
    decl.add_argument("--lon", type=float, required=True, help="degrees east")
    decl.add_argument("--height", type=float, default=0.0, help="km above the WGS 84 ellipsoid")
    decl.add_argument("--date", help="YYYY-MM-DD or decimal year (default: today)")
    decl.set_defaults(func=_cmd_declination)
    return parser


def main(argv: Optional[List[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except (ValueError, TypeError, OSError) as err:
        print(f"ecompass {args.command}: error: {err}", file=sys.stderr)
        return 2




