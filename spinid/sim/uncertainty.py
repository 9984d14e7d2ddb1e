"""Uncertainty profile: the imperfections that separate the real vehicle from the simulator's
benign defaults, as a mapping over the mechanism registry (:mod:`spinid.sim.mechanisms`),
applied to a :class:`ScenarioSpec`.

The simulator's defaults (:mod:`spinid.sim.sensors`, :mod:`spinid.sim.models`) give a nearly
ideal vehicle: a 4 ms estimator delay, millimetre odometry noise, still air and a truth drag
equal to the controller's. Each registered mechanism (its docstring states the physics, its
bounds and their source) moves one thing away from that; a profile holds one value per
mechanism (its ``default`` when unset). The original three numbers
(``estimator_latency_s``, ``turbulence_mps``, ``drag_ratio``) are always written to a profile
file and may be given positionally; every other mechanism is written only when set.

``yaw_law`` (re-fitted truth yaw damping)
    With the mechanisms present the simulated hover no longer settles where the bare law
    predicts; a calibrated profile carries the law re-fitted so its hovers match the measured
    rates (:mod:`spinid.design.calibration`). ``None``: the sweep's own law.

:data:`DEFAULT` reproduces the simulator's defaults exactly, and :func:`apply_uncertainty`
with it returns the spec unchanged. Profiles are stored as TOML (:func:`save_profile`,
:func:`load_profile`) with a ``[provenance]`` table saying what they were fitted to; every
value is checked against its mechanism's physical bounds when a profile is built or loaded.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import tomli_w

from spinid.atomic import atomic_write_bytes
from spinid.errors import DesignError, SpinidError
from spinid.model.yaw_damping import KINDS, PrototypeYawLaw, YawDampingLaw
from spinid.resources import data_path
from spinid.sim import mechanisms as mech
from spinid.sim.mechanisms import TURBULENCE_TIME_S  # noqa: F401 - re-exported
from spinid.sim.runner import ScenarioSpec
from spinid.tomlfile import read_toml

#: the profile's required parameters, in order (always written; positional in the constructor)
PARAMETERS = ("estimator_latency_s", "turbulence_mps", "drag_ratio")


@dataclass(frozen=True, init=False)
class UncertaintyProfile:
    """A value per registered mechanism plus where they came from.

    ``UncertaintyProfile(estimator_latency_s, turbulence_mps, drag_ratio, **mechanisms,
    yaw_law=None, name="default", provenance=None, source=None)``: every keyword a
    registered mechanism's name (:data:`spinid.sim.mechanisms.REGISTRY`), each value checked
    against its bounds; unset mechanisms keep their ``default``. Values read as attributes
    (``profile.drag_ratio``) or items (``profile["drag_ratio"]``).

    Attributes
    ----------
    settings : tuple of (str, object)
        The values set away from their mechanism's default, in registry order.
    yaw_law : YawDampingLaw, PrototypeYawLaw or None
        Truth yaw damping with the mechanisms present (``None``: the sweep's); a
        :class:`~spinid.model.yaw_damping.PrototypeYawLaw` has one coefficient per alpha.
    name : str
        Short label printed by the sweep (``default``, ``calibrated``, ...).
    provenance : dict
        Free-form description of how the numbers were set (calibration target, grid, loss).
    source : str or None
        The TOML file the profile was loaded from (``None`` when built in code); reports list
        it among their inputs.
    posterior : dict
        A Bayesian calibration's record (:mod:`spinid.design.posterior`): ``samples`` (the
        ``[posterior]`` table: parameter names, samples, sampler settings, summary) and
        ``emulator`` (the ``[emulator]`` table it was sampled on); empty otherwise.
    """

    settings: tuple[tuple[str, object], ...]
    yaw_law: YawDampingLaw | PrototypeYawLaw | None
    name: str
    provenance: dict = field(compare=False, hash=False)
    source: str | None = field(compare=False, hash=False)
    posterior: dict = field(compare=False, hash=False)

    def __init__(self, *positional, settings: tuple | None = None,
                 yaw_law: YawDampingLaw | PrototypeYawLaw | None = None, name: str = "default",
                 provenance: dict | None = None, source: str | None = None,
                 posterior: dict | None = None, **values) -> None:
        if len(positional) > len(PARAMETERS):
            raise TypeError(f"UncertaintyProfile takes at most {len(PARAMETERS)} positional "
                            "values")
        given = dict(zip(PARAMETERS, positional, strict=False))
        values = {**dict(settings or ()), **given, **values}
        where = f"uncertainty profile {name!r}"
        checked = {}
        for key, value in values.items():
            m = mech.lookup(key, where)
            value = m.validate(value, where)
            if value != m.default or (value is None) != (m.default is None):
                checked[key] = value
        order = list(mech.REGISTRY)
        object.__setattr__(self, "settings", tuple(sorted(checked.items(),
                                                          key=lambda kv: order.index(kv[0]))))
        object.__setattr__(self, "yaw_law", yaw_law)
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "provenance", {} if provenance is None else provenance)
        object.__setattr__(self, "source", source)
        object.__setattr__(self, "posterior", {} if posterior is None else posterior)

    def __getitem__(self, key: str):
        """The value of mechanism ``key`` (its default when unset)."""
        for k, v in self.settings:
            if k == key:
                return v
        return mech.lookup(key, f"uncertainty profile {self.name!r}").default

    def __getattr__(self, key: str):
        if key.startswith("_") or key not in mech.REGISTRY:
            raise AttributeError(key)
        return self[key]

    @property
    def values(self) -> dict[str, object]:
        """The required parameters and the mechanisms set away from their defaults (numbers
        as floats, flags as booleans)."""
        keys = [*PARAMETERS, *(k for k, _ in self.settings if k not in PARAMETERS)]
        return {k: self[k] if mech.REGISTRY[k].flag else float(self[k]) for k in keys}

    def is_default(self) -> bool:
        """True when the profile leaves the simulator's defaults untouched."""
        return not self.settings and self.yaw_law is None

    def describe(self) -> str:
        """One line: name and the values with units (the required ones always, others when
        set)."""
        parts = [mech.REGISTRY[k].describe(self[k])
                 for k in [*PARAMETERS, *(k for k, _ in self.settings if k not in PARAMETERS)]]
        if self.yaw_law is not None:
            parts.append(f"truth yaw damping {self.yaw_law.describe()}")
        return f"{self.name}: " + ", ".join(parts)


