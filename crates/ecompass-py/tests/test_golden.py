"""Each bound function gives the Rust API's result on the same inputs (tests/data/golden.txt,
written and checked by the Rust test tests/golden.rs)."""

import pathlib

import numpy as np
import pytest

import ecompass

GOLDEN = pathlib.Path(__file__).with_name("data") / "golden.txt"


def load():
    tables = {}
    lines = [l for l in GOLDEN.read_text().splitlines() if not l.startswith("#")]
    i = 0
    while i < len(lines):
        name, rows, cols = lines[i].split()
        rows, cols = int(rows), int(cols)
        block = np.array([[float(v) for v in l.split()] for l in lines[i + 1 : i + 1 + rows]]).reshape(rows, cols)
        tables[name] = block
        i += 1 + rows
    return tables


@pytest.fixture(scope="module")
def golden():
    return load()


def test_tilt_heading_equals_rust(golden):
    out = ecompass.tilt_heading(golden["input.acc"], golden["input.mag"])
    # Rust wraps in f32 radians then converts; Python does the same in Rust: equal to f64 printing.
    np.testing.assert_allclose(out, golden["tilt_heading"][:, 0], rtol=0, atol=1e-9)


@pytest.mark.parametrize("frame", ["Ned", "Enu"])
def test_heading_equals_rust(golden, frame):
    out = ecompass.heading(golden["input.quat"], frame=frame.upper())
    np.testing.assert_allclose(out, golden[f"heading.{frame}"][:, 0], rtol=0, atol=1e-9)


def test_simulate_equals_rust(golden):
    log = ecompass.simulate("tumble", duration=10.0, sample_rate=20.0, seed=11, mag_noise=0.4)
    for key in ("acc", "mag", "gyr"):
        np.testing.assert_array_equal(log[key], golden[f"input.{key}"])
    distorted = ecompass.simulate(
        "tumble", duration=60.0, sample_rate=10.0, seed=5, hard_iron=[31.0, -44.0, 12.0],
        soft_iron=[[1.15, 0.05, -0.03], [0.05, 0.92, 0.06], [-0.03, 0.06, 1.02]], mag_noise=0.3,
    )
    np.testing.assert_array_equal(distorted["mag"], golden["input.distorted_mag"])


def test_ecompass_equals_rust(golden):
    out = ecompass.ECompass(20.0).update_batch(golden["input.acc"], golden["input.mag"])
    np.testing.assert_array_equal(out, golden["ECompass.update_batch"])


@pytest.mark.parametrize("name", ["Ekf", "Ukf"])
def test_fusion_equals_rust(golden, name):
    out = getattr(ecompass, name)(20.0).update_batch(golden["input.gyr"], golden["input.acc"], golden["input.mag"])
    np.testing.assert_array_equal(out, golden[f"{name}.update_batch"])


def test_calibrate_and_apply_equal_rust(golden):
    cal = ecompass.calibrate(golden["input.distorted_mag"])
    hx, hy, hz, strength, fit = golden["calibrate"][0]
    np.testing.assert_array_equal(cal.hard_iron, [hx, hy, hz])
    assert cal.field_strength == strength and cal.fit_error == fit
    np.testing.assert_array_equal(cal.soft_iron, golden["calibrate.soft_iron"])
    np.testing.assert_array_equal(cal.apply(golden["input.distorted_mag"]), golden["calibrate.apply"])


def test_streaming_calibrator_equals_rust(golden):
    calibrator = ecompass.MagCalibrator()
    calibrator.add(golden["input.distorted_mag"])
    cal = calibrator.solve()
    hx, hy, hz, strength, coverage = golden["MagCalibrator.solve"][0]
    np.testing.assert_array_equal(cal.hard_iron, [hx, hy, hz])
    assert cal.field_strength == strength and calibrator.coverage == coverage


def test_magnetic_field_equals_rust(golden):
    places = [(53.9, 27.57, 0.2, 2026.5), (-33.9, 151.2, 0.0, 2025.3), (80.0, 0.0, 0.0, 2025.0)]
    for row, place in zip(golden["magnetic_field"], places):
        f = ecompass.magnetic_field(*place)
        got = [f.declination, f.inclination, f.total_intensity, f.horizontal_intensity, f.north, f.east, f.down]
        np.testing.assert_array_equal(got, row)
