"""User regressor terms written as small arithmetic expressions (no Python is evaluated).

An expression is parsed with :mod:`ast` and only this grammar is accepted: numbers, the
variables and functions of :data:`DOC`, ``+ - * /``, ``**`` with a numeric exponent, unary
minus and component indexing ``x[0]``, ``x[1]``, ``x[2]``. Anything else (attributes, other
names, keyword arguments, comprehensions, ...) is rejected with a one-line error naming the
file, the term and the construct. Values are numpy arrays whose last axis is 1 (scalars) or 3
(vectors), so ``scalar * vector`` broadcasts; a term's ``force`` and ``torque`` must be
vectors. A term must be finite on every sample whose inputs are finite (checked on the data
before fitting); an expression that divides by zero or overflows there is refused.
"""

from __future__ import annotations

import ast
import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from spinid.errors import IdentificationError
from spinid.identify.data import FlightData
from spinid.model import rotor_aero as ra
from spinid.model.airframe import Airframe

if TYPE_CHECKING:
    from spinid.identify.features import Term

#: what an expression may use (body frame, SI units)
DOC = {
    "v": "body velocity v_B [m/s] (vector)",
    "omega": "body rate [rad/s] (vector)",
    "speed": "|v_B| [m/s]",
    "e1, e2, e3": "body unit vectors",
    "varpi": "per_rotor only: rotor speed [rad/s]",
    "varpi_dot": "per_rotor only: rotor acceleration [rad/s^2] (needs logged rotor accelerations)",
    "vr": "per_rotor only: rotor air velocity v_B + omega x r_i [m/s] (vector)",
    "r": "per_rotor only: rotor position [m] (vector)",
    "d": "per_rotor only: spin direction (+1 counter-clockwise from above)",
    "norm(x), dot(a, b), cross(a, b), perp(x), abs(x), sqrt(x), sign(x)": "functions "
    "(perp: the component in the rotor plane, x - (x . e3) e3)",
}

MAX_LENGTH = 400
NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*")   #: a whole term name (fullmatch: no newline)
TERM_KEYS = {"name", "unit", "description", "per_rotor", "force", "torque"}


def _norm(x):
    return np.sqrt(np.sum(x * x, axis=-1, keepdims=True))


def _dot(a, b):
    return np.sum(a * b, axis=-1, keepdims=True)


def _cross(a, b):
    a, b = np.broadcast_arrays(a, b)
    if a.shape[-1] != 3:
        raise ValueError("cross() needs two vectors")
    return np.cross(a, b)


def _perp(x):
    if x.shape[-1] != 3:
        raise ValueError("perp() needs a vector")
    return ra.stacked(ra.in_plane(ra.components(x)))


FUNCTIONS: dict[str, tuple[int, Callable]] = {
    "norm": (1, _norm), "dot": (2, _dot), "cross": (2, _cross), "perp": (1, _perp),
    "abs": (1, np.abs), "sqrt": (1, np.sqrt), "sign": (1, np.sign)}
BODY_NAMES = {"v", "omega", "speed", "e1", "e2", "e3"}
ROTOR_NAMES = {"varpi", "varpi_dot", "vr", "r", "d"}
_BINOPS = {ast.Add: np.add, ast.Sub: np.subtract, ast.Mult: np.multiply, ast.Div: np.divide}


