"""Row-wise products of 3-vectors, written out component by component.

numpy reduces a length-3 last axis (``np.linalg.norm(d, axis=-1)``, ``(a * b).sum(-1)``,
``np.all(m, axis=1)``) several times slower than three element-wise products and two sums, which
is what the inner loops of ICP and acquisition do thousands of times per frame. The results equal
numpy's to the bit: the sums are taken in the same order, (x + y) + z (``tests/test_vec3.py``).
"""

from __future__ import annotations

import numpy as np


def dot3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a . b of (..., 3) arrays: (...)."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def norm3(a: np.ndarray) -> np.ndarray:
    """Row-wise Euclidean length of a (..., 3) array: (...)."""
    return np.sqrt(dot3(a, a))


def cross3(a: np.ndarray, b: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Row-wise a x b of (..., 3) arrays (``np.cross`` is several times slower on small inputs)."""
    out = np.empty_like(a) if out is None else out
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out
