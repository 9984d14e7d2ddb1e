"""The design grid of a sweep: rear-arm parameters alpha and reference speeds.

Every function raises :class:`spinid.errors.DesignError` with one line naming the option
(``--alpha``, ``--alpha-range``, ``--speeds``) and what is wrong.
"""

from __future__ import annotations

import math

from spinid.errors import DesignError, SpinidError
from spinid.model.airframe import Airframe
from spinid.model.allocation import require_hoverable

#: alphas are rounded to this many decimals so that ranges give exact, reproducible keys
ALPHA_DECIMALS = 10
#: the largest grid a range may generate (guards against a step typed in the wrong unit)
MAX_GRID_POINTS = 1000


def _number(token: str, option: str) -> float:
    try:
        value = float(token)
    except ValueError:
        raise DesignError(f"{option}: {token.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise DesignError(f"{option}: {token.strip()!r} is not a finite number")
    return value


def _number_list(text: str, option: str, what: str) -> tuple[float, ...]:
    tokens = text.split(",")
    if all(not t.strip() for t in tokens):
        raise DesignError(f"{option}: empty {what} list")
    if any(not t.strip() for t in tokens):
        raise DesignError(f"{option}: empty entry in {text!r} (use comma-separated numbers)")
    values = tuple(_number(t, option) for t in tokens)
    seen = set()
    for v in values:
        if v in seen:
            raise DesignError(f"{option}: {v:g} is given twice")
        seen.add(v)
    return values


def _check_alpha_interval(values: tuple[float, ...], option: str) -> tuple[float, ...]:
    for a in values:
        if not 0.0 < a < 1.0:
            raise DesignError(f"{option}: alpha {a:g} is outside (0, 1)")
    return tuple(round(a, ALPHA_DECIMALS) for a in values)


def parse_alpha_list(text: str) -> tuple[float, ...]:
    """Parse ``--alpha 0.5,0.65,0.75``: distinct values, each in the open interval (0, 1)."""
    return _check_alpha_interval(_number_list(text, "--alpha", "alpha"), "--alpha")


def parse_alpha_range(text: str) -> tuple[float, ...]:
    """Parse ``--alpha-range a:b:step``: ``a, a + step, ...`` up to and including ``b``.

    ``b`` is included when it lies on the grid (within 1e-9 of a step); values are rounded to
    :data:`ALPHA_DECIMALS` decimals so that ``0.40:0.90:0.05`` yields exactly 0.4, 0.45, ...
    """
    option = "--alpha-range"
    parts = text.split(":")
    if len(parts) != 3 or any(not p.strip() for p in parts):
        raise DesignError(f"{option}: {text!r} is not of the form start:stop:step "
                          "(e.g. 0.40:0.90:0.05)")
    start, stop, step = (_number(p, option) for p in parts)
    if step <= 0:
        raise DesignError(f"{option}: step must be > 0 (got {step:g})")
    if stop < start:
        raise DesignError(f"{option}: stop {stop:g} is below start {start:g}")
    n_steps = math.floor((stop - start) / step + 1e-9)
    if n_steps + 1 > MAX_GRID_POINTS:
        raise DesignError(f"{option}: {text!r} gives {n_steps + 1} points "
                          f"(at most {MAX_GRID_POINTS})")
    values = tuple(start + k * step for k in range(n_steps + 1))
    return _check_alpha_interval(values, option)


def parse_speeds(text: str) -> tuple[float, ...]:
    """Parse ``--speeds 2,3,4,5``: distinct reference speeds [m/s], each > 0, sorted."""
    speeds = _number_list(text, "--speeds", "speed")
    for v in speeds:
        if v <= 0:
            raise DesignError(f"--speeds: reference speed {v:g} m/s must be > 0")
    return tuple(sorted(speeds))


def speed_label(speed_mps: float) -> str:
    """Short label of a reference speed used in column and JSON keys (``5`` -> ``"5"``)."""
    return f"{speed_mps:g}"


def airframes_for(base: Airframe, alphas: tuple[float, ...]) -> tuple[Airframe, ...]:
    """The base tricopter at every alpha, each checked to hover within its thrust bounds.

    Raises
    ------
    DesignError
        When the base is not a tricopter layout, or an alpha gives an allocation whose hover
        thrusts (eq. 2) leave ``[u_min, u_max]``.
    """
    if not alphas:
        raise DesignError("--alpha: empty alpha list")
    out = []
    for a in alphas:
        try:
            af = base.with_alpha(a)
            require_hoverable(af)
        except SpinidError as exc:
            raise DesignError(f"alpha {a:g}: {exc}") from None
        out.append(af)
    return tuple(out)
