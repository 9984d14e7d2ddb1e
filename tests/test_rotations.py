"""Rotation vectors <-> quaternions of spinid.model.rotations against scipy's Rotation."""

import numpy as np
from scipy.spatial.transform import Rotation

from spinid.model.rotations import quat_from_rotvec, quat_multiply, quat_to_rotvec


def _rotvecs(n: int = 2000) -> np.ndarray:
    """Random axes with angles from 1e-12 rad to just under pi (small-angle branches too)."""
    rng = np.random.default_rng(11)
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    return axis * np.geomspace(1e-12, 3.14, n)[:, None]


def test_rotvec_quaternion_round_trip_equals_scipy():
    v = _rotvecs()
    q = quat_from_rotvec(v)
    np.testing.assert_allclose(q, Rotation.from_rotvec(v).as_quat(scalar_first=True),
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(quat_to_rotvec(q), v, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(quat_to_rotvec(-q), v, rtol=1e-12, atol=1e-18)   # either sign
    np.testing.assert_array_equal(quat_from_rotvec(np.zeros((1, 3))), [[1.0, 0.0, 0.0, 0.0]])


def test_hamilton_product_composes_like_scipy():
    a, b = _rotvecs(50), _rotvecs(50)[::-1] * 0.7
    got = quat_to_rotvec(quat_multiply(quat_from_rotvec(a), quat_from_rotvec(b)))
    want = (Rotation.from_rotvec(a) * Rotation.from_rotvec(b)).as_rotvec()
    np.testing.assert_allclose(got, want, atol=1e-12)
    qa, qb = quat_from_rotvec(a), quat_from_rotvec(b)
    single = np.array([quat_multiply(x, y) for x, y in zip(qa, qb, strict=True)])
    np.testing.assert_array_equal(single, quat_multiply(qa, qb))   # one product = batched
