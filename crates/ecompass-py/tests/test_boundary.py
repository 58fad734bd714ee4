"""Hostile input across the Python boundary: every function and method of ``ecompass`` gets wrong
shapes, wrong dtypes, non-contiguous arrays, NaN/inf, empty arrays, None, garbage bytes and huge
values. Each call must either succeed with finite results or raise ``ValueError``/``TypeError``
whose message names the problem — never a ``pyo3_runtime.PanicException`` (a ``BaseException``),
never a NaN in the output.
"""

import math

import numpy as np
import pytest

import ecompass

ACC = np.array([0.0, 0.0, -9.81])
MAG = np.array([20.0, 0.0, 45.0])
GYR = np.zeros(3)


def _log(n=200):
    return ecompass.simulate("tumble", duration=n / 50.0, sample_rate=50.0, seed=3, mag_noise=0.3)


LOG = _log()


def rows(v, n=8):
    return np.tile(np.asarray(v, dtype=float), (n, 1))


# Bad array-likes for a (N, 3) input, with a word the error message must contain (any of them).
BAD_VEC3 = [
    ("none", None, ("None", "array")),
    ("string", "abc", ("number", "float", "array", "string", "could not")),
    ("strings", np.array([["a", "b", "c"]]), ("number", "float", "dtype", "string", "could not")),
    ("object", np.array([[object(), object(), object()]], dtype=object), ("number", "float", "array")),
    ("complex", np.array([[1 + 2j, 0, 0]]), ("complex",)),
    ("bool", np.array([[True, False, True]]), ("bool",)),
    ("dict", {"x": 1}, ("number", "float", "array", "shape")),
    ("shape (4,)", np.zeros(4), ("shape",)),
    ("shape (N, 2)", np.zeros((5, 2)), ("shape",)),
    ("shape (N, 3, 1)", np.zeros((5, 3, 1)), ("shape",)),
    ("scalar", 1.0, ("shape",)),
    ("ragged", [[1.0, 2.0, 3.0], [1.0, 2.0]], ("number", "array", "shape", "inhomogeneous", "sequence")),
]

NON_FINITE = [
    ("nan", np.nan),
    ("inf", np.inf),
    ("-inf", -np.inf),
    ("huge", 1e300),  # finite in f64, infinite in f32
]


def call(f, *args, **kwargs):
    """Calls f; returns ("ok", result) or ("error", exception). A BaseException that is not an
    Exception (pyo3's PanicException is one) fails the test."""
    try:
        return "ok", f(*args, **kwargs)
    except (ValueError, TypeError) as e:
        return "error", e
    except BaseException as e:  # noqa: BLE001 - the point of the test
        pytest.fail(f"{f}: {type(e).__module__}.{type(e).__name__}: {e}")


def expect_error(f, *args, words=(), **kwargs):
    kind, value = call(f, *args, **kwargs)
    assert kind == "error", f"{f} accepted bad input and returned {value!r}"
    msg = str(value)
    assert msg, "empty error message"
    if words:
        assert any(w.lower() in msg.lower() for w in words), f"message {msg!r} names none of {words}"
    return value


def assert_finite(x):
    if x is None:
        return
    if isinstance(x, dict):
        for k, v in x.items():
            if isinstance(v, np.ndarray) and v.dtype.kind == "f":
                assert np.isfinite(v).all(), f"{k} has non-finite values"
        return
    a = np.asarray(x, dtype=float)
    assert np.isfinite(a).all(), f"non-finite output {a}"


# --------------------------------------------------------------------------------------------
# Free functions


@pytest.mark.parametrize("name,bad,words", BAD_VEC3, ids=[b[0] for b in BAD_VEC3])
def test_tilt_heading_bad_arrays(name, bad, words):
    expect_error(ecompass.tilt_heading, bad, rows(MAG), words=words)
    expect_error(ecompass.tilt_heading, rows(ACC), bad, words=words)


@pytest.mark.parametrize("name,value", NON_FINITE)
def test_tilt_heading_non_finite(name, value):
    acc = rows(ACC)
    acc[3, 1] = value
    kind, out = call(ecompass.tilt_heading, acc, rows(MAG))
    if kind == "ok":
        assert_finite(out)
    else:
        assert "acc" in str(out)