def _check(node: ast.AST, names: set[str], where: str) -> None:
    """Reject every construct outside the grammar of the module docstring."""
    ok = (ast.Expression, ast.BinOp, ast.UnaryOp, ast.Call, ast.Name, ast.Constant,
          ast.Subscript, ast.Load, ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow, ast.USub,
          ast.UAdd)
    for sub in ast.walk(node):
        if not isinstance(sub, ok):
            raise IdentificationError(f"{where}: {type(sub).__name__} is not allowed in a "
                                      "regressor expression")
        if isinstance(sub, ast.Constant) and (isinstance(sub.value, bool)
                                              or not isinstance(sub.value, int | float)):
            raise IdentificationError(f"{where}: constant {sub.value!r} is not a number")
        if isinstance(sub, ast.Constant) and not _finite(sub.value):
            text = str(sub.value) if isinstance(sub.value, float) else \
                f"a {len(str(abs(sub.value)))}-digit integer"
            raise IdentificationError(f"{where}: constant {text} is not a finite double")
        if isinstance(sub, ast.Name) and sub.id not in names and sub.id not in FUNCTIONS:
            raise IdentificationError(f"{where}: unknown name {sub.id!r} (allowed: "
                                      f"{', '.join(sorted(names | set(FUNCTIONS)))})")
        if isinstance(sub, ast.Call):
            if not isinstance(sub.func, ast.Name) or sub.func.id not in FUNCTIONS or sub.keywords:
                raise IdentificationError(f"{where}: only the functions "
                                          f"{', '.join(FUNCTIONS)} may be called")
            if len(sub.args) != FUNCTIONS[sub.func.id][0]:
                raise IdentificationError(f"{where}: {sub.func.id}() takes "
                                          f"{FUNCTIONS[sub.func.id][0]} argument(s)")
        if isinstance(sub, ast.Subscript) and not (
                isinstance(sub.slice, ast.Constant) and sub.slice.value in (0, 1, 2)
                and not isinstance(sub.slice.value, bool)):
            raise IdentificationError(f"{where}: only x[0], x[1] or x[2] indexing is allowed")
        if isinstance(sub, ast.BinOp) and isinstance(sub.op, ast.Pow) and not (
                isinstance(sub.right, ast.Constant)
                or (isinstance(sub.right, ast.UnaryOp) and isinstance(sub.right.operand,
                                                                      ast.Constant))):
            raise IdentificationError(f"{where}: the exponent of ** must be a number")


def _finite(value: int | float) -> bool:
    try:
        return math.isfinite(float(value))
    except OverflowError:                     # an integer beyond the double range
        return False


def parse(text: str, names: set[str], where: str) -> ast.Expression:
    """Parse and check one expression."""
    if not isinstance(text, str) or not text.strip():
        raise IdentificationError(f"{where}: must be a non-empty expression string")
    if len(text) > MAX_LENGTH:
        raise IdentificationError(f"{where}: expression longer than {MAX_LENGTH} characters")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise IdentificationError(f"{where}: not a valid expression ({exc.msg})") from None
    _check(tree, names, where)
    return tree


def evaluate(tree: ast.Expression, env: dict[str, np.ndarray]) -> np.ndarray:
    """Evaluate a checked expression on the arrays of ``env``."""

    def ev(node):
        if isinstance(node, ast.Expression):
            return ev(node.body)
        if isinstance(node, ast.Constant):
            return np.array([float(node.value)])
        if isinstance(node, ast.Name):
            return env[node.id]
        if isinstance(node, ast.UnaryOp):
            val = ev(node.operand)
            return -val if isinstance(node.op, ast.USub) else val
        if isinstance(node, ast.Subscript):
            val = ev(node.value)
            if val.shape[-1] != 3:
                raise ValueError("indexing needs a vector")
            k = int(node.slice.value)
            return val[..., k:k + 1]
        if isinstance(node, ast.Call):
            return FUNCTIONS[node.func.id][1](*(ev(a) for a in node.args))
        if isinstance(node.op, ast.Pow):
            return np.power(ev(node.left), float(ev(node.right).ravel()[0]))
        return _BINOPS[type(node.op)](ev(node.left), ev(node.right))

    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        return ev(tree)


