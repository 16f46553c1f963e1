"""Typed views of OpenCV results (the stubs type them loosely; these cast without copying)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray


def u8(a: Any) -> NDArray[np.uint8]:
    return np.asarray(a, dtype=np.uint8)


def i32(a: Any) -> NDArray[np.int32]:
    return np.asarray(a, dtype=np.int32)


def f64(a: Any) -> NDArray[np.float64]:
    return np.asarray(a, dtype=np.float64)
