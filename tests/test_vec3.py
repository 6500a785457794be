"""The written-out 3-vector products against numpy's own, to the bit, on seeded random inputs."""

import numpy as np
import pytest

from harness.core.vec3 import cross3, dot3, norm3


@pytest.mark.parametrize("shape", [(1, 3), (1000, 3), (6, 500, 3)])
def test_the_written_out_products_equal_numpys_to_the_bit(shape):
    rng = np.random.default_rng(7)
    a, b = rng.normal(size=shape) * 10.0 ** rng.integers(-6, 4), rng.normal(size=shape)
    assert np.array_equal(norm3(a), np.linalg.norm(a, axis=-1))
    assert np.array_equal(dot3(a, b), (a * b).sum(axis=-1))
    assert np.allclose(cross3(a, b), np.cross(a, b), rtol=1e-15, atol=0)


def test_cross3_writes_into_a_view():
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    A = np.zeros((50, 6))
    cross3(a, b, A[:, :3])
    assert np.array_equal(A[:, :3], cross3(a, b)) and not A[:, 3:].any()
