"""Regressor (feature) libraries for the force and torque residuals of eqs. (9)-(10).

In the spirit of pysindy's feature libraries, a :class:`FeatureLibrary` is a list of terms,
each one scalar coefficient times a *wrench feature*: the body force [N] (rows 0-2) and body
moment [N m] (rows 3-5) the term exerts for a coefficient of one. The measured aerodynamic
wrench the model of eqs. (5), (7) lacks is

    w_aero = [-m eta_D, -eta_omega]        (eta_D of eq. 9, eta_omega of eq. 10)

so that a library with features ``Phi (n, 6, p)`` models ``w_aero ~ Phi theta``, linear in the
coefficients (:mod:`spinid.identify.aero_model` fits and selects them). Libraries:

* :class:`PaperLibrary` (``paper``): the paper's terms, ``D/m`` of eq. (5) (diagonal or full)
  and ``c, A_v, B_omega`` of eq. (8), with the paper's signs (``D/m`` and ``tau_aero`` are
  subtracted by the model);
* :class:`RotorAeroLibrary` (``rotor-aero``): the paper's terms plus the rotor-level terms of
  :mod:`spinid.model.rotor_aero` at the airframe's rotor positions: rotor drag ``k_d``, axial
  inflow ``k_z`` and translational lift ``k_h``, the moments of these per-rotor forces at
  the rotor positions (``k_d_m``, ``k_z_m``, ``k_h_m``), hub moment ``k_f``, quadratic body
  drag ``c_b`` and per-rotor thrust-coefficient corrections ``dk_t_i``;
* :class:`UserLibrary` (``FILE.toml``): a base library plus terms written as expressions
  (:mod:`spinid.identify.expressions`; no Python is evaluated).

:func:`resolve_library` turns ``paper|rotor-aero|FILE.toml`` into a library;
``library.describe()`` is what the params TOML stores to rebuild it (:func:`library_from_dict`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from spinid.errors import IdentificationError
from spinid.identify.data import FlightData
from spinid.identify.options import DRAG_STRUCTURES, check_choice
from spinid.model import rotor_aero as ra
from spinid.model.airframe import AeroCoefficients, Airframe

AXES = "xyz"
#: most terms a library may have (base and own): the identifiability check refits every term
#: on the others once per removal, so its time grows as terms^5 (200 terms ran for minutes)
MAX_TERMS = 64
#: rotor counts a library may be built for
MAX_ROTORS = 16
#: float64 copies of the ``(n, 6, p)`` features a fit holds at its peak (features, stacked
#: rows, unit-RMS rows, one temporary: :meth:`AeroModelEstimator.fit`)
FEATURE_COPIES = 4


def check_feature_memory(library: FeatureLibrary, n_samples: int) -> None:
    """Refuse, before allocating, a library whose features on ``n_samples`` samples would
    exceed the memory limit (``spinid --max-memory``)."""
    from spinid.limits import check_memory

    p = len(library.terms())
    check_memory(FEATURE_COPIES * n_samples * 6 * p * 8.0,
                 f"the regressor library {library.name} ({p} terms on {n_samples} samples)",
                 "fewer terms or shorter logs")


def library_rotors(value, where: str) -> int:
    """A library's ``n_rotors``: an integer in [1, :data:`MAX_ROTORS`]."""
    if isinstance(value, bool) or not isinstance(value, int | float) or value != int(value) \
            or not 1 <= value <= MAX_ROTORS:
        raise IdentificationError(f"{where}: n_rotors must be an integer in [1, {MAX_ROTORS}] "
                                  f"(got {value!r})")
    return int(value)


@dataclass(frozen=True)
class Term:
    """One coefficient of a library: its name, unit and what it models."""

    name: str
    unit: str
    description: str


class FeatureLibrary(ABC):
    """Base class: :meth:`terms` and :meth:`features` (one column of features per term)."""

    #: the ``--regressors`` name (or the user file) the library was built from
    name: str = ""

    @abstractmethod
    def terms(self) -> tuple[Term, ...]:
        """The coefficients, in the order of the feature columns."""

    @abstractmethod
    def features(self, data: FlightData, airframe: Airframe) -> np.ndarray:
        """Wrench features ``(n, 6, p)``: body force [N] and moment [N m] per unit coefficient."""

    @abstractmethod
    def describe(self) -> dict:
        """TOML-friendly description from which :func:`library_from_dict` rebuilds it."""

    @property
    def names(self) -> tuple[str, ...]:
        """Term names in column order."""
        return tuple(t.name for t in self.terms())


