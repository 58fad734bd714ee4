"""Estimators over whole logs: accuracy against the simulator's truth, chunking, bad input."""

import os

import numpy as np
import pytest

import ecompass


def wrap(d):
    return (np.asarray(d) + 180.0) % 360.0 - 180.0


def rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


@pytest.fixture(scope="module")
def walk():
    return ecompass.simulate("walk", duration=30.0, sample_rate=50.0, mag_noise=0.5, acc_noise=0.05, heading=70.0, seed=2)


def test_ecompass_beats_the_raw_compass_on_a_walk(walk):
    compass = ecompass.ECompass(50.0)
    quat = compass.update_batch(walk["acc"], walk["mag"])
    assert quat.shape == (1500, 4)
    np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-5)
    filtered = wrap(ecompass.heading(quat) - walk["heading"])[100:]
    raw = wrap(ecompass.tilt_heading(walk["acc"], walk["mag"]) - walk["heading"])[100:]
    assert rms(filtered) < 0.5 * rms(raw), (rms(filtered), rms(raw))


def test_chunks_give_the_same_result_as_one_batch(walk):
    whole = ecompass.ECompass(50.0).update_batch(walk["acc"], walk["mag"])
    compass = ecompass.ECompass(50.0)
    parts = [compass.update_batch(walk["acc"][i : i + 333], walk["mag"][i : i + 333]) for i in range(0, 1500, 333)]
    np.testing.assert_array_equal(np.vstack(parts), whole)
    assert compass.heading == pytest.approx(ecompass.heading(whole[-1]), abs=1e-4)
    assert compass.heading_sigma is not None and 0 < compass.heading_sigma < 5


def test_details_flags_and_sigma_during_a_magnet():
    log = ecompass.simulate("static", duration=12.0, sample_rate=50.0, mag_noise=0.5, acc_noise=0.05, heading=200.0, magnet=(5.0, 3.0, [0.0, 20.0, -10.0]))
    out = ecompass.ECompass(50.0).update_batch(log["acc"], log["mag"], details=True)
    assert set(out) >= {"quat", "heading", "heading_sigma", "roll", "pitch", "magnetic_disturbance", "accelerating", "rejected"}
    assert out["magnetic_disturbance"][(log["t"] > 5.5) & (log["t"] < 7.5)].all()
    assert not out["magnetic_disturbance"][log["t"] < 4.5].any()
    # Held while flagged (the core's tests cover the onset itself).
    held = (log["t"] > 5.2) & (log["t"] < 7.75)
    raw = wrap(ecompass.tilt_heading(log["acc"], log["mag"]) - log["heading"])
    assert np.min(np.abs(raw[held])) > 20.0
    assert np.max(np.abs(wrap(out["heading"] - log["heading"])[held])) < 3.0
    assert np.all((out["heading_sigma"] > 0) & np.isfinite(out["heading_sigma"]))


def test_declination_makes_it_true_north():
    log = ecompass.simulate("static", duration=5.0, sample_rate=50.0, declination=10.0, heading=30.0)
    out = ecompass.ECompass(50.0, declination=10.0).update_batch(log["acc"], log["mag"], details=True)
    assert abs(wrap(out["heading"][-1] - 30.0)) < 0.2


def test_bad_rows_raise_and_lose_nothing(walk):
    compass = ecompass.ECompass(50.0)
    compass.update_batch(walk["acc"][:100], walk["mag"][:100])
    before = compass.quat
    acc = walk["acc"][100:200].copy()
    acc[40] = np.nan
    with pytest.raises(ValueError, match="row 40"):
        compass.update_batch(acc, walk["mag"][100:200])
    assert compass.quat == before
    held = compass.update_batch(acc, walk["mag"][100:200], skip_invalid=True, details=True)
    assert held["rejected"][40] and held["rejected"].sum() == 1
    np.testing.assert_array_equal(held["quat"][40], held["quat"][39])
    assert np.isfinite(held["quat"]).all()


@pytest.fixture(scope="module")
def long_walk():
    # 20 000 rows: enough for the two-thread pipeline (from 8 192 rows in one call).
    return ecompass.simulate("walk", duration=400.0, sample_rate=50.0, mag_noise=0.5, acc_noise=0.05, heading=70.0, seed=5)


