"""Reading and writing sensor logs as CSV, with columns found by header name.

A log has any of the column groups ``acc_x, acc_y, acc_z`` (m/s²), ``mag_x, mag_y, mag_z`` (µT),
``gyr_x, gyr_y, gyr_z`` (rad/s), ``quat_w, quat_x, quat_y, quat_z`` (a reference orientation) and
an optional time column ``t_s`` (s). Other columns are kept but ignored. Files ending in ``.gz`` are
decompressed on the fly, so the BROAD benchmark files work as they are.
"""

from __future__ import annotations

import gzip
import io
import pathlib
from typing import Dict, Optional, TextIO, Union

import numpy as np
import numpy.typing as npt

PathLike = Union[str, "pathlib.Path"]

GROUPS = {
    "acc": ("acc_x", "acc_y", "acc_z"),
    "mag": ("mag_x", "mag_y", "mag_z"),
    "gyr": ("gyr_x", "gyr_y", "gyr_z"),
    "quat": ("quat_w", "quat_x", "quat_y", "quat_z"),
}


class Log(dict):  # type: ignore[type-arg]
    """Column groups of a log: ``log["acc"]`` is (N, 3), ``log["t"]`` is (N,) when present."""

    @property
    def n(self) -> int:
        return len(next(iter(self.values()))) if self else 0

    def sample_rate(self) -> Optional[float]:
        """The sample rate from the time column (median step), or None without one."""
        t = self.get("t")
        if t is None or len(t) < 2:
            return None
        step = float(np.median(np.diff(t)))
        if not step > 0:
            raise ValueError("the t_s column does not increase")
        return 1.0 / step


def _open_text(path: PathLike) -> TextIO:
    path = pathlib.Path(path)
    if path.suffix == ".gz":
        return io.TextIOWrapper(gzip.open(path, "rb"), encoding="utf-8")
    return open(path, encoding="utf-8")


def read_log(path: PathLike) -> Log:
    """Reads a CSV log. Raises ValueError naming the file and what is missing or malformed."""
    with _open_text(path) as f:
        header = f.readline().strip()
        if not header:
            raise ValueError(f"{path}: empty file")
        names = [h.strip() for h in header.split(",")]
        try:
            data = np.loadtxt(f, delimiter=",", ndmin=2, dtype=np.float64)
        except ValueError as err:
            raise ValueError(f"{path}: malformed numbers: {err}") from None
    if data.size == 0:
        raise ValueError(f"{path}: no data rows")
    if data.shape[1] != len(names):
        raise ValueError(f"{path}: {len(names)} header columns but {data.shape[1]} data columns")
    index = {name: i for i, name in enumerate(names)}
    log = Log()
    if "t_s" in index:
        log["t"] = data[:, index["t_s"]].copy()
    for group, columns in GROUPS.items():
        present = [c in index for c in columns]
        if all(present):
            log[group] = np.ascontiguousarray(data[:, [index[c] for c in columns]])
        elif any(present):
            missing = [c for c, p in zip(columns, present) if not p]
            raise ValueError(f"{path}: incomplete {group} columns, missing {', '.join(missing)}")
    if not any(g in log for g in ("acc", "mag", "gyr")):
        raise ValueError(f"{path}: no acc_*, mag_* or gyr_* columns in header {names}")
    return log


def write_csv(out: TextIO, columns: Dict[str, npt.NDArray[np.float64]]) -> None:
    """Writes named columns ((N,) or (N, k) arrays; k-column groups get the GROUPS names)."""
    names = []
    blocks = []
    for name, values in columns.items():
        values = np.asarray(values, dtype=np.float64)
        if values.ndim == 1:
            names.append(name)
            blocks.append(values[:, None])
        else:
            names.extend(GROUPS.get(name, tuple(f"{name}_{i}" for i in range(values.shape[1]))))
            blocks.append(values)
    out.write(",".join(names) + "\n")
    np.savetxt(out, np.hstack(blocks), delimiter=",", fmt="%.7g")
