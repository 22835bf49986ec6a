"""Type stub of the compiled fast path (_fastkin.c). ``None`` means: ask the Python code."""

from collections.abc import Sequence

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