def test_a_long_batch_on_two_threads_is_the_chunked_batch_bit_for_bit(long_walk):
    acc, mag = long_walk["acc"].copy(), long_walk["mag"].copy()
    # Bad rows inside chunks and at a chunk boundary (2 048 rows per chunk).
    for i in (5, 2047, 2048, 9000, 19999):
        mag[i] = 0.0
    whole = ecompass.ECompass(50.0)
    out = whole.update_batch(acc, mag, skip_invalid=True, details=True)
    pieces = ecompass.ECompass(50.0)
    parts = [pieces.update_batch(acc[i : i + 1000], mag[i : i + 1000], skip_invalid=True, details=True) for i in range(0, len(acc), 1000)]
    for key in out:
        np.testing.assert_array_equal(out[key], np.concatenate([p[key] for p in parts]), err_msg=key)
    assert out["rejected"].sum() == 5 and out["rejected"][2048]
    np.testing.assert_array_equal(out["quat"][2048], out["quat"][2046])
    assert whole.quat == pieces.quat and whole.heading_sigma == pieces.heading_sigma
    quat = ecompass.ECompass(50.0).update_batch(acc, mag, skip_invalid=True)
    np.testing.assert_array_equal(quat, out["quat"])
    one = ecompass.ECompass(50.0).update_batch(acc, mag, skip_invalid=True, threads=1)
    np.testing.assert_array_equal(one, quat)


@pytest.mark.parametrize("threads", [1, 2])
def test_any_memory_layout_of_the_input_gives_the_same_result(long_walk, threads):
    acc, mag = long_walk["acc"][:9000], long_walk["mag"][:9000]
    expected = ecompass.ECompass(50.0).update_batch(acc, mag, threads=threads)
    twice_acc, twice_mag = np.repeat(acc, 2, axis=0), np.repeat(mag, 2, axis=0)
    layouts = {
        "Fortran order": (np.asfortranarray(acc), np.asfortranarray(mag)),
        "every second row of a larger array": (twice_acc[::2], twice_mag[::2]),
        "lists": (acc.tolist(), mag.tolist()),
    }
    for name, (a, m) in layouts.items():
        got = ecompass.ECompass(50.0).update_batch(a, m, threads=threads)
        np.testing.assert_array_equal(got, expected, err_msg=name)
    # float32 input: the values the core sees anyway (it rounds every row to f32).
    a32, m32 = acc.astype(np.float32), mag.astype(np.float32)
    np.testing.assert_array_equal(ecompass.ECompass(50.0).update_batch(a32, m32, threads=threads), expected)


@pytest.mark.parametrize("rows", [0, 1, 100, 600, 3000])
def test_two_threads_on_a_short_batch_give_the_one_thread_results(long_walk, rows):
    acc, mag = long_walk["acc"][:rows], long_walk["mag"][:rows]
    two, one = ecompass.ECompass(50.0), ecompass.ECompass(50.0)
    np.testing.assert_array_equal(two.update_batch(acc, mag, threads=2), one.update_batch(acc, mag, threads=1))
    assert two.quat == one.quat


@pytest.mark.parametrize("threads, error", [(0, ValueError), (3, ValueError), (-1, ValueError), ("two", TypeError), (1.5, TypeError)])
def test_threads_must_be_one_or_two(walk, threads, error):
    with pytest.raises(error, match="threads"):
        ecompass.ECompass(50.0).update_batch(walk["acc"], walk["mag"], threads=threads)


def test_a_bad_row_late_in_a_long_batch_raises_and_loses_nothing(long_walk):
    acc, mag = long_walk["acc"], long_walk["mag"].copy()
    compass = ecompass.ECompass(50.0)
    compass.update_batch(acc[:50], mag[:50])
    before = compass.quat
    mag[15000] = np.nan
    with pytest.raises(ValueError, match="row 14950"):
        compass.update_batch(acc[50:], mag[50:])
    assert compass.quat == before
    # The state is as before the call: what follows equals a fresh run of the same rows.
    again = ecompass.ECompass(50.0)
    again.update_batch(acc[:50], mag[:50])
    np.testing.assert_array_equal(compass.update_batch(acc[50:9000], mag[50:9000]), again.update_batch(acc[50:9000], mag[50:9000]))
    # The first row bad, nothing to hold: raises, also with skip_invalid.
    mag[0] = 0.0
    with pytest.raises(ValueError, match="row 0.*no earlier estimate"):
        ecompass.ECompass(50.0).update_batch(acc, mag, skip_invalid=True)


