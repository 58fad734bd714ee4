"""Magnetometer calibration from Python, checked against the simulator's truth."""

import numpy as np
import pytest

import ecompass

SOFT = np.array([[1.15, 0.05, -0.03], [0.05, 0.92, 0.06], [-0.03, 0.06, 1.02]])
HARD = np.array([31.0, -44.0, 12.0])


@pytest.fixture(scope="module")
def tumble():
    return ecompass.simulate("tumble", duration=60.0, sample_rate=10.0, hard_iron=HARD, soft_iron=SOFT, mag_noise=0.3, seed=9)


def test_calibrate_recovers_the_true_field(tumble):
    cal = ecompass.calibrate(tumble["mag"])
    assert cal.model in ("full", "axis_aligned")
    np.testing.assert_allclose(cal.hard_iron, HARD, atol=0.5)
    # W ∝ S⁻¹ for a symmetric S: the calibrated field equals the true one up to a scale.
    corrected = cal.apply(tumble["mag"])
    scale = 50.0 / cal.field_strength
    err = np.linalg.norm(corrected * scale - tumble["field_body"], axis=1)
    assert np.sqrt(np.mean(err**2)) < 0.6
    assert 0 < cal.fit_error < 2.0  # percent
    heading_err = (ecompass.tilt_heading(tumble["acc"], corrected) - tumble["magnetic_heading"] + 180) % 360 - 180
    ok = np.abs(tumble["pitch"]) < 60
    assert np.sqrt(np.mean(heading_err[ok] ** 2)) < 1.0
    raw_err = (ecompass.tilt_heading(tumble["acc"], tumble["mag"]) - tumble["magnetic_heading"] + 180) % 360 - 180
    assert np.sqrt(np.mean(raw_err[ok] ** 2)) > 20.0


def test_models_and_single_samples(tumble):
    # Soft iron this strong is not a sphere: the hard-iron model is refused with the reason.
    with pytest.raises(ValueError, match="fit error"):
        ecompass.calibrate(tumble["mag"], "hard_iron")
    sphere = ecompass.simulate("tumble", duration=60.0, sample_rate=10.0, hard_iron=HARD, mag_noise=0.3)
    hard = ecompass.calibrate(sphere["mag"], "hard_iron")
    assert hard.model == "hard_iron"
    np.testing.assert_allclose(hard.hard_iron, HARD, atol=0.3)
    np.testing.assert_array_equal(hard.soft_iron, np.eye(3) * hard.soft_iron[0, 0])
    assert ecompass.calibrate(sphere["mag"]).model == "hard_iron", "auto picks the simplest model that fits"
    cal = ecompass.calibrate(tumble["mag"], model="full")
    one = cal.apply(tumble["mag"][3])
    assert one.shape == (3,)
    np.testing.assert_allclose(one, cal.apply(tumble["mag"])[3])


def test_records_round_trip_and_reject_corruption(tumble):
    cal = ecompass.calibrate(tumble["mag"])
    record = cal.to_bytes()
    assert isinstance(record, bytes)
    again = ecompass.MagCalibration.from_bytes(record)
    assert again == cal
    np.testing.assert_array_equal(again.hard_iron, cal.hard_iron)
    for i in (0, 10, len(record) - 1):
        flipped = bytearray(record)
        flipped[i] ^= 0x04
        with pytest.raises(ValueError, match="not a valid calibration record"):
            ecompass.MagCalibration.from_bytes(bytes(flipped))
    with pytest.raises(ValueError):
        ecompass.MagCalibration.from_bytes(record[:-1])
    with pytest.raises(ValueError):
        ecompass.MagCalibration.from_bytes(b"garbage")
    with pytest.raises(TypeError, match="bytes"):
        ecompass.MagCalibration.from_bytes(12345)  # type: ignore[arg-type]


def test_streaming_calibrator_coverage_rises_and_solves_close_to_batch(tumble):
    calibrator = ecompass.MagCalibrator()
    coverage = []
    for chunk in np.array_split(tumble["mag"], 12):
        calibrator.add(chunk)
        coverage.append(calibrator.coverage)
    assert all(b >= a for a, b in zip(coverage, coverage[1:]))
    assert coverage[-1] > 0.8
    assert len(calibrator) > 0
    streamed = calibrator.solve()
    batch = ecompass.calibrate(tumble["mag"])
    assert np.linalg.norm(streamed.hard_iron - batch.hard_iron) < 1.0
    assert calibrator.residual_rms(streamed) < 1.0


