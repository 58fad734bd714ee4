"""Plots render to PNG (matplotlib with the Agg backend)."""

import numpy as np
import pytest

import ecompass

plot = pytest.importorskip("ecompass.plot")
pytest.importorskip("matplotlib")


def png_ok(fig, path):
    fig.savefig(path, dpi=80)
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_calibration_coverage_and_heading_plots(tmp_path):
    log = ecompass.simulate("tumble", duration=60.0, sample_rate=10.0, hard_iron=[20, -30, 5], mag_noise=0.3)
    cal = ecompass.calibrate(log["mag"])
    png_ok(plot.calibration(log["mag"], cal), tmp_path / "cal.png")
    png_ok(plot.coverage(log["mag"], cal.hard_iron), tmp_path / "cov.png")
    out = ecompass.ECompass(10.0).update_batch(log["acc"], cal.apply(log["mag"]), details=True)
    png_ok(plot.heading(log["t"], out["heading"], out["heading_sigma"], log["magnetic_heading"]), tmp_path / "heading.png")