DEFAULT = UncertaintyProfile()


def apply_uncertainty(spec: ScenarioSpec, profile: UncertaintyProfile | None) -> ScenarioSpec:
    """``spec`` with ``profile``'s imperfections (``None`` or :data:`DEFAULT`: ``spec`` itself).

    The controller's nominal airframe is resolved from the *unmodified* truth first, so a
    truth-side mechanism is a truth/nominal mismatch and not a change of both; then each
    mechanism set in the profile applies itself, in registry order.
    """
    if profile is None or profile.is_default():
        return spec
    if profile.yaw_law is not None:
        spec = dataclasses.replace(spec, yaw_law=profile.yaw_law.at(spec.airframe.alpha))
    spec = dataclasses.replace(spec, nominal=spec.resolved_nominal())
    for key, value in profile.settings:
        spec = mech.REGISTRY[key].apply(spec, value)
    return spec


#: the shipped profile calibrated on every flown prototype of the bundled table
#: (``make calibrated-profile`` writes it)
CALIBRATED_PROFILE = "prototypes_I_II_III.toml"


def calibrated_profile_path() -> Path:
    """The shipped all-prototype profile (``spinid/data/uncertainty/``)."""
    return data_path("uncertainty", CALIBRATED_PROFILE)


def resolve_uncertainty(name: str) -> UncertaintyProfile:
    """``default``, ``calibrated`` (the shipped all-prototype profile) or a profile TOML
    (what ``--uncertainty`` takes in ``sweep-alpha`` and ``simulate``)."""
    if name == "default":
        return DEFAULT
    path = calibrated_profile_path() if name == "calibrated" else Path(name)
    if not path.is_file():
        raise DesignError(f"--uncertainty: {path} not found; choose default, calibrated "
                          "or a profile TOML")
    return load_profile(path)