def test_gaps_tell_a_user_what_is_missing():
    level = ecompass.simulate("turntable", duration=20.0, sample_rate=10.0, hard_iron=HARD, rate=36.0)
    calibrator = ecompass.MagCalibrator()
    calibrator.add(level["mag"])
    assert calibrator.gaps, "a level turntable cannot have covered every body axis"
    assert all(isinstance(g, str) and g for g in calibrator.gaps)


def test_planar_data_refuses_3d_models_and_fits_with_a_known_field():
    level = ecompass.simulate("turntable", duration=30.0, sample_rate=10.0, hard_iron=HARD, mag_noise=0.3, rate=24.0)
    with pytest.raises(ValueError, match="calibration failed"):
        ecompass.calibrate(level["mag"], "full")
    cal = ecompass.calibrate(level["mag"], known_field=(50.0, 66.0))
    assert cal.model == "planar"
    err = (ecompass.tilt_heading(level["acc"], cal.apply(level["mag"])) - level["magnetic_heading"] + 180) % 360 - 180
    assert np.sqrt(np.mean(err**2)) < 1.5


@pytest.mark.parametrize(
    "mag, words",
    [
        (np.zeros((0, 3)), "too few samples"),
        (np.tile([20.0, 5.0, 40.0], (50, 1)), "the same"),
        ([[1.0, 2.0, np.nan]] * 20, "finite"),
    ],
)
def test_unsolvable_input_raises_value_error(mag, words):
    with pytest.raises(ValueError, match=words):
        ecompass.calibrate(mag)


def test_bad_arguments():
    with pytest.raises(ValueError, match="model"):
        ecompass.calibrate(np.ones((10, 3)), model="sphere")
    with pytest.raises(ValueError, match="min_field_strength"):
        ecompass.MagCalibrator(min_field_strength=80.0, max_field_strength=20.0)
    calibrator = ecompass.MagCalibrator()
    with pytest.raises(ValueError, match="row 1"):
        calibrator.add([[10.0, 20.0, 30.0], [np.inf, 0.0, 0.0]])
    assert len(calibrator) == 0, "a rejected batch must add nothing"


def _stub_defaults(function, cls=None):
    import ast
    import os
    stub = os.path.join(os.path.dirname(ecompass.__file__), "_ecompass.pyi")
    tree = ast.parse(open(stub).read())
    body = tree.body
    if cls is not None:
        (node,) = [n for n in body if isinstance(n, ast.ClassDef) and n.name == cls]
        body = node.body
    (fn,) = [n for n in body if isinstance(n, ast.FunctionDef) and n.name == function]
    return {a.arg: ast.literal_eval(d) for a, d in zip(fn.args.kwonlyargs, fn.args.kw_defaults)}


def test_every_threshold_is_a_keyword_with_the_stub_s_default():
    thresholds = ecompass.MagCalibrator().settings
    assert "max_fit_error" in thresholds and "max_offset_uncertainty" in thresholds
    for stub in (_stub_defaults("calibrate"), _stub_defaults("__new__", "MagCalibrator")):
        assert set(thresholds) <= set(stub)
        for name, value in thresholds.items():
            assert value == pytest.approx(stub[name], rel=1e-6), name
    # Each keyword reaches the core.
    for name, value in thresholds.items():
        changed = min(value * 0.5, 0.5) if name != "max_field_strength" else 150.0
        assert ecompass.MagCalibrator(**{name: changed}).settings[name] == pytest.approx(changed), name


@pytest.mark.parametrize("kwargs, error, words", [
    ({"min_coverge": 0.2}, TypeError, "unexpected keyword argument 'min_coverge'"),
    ({"min_coverage": 1.5}, ValueError, "min_coverage must be a fraction"),
    ({"max_fit_error": -1.0}, ValueError, "max_fit_error must be positive"),
    ({"planar_axis_tolerance": 120.0}, ValueError, "angle"),
    ({"outlier_scale": "four"}, TypeError, "outlier_scale must be a number"),
])
def test_bad_thresholds_raise(kwargs, error, words):
    with pytest.raises(error, match=words):
        ecompass.calibrate(np.ones((30, 3)), **kwargs)
    with pytest.raises(error, match=words.replace("calibrate", "MagCalibrator")):
        ecompass.MagCalibrator(**kwargs)