@pytest.mark.parametrize("kwargs, words", [
    ({"sample_rate": 0.0}, "sample_rate"),
    ({"sample_rate": 50.0, "mag_noise": -1.0}, "mag_noise"),
    ({"sample_rate": 50.0, "frame": "XYZ"}, "frame"),
    ({"sample_rate": 50.0, "reference_field_strength": 50.0}, "both"),
])
def test_bad_settings_raise(kwargs, words):
    with pytest.raises(ValueError, match=words):
        ecompass.ECompass(**kwargs)


def test_every_tuning_field_is_a_keyword_with_the_stub_s_default():
    import ast
    stub = os.path.join(os.path.dirname(ecompass.__file__), "_ecompass.pyi")
    tree = ast.parse(open(stub).read())
    (cls,) = [n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "ECompass"]
    (new,) = [n for n in cls.body if isinstance(n, ast.FunctionDef) and n.name == "__new__"]
    args = new.args
    stub_defaults = {a.arg: ast.literal_eval(d) for a, d in zip(args.kwonlyargs, args.kw_defaults)}
    tuning = ecompass.ECompass(50.0).tuning
    assert set(tuning) <= set(stub_defaults)
    for name, value in tuning.items():
        assert value == pytest.approx(stub_defaults[name], rel=1e-6), name
    # Each keyword reaches the core, in its unit.
    for name, value in tuning.items():
        changed = value + 1
        assert ecompass.ECompass(50.0, **{name: changed}).tuning[name] == pytest.approx(changed, rel=1e-6)


@pytest.mark.parametrize("kwargs, error, words", [
    ({"tilt_rate": -1.0}, ValueError, "tilt_rate must be positive"),
    ({"recovery_time": float("nan")}, ValueError, "recovery_time"),
    ({"onset_samples": 2.5}, ValueError, "onset_samples must be an integer"),
    ({"tilt_rat": 1.0}, TypeError, "unexpected keyword argument 'tilt_rat'"),
    ({"tilt_rate": "fast"}, TypeError, "real number"),
])
def test_bad_tuning_keywords_raise(kwargs, error, words):
    with pytest.raises(error, match=words):
        ecompass.ECompass(50.0, **kwargs)


def test_magnetic_field_matches_the_official_wmm2025_test_value():
    # WMM2025_TEST_VALUES.txt: 2025.0, 0 km, 80°N 0°E: X 6521.6, Y 145.9, Z 54791.5, F 55178.5 nT,
    # I 83.21°, D 1.28°.
    f = ecompass.magnetic_field(80.0, 0.0, 0.0, 2025.0)
    assert f.total_intensity == pytest.approx(55178.5, abs=1.0)
    assert f.north == pytest.approx(6521.6, abs=1.0)
    assert f.down == pytest.approx(54791.5, abs=1.0)
    assert f.inclination == pytest.approx(83.21, abs=0.01)
    assert f.declination == pytest.approx(1.28, abs=0.01)
    assert f.warning in (None, "caution", "blackout")
    with pytest.raises(ValueError, match="latitude"):
        ecompass.magnetic_field(95.0, 0.0)
    with pytest.raises(ValueError, match="date"):
        ecompass.magnetic_field(10.0, 0.0, 0.0, 2040.0)


@pytest.mark.parametrize("cls", [ecompass.Ekf, ecompass.Ukf])
@pytest.mark.parametrize("frame", ["NED", "ENU"])
def test_fusion_filters_track_the_truth_and_learn_the_gyro_bias(cls, frame):
    # A residual bias after start-up calibration; larger ones in motion converge slowly (see the
    # core's fusion tests and BENCHMARKS.md).
    bias = np.radians([0.3, -0.2, 0.15])
    log = ecompass.simulate("walk", duration=40.0, sample_rate=100.0, frame=frame, mag_noise=0.5, acc_noise=0.05, gyr_noise=0.003, gyr_bias=bias, heading=300.0, seed=4)
    f = cls(100.0, frame)
    out = f.update_batch(log["gyr"], log["acc"], log["mag"], details=True)
    err = wrap(out["heading"] - log["heading"])[500:]
    assert rms(err) < 2.0, rms(err)
    raw = wrap(ecompass.tilt_heading(log["acc"], log["mag"], frame=frame) - log["heading"])[500:]
    assert rms(err) < 0.5 * rms(raw)
    assert f.gyro_bias is not None
    assert np.degrees(np.abs(np.asarray(f.gyro_bias) - log["gyro_bias"][-1])).max() < 0.1
    assert np.all(np.isfinite(out["quat"])) and np.all(out["heading_sigma"] > 0)


