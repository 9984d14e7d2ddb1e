"""The two array backends the model's equations (:mod:`spinid.model.rhs`) are written against.

An equation is written once, with its vector algebra spelled through a backend ``xp``:

* :data:`CASADI`: casadi column vectors ``(k, 1)`` (symbolic: the truth plant, the NMPC's
  prediction model, the INDI);
* :data:`NUMPY`: numpy arrays ``(k, n)`` holding ``n`` samples as columns, the layout casadi
  batches to (identification and validation evaluate 25k-row tables in one vectorised call).

Both spell ``@`` (matrix times vectors), ``+ - * /`` and slicing of the leading axis the
same way; the backend supplies the rest: ``vertcat``, ``cross``, ``dot``, ``sqrt``,
``fmax``, ``exp``, ``e3`` and the rotation ``R(q)`` (from the one
:func:`spinid.model.rotations.rotmat_entries`) applied by ``rotate`` / ``rotate_t``
(``R v`` / ``R^T v``). The numpy rotation normalises ``q`` first (a logged quaternion is unit
only to its storage precision; the simulators renormalise theirs every step).
"""

from __future__ import annotations

from types import SimpleNamespace

import casadi as ca
import numpy as np

from spinid.model.rotations import quat_to_rotmat, rotmat_entries


def rotmat(q) -> ca.SX:
    """``R(q)`` (body -> world) of a unit quaternion ``[w, x, y, z]`` (casadi)."""
    return ca.vertcat(*[ca.horzcat(*row) for row in rotmat_entries(q[0], q[1], q[2], q[3])])


CASADI = SimpleNamespace(
    name="casadi", vertcat=ca.vertcat, cross=ca.cross, dot=ca.dot, sqrt=ca.sqrt,
    fmax=ca.fmax, exp=ca.exp, e3=ca.DM([0.0, 0.0, 1.0]), rotmat=rotmat,
    rotate=lambda R, v: R @ v, rotate_t=lambda R, v: R.T @ v)

NUMPY = SimpleNamespace(
    name="numpy", vertcat=lambda *parts: np.vstack(parts),
    cross=lambda a, b: np.cross(a, b, axis=0),
    dot=lambda a, b: np.tensordot(a, b, axes=(0, 0)), sqrt=np.sqrt, fmax=np.fmax, exp=np.exp,
    e3=np.array([[0.0], [0.0], [1.0]]),
    rotmat=lambda q: quat_to_rotmat(q.T),                                    # (n, 3, 3)
    rotate=lambda R, v: np.einsum("nij,jn->in", R, v),
    rotate_t=lambda R, v: np.einsum("nji,jn->in", R, v))
