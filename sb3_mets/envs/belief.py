"""Target existence probability maths: the Bayesian scan update (Eq. 2) and cell entropy (Eq. 8).

All functions are elementwise over NumPy arrays of any shape (cells, copies × cells, ...).
"""

from __future__ import annotations

import numpy as np

__all__ = ["bayes_update", "entropy"]


def bayes_update(b: np.ndarray, z: np.ndarray, p: float, clip: tuple[float, float]) -> np.ndarray:
    """Eq. 2: posterior target probability after one scan report ``z`` (True = "target"), then clipped.

    ``p_s = p`` for a positive report and ``1 - p`` for a negative one; the sensor reports "target" with
    probability ``p`` over a target and ``1 - p`` over an empty cell.
    """
    ps = np.where(z, p, 1.0 - p)
    num = ps * b
    den = num + (1.0 - ps) * (1.0 - b)
    # den == 0 only for p in {0, 1} with b at 0 or 1: the report is then impossible; keep b.
    post = np.divide(num, den, out=np.array(b, dtype=np.float64, copy=True), where=den > 0)
    return np.clip(post, clip[0], clip[1], out=post)


_TINY = 1e-300
_ONE_MINUS = 1.0 - 2.0**-53


def entropy(b: np.ndarray) -> np.ndarray:
    """Eq. 8: Shannon entropy H(b) in bits of a Bernoulli(b) cell (0 at b in {0, 1}, to within 1e-14)."""
    # Clamping away from 0 and 1 avoids log(0) without the cost of np.errstate (this runs every step).
    b = np.minimum(np.maximum(np.asarray(b, dtype=np.float64), _TINY), _ONE_MINUS)
    c = 1.0 - b
    h = b * np.log2(b)
    h += c * np.log2(c)
    return -h
