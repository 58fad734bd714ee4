"""The command line, run as a user runs it: a subprocess on files."""

import subprocess
import sys

import numpy as np

import ecompass
from ecompass.io import read_log


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "ecompass", *args], capture_output=True, text=True, cwd=cwd)


def test_simulate_writes_a_log_that_read_log_reads_back(tmp_path):
    out = run("simulate", "--motion", "walk", "--duration", "2", "--rate", "50", "--seed", "5")
    assert out.returncode == 0, out.stderr
    path = tmp_path / "log.csv"
    path.write_text(out.stdout)
    log = read_log(path)
    assert log["acc"].shape == (100, 3) and log["mag"].shape == (100, 3) and log["gyr"].shape == (100, 3)
    assert log.sample_rate() == np.float64(50.0) or abs(log.sample_rate() - 50.0) < 1e-6
    direct = ecompass.simulate("walk", duration=2.0, sample_rate=50.0, seed=5, mag_noise=0.3, acc_noise=0.02, gyr_noise=0.003)
    # CSV keeps 7 significant digits.
    np.testing.assert_allclose(log["mag"], direct["mag"], rtol=1e-6, atol=1e-5)


def test_console_script_is_installed():
    exe = __import__("shutil").which("ecompass", path=str(__import__("pathlib").Path(sys.executable).parent))
    assert exe is not None
    out = subprocess.run([exe, "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and ecompass.__version__ in out.stdout


def test_errors_are_reported_not_raised(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("acc_x,acc_y\n1,2\n")
    from ecompass import io

    try:
        io.read_log(bad)
    except ValueError as err:
        assert "no acc_*" in str(err) or "incomplete" in str(err)
    else:
        raise AssertionError("a log without complete columns was accepted")
    out = run("simulate", "--duration", "-1")
    assert out.returncode == 2 and "duration" in out.stderr and "Traceback" not in out.stderr


def test_heading_filters_a_simulated_log(tmp_path):
    log = tmp_path / "walk.csv"
    out = run("simulate", "--motion", "walk", "--duration", "10", "--rate", "50", "--mag-noise", "0.5", "--acc-noise", "0.05")
    log.write_text(out.stdout)
    result = tmp_path / "heading.csv"
    out = run("heading", str(log), "--out", str(result))
    assert out.returncode == 0, out.stderr
    table = np.genfromtxt(result, delimiter=",", names=True)
    truth = np.genfromtxt(log, delimiter=",", names=True)["heading_deg"]
    err = (table["heading_deg"] - truth + 180) % 360 - 180
    assert np.sqrt(np.mean(err[50:] ** 2)) < 2.0
    assert np.all(table["heading_sigma_deg"] > 0)


def test_heading_reads_a_broad_file_as_it_is(tmp_path):
    import gzip
    from conftest import broad_dir

    broad = broad_dir() / "02_undisturbed_slow_rotation_B.csv.gz"
    assert broad.exists(), f"{broad} missing: the BROAD trials live in shared/ beside the repository (or set ECOMPASS_BROAD_DIR)"
    # The first 2000 rows keep the test quick; the columns are BROAD's own.
    small = tmp_path / "broad.csv.gz"
    with gzip.open(broad, "rt") as src, gzip.open(small, "wt") as dst:
        for i, line in enumerate(src):
            if i > 2000:
                break
            dst.write(line)
    out = run("heading", str(small), "--frame", "ENU")
    assert out.returncode == 0, out.stderr
    assert out.stdout.count("\n") == 2001


def test_declination_prints_the_wmm_values():
    out = run("declination", "--lat", "80", "--lon", "0", "--date", "2025.0")
    assert out.returncode == 0, out.stderr
    assert "+1.28°" in out.stdout and "83.21°" in out.stdout
    bad = run("declination", "--lat", "80", "--lon", "0", "--date", "yesterday")
    assert bad.returncode == 2 and "YYYY-MM-DD" in bad.stderr


def test_calibrate_writes_json_and_a_png_of_the_fit(tmp_path):
    import json

    log = tmp_path / "tumble.csv"
    out = run("simulate", "--motion", "tumble", "--duration", "60", "--rate", "10", "--hard-iron", "25", "-40", "10")
    log.write_text(out.stdout)
    out = run("calibrate", str(log), "--json", str(tmp_path / "cal.json"), "--plot", str(tmp_path / "cal.png"))
    assert out.returncode == 0, out.stderr
    assert "hard iron" in out.stdout
    result = json.loads((tmp_path / "cal.json").read_text())
    np.testing.assert_allclose(result["hard_iron_uT"], [25, -40, 10], atol=0.5)
    assert abs(result["field_strength_uT"] - 50.0) < 2.0
    record = bytes.fromhex(result["record_hex"])
    np.testing.assert_allclose(ecompass.MagCalibration.from_bytes(record).hard_iron, result["hard_iron_uT"], atol=1e-5)
    png = (tmp_path / "cal.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000


def test_heading_with_the_gyro_filters(tmp_path):
    log = tmp_path / "walk.csv"
    log.write_text(run("simulate", "--motion", "walk", "--duration", "10", "--rate", "100").stdout)
    truth = np.genfromtxt(log, delimiter=",", names=True)["heading_deg"]
    for name in ("ekf", "ukf"):
        result = tmp_path / f"{name}.csv"
        out = run("heading", str(log), "--filter", name, "--out", str(result))
        assert out.returncode == 0, out.stderr
        h = np.genfromtxt(result, delimiter=",", names=True)["heading_deg"]
        err = (h - truth + 180) % 360 - 180
        assert np.sqrt(np.mean(err[200:] ** 2)) < 2.0, name
