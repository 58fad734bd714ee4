"""Type stubs of the native module (kept beside it; checked by the tests with mypy.stubtest)."""

from typing import Any, Optional, Sequence, Tuple, Union, final

import numpy as np
import numpy.typing as npt
from numpy.typing import ArrayLike
from typing_extensions import Self

__version__: str
STANDARD_GRAVITY: float


def heading(quat: ArrayLike, frame: str = "NED") -> Union[npt.NDArray[np.float64], float]: ...
def tilt_heading(acc: ArrayLike, mag: ArrayLike, frame: str = "NED") -> Union[npt.NDArray[np.float64], float]: ...
def simulate(
    motion: str = "tumble",
    duration: float = 60.0,
    sample_rate: float = 100.0,
    seed: int = 0,
    frame: str = "NED",
    intensity: float = 50.0,
    inclination: float = 66.0,
    declination: float = 0.0,
    hard_iron: Optional[Sequence[float]] = None,
    soft_iron: Optional[Sequence[Sequence[float]]] = None,
    mag_noise: float = 0.0,
    acc_noise: float = 0.0,
    gyr_noise: float = 0.0,
    gyr_bias: Optional[Sequence[float]] = None,
    heading: float = 0.0,
    rate: float = 30.0,
    magnet: Optional[Tuple[float, float, Sequence[float]]] = None,
    wobble: float = 0.0,
) -> dict[str, npt.NDArray[np.float64]]: ...

@final
class ECompass:
    def __new__(
        cls,
        sample_rate: float,
        frame: str = "NED",
        *,
        mag_noise: float = 0.5,
        acc_noise: float = 0.05,
        declination: float = 0.0,
        reference_field_strength: Optional[float] = None,
        reference_dip: Optional[float] = None,
        # The core's `Tuning` (SI units; see its Rust docs for each field's meaning).
        gravity: float = 9.81,
        tilt_rate: float = 1.0,
        tilt_rate_time: float = 0.07,
        turn_rate: float = 0.55,
        turn_rate_time: float = 0.2,
        rest_rate_noise: float = 0.01,
        cruise_rate_noise: float = 0.1,
        linear_acceleration_allowance: float = 0.03,
        sideways_acceleration_ratio: float = 2.0,
        acceleration_level_time: float = 0.3,
        acceleration_tolerance: float = 0.5,
        field_direction_residual: float = 0.015,
        manoeuvre_time: float = 0.1,
        manoeuvre_threshold: float = 1.0,
        manoeuvre_hold: float = 1.0,
        rest_rate: float = 0.05,
        rate_time: float = 0.3,
        turn_consistency: float = 0.5,
        steep_pitch: float = 1.0471975511965976,
        onset_samples: int = 8,
        onset_rate: float = 1.5707963267948966,
        learning_time: float = 1.0,
        spread_time: float = 10.0,
        tolerance_spreads: float = 4.0,
        spread_floor: float = 0.005,
        rejection_gain: float = 10.0,
        recovery_time: float = 0.5,
        anchor_time: float = 1.5,
        still_tilt: float = 0.05,
    ) -> Self: ...
    def update_batch(
        self,
        acc: ArrayLike,
        mag: ArrayLike,
        *,
        skip_invalid: bool = False,
        details: bool = False,
        threads: Optional[int] = None,
    ) -> Any: ...
    @property
    def quat(self) -> Optional[Tuple[float, float, float, float]]: ...
    @property
    def heading(self) -> Optional[float]: ...
    @property
    def heading_sigma(self) -> Optional[float]: ...
    @property
    def magnetic_disturbance(self) -> bool: ...
    @property
    def accelerating(self) -> bool: ...
    @property
    def tuning(self) -> dict[str, float]: ...
    def reset(self) -> None: ...

@final
class MagneticField:
    @property
    def declination(self) -> float: ...
    @property
    def inclination(self) -> float: ...
    @property
    def total_intensity(self) -> float: ...
    @property
    def horizontal_intensity(self) -> float: ...
    @property
    def north(self) -> float: ...
    @property
    def east(self) -> float: ...
    @property
    def down(self) -> float: ...
    @property
    def warning(self) -> Optional[str]: ...

def magnetic_field(lat_deg: float, lon_deg: float, height_km: float = 0.0, year: float = 2026.0) -> MagneticField: ...

@final
class MagCalibration:
    @property
    def hard_iron(self) -> npt.NDArray[np.float64]: ...
    @property
    def soft_iron(self) -> npt.NDArray[np.float64]: ...
    @property
    def field_strength(self) -> float: ...
    @property
    def fit_error(self) -> float: ...
    @property
    def model(self) -> str: ...
    @property
    def warnings(self) -> list[str]: ...
    @property
    def coverage(self) -> Optional[float]: ...
    @property
    def thickness(self) -> Optional[float]: ...
    @property
    def offset_uncertainty(self) -> Optional[float]: ...
    @property
    def turn_axis(self) -> Optional[npt.NDArray[np.float64]]: ...
    def apply(self, mag: ArrayLike) -> npt.NDArray[np.float64]: ...
    def to_bytes(self) -> bytes: ...
    @staticmethod
    def from_bytes(data: bytes) -> MagCalibration: ...
    def __eq__(self, value: object, /) -> bool: ...

