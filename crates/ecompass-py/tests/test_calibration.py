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