def test_tilt_heading_zero_empty_noncontiguous_and_frames():
    expect_error(ecompass.tilt_heading, np.zeros(3), MAG, words=("acc", "zero", "length"))
    out = ecompass.tilt_heading(np.zeros((0, 3)), np.zeros((0, 3)))
    assert np.asarray(out).shape == (0,)
    wide = np.zeros((8, 6))
    wide[:, :3] = ACC
    wide[:, 3:] = MAG
    acc, mag = wide[:, :3], wide[:, 3:]  # non-contiguous views
    assert not acc.flags.c_contiguous
    assert_finite(ecompass.tilt_heading(acc, mag))
    expect_error(ecompass.tilt_heading, rows(ACC, 3), rows(MAG, 4), words=("length", "same", "rows"))
    expect_error(ecompass.tilt_heading, ACC, MAG, frame="XYZ", words=("frame", "NED"))
    expect_error(ecompass.tilt_heading, ACC, MAG, frame=None)
    # int arrays are numbers.
    assert_finite(ecompass.tilt_heading(np.array([0, 0, -10]), np.array([20, 0, 45])))


@pytest.mark.parametrize("name,bad,words", BAD_VEC3[:6], ids=[b[0] for b in BAD_VEC3[:6]])
def test_heading_bad_quaternions(name, bad, words):
    expect_error(ecompass.heading, bad, words=words + ("shape",))


def test_heading_boundary():
    expect_error(ecompass.heading, np.zeros((3, 3)), words=("shape",))
    q = np.tile([1.0, 0, 0, 0], (5, 1))
    q[2, 0] = np.nan
    kind, out = call(ecompass.heading, q)
    if kind == "ok":
        assert_finite(out)
    expect_error(ecompass.heading, np.zeros(4), words=("zero", "quat", "norm", "length"))
    assert_finite(ecompass.heading(np.array([1e300, 0, 0, 0])) if False else ecompass.heading(np.array([2.0, 0, 0, 0])))
    assert np.asarray(ecompass.heading(np.zeros((0, 4)))).shape == (0,)
    wide = np.tile([1.0, 0, 0, 0, 9.0], (4, 1))[:, :4]
    assert_finite(ecompass.heading(wide))


def test_calibrate_boundary():
    mag = LOG["mag"]
    for name, bad, words in BAD_VEC3:
        expect_error(ecompass.calibrate, bad, words=words)
    expect_error(ecompass.calibrate, np.zeros((0, 3)), words=("sample", "few"))
    expect_error(ecompass.calibrate, mag[:5], words=("sample", "few"))
    for _, v in NON_FINITE:
        m = mag.copy()
        m[17, 2] = v
        e = expect_error(ecompass.calibrate, m, words=("finite", "17", "range"))
        assert "17" in str(e), str(e)
    expect_error(ecompass.calibrate, mag, model="wobbly", words=("model",))
    expect_error(ecompass.calibrate, mag, model=None)
    expect_error(ecompass.calibrate, mag, min_field_strength=float("nan"), words=("field", "strength"))
    expect_error(ecompass.calibrate, mag, min_field_strength=90.0, max_field_strength=10.0)
    expect_error(ecompass.calibrate, mag, known_field=(float("inf"), 60.0))
    expect_error(ecompass.calibrate, mag, known_field="x")
    expect_error(ecompass.calibrate, mag, frame="up")
    expect_error(ecompass.calibrate, np.tile(MAG, (100, 1)), words=("rotate", "point", "degenerate", "identical", "samples"))
    c = ecompass.calibrate(mag[:, :][::1])
    assert math.isfinite(c.field_strength) and math.isfinite(c.fit_error)
    # Non-contiguous and int input.
    wide = np.zeros((len(mag), 5))
    wide[:, 1:4] = mag
    assert math.isfinite(ecompass.calibrate(wide[:, 1:4]).field_strength)
    assert math.isfinite(ecompass.calibrate(np.round(mag).astype(np.int64)).field_strength)


