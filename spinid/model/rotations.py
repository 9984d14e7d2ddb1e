"""Quaternion and rotation helpers, vectorised over a leading sample axis.

Convention: Hamilton quaternions, scalar first ``q = [w, x, y, z]``, body -> world, so that
``R(q) @ v_B`` expresses a body vector in the world frame (paper Sec. IV-A, eq. 6).
All functions accept a single quaternion of shape ``(4,)`` or a stack ``(n, 4)``.
"""

from __future__ import annotations

import math

import numpy as np

from spinid.model.rowblocks import map_rows

E3 = np.array([0.0, 0.0, 1.0])


def quat_normalize(q: np.ndarray) -> np.ndarray:
    """Return ``q / |q|`` (row-wise)."""
    q = np.asarray(q, dtype=float)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def hamilton(a, b) -> tuple:
    """Components of the Hamilton product ``a ⊗ b`` of two ``(w, x, y, z)`` component
    sequences; plain arithmetic, so the one formula serves numpy arrays and casadi
    expressions (:mod:`spinid.model.rhs`)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


def rotmat_entries(w, x, y, z) -> tuple:
    """Rows of ``R(q)`` (body -> world) of a unit quaternion's components; plain arithmetic,
    shared by the numpy :func:`quat_to_rotmat` and the casadi :func:`spinid.model.rhs.rotmat`."""
    return ((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
            (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
            (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)))


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a ⊗ b`` (row-wise, broadcasting)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.ndim == b.ndim == 1:       # one product (the simulator's loop): plain floats
        return np.array(hamilton(a.tolist(), b.tolist()))
    return np.stack(hamilton(np.moveaxis(a, -1, 0), np.moveaxis(b, -1, 0)), axis=-1)


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Conjugate ``[w, -x, -y, -z]`` (the inverse of a unit quaternion)."""
    q = np.asarray(q, dtype=float)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_to_rotmat(q: np.ndarray) -> np.ndarray:
    """Rotation matrix ``R`` (body -> world) of unit quaternion(s); shape ``(..., 3, 3)``."""
    rows = rotmat_entries(*np.moveaxis(quat_normalize(q), -1, 0))
    return np.stack([np.stack(row, -1) for row in rows], axis=-2)


def rot_y(angle_rad: float) -> np.ndarray:
    """Rotation matrix about the y axis by ``angle_rad`` (x turns towards -z for > 0)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rotmat_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion(s) ``[w, x, y, z]`` with ``w >= 0`` from rotation matrix(es)."""
    R = np.asarray(R, dtype=float)
    flat = R.reshape(-1, 3, 3)
    out = np.empty((flat.shape[0], 4))
    for k, m in enumerate(flat):
        tr = np.trace(m)
        if tr > 0:
            s = 2.0 * np.sqrt(tr + 1.0)
            out[k] = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s,
                      (m[1, 0] - m[0, 1]) / s]
        else:
            i = int(np.argmax(np.diag(m)))
            j, l = (i + 1) % 3, (i + 2) % 3
            s = 2.0 * np.sqrt(1.0 + m[i, i] - m[j, j] - m[l, l])
            v = np.empty(3)
            v[i] = 0.25 * s
            v[j] = (m[j, i] + m[i, j]) / s
            v[l] = (m[l, i] + m[i, l]) / s
            out[k] = [(m[l, j] - m[j, l]) / s, *v]
    out *= np.where(out[:, :1] < 0, -1.0, 1.0)
    return out.reshape(R.shape[:-2] + (4,))


def _rotate(q: np.ndarray, v: np.ndarray, subscripts: str) -> np.ndarray:
    """``einsum(subscripts, R(q), v)``; equally long stacks of rows a block at a time
    (:func:`spinid.model.rowblocks.map_rows`: a long log's ``(n, 3, 3)`` matrices are never
    all held at once)."""
    q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
    if q.ndim != 2 or v.ndim != 2 or len(q) != len(v):
        return np.einsum(subscripts, quat_to_rotmat(q), v)
    return map_rows(lambda qb, vb: np.einsum(subscripts, quat_to_rotmat(qb), vb), q, v)


def rotate_body_to_world(q: np.ndarray, v_body: np.ndarray) -> np.ndarray:
    """``R(q) v_B`` row-wise."""
    return _rotate(q, v_body, "...ij,...j->...i")


