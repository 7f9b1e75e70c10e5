"""Arrow arrays in the exact types of rerun's components, so that rerun takes them as they are."""
from __future__ import annotations

from typing import Any

import numpy as np


def strip_array(points: np.ndarray, offsets: np.ndarray, dtype: type) -> Any:
    """Points (P, D) and row offsets (R+1,) -> an arrow list<fixed_size_list<dtype, D>> of R strips.

    The exact arrow type of rerun's LineStrip3D (float32, D=3) or GeoLineString (float64, D=2) component, so
    that rerun takes it as it is instead of converting a Python list of arrays.
    """
    import pyarrow as pa

    width = points.shape[1]
    value = pa.float32() if dtype is np.float32 else pa.float64()
    inner = pa.list_(pa.field("item", value, nullable=False), width)
    outer = pa.list_(pa.field("item", inner, nullable=False))
    values = pa.FixedSizeListArray.from_arrays(pa.array(np.ascontiguousarray(points, dtype=dtype).ravel()), type=inner)
    return pa.ListArray.from_arrays(pa.array(offsets, pa.int32()), values, type=outer)