def calibrate(
    mag: ArrayLike,
    model: str = "auto",
    *,
    known_field: Optional[Tuple[float, float]] = None,
    frame: str = "NED",
    strict: bool = True,
    # The thresholds (CalibrationSettings; MagCalibrator().settings lists them with their values):
    min_field_strength: float = 15.0,
    max_field_strength: float = 100.0,
    min_thickness: float = 0.13,
    max_offset_uncertainty: float = 1.0,
    min_recentre_thickness: float = 0.2,
    min_coverage: float = 0.1,
    min_coverage_full: float = 0.1,
    min_planar_coverage: float = 0.75,
    planar_axis_tolerance: float = 30.0,
    max_fit_error: float = 5.0,
    max_planar_fit_error: float = 35.0,
    outlier_scale: float = 4.0,
) -> MagCalibration: ...

def estimate_mag_delay(gyr: ArrayLike, mag: ArrayLike, sample_rate: float, max_lag: int = 10) -> float: ...

@final
class MagCalibrator:
    def __new__(
        cls,
        *,
        known_field: Optional[Tuple[float, float]] = None,
        frame: str = "NED",
        min_field_strength: float = 15.0,
        max_field_strength: float = 100.0,
        min_thickness: float = 0.13,
        max_offset_uncertainty: float = 1.0,
        min_recentre_thickness: float = 0.2,
        min_coverage: float = 0.1,
        min_coverage_full: float = 0.1,
        min_planar_coverage: float = 0.75,
        planar_axis_tolerance: float = 30.0,
        max_fit_error: float = 5.0,
        max_planar_fit_error: float = 35.0,
        outlier_scale: float = 4.0,
    ) -> Self: ...
    @property
    def settings(self) -> dict[str, float]: ...
    def add(self, mag: ArrayLike) -> None: ...
    @property
    def coverage(self) -> float: ...
    @property
    def gaps(self) -> list[str]: ...
    def __len__(self) -> int: ...
    def solve(self, model: str = "auto", *, strict: bool = True) -> MagCalibration: ...
    def residual_rms(self, calibration: MagCalibration) -> float: ...

@final
class Ekf:
    def __new__(
        cls,
        sample_rate: float,
        frame: str = "NED",
        *,
        gyro_noise_density: Optional[float] = None,
        gyro_bias_random_walk: Optional[float] = None,
        acc_noise: Optional[float] = None,
        mag_noise: Optional[float] = None,
        linear_acceleration_allowance: Optional[float] = None,
        mag_disturbance_allowance: Optional[float] = None,
        mag_delay: Optional[float] = None,
        declination: float = 0.0,
    ) -> Self: ...
    def update_batch(
        self,
        gyr: ArrayLike,
        acc: ArrayLike,
        mag: Optional[ArrayLike] = None,
        *,
        skip_invalid: bool = False,
        details: bool = False,
    ) -> Any: ...
    @property
    def quat(self) -> Optional[Tuple[float, float, float, float]]: ...
    @property
    def heading(self) -> Optional[float]: ...
    @property
    def heading_sigma(self) -> Optional[float]: ...
    @property
    def inclination_sigma(self) -> Optional[float]: ...
    @property
    def gyro_bias(self) -> Optional[Tuple[float, float, float]]: ...
    @property
    def rest(self) -> bool: ...
    @property
    def mag_disturbed(self) -> bool: ...
    @property
    def accelerating(self) -> bool: ...

@final
class Ukf:
    def __new__(
        cls,
        sample_rate: float,
        frame: str = "NED",
        *,
        gyro_noise_density: Optional[float] = None,
        gyro_bias_random_walk: Optional[float] = None,
        acc_noise: Optional[float] = None,
        mag_noise: Optional[float] = None,
        linear_acceleration_allowance: Optional[float] = None,
        mag_disturbance_allowance: Optional[float] = None,
        mag_delay: Optional[float] = None,
        declination: float = 0.0,
    ) -> Self: ...
    def update_batch(
        self,
        gyr: ArrayLike,
        acc: ArrayLike,
        mag: Optional[ArrayLike] = None,
        *,
        skip_invalid: bool = False,
        details: bool = False,
    ) -> Any: ...
    @property
    def quat(self) -> Optional[Tuple[float, float, float, float]]: ...
    @property
    def heading(self) -> Optional[float]: ...
    @property
    def heading_sigma(self) -> Optional[float]: ...
    @property
    def inclination_sigma(self) -> Optional[float]: ...
    @property
    def gyro_bias(self) -> Optional[Tuple[float, float, float]]: ...
    @property
    def rest(self) -> bool: ...
    @property
    def mag_disturbed(self) -> bool: ...
    @property
    def accelerating(self) -> bool: ...