def rotate_world_to_body(q: np.ndarray, v_world: np.ndarray) -> np.ndarray:
    """``R(q)^T v_W`` row-wise (e.g. body-frame velocity ``v_B = R^T v``, eq. 9)."""
    return _rotate(q, v_world, "...ji,...j->...i")


def quat_from_axis_angle(axis: np.ndarray, angle_rad: np.ndarray) -> np.ndarray:
    """Quaternion of a rotation by ``angle_rad`` about unit ``axis``."""
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    half = 0.5 * np.asarray(angle_rad, dtype=float)[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * axis], axis=-1)


def quat_from_rotvec(v: np.ndarray) -> np.ndarray:
    """Quaternion(s) ``[w, x, y, z]`` of rotation vector(s) ``v`` (axis x angle [rad]):
    ``(cos(|v|/2), sin(|v|/2) v / |v|)``, exact at ``v = 0``."""
    v = np.asarray(v, dtype=float)
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    half_sinc = 0.5 * np.sinc(angle / (2.0 * np.pi))        # sin(|v|/2) / |v|
    return np.concatenate([np.cos(0.5 * angle), half_sinc * v], axis=-1)


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """Rotation vector(s) (axis x angle [rad], angle in [0, pi]) of unit quaternion(s)."""
    q = np.asarray(q, dtype=float)
    q = np.where(q[..., :1] < 0, -q, q)                    # the shorter way round
    w, xyz = q[..., :1], q[..., 1:]
    n = np.linalg.norm(xyz, axis=-1, keepdims=True)
    small = n < 1e-8
    scale = np.where(small, 2.0 / np.where(small, w, 1.0),
                     2.0 * np.arctan2(n, w) / np.where(small, 1.0, n))
    return scale * xyz


def yaw_of(q: np.ndarray) -> np.ndarray:
    """Heading angle [rad] of the body x axis projected on the world xy plane."""
    R = quat_to_rotmat(q)
    return np.arctan2(R[..., 1, 0], R[..., 0, 0])


def continuous_sign(q: np.ndarray) -> np.ndarray:
    """Flip quaternion signs (in place) so consecutive samples lie in the same hemisphere
    (the first sample with ``w >= 0``); rotations are unchanged, the series stays smooth."""
    if q.shape[0] == 0:
        return q
    negative = np.concatenate([[q[0, 0] < 0], np.einsum("ij,ij->i", q[1:], q[:-1]) < 0])
    flip = np.cumsum(negative) % 2 == 1          # odd number of sign changes so far
    q[flip] *= -1.0
    return q


def slerp(t_src: np.ndarray, q_wxyz: np.ndarray, t: np.ndarray,
          block: int = 1 << 16) -> np.ndarray:
    """Spherical linear interpolation of unit quaternions ``[w, x, y, z]`` sampled at sorted
    ``t_src`` onto ``t`` (shortest arc, constant angular rate between samples; instants outside
    ``t_src`` are clamped). The one sign convention: the result is sign-continuous with its
    first sample at ``w >= 0`` (:func:`continuous_sign`). Evaluated ``block`` instants at a
    time to bound temporary memory."""
    t = np.asarray(t, dtype=float)
    out = np.empty((t.size, 4))
    for a in range(0, t.size, block):
        tt = np.clip(t[a:a + block], t_src[0], t_src[-1])
        i = np.clip(np.searchsorted(t_src, tt, side="right") - 1, 0, t_src.size - 2)
        u = ((tt - t_src[i]) / (t_src[i + 1] - t_src[i]))[:, None]
        q0, q1 = q_wxyz[i], q_wxyz[i + 1]
        dot = np.einsum("ij,ij->i", q0, q1)[:, None]
        q1 = np.where(dot < 0, -q1, q1)
        theta = np.arccos(np.clip(np.abs(dot), 0.0, 1.0))
        sin = np.sin(theta)
        tiny = sin < 1e-9
        safe = np.where(tiny, 1.0, sin)
        q = np.where(tiny, 1.0 - u, np.sin((1.0 - u) * theta) / safe) * q0
        q += np.where(tiny, u, np.sin(u * theta) / safe) * q1
        out[a:a + block] = q / np.linalg.norm(q, axis=1, keepdims=True)
    return continuous_sign(out)