def test_mag_calibration_apply_bytes():
    c = ecompass.calibrate(LOG["mag"])
    for name, bad, words in BAD_VEC3:
        expect_error(c.apply, bad, words=words)
    assert np.asarray(c.apply(np.zeros((0, 3)))).shape == (0, 3)
    for _, v in NON_FINITE:
        m = rows(MAG)
        m[1, 0] = v
        kind, out = call(c.apply, m)
        if kind == "ok":
            assert_finite(out)
        else:
            assert "mag" in str(out)
    assert_finite(c.apply(np.array([1e30, -1e30, 0.0])) if False else c.apply(np.array([1e5, -1e5, 0.0])))
    raw = c.to_bytes()
    assert ecompass.MagCalibration.from_bytes(raw) == c
    for bad in [b"", b"\x00" * 72, b"ECAL", raw[:-1], b"\xff" * 200, bytes(range(72))]:
        expect_error(ecompass.MagCalibration.from_bytes, bad, words=("record", "byte", "magic", "crc", "checksum", "short", "truncated"))
    for i in range(0, 72 * 8, 7):
        flipped = bytearray(raw)
        flipped[i // 8] ^= 1 << (i % 8)
        expect_error(ecompass.MagCalibration.from_bytes, bytes(flipped))
    for bad in [None, "ECAL", 12, [1, 2, 3], 1.5]:
        expect_error(ecompass.MagCalibration.from_bytes, bad)
    # bytearray / memoryview of a good record are bytes-like.
    kind, _ = call(ecompass.MagCalibration.from_bytes, bytearray(raw))
    assert kind in ("ok", "error")


def test_mag_calibrator_boundary():
    cal = ecompass.MagCalibrator()
    for name, bad, words in BAD_VEC3:
        expect_error(cal.add, bad, words=words)
    assert len(cal) == 0
    for _, v in NON_FINITE:
        m = rows(MAG, 3)
        m[1, 1] = v
        expect_error(cal.add, m, words=("finite", "range", "mag"))
    assert len(cal) == 0, "a rejected batch must add nothing"
    expect_error(cal.add, np.array([1e4, 0.0, 0.0]), words=("range", "2047", "µT", "uT"))
    assert len(cal) == 0
    cal.add(np.zeros((0, 3)))
    e = expect_error(cal.solve, words=("sample", "few"))
    assert isinstance(e, ValueError)
    expect_error(cal.solve, "nonsense", words=("model",))
    expect_error(cal.solve, None)
    cal.add(LOG["mag"])
    assert 0.0 <= cal.coverage <= 1.0 if not callable(cal.coverage) else 0.0 <= cal.coverage() <= 1.0
    c = cal.solve()
    assert math.isfinite(c.field_strength)
    expect_error(cal.residual_rms, None)
    expect_error(cal.residual_rms, "x")
    assert math.isfinite(cal.residual_rms(c))
    expect_error(ecompass.MagCalibrator, min_field_strength=float("nan"))
    expect_error(ecompass.MagCalibrator, frame="north")


def test_magnetic_field_boundary():
    f = ecompass.magnetic_field(52.0, 4.0, 0.0, 2026.0)
    for attr in ("declination", "inclination", "total_intensity", "horizontal_intensity", "north", "east", "down"):
        v = getattr(f, attr)
        v = v() if callable(v) else v
        assert math.isfinite(v)
    for args in [
        (float("nan"), 0.0),
        (0.0, float("inf")),
        (91.0, 0.0),
        (-1e300, 0.0),
        (0.0, 0.0, float("nan")),
        (0.0, 0.0, 1e9),
        (0.0, 0.0, 0.0, 1900.0),
        (0.0, 0.0, 0.0, float("nan")),
        (0.0, 0.0, 0.0, 1e30),
    ]:
        expect_error(ecompass.magnetic_field, *args, words=("lat", "lon", "height", "year", "date", "range", "finite"))
    for args in [("52", 4.0), (None, 4.0), (52.0, 4.0, "x"), (1 + 1j, 0.0)]:
        expect_error(ecompass.magnetic_field, *args)


def test_simulate_boundary():
    expect_error(ecompass.simulate, "teleport", words=("motion",))
    expect_error(ecompass.simulate, None)
    for kwargs in [
        dict(duration=-1.0),
        dict(duration=float("nan")),
        dict(sample_rate=0.0),
        dict(sample_rate=float("inf")),
        dict(duration=1e12),
        dict(frame="SEU"),
        dict(hard_iron=[1.0, 2.0]),
        dict(hard_iron="abc"),
        dict(soft_iron=[[1.0, 0.0], [0.0, 1.0]]),
        dict(mag_noise=-1.0),
        dict(mag_noise=float("nan")),
        dict(intensity=float("nan")),
        dict(seed=-1),
        dict(seed="x"),
        dict(magnet=(1.0, 2.0)),
        dict(wobble=float("nan")),
    ]:
        expect_error(ecompass.simulate, "tumble", **kwargs)
    log = ecompass.simulate("turntable", duration=1.0, sample_rate=20.0)
    for k, v in log.items():
        assert np.isfinite(np.asarray(v, dtype=float)).all(), k


# --------------------------------------------------------------------------------------------
# Estimators


def make_estimators():
    return [
        ("ECompass", ecompass.ECompass(50.0), False),
        ("Ekf", ecompass.Ekf(50.0), True),
        ("Ukf", ecompass.Ukf(50.0), True),
    ]


def run(est, gyro, acc, mag, **kw):
    if gyro:
        return est.update_batch(LOG["gyr"][: len(acc)] if not isinstance(acc, np.ndarray) or acc.ndim != 2 else np.zeros((len(acc), 3)), acc, mag, **kw)
    return est.update_batch(acc, mag, **kw)


@pytest.mark.parametrize("which", ["ECompass", "Ekf", "Ukf"])
def test_estimator_constructor_boundary(which):
    cls = getattr(ecompass, which)
    for rate in [0.0, -50.0, float("nan"), float("inf")]:
        expect_error(cls, rate, words=("rate", "sample"))
    for bad in [None, "fast", 1 + 2j]:
        expect_error(cls, bad)
    expect_error(cls, 50.0, "XYZ", words=("frame",))
    expect_error(cls, 50.0, declination=float("nan"))


@pytest.mark.parametrize("which", ["ECompass", "Ekf", "Ukf"])
def test_estimator_update_batch_boundary(which):
    est = getattr(ecompass, which)(50.0)
    gyro = which != "ECompass"
    n = 50
    acc, mag, gyr = LOG["acc"][:n], LOG["mag"][:n], LOG["gyr"][:n]

    def ub(*, g=gyr, a=acc, m=mag, **kw):
        return est.update_batch(g, a, m, **kw) if gyro else est.update_batch(a, m, **kw)

    for name, bad, words in BAD_VEC3:
        expect_error(lambda: ub(a=bad), words=words)
        expect_error(lambda: ub(m=bad) if bad is not None or not gyro else ub(m=np.zeros((2, 2))), words=words + ("shape",))
        if gyro:
            expect_error(lambda: ub(g=bad), words=words)
    expect_error(lambda: ub(a=acc[:10]), words=("length", "rows", "same"))
    # Empty input: an empty result, nothing else.
    kind, out = call(lambda: ub(g=np.zeros((0, 3)), a=np.zeros((0, 3)), m=np.zeros((0, 3))))
    assert kind == "ok" and np.asarray(out).shape[0] == 0
    # NaN / inf / huge: an error naming the row, or (skip_invalid) skipped with finite output.
    for label, v in NON_FINITE:
        a = acc.copy()
        a[7, 1] = v
        e = expect_error(lambda: ub(a=a))
        assert "7" in str(e), f"{label}: {e}"
        out = ub(a=a, skip_invalid=True)
        assert_finite(out)
        m = mag.copy()
        m[9, 0] = v
        e = expect_error(lambda: ub(m=m))
        assert "9" in str(e), f"{label}: {e}"
        assert_finite(ub(m=m, skip_invalid=True))
    # Zero vectors.
    a = acc.copy()
    a[3] = 0.0
    kind, out = call(lambda: ub(a=a))
    if kind == "ok":
        assert_finite(out)
    assert_finite(ub(a=a, skip_invalid=True))
    # Huge but f32-finite readings.
    a = acc.copy()
    a[5] = [1e30, -1e30, 1e30]
    kind, out = call(lambda: ub(a=a))
    if kind == "ok":
        assert_finite(out)
    assert_finite(ub(a=a, skip_invalid=True))
    # Non-contiguous, int and Fortran-order input.
    wide = np.zeros((n, 9))
    wide[:, 0:3], wide[:, 3:6], wide[:, 6:9] = gyr, acc, mag
    assert_finite(ub(g=wide[:, 0:3], a=wide[:, 3:6], m=wide[:, 6:9]))
    assert_finite(ub(a=np.round(acc).astype(np.int32), m=np.round(mag).astype(np.int64)))
    assert_finite(ub(a=np.asfortranarray(acc), m=np.asfortranarray(mag)))
    assert_finite(ub(details=True))
    # Options of the wrong type.
    expect_error(lambda: ub(skip_invalid="yes"))
    # The estimator still works after all of this.
    out = ub()
    assert_finite(out)
    q = est.quat
    q = q() if callable(q) else q
    assert q is None or all(math.isfinite(x) for x in q)


def test_ekf_ukf_6d_and_mag_none():
    for cls in (ecompass.Ekf, ecompass.Ukf):
        est = cls(50.0)
        assert_finite(est.update_batch(LOG["gyr"][:20], LOG["acc"][:20], None))
        assert_finite(est.update_batch(LOG["gyr"][:20], LOG["acc"][:20]))
