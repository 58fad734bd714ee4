"""The ``ecompass`` command line (also ``python -m ecompass``)."""

from __future__ import annotations

import argparse
import sys
from typing import List, Optional



from . import _ecompass
from .io import write_csv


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
    return parser


def main(argv: Optional[List[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except (ValueError, TypeError, OSError) as err:
        print(f"ecompass {args.command}: error: {err}", file=sys.stderr)
        return 2