@pytest.mark.parametrize("cls", [ecompass.Ekf, ecompass.Ukf])
def test_fusion_without_magnetometer_and_in_chunks(cls):
    log = ecompass.simulate("tumble", duration=10.0, sample_rate=100.0, acc_noise=0.05, gyr_noise=0.003)
    whole = cls(100.0).update_batch(log["gyr"], log["acc"])
    f = cls(100.0)
    parts = [f.update_batch(log["gyr"][i : i + 250], log["acc"][i : i + 250], None) for i in range(0, 1000, 250)]
    np.testing.assert_array_equal(np.vstack(parts), whole)
    # 6-D: the tilt is right even though the heading is free.
    q = whole[-1]
    w, x, y, z = q
    down_body = np.array([2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z])
    true_down = -log["acc"][-1] / np.linalg.norm(log["acc"][-1])
    assert np.degrees(np.arccos(np.clip(down_body @ true_down, -1, 1))) < 3.0


@pytest.mark.parametrize("cls", [ecompass.Ekf, ecompass.Ukf])
def test_fusion_bad_input(cls):
    log = ecompass.simulate("walk", duration=2.0, sample_rate=50.0)
    f = cls(50.0)
    f.update_batch(log["gyr"][:50], log["acc"][:50], log["mag"][:50])
    before = f.quat
    gyr = log["gyr"][50:].copy()
    gyr[7, 1] = np.inf
    with pytest.raises(ValueError, match="row 7"):
        f.update_batch(gyr, log["acc"][50:], log["mag"][50:])
    assert f.quat == before
    held = f.update_batch(gyr, log["acc"][50:], log["mag"][50:], skip_invalid=True, details=True)
    assert held["rejected"].sum() == 1 and np.isfinite(held["quat"]).all()
    with pytest.raises(ValueError, match="same number of rows"):
        f.update_batch(log["gyr"], log["acc"][:10])
    with pytest.raises(ValueError, match="gyro_noise_density"):
        cls(50.0, gyro_noise_density=-1.0)


@pytest.mark.parametrize("cls", [ecompass.Ekf, ecompass.Ukf])
def test_mag_delay_compensates_a_late_magnetometer(cls):
    # A fast turn with the magnetometer two samples late (the simulator has none: delayed here).
    log = ecompass.simulate("turntable", duration=20.0, sample_rate=250.0, rate=300.0, mag_noise=0.3,
                            acc_noise=0.03, gyr_noise=0.002, seed=3)
    late = np.vstack([log["mag"][:2], log["mag"][:-2]])

    def heading_rms(mag, **kwargs):
        q = cls(250.0, **kwargs).update_batch(log["gyr"], log["acc"], mag)
        err = wrap(ecompass.heading(q) - log["heading"])
        return rms(err[log["t"] > 5.0])

    synced, lagging = heading_rms(log["mag"]), heading_rms(late)
    fixed = heading_rms(late, mag_delay=2 / 250.0)
    assert lagging > synced + 0.5, (synced, lagging)
    assert fixed < synced + 0.1 * (lagging - synced), (synced, lagging, fixed)
    with pytest.raises(ValueError, match="mag_delay"):
        cls(250.0, mag_delay=-0.01)
    # The latency is measured from a log itself (one whose rate varies: a tumble).
    tumble = ecompass.simulate("tumble", duration=20.0, sample_rate=250.0, mag_noise=0.3, gyr_noise=0.002, seed=4)
    late_tumble = np.vstack([tumble["mag"][:2], tumble["mag"][:-2]])
    assert ecompass.estimate_mag_delay(tumble["gyr"], late_tumble, 250.0) == pytest.approx(2 / 250.0)
    assert ecompass.estimate_mag_delay(tumble["gyr"], tumble["mag"], 250.0) == 0.0


def test_estimate_mag_delay_says_what_it_cannot_measure():
    still = ecompass.simulate("static", duration=5.0, sample_rate=100.0, mag_noise=0.3, seed=1)
    with pytest.raises(ValueError, match="never turns"):
        ecompass.estimate_mag_delay(still["gyr"] * 0.0, still["mag"], 100.0)
    with pytest.raises(ValueError, match="same number of rows"):
        ecompass.estimate_mag_delay(still["gyr"][1:], still["mag"], 100.0)
    with pytest.raises(ValueError, match="sample_rate"):
        ecompass.estimate_mag_delay(still["gyr"], still["mag"], 0.0)
