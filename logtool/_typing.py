"""Array aliases used across logtool. Quaternions are (n, 4) in w, x, y, z order."""

from typing import TypeAlias

import numpy as np

Float1D: TypeAlias = np.ndarray[tuple[int], np.dtype[np.float64]]
Float2D: TypeAlias = np.ndarray[tuple[int, int], np.dtype[np.float64]]
Quaternion: TypeAlias = Float2D
