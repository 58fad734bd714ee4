"""Plots for calibration and heading (needs matplotlib: ``pip install ecompass[plot]``).

Every function draws into a new figure and returns it, so it can be saved with
``fig.savefig("out.png")`` or shown.
"""

from __future__ import annotations

from typing import Any, Optional, Sequence

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


def _pyplot() -> Any:
    try:
        import matplotlib

        if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
            matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt
    except ImportError as err:  # pragma: no cover - depends on the environment
        raise ImportError("ecompass.plot needs matplotlib: pip install 'ecompass[plot]'") from err
    return plt


def calibration(mag: npt.ArrayLike, calib: Any, title: Optional[str] = None) -> Any:
    """Raw vs calibrated magnetometer cloud in three projections, with the fitted ellipsoid and
    the sphere of radius ``calib.field_strength``.

    ``calib`` is an :class:`ecompass.MagCalibration` (``hard_iron``, ``soft_iron``,
    ``field_strength``, ``apply``).
    """
    plt = _pyplot()
    raw = np.asarray(mag, dtype=np.float64)
    corrected = np.asarray(calib.apply(raw))
    radius = float(calib.field_strength)
    # The ellipsoid the fit found is m = v + M s for |s| = 1, M = B·W⁻¹. Its outline in the plane
    # of axes (i, j) is the ellipse v_ij + L c, |c| = 1, with L Lᵀ = M_ij M_ijᵀ.
    shape = radius * np.linalg.inv(np.asarray(calib.soft_iron))
    centre = np.asarray(calib.hard_iron)
    circle = np.linspace(0, 2 * np.pi, 200)
    unit_circle = np.stack([np.cos(circle), np.sin(circle)])
    fig, axes = plt.subplots(2, 3, figsize=(12, 8))
    planes = [(0, 1, "x", "y"), (0, 2, "x", "z"), (1, 2, "y", "z")]
    for col, (i, j, a, b) in enumerate(planes):
        ax = axes[0, col]
        ax.scatter(raw[:, i], raw[:, j], s=2, alpha=0.5, label="raw")
        rows = shape[[i, j], :]
        outline = np.linalg.cholesky(rows @ rows.T) @ unit_circle + centre[[i, j], None]
        ax.plot(outline[0], outline[1], color="tab:red", lw=1.5, label="fitted ellipsoid")
        ax.plot(centre[i], centre[j], "+", color="tab:red", ms=10)
        ax.set_title(f"raw {a}–{b} with fitted ellipsoid")
        ax = axes[1, col]
        ax.scatter(corrected[:, i], corrected[:, j], s=2, alpha=0.5, color="tab:green", label="calibrated")
        ax.plot(radius * np.cos(circle), radius * np.sin(circle), color="k", lw=1, label=f"|B| = {radius:.1f} µT")
        ax.set_title(f"calibrated {a}–{b}")
        for ax in axes[:, col]:
            ax.set_aspect("equal")
            ax.set_xlabel(f"{a} [µT]")
            ax.set_ylabel(f"{b} [µT]")
            ax.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize="small")
    axes[1, 0].legend(loc="upper right", fontsize="small")
    fig.suptitle(title or f"magnetometer calibration ({getattr(calib, 'model', '')}, fit error {float(getattr(calib, 'fit_error', 0.0)):.2f} %)")
    fig.tight_layout()
    return fig


def coverage(mag: npt.ArrayLike, hard_iron: Optional[Sequence[float]] = None, bins: int = 18) -> Any:
    """Which directions of the field (seen from the body) the samples cover: a latitude/longitude
    map of sample counts; empty cells are the directions still missing."""
    plt = _pyplot()
    m = np.asarray(mag, dtype=np.float64)
    if hard_iron is not None:
        m = m - np.asarray(hard_iron, dtype=np.float64)
    d = m / np.linalg.norm(m, axis=1, keepdims=True)
    lon = np.degrees(np.arctan2(d[:, 1], d[:, 0]))
    lat = np.degrees(np.arcsin(np.clip(d[:, 2], -1, 1)))
    # Equal-area cells: uniform in sin(latitude).
    counts, xe, ye = np.histogram2d(lon, np.sin(np.radians(lat)), bins=[2 * bins, bins], range=[[-180, 180], [-1, 1]])
    fig, ax = plt.subplots(figsize=(9, 4.5))
    mesh = ax.pcolormesh(xe, np.degrees(np.arcsin(ye)), counts.T, cmap="viridis", shading="flat")
    missing = counts == 0
    covered = 1.0 - missing.mean()
    ax.set_title(f"field directions covered: {100 * covered:.0f} % of equal-area cells (dark = missing)")
    ax.set_xlabel("azimuth in the body x–y plane [°]")
    ax.set_ylabel("elevation towards body z [°]")
    fig.colorbar(mesh, ax=ax, label="samples")
    fig.tight_layout()
    return fig


def heading(
    t: npt.ArrayLike,
    estimate_deg: npt.ArrayLike,
    sigma_deg: Optional[npt.ArrayLike] = None,
    truth_deg: Optional[npt.ArrayLike] = None,
    label: str = "estimate",
) -> Any:
    """Heading over time, with a ±2σ band when ``sigma_deg`` is given and the error against the
    truth in a second panel when ``truth_deg`` is given."""
    plt = _pyplot()
    t = np.asarray(t, dtype=np.float64)
    h = np.asarray(estimate_deg, dtype=np.float64)
    rows = 2 if truth_deg is not None else 1
    fig, axes = plt.subplots(rows, 1, figsize=(10, 3.5 * rows), sharex=True, squeeze=False)
    ax = axes[0, 0]
    ax.plot(t, h, lw=1, label=label)
    if sigma_deg is not None:
        s = np.asarray(sigma_deg, dtype=np.float64)
        ax.fill_between(t, h - 2 * s, h + 2 * s, alpha=0.25, label="±2σ")
    if truth_deg is not None:
        ax.plot(t, np.asarray(truth_deg, dtype=np.float64), "k--", lw=0.8, label="truth")
    ax.set_ylabel("heading [°]")
    ax.legend(loc="upper right", fontsize="small")
    ax.grid(True, alpha=0.3)
    if truth_deg is not None:
        err = (h - np.asarray(truth_deg, dtype=np.float64) + 180.0) % 360.0 - 180.0
        ax = axes[1, 0]
        ax.plot(t, err, lw=1, color="tab:red", label="error")
        if sigma_deg is not None:
            s = np.asarray(sigma_deg, dtype=np.float64)
            ax.fill_between(t, -2 * s, 2 * s, alpha=0.25, color="tab:blue", label="±2σ")
        ax.set_ylabel("error [°]")
        ax.legend(loc="upper right", fontsize="small")
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    fig.tight_layout()
    return fig
