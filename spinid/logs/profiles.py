"""Topic profiles: which topic and field of a log carries each canonical signal.

A profile is a TOML file (shipped ones live in ``spinid/data/profiles/``)::

    name = "spinid-sim"
    format = "ros"                  # ros (.bag/.mcap/.db3), ulog, or csv
    description = "..."
    rotor_order = "..."             # how source rotor indices map to the airframe's

    [defaults]                      # keys every signal below inherits unless it sets them
    time = "header"

    [options]                       # ingest tuning (see DEFAULT_OPTIONS)
    derivative_window_s = 0.05

    [signals.velocity]              # one table per canonical signal (canonical.SIGNALS) ...
    topic = "/spinid/odometry"      # ROS topic, ULog message ("name" or "name:1" for
                                    # instance 1), "" for CSV; shell wildcards allowed
    type = "nav_msgs/msg/Odometry"  # optional: expected message type
    fields = ["twist.twist.linear.x", "twist.twist.linear.y", "twist.twist.linear.z"]
    frame = "body"                  # frame the source expresses it in (canonical.SIGNALS)
    unit = "m/s"                    # canonical.UNITS; times ``scale`` (default 1)
    time = "header"                 # header (header.stamp) | log (receive time) |
                                    # a field path, with time_unit = s|ms|us|ns
    required = true

    [[signals.angular_rate]]        # ... or an array of candidates: the first whose topic
    topic = "vehicle_angular_velocity"    # and fields exist in the log is used
    fields = ["xyz"]

Array signals (rotor speeds, commands) take one ``fields`` path selecting every rotor,
``order`` (1-based source index for each airframe rotor) and ``count`` (a field holding how
many elements are valid, or an integer). ``valid`` names flag fields (one, or one per
component) whose zero marks a sample invalid.

A user *topic map* has the same layout; :func:`apply_topic_map` overlays it on a profile:
keys of ``[signals.X]`` replace those of every candidate of X, ``enabled = false`` drops X,
an array ``[[signals.X]]`` replaces the candidates outright, and ``profile = "name"`` picks
the base profile (``"none"``: the map alone is the profile, its signals required unless
they say ``required = false``).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field, replace
from pathlib import Path

from spinid import tomlfile
from spinid.errors import LogError
from spinid.logs import derivatives
from spinid.logs.canonical import QUAT_FRAMES, SIGNALS, TIME_UNITS, UNITS
from spinid.resources import data_path

PROFILE_DIR = data_path("profiles")
FORMATS = ("ros", "ulog", "csv")

#: ingest tuning, overridable per profile or topic map ``[options]``
DEFAULT_OPTIONS: dict[str, float] = {
    "max_gap_factor": 5.0,        # a gap is > factor x the signal's median sample period ...
    "min_gap_s": 0.05,            # ... and longer than this
    "clock_jump_s": 1.0,          # timestamps stepping back more than this are a clock jump
    "derivative_window_s": derivatives.WINDOW_S,  # Savitzky-Golay (>= 4 native periods)
    "derivative_polyorder": derivatives.POLYORDER,
    "min_optional_coverage": 0.5,  # optional signals covering less of the table are dropped
}

_SPEC_KEYS = {"topic", "type", "fields", "time", "time_unit", "unit", "scale", "frame",
              "order", "count", "valid", "required", "enabled"}
_TOP_KEYS = {"name", "format", "description", "rotor_order", "defaults", "options", "signals",
             "profile"}


@dataclass(frozen=True)
class SignalSpec:
    """Where one canonical signal lives in a log (one candidate of a profile)."""

    signal: str
    topic: str
    fields: tuple[str, ...]
    type: str | None = None
    time: str = "auto"
    time_unit: str = "s"
    unit: str | None = None
    scale: float = 1.0
    frame: str | None = None
    order: tuple[int, ...] | None = None
    count: str | int | None = None
    valid: tuple[str, ...] = ()
    required: bool = False

    @property
    def factor(self) -> float:
        """Multiplier taking source values to the canonical unit."""
        return (UNITS[self.unit] if self.unit else 1.0) * self.scale


@dataclass(frozen=True)
class Profile:
    """A named mapping from canonical signals to candidate :class:`SignalSpec`."""

    name: str
    format: str
    signals: dict[str, tuple[SignalSpec, ...]]
    description: str = ""
    rotor_order: str = ""
    options: dict = field(default_factory=lambda: dict(DEFAULT_OPTIONS))
    origin: str = ""


def _err(origin: str, key: str, what: str) -> LogError:
    return LogError(f"{origin}: {key} {what}")


def _spec(origin: str, name: str, raw: dict, defaults: dict, fmt: str) -> SignalSpec:
    key = f"signals.{name}"
    unknown = set(raw) - _SPEC_KEYS
    if unknown:
        raise _err(origin, key, f"has unknown key(s) {', '.join(sorted(unknown))} "
                   f"(allowed: {', '.join(sorted(_SPEC_KEYS - {'enabled'}))})")
    data = {**defaults, **raw}
    data.pop("enabled", None)
    kind = SIGNALS[name]
    if "fields" not in data:
        raise _err(origin, key, "needs fields = [...]")
    fields = data["fields"]
    fields = (fields,) if isinstance(fields, str) else tuple(fields)
    if not fields or not all(isinstance(f, str) for f in fields):
        raise _err(origin, f"{key}.fields", "must be a non-empty list of field paths")
    topic = data.get("topic", "" if fmt == "csv" else None)
    if not isinstance(topic, str) or (not topic and fmt != "csv"):
        raise _err(origin, key, "needs topic = \"...\"")
    frame = data.get("frame")
    if frame is not None and frame not in kind.frames:
        allowed = ", ".join(kind.frames) or "none (this signal has no frame)"
        raise _err(origin, f"{key}.frame", f"= {frame!r} is not one of {allowed}")
    unit = data.get("unit")
    if unit is not None and unit not in UNITS:
        raise _err(origin, f"{key}.unit", f"= {unit!r} is unknown (known: {', '.join(UNITS)})")
    time_unit = data.get("time_unit", "s")
    if time_unit not in TIME_UNITS:
        raise _err(origin, f"{key}.time_unit", f"= {time_unit!r} is not one of "
                   f"{', '.join(TIME_UNITS)}")
    scale = data.get("scale", 1.0)
    if not isinstance(scale, (int, float)) or isinstance(scale, bool) or scale == 0:
        raise _err(origin, f"{key}.scale", "must be a non-zero number")
    order = data.get("order")
    if order is not None:
        if (not isinstance(order, list) or not order
                or sorted(order) != list(range(1, len(order) + 1))):
            raise _err(origin, f"{key}.order", f"= {order!r} must be a permutation of 1..n")
        if kind.size is not None:
            raise _err(origin, f"{key}.order", "applies to per-rotor signals only")
        order = tuple(order)
    valid = data.get("valid", ())
    valid = (valid,) if isinstance(valid, str) else tuple(valid)
    count = data.get("count")
    if count is not None and not isinstance(count, (str, int)):
        raise _err(origin, f"{key}.count", "must be a field path or an integer")
    return SignalSpec(signal=name, topic=topic, fields=fields, type=data.get("type"),
                      time=str(data.get("time", "auto")), time_unit=time_unit, unit=unit,
                      scale=float(scale), frame=frame, order=order, count=count, valid=valid,
                      required=bool(data.get("required", False)))


def _candidates(origin: str, name: str, raw, defaults: dict, fmt: str) -> tuple[SignalSpec, ...]:
    if name not in SIGNALS:
        raise _err(origin, f"signals.{name}", f"is not a canonical signal (known: "
                   f"{', '.join(SIGNALS)})")
    items = raw if isinstance(raw, list) else [raw]
    return tuple(_spec(origin, name, item, defaults, fmt) for item in items)


def _check_top(origin: str, data: dict) -> None:
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise _err(origin, ", ".join(sorted(unknown)), f"unknown top-level key(s) (allowed: "
                   f"{', '.join(sorted(_TOP_KEYS))})")
    for key in ("defaults", "options", "signals"):
        if not isinstance(data.get(key, {}), dict):
            raise _err(origin, key, "must be a table")
    bad = set(data.get("options", {})) - set(DEFAULT_OPTIONS)
    if bad:
        raise _err(origin, "options", f"has unknown key(s) {', '.join(sorted(bad))} "
                   f"(allowed: {', '.join(DEFAULT_OPTIONS)})")


def parse_profile(data: dict, origin: str) -> Profile:
    """Build a :class:`Profile` from a parsed TOML document (``origin`` names it in errors)."""
    _check_top(origin, data)
    fmt = data.get("format")
    if fmt not in FORMATS:
        raise _err(origin, "format", f"= {fmt!r} must be one of {', '.join(FORMATS)}")
    defaults = data.get("defaults", {})
    signals = {name: _candidates(origin, name, raw, defaults, fmt)
               for name, raw in data.get("signals", {}).items()
               if not (isinstance(raw, dict) and raw.get("enabled") is False)}
    if "quaternion" in signals and any(s.frame not in (None, *QUAT_FRAMES)
                                       for s in signals["quaternion"]):
        raise _err(origin, "signals.quaternion.frame", f"must be one of {QUAT_FRAMES}")
    return Profile(name=str(data.get("name", Path(origin).stem)), format=fmt, signals=signals,
                   description=str(data.get("description", "")),
                   rotor_order=str(data.get("rotor_order", "")),
                   options={**DEFAULT_OPTIONS, **data.get("options", {})}, origin=origin)


def read_toml(path: str | Path) -> dict:
    """Parse a TOML file (:func:`spinid.tomlfile.read_toml`), raising :class:`LogError`."""
    return tomlfile.read_toml(path, LogError)


def shipped_profiles() -> list[Profile]:
    """Every profile shipped in ``spinid/data/profiles``, sorted by file name."""
    return [parse_profile(read_toml(p), str(p)) for p in sorted(PROFILE_DIR.glob("*.toml"))]


def load_profile(name_or_path: str | Path) -> Profile:
    """A shipped profile by ``name``, or a profile TOML file by path."""
    for prof in shipped_profiles():
        if prof.name == str(name_or_path):
            return prof
    path = Path(name_or_path)
    if path.suffix == ".toml" and path.exists():
        return parse_profile(read_toml(path), str(path))
    names = ", ".join(p.name for p in shipped_profiles())
    raise LogError(f"unknown profile {str(name_or_path)!r} (shipped: {names}; or give a "
                   ".toml profile file)")


def apply_topic_map(base: Profile | None, data: dict, origin: str) -> Profile:
    """Overlay a user topic map (parsed TOML ``data`` from ``origin``) on ``base``.

    With ``base=None`` the map alone must form a complete profile (``format`` given in
    ``data``; :func:`spinid.logs.resolve.choose_plan` fills in the log's).
    """
    _check_top(origin, data)
    if base is None:
        doc = copy.deepcopy({k: v for k, v in data.items() if k != "profile"})
        doc.setdefault("name", f"topic map {Path(origin).name}")
        for raw in doc.get("signals", {}).values():
            for item in raw if isinstance(raw, list) else [raw]:
                item.setdefault("required", True)
        return parse_profile(doc, origin)
    fmt = data.get("format", base.format)
    if fmt != base.format:
        raise _err(origin, "format", f"= {fmt!r} contradicts profile {base.name} "
                   f"({base.format})")
    defaults = data.get("defaults", {})
    signals = dict(base.signals)
    for name, raw in data.get("signals", {}).items():
        if name not in SIGNALS:
            raise _err(origin, f"signals.{name}", f"is not a canonical signal (known: "
                       f"{', '.join(SIGNALS)})")
        if isinstance(raw, dict) and raw.get("enabled") is False:
            signals.pop(name, None)
        elif isinstance(raw, list) or name not in signals:
            signals[name] = _candidates(origin, name, raw, defaults, fmt)
        else:
            merged = []
            for cand in signals[name]:
                own = {k: v for k, v in _spec_dict(cand).items() if k not in raw}
                merged.append(_spec(origin, name, {**own, **raw}, defaults, fmt))
            signals[name] = tuple(merged)
    return replace(base, signals=signals, name=f"{base.name} + {Path(origin).name}",
                   options={**base.options, **data.get("options", {})})


def _spec_dict(spec: SignalSpec) -> dict:
    """Inverse of :func:`_spec` (TOML-style keys of a spec)."""
    out = {"topic": spec.topic, "fields": list(spec.fields), "time": spec.time,
           "time_unit": spec.time_unit, "scale": spec.scale, "required": spec.required}
    for key in ("type", "unit", "frame", "count"):
        if getattr(spec, key) is not None:
            out[key] = getattr(spec, key)
    if spec.order is not None:
        out["order"] = list(spec.order)
    if spec.valid:
        out["valid"] = list(spec.valid)
    return out
