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
