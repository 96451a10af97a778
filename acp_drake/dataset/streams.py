"""One episode in memory: per-arm streams, wrist-camera frames and metadata (numpy, no zarr)."""

from __future__ import annotations

import dataclasses as dc
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray


@dc.dataclass
class ArmStreams:
    """One arm's recorded streams (shapes as in layout.py); labels are None until labelled."""

    time: NDArray[np.float64]  # (N,) robot rate
    pose: NDArray[np.float64]  # (N, 7)
    command_pose: NDArray[np.float64]  # (N, 7)
    hand_wrench: NDArray[np.float64]  # (N, 6) world, analysis only
    wrench_time: NDArray[np.float64]  # (M,) sensor rate
    wrench: NDArray[np.float64]  # (M, 6) compensated, tool frame
    stiffness: NDArray[np.float64] | None = None  # (N,)
    virtual_target: NDArray[np.float64] | None = None  # (N, 7)


@dc.dataclass
class CameraStreams:
    """One wrist camera's frames: `rgb` (F, H, W, 3) uint8 and their times (F,)."""

    time: NDArray[np.float64]
    rgb: NDArray[np.uint8]


@dc.dataclass
class Episode:
    """An episode's metadata (the group's attrs) and its streams."""

    attrs: dict[str, Any]
    arms: list[ArmStreams]
    cameras: list[CameraStreams]


def jsonable(value: Any) -> Any:
    """`value` as plain JSON types (dataclasses, numpy values, tuples become dicts, numbers,
    lists); non-finite floats become None so that every JSON reader accepts the attributes."""
    if dc.is_dataclass(value) and not isinstance(value, type):
        return {f.name: jsonable(getattr(value, f.name)) for f in dc.fields(value)}
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    if value is None or isinstance(value, str):
        return value
    raise TypeError(f"cannot store {type(value).__name__} in the dataset's attributes")