def _drifting_sphere():
    """A 50 µT sphere of directions whose field strength drifts by ±8 % during the log."""
    k = np.arange(400)
    z = 1.0 - (k + 0.5) / 200.0
    r = np.sqrt(1.0 - z * z)
    a = np.pi * (3.0 - np.sqrt(5.0)) * k
    drift = 1.0 + 0.08 * np.sin(0.05 * k)
    return 50.0 * drift[:, None] * np.c_[r * np.cos(a), r * np.sin(a), z] + HARD


def test_a_refused_fit_is_returned_with_its_warnings_when_not_strict():
    mag = _drifting_sphere()
    with pytest.raises(ValueError, match="fit error"):
        ecompass.calibrate(mag)
    cal = ecompass.calibrate(mag, strict=False)
    assert cal.fit_error > 5.0
    assert len(cal.warnings) == 1 and "fit error" in cal.warnings[0]
    # The fit is still the best ellipsoid: the offset is found.
    np.testing.assert_allclose(cal.hard_iron, HARD, atol=1.0)
    # A wider limit accepts it with no warning, and a strict fit has none.
    wide = ecompass.calibrate(mag, max_fit_error=10.0)
    assert wide.warnings == [] and wide == cal
    calibrator = ecompass.MagCalibrator()
    calibrator.add(mag)
    with pytest.raises(ValueError, match="fit error"):
        calibrator.solve()
    assert calibrator.solve(strict=False).warnings


def test_the_planar_fit_finds_the_turn_axis():
    # A robot's turns logged with the driver's axes swapped: the turn axis is the sensor's y.
    level = ecompass.simulate("turntable", duration=30.0, sample_rate=10.0, hard_iron=HARD, mag_noise=0.3, rate=24.0)
    swapped = level["mag"][:, [0, 2, 1]]
    with pytest.raises(ValueError, match="turned about (one|that) axis only"):
        ecompass.calibrate(swapped, "hard_iron")
    cal = ecompass.calibrate(swapped)
    assert cal.model == "planar" and cal.warnings == []
    np.testing.assert_allclose(cal.turn_axis, [0.0, 1.0, 0.0])
    # The field across the turn axis is the circle the unswapped log gives about z.
    unswapped = ecompass.calibrate(level["mag"])
    assert unswapped.turn_axis.tolist() == [0.0, 0.0, 1.0]
    b, c = cal.apply(swapped), unswapped.apply(level["mag"])
    angle = np.degrees(np.arctan2(b[:, 2], b[:, 0]) - np.arctan2(c[:, 1], c[:, 0]))
    err = (angle + 180.0) % 360.0 - 180.0
    assert np.sqrt(np.mean(err**2)) < 0.2, err
    radius = np.hypot(b[:, 0], b[:, 2])
    assert np.std(radius) < 0.02 * np.mean(radius)


def test_a_3d_fit_reports_its_quality(tumble):
    cal = ecompass.calibrate(tumble["mag"])
    assert cal.turn_axis is None and cal.warnings == []
    assert 0.5 < cal.coverage <= 1.0 and 0.3 < cal.thickness <= 1.0
    assert 0.0 < cal.offset_uncertainty < 1.0
    back = ecompass.MagCalibration.from_bytes(cal.to_bytes())
    assert back == cal and back.coverage is None and back.warnings == []


def test_a_half_turn_is_refused_with_the_right_advice():
    level = ecompass.simulate("turntable", duration=8.0, sample_rate=10.0, hard_iron=HARD, mag_noise=0.3, rate=24.0)
    with pytest.raises(ValueError, match="turn the device through a whole circle.*strict=False"):
        ecompass.calibrate(level["mag"], "planar")
    half = ecompass.calibrate(level["mag"], "planar", strict=False)
    assert len(half.warnings) == 1 and "of a full circle" in half.warnings[0]
