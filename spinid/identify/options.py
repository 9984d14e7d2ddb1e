"""The options of ``spinid fit logs`` as one typed dataclass, validated on construction.

Each option's default, allowed values, command-line flag and help live in its field here
(``metadata``); the library checks them in :meth:`FitOptions.__post_init__` (raising
:class:`~spinid.errors.OptionError`) and the command line (:mod:`spinid.cli.fit`) builds its
flags from :func:`flag`. The estimators check the same choices with :func:`check_choice`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from spinid.config import SPIN_WINDOW_S
from spinid.errors import OptionError
from spinid.logs.derivatives import Differentiator, SavitzkyGolay

DRAG_STRUCTURES = ("diagonal", "full")
LOSSES = ("ols", "huber")
UNCERTAINTIES = ("hac", "bootstrap")
ALLOCATIONS = ("auto", "airframe", "thrust", "full")
SELECTIONS = ("excited", "all")


def check_choice(name: str, value, allowed: tuple[str, ...]) -> None:
    """Raise :class:`~spinid.errors.OptionError` unless ``value`` is one of ``allowed``."""
    if value not in allowed:
        raise OptionError(f"{name} must be one of {', '.join(allowed)} (got {value!r})")


def _option(default, flag: str | None, text: str, choices: tuple[str, ...] | None = None,
            factory=None):
    meta = {"flag": flag, "help": text, "choices": choices}
    if factory is not None:
        return field(default_factory=factory, metadata=meta)
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class FitOptions:
    """Choices of ``spinid fit logs`` (defaults follow the paper)."""

    drag_structure: str = _option("diagonal", "--drag", "D/m structure: diagonal (paper) or "
                                  "full 3x3.", DRAG_STRUCTURES)
    nonnegative_drag: bool = _option(False, "--nonneg-drag", "Constrain the diagonal of D/m "
                                     "to be >= 0 (cvxpy).")
    loss: str = _option("ols", "--loss", "ols or huber.", LOSSES)
    uncertainty: str = _option("hac", "--uncertainty", "hac (Newey-West, fixed-b) or bootstrap "
                               "(moving block).", UNCERTAINTIES)
    allocation: str = _option(
        "auto", "--allocation", "auto (the airframe's k_t if it gives one, else as thrust), "
        "airframe, thrust (identify k_t and kappa_tau where determined; geometry kept) or "
        "full (k_t and the whole moment map, checked against the airframe). Logs without "
        "rotor speeds identify the thrust from motor commands.", ALLOCATIONS)
    select: str = _option("excited", "--select", "excited (2 s blocks with enough excitation) "
                          "or all.", SELECTIONS)
    #: explicit spin window [s] in the first log (``--window t0:t1``)
    window: tuple[float, float] | None = _option(None, None, "explicit spin window [s]")
    window_s: float = _option(SPIN_WINDOW_S, None, "automatic spin window length [s] (paper: 12 s)")
    min_velocity_mps: float = _option(0.2, None, "identifiability threshold, velocity groups")
    min_rate_radps: float = _option(0.1, None, "identifiability threshold, rate groups")
    seed: int = _option(0, "--seed", "Bootstrap seed.")
    time_offset: str | float = _option(
        "auto", "--time-offset", "Lag of the attitude/velocity stream behind the gyro: auto "
        "(estimate and compensate), off, or seconds (e.g. 0.004).")
    regressors: str = _option(
        "paper", "--regressors", "Regressor library of the force/torque residuals: paper (D/m, "
        "c, A_v, B_omega only), rotor-aero (+ rotor drag, inflow, lift, hub moment, body drag, "
        "per-rotor thrust; terms selected by leave-one-log-out error) or a FILE.toml of user "
        "terms.")
    #: differentiates omega for eq. (10) and smooths its other terms alike (:mod:`.residual`)
    differentiator: Differentiator = _option(None, None, "omega_dot differentiator",
                                             factory=SavitzkyGolay)

    def __post_init__(self):
        for f in fields(self):
            if f.metadata["choices"]:
                check_choice(f.metadata["flag"], getattr(self, f.name), f.metadata["choices"])
        if self.window is not None and not self.window[1] > self.window[0]:
            raise OptionError(f"--window {self.window[0]:g}:{self.window[1]:g}: t1 must be "
                              "larger than t0")
        for name in ("window_s", "min_velocity_mps", "min_rate_radps"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise OptionError(f"{name} must be a finite number >= 0 "
                                  f"(got {getattr(self, name)!r})")
        off = self.time_offset
        if not (off in ("auto", "off") or (isinstance(off, float | int)
                                           and not isinstance(off, bool) and math.isfinite(off))):
            raise OptionError(f"--time-offset must be auto, off or a number of seconds "
                              f"(got {off!r})")
        if not isinstance(self.differentiator, Differentiator):
            raise OptionError(f"differentiator must be a Differentiator (got "
                              f"{self.differentiator!r})")


def flag(name: str) -> tuple[str, str]:
    """``(flag, help)`` of the :class:`FitOptions` field ``name`` (for the command line)."""
    f = {f.name: f for f in fields(FitOptions)}[name]
    return f.metadata["flag"], f.metadata["help"]


#: every default, for the command line
DEFAULTS = FitOptions()
