"""ecompass: a tilt-compensated electronic compass for MEMS sensors.

The computations run in the same Rust core that runs on the microcontroller; this package is a
thin numpy layer over it. Conventions: field in µT, acceleration in m/s² (specific force: +g on the
up axis at rest), angular rate in rad/s, time in s; quaternions are scalar-first ``[w, x, y, z]``
and rotate body-frame vectors into the earth frame (``"NED"`` by default, or ``"ENU"``); headings
are degrees in [0, 360), clockwise from north.

>>> import ecompass
>>> log = ecompass.simulate("turntable", duration=2.0, sample_rate=50.0)
>>> h = ecompass.tilt_heading(log["acc"], log["mag"])
>>> bool(abs(h[-1] - log["magnetic_heading"][-1]) < 1e-3)
True
"""

from ._ecompass import (
    STANDARD_GRAVITY,
    ECompass,
    Ekf,
    MagCalibration,
    MagCalibrator,
    MagneticField,
    __version__,
    calibrate,
    estimate_mag_delay,
    heading,
    magnetic_field,
    simulate,
    tilt_heading,
    Ukf,
)

__all__ = [
    "STANDARD_GRAVITY",
    "ECompass",
    "Ekf",
    "MagCalibration",
    "MagCalibrator",
    "MagneticField",
    "__version__",
    "calibrate",
    "estimate_mag_delay",
    "heading",
    "magnetic_field",
    "simulate",
    "tilt_heading",
    "Ukf",
]
