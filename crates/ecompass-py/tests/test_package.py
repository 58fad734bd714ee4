"""The installed package: import, typing, conventions, the simulator and the heading helpers."""

import subprocess
import sys

import numpy as np
import pytest

import ecompass


def test_imports_from_any_directory(tmp_cwd):
    out = subprocess.run(
        [sys.executable, "-c", "import ecompass; print(ecompass.__version__)"],
        capture_output=True, text=True, check=True, cwd=tmp_cwd,
    )
    assert out.stdout.strip() == ecompass.__version__


def test_stubs_agree_with_the_module():
    out = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "ecompass", "--ignore-missing-stub"],
        capture_output=True, text=True,
    )
    assert out.returncode == 0, out.stdout + out.stderr


def test_py_typed_marker_is_installed():
    import importlib.resources

    assert importlib.resources.files("ecompass").joinpath("py.typed").is_file()


def test_simulate_returns_consistent_arrays():
    log = ecompass.simulate("walk", duration=3.0, sample_rate=50.0, mag_noise=0.3, seed=3)
    n = 150
    assert log["t"].shape == (n,)
    for key in ("acc", "gyr", "mag", "field_body", "gyro_bias"):
        assert log[key].shape == (n, 3) and log[key].dtype == np.float64
    assert log["quat"].shape == (n, 4)
    np.testing.assert_allclose(np.linalg.norm(log["quat"], axis=1), 1.0, atol=1e-12)
    # Same seed, same samples; another seed, other noise.
    again = ecompass.simulate("walk", duration=3.0, sample_rate=50.0, mag_noise=0.3, seed=3)
    np.testing.assert_array_equal(log["mag"], again["mag"])
    other = ecompass.simulate("walk", duration=3.0, sample_rate=50.0, mag_noise=0.3, seed=4)
    assert not np.array_equal(log["mag"], other["mag"])


def test_a_wobbling_turntable_sways_by_the_wobble():
    # Roll and pitch are sines of the wobble's amplitude (0.13 and 0.21 Hz); 20 s covers a peak of each.
    log = ecompass.simulate("turntable", duration=20.0, sample_rate=50.0, rate=5.0, wobble=8.0)
    assert 7.5 < np.abs(log["roll"]).max() <= 8.0 + 1e-9
    assert 7.5 < np.abs(log["pitch"]).max() <= 8.0 + 1e-9
    level = ecompass.simulate("turntable", duration=20.0, sample_rate=50.0, rate=5.0)
    assert np.abs(level["roll"]).max() < 1e-9 and np.abs(level["pitch"]).max() < 1e-9


def test_accelerometer_reads_plus_g_on_the_up_axis():
    ned = ecompass.simulate("static", duration=0.1, sample_rate=10.0)
    np.testing.assert_allclose(ned["acc"][0], [0, 0, -ecompass.STANDARD_GRAVITY], atol=1e-5)
    enu = ecompass.simulate("static", duration=0.1, sample_rate=10.0, frame="ENU")
    np.testing.assert_allclose(enu["acc"][0], [0, 0, ecompass.STANDARD_GRAVITY], atol=1e-5)


@pytest.mark.parametrize("frame", ["NED", "ENU"])
def test_heading_of_the_true_quaternion_is_the_true_heading(frame):
    log = ecompass.simulate("tumble", duration=20.0, sample_rate=20.0, frame=frame, declination=12.0)
    h = ecompass.heading(log["quat"], frame=frame)
    assert h.shape == (400,)
    assert np.all((h >= 0) & (h < 360))
    err = (h - log["heading"] + 180.0) % 360.0 - 180.0
    # Away from pitch ±90° where heading is undefined.
    ok = np.abs(log["pitch"]) < 85
    assert np.max(np.abs(err[ok])) < 1e-3


def test_level_device_facing_east_reads_90():
    q = [np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)]  # 90° about down (NED)
    assert ecompass.heading(q) == pytest.approx(90.0, abs=1e-4)
    assert isinstance(ecompass.heading(q), float)


@pytest.mark.parametrize("frame", ["NED", "ENU"])
def test_tilt_heading_of_ideal_sensors_is_the_magnetic_heading(frame):
    log = ecompass.simulate("tumble", duration=20.0, sample_rate=20.0, frame=frame, declination=-8.0)
    h = ecompass.tilt_heading(log["acc"], log["mag"], frame=frame)
    err = (h - log["magnetic_heading"] + 180.0) % 360.0 - 180.0
    assert np.max(np.abs(err[np.abs(log["pitch"]) < 85])) < 1e-2
    assert np.all((h >= 0) & (h < 360))


def test_single_samples_and_non_contiguous_arrays_are_accepted():
    log = ecompass.simulate("tumble", duration=2.0, sample_rate=20.0)
    single = ecompass.tilt_heading(log["acc"][5], log["mag"][5])
    assert isinstance(single, float)
    strided = ecompass.tilt_heading(log["acc"][::2], log["mag"][::2])
    np.testing.assert_allclose(strided, ecompass.tilt_heading(log["acc"], log["mag"])[::2])
    fortran = np.asfortranarray(log["acc"])
    np.testing.assert_allclose(ecompass.tilt_heading(fortran, log["mag"]), ecompass.tilt_heading(log["acc"], log["mag"]))


@pytest.mark.parametrize(
    "acc, mag, error, words",
    [
        (np.zeros((3, 2)), np.ones((3, 3)), ValueError, "shape"),
        (np.ones((3, 3)), np.ones((4, 3)), ValueError, "same number of rows"),
        ([[0, 0, np.nan]], [[1, 0, 0]], ValueError, "not finite"),
        ([[0, 0, 1e39]], [[1, 0, 0]], ValueError, "not finite"),
        ([[0, 0, -9.8]], [[0, 0, 40.0]], ValueError, "parallel to gravity"),
        ("garbage", [[1, 0, 0]], TypeError, "array of numbers"),
        (None, [[1, 0, 0]], TypeError, "None"),
    ],
)
def test_bad_input_raises_a_clear_error(acc, mag, error, words):
    with pytest.raises(error, match=words):
        ecompass.tilt_heading(acc, mag)


def test_bad_frame_and_quaternion():
    with pytest.raises(ValueError, match="NED"):
        ecompass.heading([1, 0, 0, 0], frame="XYZ")
    with pytest.raises(ValueError, match="quaternion"):
        ecompass.heading([0, 0, 0, 0])
    with pytest.raises(ValueError, match="duration"):
        ecompass.simulate(duration=-1.0)
    with pytest.raises(ValueError, match="motion"):
        ecompass.simulate("cartwheel")


def test_the_python_layer_type_checks_strictly():
    out = subprocess.run(
        [sys.executable, "-m", "mypy", "--strict", "--no-incremental", "-p", "ecompass"],
        capture_output=True, text=True,
    )
    assert out.returncode == 0, out.stdout + out.stderr