def _force(f: np.ndarray) -> np.ndarray:
    """A force-only wrench feature ``(n, 6)`` from ``(n, 3)``."""
    return np.concatenate([f, np.zeros_like(f)], axis=-1)


def _moment(t: np.ndarray) -> np.ndarray:
    """A moment-only wrench feature ``(n, 6)`` from ``(n, 3)``."""
    return np.concatenate([np.zeros_like(t), t], axis=-1)


def _unit(n: int, k: int) -> np.ndarray:
    e = np.zeros((n, 3))
    e[:, k] = 1.0
    return e


def _entry(group: str, i: int, j: int) -> str:
    """Term name of entry ``(i, j)`` of a paper matrix (``D_over_m``, ``A_v``, ``B_omega``)."""
    return f"{group}_{AXES[i]}{AXES[j]}"


def split_paper_terms(coefficients: dict[str, float]
                      ) -> tuple[AeroCoefficients, dict[str, float]]:
    """A fitted model's coefficients as the paper's ``D/m, c, A_v, B_omega`` (terms of
    :class:`PaperLibrary`; absent terms are zero, as the selection left them) and the
    remaining, non-paper terms by name."""
    def matrix(group):
        return np.array([[coefficients.get(_entry(group, i, j), 0.0) for j in range(3)]
                         for i in range(3)])

    paper = set(PaperLibrary("full").names)
    aero = AeroCoefficients(
        drag_over_mass=matrix("D_over_m"),
        residual_bias=np.array([coefficients.get(f"c_{a}", 0.0) for a in AXES]),
        residual_velocity=matrix("A_v"), residual_rate=matrix("B_omega"))
    return aero, {k: v for k, v in coefficients.items() if k not in paper}


class PaperLibrary(FeatureLibrary):
    """``D/m`` (eq. 5) and ``c, A_v, B_omega`` (eq. 8) as wrench features.

    ``D/m[i, j]``: force ``-m v_Bj e_i`` [1/s]; ``c[i]``: moment ``-e_i`` [N m];
    ``A_v[i, j]``: ``-v_Bj e_i`` [N s]; ``B_omega[i, j]``: ``-omega_j e_i`` [N m s].
    """

    name = "paper"

    def __init__(self, drag_structure: str = "diagonal"):
        check_choice("drag structure", drag_structure, DRAG_STRUCTURES)
        self.drag_structure = drag_structure

    def _drag_pairs(self) -> list[tuple[int, int]]:
        if self.drag_structure == "diagonal":
            return [(i, i) for i in range(3)]
        return [(i, j) for i in range(3) for j in range(3)]

    def terms(self) -> tuple[Term, ...]:
        out = [Term(_entry("D_over_m", i, j), "1/s", "translational drag D/m, eq. (5)")
               for i, j in self._drag_pairs()]
        out += [Term(f"c_{a}", "N m", "residual bias c, eq. (8)") for a in AXES]
        out += [Term(_entry("A_v", i, j), "N s", "residual velocity coefficient A_v, "
                     "eq. (8)") for i in range(3) for j in range(3)]
        out += [Term(_entry("B_omega", i, j), "N m s", "residual rate coefficient "
                     "B_omega, eq. (8)") for i in range(3) for j in range(3)]
        return tuple(out)

    def features(self, data: FlightData, airframe: Airframe) -> np.ndarray:
        n, v, w = data.n, data.v_body, data.omega
        cols = [_force(-airframe.mass_kg * v[:, [j]] * _unit(n, i))
                for i, j in self._drag_pairs()]
        cols += [_moment(-_unit(n, i)) for i in range(3)]
        cols += [_moment(-v[:, [j]] * _unit(n, i)) for i in range(3) for j in range(3)]
        cols += [_moment(-w[:, [j]] * _unit(n, i)) for i in range(3) for j in range(3)]
        return np.stack(cols, axis=-1)

    def describe(self) -> dict:
        return {"library": self.name, "drag_structure": self.drag_structure}


