"""Type stub of the compiled fast path (_fastkin.c). ``None`` means: ask the Python code."""

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

def inverse(
    constants: tuple[float, ...],
    position: Sequence[float],
    quaternion: Sequence[float],
    reference: Sequence[float],
) -> tuple[float, float, float, float, float, float] | None: ...
def forward(
    constants: tuple[float, ...],
    angles: Sequence[float],
    seed_position: Sequence[float],
    seed_quaternion: Sequence[float],
) -> tuple[float, float, float, float, float, float, float] | None: ...
def inverse_batch(
    constants: tuple[float, ...],
    positions: npt.NDArray[np.float64],
    quaternions: npt.NDArray[np.float64],
    reference: npt.NDArray[np.float64],
    out: npt.NDArray[np.float64],
    valid: npt.NDArray[np.uint8],
) -> int: ...
