"""Type aliases shared by the whole package (defined once, imported everywhere).

``FloatArray`` holds SI values unless the name it is bound to says otherwise (``_mm``,
``_deg``).
"""

from typing import TypeAlias

import numpy as np
import numpy.typing as npt

FloatArray: TypeAlias = npt.NDArray[np.float64]
"""An array of float64."""
IntArray: TypeAlias = npt.NDArray[np.int64]
"""An array of int64 (indices, counts)."""
BoolArray: TypeAlias = npt.NDArray[np.bool_]
"""An array of booleans (masks)."""
StrArray: TypeAlias = npt.NDArray[np.str_]
"""An array of strings (labels)."""

__all__ = ["BoolArray", "FloatArray", "IntArray", "StrArray"]