#: the rotor-level terms of :class:`RotorAeroLibrary`. The force of each per-rotor term and
#: its moment at the rotor positions (``_m``) carry separate coefficients (equal when the
#: rotor positions and the allocation are exact; a closed-loop-identified moment map is
#: not, see :mod:`spinid.identify.allocation`), so force and moment rows decouple.
ROTOR_FORCE_TERMS = (
    Term("k_d", "N s/m", "rotor drag force -k_d sum_i varpi_i v_i,perp"),
    Term("k_z", "N s/m", "axial-inflow thrust change -k_z sum_i varpi_i v_i,z e3"),
    Term("k_h", "N s^2/m^2", "translational-lift thrust change k_h sum_i |v_i,perp|^2 e3"),
    Term("c_b", "kg/m", "quadratic body drag -c_b |v_B| v_B"),
)
ROTOR_MOMENT_TERMS = (
    Term("k_d_m", "N s/m", "moment sum_i r_i x (-k_d varpi_i v_i,perp) of the rotor drag"),
    Term("k_z_m", "N s/m", "moment sum_i r_i x (-k_z varpi_i v_i,z e3) of the inflow thrust"),
    Term("k_h_m", "N s^2/m^2", "moment sum_i r_i x (k_h |v_i,perp|^2 e3) of the translational "
         "lift"),
    Term("k_f", "N s", "hub (flapping) moment -k_f sum_i varpi_i e3 x v_i"),
)


def thrust_terms(n_rotors: int) -> tuple[Term, ...]:
    """Per-rotor thrust-coefficient corrections ``dk_t_i varpi_i^2 e3`` (force only: their
    moments belong to the allocation's moment map)."""
    return tuple(Term(f"dk_t_{i + 1}", "N s^2", f"thrust-coefficient correction of rotor "
                      f"{i + 1}: dk_t varpi_{i + 1}^2 e3") for i in range(n_rotors))


def rotor_features(data: FlightData, airframe: Airframe) -> np.ndarray:
    """Features ``(n, 6, 8 + N)`` of :data:`ROTOR_FORCE_TERMS`, :data:`ROTOR_MOMENT_TERMS` and
    :func:`thrust_terms` (:func:`spinid.model.rotor_aero.rotor_level_features`, the function
    the truth plant flies too)."""
    rs = data.require("rotor_speed", "the rotor-level regressors")
    per_term = ra.rotor_level_features(ra.components(data.v_body), ra.components(data.omega),
                                       list(rs.T), airframe.rotor_positions_m)
    cols = [np.concatenate([ra.stacked(f), ra.stacked(m)], axis=-1)
            for f, m in (per_term[t.name] for t in ROTOR_FORCE_TERMS + ROTOR_MOMENT_TERMS)]
    cols += [_force(ra.stacked(ra.rotor_thrust_force(rs[:, i]))) for i in range(rs.shape[1])]
    return np.stack(cols, axis=-1)


class RotorAeroLibrary(PaperLibrary):
    """The paper's terms plus the rotor-level terms (:func:`rotor_features`)."""

    name = "rotor-aero"

    def __init__(self, drag_structure: str = "diagonal", n_rotors: int = 4):
        super().__init__(drag_structure)
        self.n_rotors = n_rotors

    def terms(self) -> tuple[Term, ...]:
        return (super().terms() + ROTOR_FORCE_TERMS + ROTOR_MOMENT_TERMS
                + thrust_terms(self.n_rotors))

    def features(self, data: FlightData, airframe: Airframe) -> np.ndarray:
        if airframe.n_rotors != self.n_rotors:
            raise IdentificationError(f"{airframe.source}: has {airframe.n_rotors} rotors but "
                                      f"the rotor-aero library was built for {self.n_rotors}")
        return np.concatenate([super().features(data, airframe),
                               rotor_features(data, airframe)], axis=-1)

    def describe(self) -> dict:
        return {**super().describe(), "n_rotors": self.n_rotors}