@dataclass(frozen=True)
class CompiledTerm:
    """A user term ready to produce its wrench feature ``(n, 6)``."""

    term: Term
    per_rotor: bool
    force: ast.Expression | None
    torque: ast.Expression | None
    where: str

    def _env(self, data: FlightData, airframe: Airframe) -> dict[str, np.ndarray]:
        n = data.n
        env = {"v": data.v_body, "omega": data.omega,
               "speed": np.linalg.norm(data.v_body, axis=1, keepdims=True)}
        for k, name in enumerate(("e1", "e2", "e3")):
            env[name] = np.broadcast_to(np.eye(3)[k], (n, 3))
        if not self.per_rotor:
            return env
        env = {k: v[:, None, :] for k, v in env.items()}
        rs = data.require("rotor_speed", f"{self.where} (per_rotor)")
        pos = airframe.rotor_positions_m
        env.update({"varpi": rs[..., None],
                    "vr": np.stack([ra.stacked(ra.rotor_air_velocity(
                        ra.components(data.v_body), ra.components(data.omega), r))
                        for r in pos], axis=1),
                    "r": np.broadcast_to(pos, (n,) + pos.shape),
                    "d": np.broadcast_to(airframe.rotor_spin_directions[:, None],
                                         (n, pos.shape[0], 1))})
        if data.rotor_accel is not None:
            env["varpi_dot"] = data.rotor_accel[..., None]
        return env

    def _vector(self, tree, env, key: str, shape: tuple[int, ...]) -> np.ndarray:
        if "varpi_dot" in {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)} \
                and "varpi_dot" not in env:
            raise IdentificationError(f"{self.where}.{key}: uses varpi_dot but the log has no "
                                      "rotor accelerations")
        try:
            val = evaluate(tree, env)
        except ValueError as exc:
            raise IdentificationError(f"{self.where}.{key}: {exc}") from None
        if val.shape[-1] != 3:
            raise IdentificationError(f"{self.where}.{key}: must be a vector (e.g. "
                                      "'... * e3'), got a scalar")
        val = np.broadcast_to(val, shape + (3,)).astype(float)
        inputs = np.all(np.isfinite(np.concatenate([env["v"], env["omega"]], axis=-1)
                                    if not self.per_rotor else env["vr"]), axis=-1)
        for name in ("varpi", "varpi_dot") if self.per_rotor else ():
            if name in env:
                inputs &= np.isfinite(env[name][..., 0])
        bad = inputs & ~np.all(np.isfinite(val), axis=-1)
        if bad.any():
            rows = bad.reshape(bad.shape[0], -1).any(axis=1)
            raise IdentificationError(
                f"{self.where}.{key}: not finite (NaN or Inf) on {int(rows.sum())} of "
                f"{int(inputs.reshape(bad.shape[0], -1).all(axis=1).sum())} samples whose "
                "inputs are finite (a division by zero or an overflow?); the fit needs every "
                "term finite")
        return val

    def evaluate(self, data: FlightData, airframe: Airframe) -> np.ndarray:
        """Body force and moment ``(n, 6)`` for a coefficient of one."""
        env = self._env(data, airframe)
        shape = (data.n, airframe.n_rotors) if self.per_rotor else (data.n,)
        f = (self._vector(self.force, env, "force", shape) if self.force is not None
             else np.zeros(shape + (3,)))
        t = (self._vector(self.torque, env, "torque", shape) if self.torque is not None
             else np.zeros(shape + (3,)))
        if self.per_rotor:
            t = t.sum(axis=1) + sum(ra.stacked(ra.cross(tuple(r), ra.components(f[:, i])))
                                    for i, r in enumerate(airframe.rotor_positions_m))
            f = f.sum(axis=1)
        return np.concatenate([f, t], axis=-1)


def compile_term(raw: dict, where: str) -> CompiledTerm:
    """Check one ``[[terms]]`` table and parse its expressions."""
    from spinid.identify.features import Term

    unknown = set(raw) - TERM_KEYS
    if unknown:
        raise IdentificationError(f"{where}: unknown key(s) {', '.join(sorted(unknown))} "
                                  f"(allowed: {', '.join(sorted(TERM_KEYS))})")
    name = raw.get("name")
    if not isinstance(name, str) or not NAME.fullmatch(name):
        raise IdentificationError(f"{where}.name must be letters, digits and underscores "
                                  f"starting with a letter (got {name!r})")
    where = f"{where} ({name})"
    per_rotor = raw.get("per_rotor", False)
    if not isinstance(per_rotor, bool):
        raise IdentificationError(f"{where}.per_rotor must be true or false")
    names = BODY_NAMES | (ROTOR_NAMES if per_rotor else set())
    if "force" not in raw and "torque" not in raw:
        raise IdentificationError(f"{where}: needs a force and/or a torque expression")
    force = parse(raw["force"], names, f"{where}.force") if "force" in raw else None
    torque = parse(raw["torque"], names, f"{where}.torque") if "torque" in raw else None
    term = Term(name, str(raw.get("unit", "")), str(raw.get("description", "user term")))
    return CompiledTerm(term, per_rotor, force, torque, where)