def save_profile(profile: UncertaintyProfile, path: str | Path) -> Path:
    """Write ``profile`` as TOML (atomically: temp file + ``os.replace``)."""
    p = Path(path)
    doc = {"uncertainty": {"name": profile.name, **profile.values},
           "provenance": _plain(profile.provenance)}
    law = profile.yaw_law
    if isinstance(law, PrototypeYawLaw):
        doc["yaw_law"] = {"kind": law.kind, "b_ref_n_m_s": law.b_ref_n_m_s,
                          "alphas": list(law.alphas), "log_scales": list(law.log_scales)}
    elif law is not None:
        doc["yaw_law"] = {"kind": law.kind, "a_n_m": law.a_n_m, "b_n_m_s": law.b_n_m_s,
                          "k": law.k, "n": law.n}
    if profile.posterior:
        doc["posterior"] = _plain(profile.posterior["samples"])
        doc["emulator"] = _plain(profile.posterior["emulator"])
    p.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(p, tomli_w.dumps(doc).encode("utf-8"))
    return p


def load_profile(path: str | Path) -> UncertaintyProfile:
    """Read a profile written by :func:`save_profile`."""
    p = Path(path)
    doc = read_toml(p)
    table = doc.get("uncertainty")
    if not isinstance(table, dict):
        raise SpinidError(f"{p}: missing [uncertainty] table")
    unknown = sorted(set(table) - {"name", *mech.REGISTRY})
    if unknown:
        raise SpinidError(f"{p}: [uncertainty] has unknown key(s) {', '.join(unknown)} "
                          f"(known: {', '.join(mech.REGISTRY)})")
    missing = [k for k in PARAMETERS if k not in table]
    if missing:
        raise SpinidError(f"{p}: [uncertainty] lacks {', '.join(missing)}")
    try:
        return UncertaintyProfile(**{k: v for k, v in table.items() if k != "name"},
                                  yaw_law=_read_law(doc.get("yaw_law"), p),
                                  name=str(table.get("name", p.stem)),
                                  provenance=doc.get("provenance", {}), source=str(p),
                                  posterior=_read_posterior(doc, p))
    except SpinidError as exc:
        raise SpinidError(f"{p}: [uncertainty] {exc}") from None


def _read_posterior(doc: dict, path: Path) -> dict:
    """The ``[posterior]`` and ``[emulator]`` tables (both or neither)."""
    post, emu = doc.get("posterior"), doc.get("emulator")
    if post is None and emu is None:
        return {}
    if not (isinstance(post, dict) and isinstance(emu, dict)):
        raise SpinidError(f"{path}: [posterior] and [emulator] come together")
    return {"samples": post, "emulator": emu}


def _read_law(table, path: Path) -> YawDampingLaw | PrototypeYawLaw | None:
    if table is None:
        return None
    if isinstance(table, dict) and table.get("kind") == "by_alpha":
        try:
            return PrototypeYawLaw(float(table["b_ref_n_m_s"]),
                                   tuple(float(a) for a in table["alphas"]),
                                   tuple(float(v) for v in table["log_scales"]))
        except (KeyError, TypeError, ValueError):
            raise SpinidError(f"{path}: [yaw_law] kind by_alpha needs b_ref_n_m_s and "
                              "equally long lists alphas and log_scales") from None
    if not isinstance(table, dict) or table.get("kind") not in KINDS:
        raise SpinidError(f"{path}: [yaw_law] needs kind = one of {', '.join(KINDS)}")
    unknown = sorted(set(table) - {"kind", "a_n_m", "b_n_m_s", "k", "n"})
    if unknown:
        raise SpinidError(f"{path}: [yaw_law] has unknown key(s) {', '.join(unknown)}")
    vals = {k: table.get(k, d) for k, d in (("a_n_m", 0.0), ("b_n_m_s", 0.0), ("k", 0.0),
                                            ("n", 1.0))}
    if not all(isinstance(v, int | float) and math.isfinite(v) for v in vals.values()):
        raise SpinidError(f"{path}: [yaw_law] coefficients must be finite numbers")
    return YawDampingLaw(table["kind"], **{k: float(v) for k, v in vals.items()})


def _plain(obj):
    """TOML-serialisable copy (tuples -> lists, None dropped)."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items() if v is not None}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    return obj
