"""Type stubs of the native module (kept beside it; checked by the tests with mypy.stubtest)."""

from typing import Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt
from numpy.typing import ArrayLike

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
) -> dict[str, npt.NDArray[np.float64]]: ...