class UserLibrary(FeatureLibrary):
    """A base library extended by expression terms (:mod:`spinid.identify.expressions`).

    The TOML file::

        base = "paper"                 # paper | rotor-aero | none
        drag_structure = "diagonal"    # of the base's D/m

        [[terms]]
        name = "k_dz"                  # letters, digits, underscores
        unit = "N s/m"
        description = "vertical rotor drag"
        per_rotor = true               # evaluate per rotor i and sum; moments r_i x f_i added
        force = "-varpi * vr[2] * e3"  # body force [N] per unit coefficient (3-vector)
        torque = "0 * e3"              # optional extra moment [N m] (3-vector)

    The variables and functions an expression may use are listed in
    :data:`spinid.identify.expressions.DOC`.
    """

    def __init__(self, base: PaperLibrary | None, terms: list[dict], source: str,
                 where: str | None = None):
        from spinid.identify.expressions import compile_term

        where = where or source           # errors name the file given, not the recorded one
        self.base, self.source, self.name = base, source, source
        n_base = len(base.terms()) if base is not None else 0
        if n_base + len(terms) > MAX_TERMS:
            raise IdentificationError(f"{where}: {n_base + len(terms)} terms ({len(terms)} "
                                      f"[[terms]] + {n_base} of the base), more than "
                                      f"{MAX_TERMS}; use fewer terms")
        self.raw_terms = [dict(t) for t in terms]
        self.compiled = [compile_term(t, f"{where}: terms[{k}]")
                         for k, t in enumerate(self.raw_terms)]
        taken = set(base.names) if base is not None else set()
        for c in self.compiled:
            if c.term.name in taken:
                raise IdentificationError(f"{where}: term name {c.term.name!r} is used twice")
            taken.add(c.term.name)

    @classmethod
    def from_toml(cls, path: str | Path, n_rotors: int = 4) -> UserLibrary:
        """Read a user library file (errors name the file and the key)."""
        from spinid.model.airframe import read_toml

        doc = read_toml(path)
        return cls.from_dict(doc, str(path), n_rotors)

    @classmethod
    def from_dict(cls, doc: dict, source: str, n_rotors: int = 4) -> UserLibrary:
        """Build from a parsed TOML document."""
        unknown = set(doc) - {"base", "drag_structure", "terms", "source", "n_rotors"}
        if unknown:
            raise IdentificationError(f"{source}: unknown key(s) {', '.join(sorted(unknown))} "
                                      "(allowed: base, drag_structure, terms)")
        base_name = doc.get("base", "paper")
        structure = doc.get("drag_structure", "diagonal")
        if base_name == "none":
            base = None
        elif base_name == "paper":
            base = PaperLibrary(structure)
        elif base_name == "rotor-aero":
            base = RotorAeroLibrary(structure, library_rotors(doc.get("n_rotors", n_rotors),
                                                              source))
        else:
            raise IdentificationError(f"{source}: base must be paper, rotor-aero or none "
                                      f"(got {base_name!r})")
        terms = doc.get("terms", [])
        if not isinstance(terms, list) or not all(isinstance(t, dict) for t in terms):
            raise IdentificationError(f"{source}: terms must be an array of tables [[terms]]")
        if base is None and not terms:
            raise IdentificationError(f"{source}: base = 'none' and no [[terms]]: no regressors")
        return cls(base, terms, str(doc.get("source", source)), where=source)

    def terms(self) -> tuple[Term, ...]:
        own = tuple(c.term for c in self.compiled)
        return (self.base.terms() if self.base is not None else ()) + own

    def features(self, data: FlightData, airframe: Airframe) -> np.ndarray:
        own = [c.evaluate(data, airframe) for c in self.compiled]
        cols = [np.stack(own, axis=-1)] if own else []
        if self.base is not None:
            cols.insert(0, self.base.features(data, airframe))
        return np.concatenate(cols, axis=-1)

    def describe(self) -> dict:
        out = {"library": "user", "source": self.source,
               "base": "none" if self.base is None else self.base.name, "terms": self.raw_terms}
        if self.base is not None:
            out.update({k: v for k, v in self.base.describe().items() if k != "library"})
        return out


def resolve_library(spec: str, drag_structure: str = "diagonal", n_rotors: int = 4
                    ) -> FeatureLibrary:
    """``paper``, ``rotor-aero`` or a user ``FILE.toml`` -> a library."""
    if spec == "paper":
        return PaperLibrary(drag_structure)
    if spec == "rotor-aero":
        return RotorAeroLibrary(drag_structure, n_rotors)
    if spec.endswith(".toml"):
        return UserLibrary.from_toml(spec, n_rotors)
    raise IdentificationError(f"--regressors must be paper, rotor-aero or a FILE.toml "
                              f"(got {spec!r})")


def library_from_dict(doc: dict, where: str) -> FeatureLibrary:
    """Inverse of ``describe()`` (the params TOML ``[aero_model.library]`` table)."""
    kind = doc.get("library")
    structure = doc.get("drag_structure", "diagonal")
    if kind == "paper":
        return PaperLibrary(structure)
    if kind == "rotor-aero":
        return RotorAeroLibrary(structure, library_rotors(doc.get("n_rotors", 4), where))
    if kind == "user":
        return UserLibrary.from_dict({k: v for k, v in doc.items() if k != "library"}, where)
    raise IdentificationError(f"{where}: library must be paper, rotor-aero or user "
                              f"(got {kind!r})")
