"""Matching a log against topic profiles: which candidate serves each signal, or why none.

Resolution is static: topics, message types and field paths are checked against the log's
index and message definitions before any message is decoded, so a missing topic or a typo in
a field path is reported at once, naming the file, topic, field and profile.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from fnmatch import fnmatchcase
from pathlib import Path

from spinid.errors import LogError
from spinid.logs.canonical import SIGNALS
from spinid.logs.fieldpath import PathError
from spinid.logs.profiles import (
    Profile,
    SignalSpec,
    apply_topic_map,
    load_profile,
    read_toml,
    shipped_profiles,
)
from spinid.logs.signals import request_paths
from spinid.logs.sources.base import Source, ros_type


@dataclass
class Choice:
    """The candidate serving one signal, with its topic and time base resolved."""

    signal: str
    spec: SignalSpec
    topic: str
    msgtype: str
    time: str                 #: "header", "log" or a field path
    paths: list[str]          #: every field path to read


@dataclass
class Plan:
    """A profile resolved against one log."""

    profile: Profile
    chosen: dict[str, Choice] = field(default_factory=dict)
    unavailable: dict[str, str] = field(default_factory=dict)   #: signal -> reason

    @property
    def missing_required(self) -> dict[str, str]:
        """Required signals that no candidate could serve."""
        return {s: r for s, r in self.unavailable.items()
                if any(c.required for c in self.profile.signals[s])}


def _try(src: Source, spec: SignalSpec) -> Choice | str:
    """Resolve one candidate, or return why it does not fit the log."""
    wild = any(ch in spec.topic for ch in "*?[")
    topics = [t for t in src.topics if fnmatchcase(t, spec.topic)] if wild else \
        [spec.topic] if spec.topic in src.topics else []
    if not topics:
        return f"topic {spec.topic or '(csv)'} is not in the log"
    if len(topics) > 1:
        return (f"topic pattern {spec.topic} matches {', '.join(topics)}; name one in a topic "
                "map")
    topic = topics[0]
    meta = src.topics[topic]
    if src.family == "ros":
        if spec.type and meta.type != ros_type(spec.type):
            return f"topic {topic} is {meta.type}, the profile expects {ros_type(spec.type)}"
        if not meta.has_definition:
            return str(src.undefined(topic)).split(": ", 1)[1]
    mode = spec.time
    if mode == "auto":
        if src.family == "ros":
            mode = "header" if src.has_header(topic) else "log"
        elif src.family == "ulog":
            mode, spec = "timestamp", replace(spec, time_unit="us")
        else:
            return "CSV signals need time = \"<time column>\""
    if mode == "header" and not src.has_header(topic):
        return f"topic {topic} ({meta.type}) has no header; set time = \"log\""
    paths = request_paths(spec, mode)
    sizes = []
    for path in paths:
        try:
            k = src.resolve(topic, path)
        except PathError as exc:
            return f"topic {topic or '(csv)'}: {exc}"
        if path in spec.fields:
            sizes.append(k)
    size = SIGNALS[spec.signal].size
    if size is not None and None not in sizes and sum(sizes) != size:
        return (f"topic {topic or '(csv)'}: fields {', '.join(spec.fields)} give {sum(sizes)} "
                f"values, {spec.signal} needs {size}")
    return Choice(spec.signal, spec, topic, meta.type, mode, paths)


def resolve_profile(src: Source, profile: Profile) -> Plan:
    """Pick, for every signal of ``profile``, the first candidate that fits ``src``."""
    plan = Plan(profile)
    for signal, candidates in profile.signals.items():
        reasons = []
        for spec in candidates:
            got = _try(src, spec)
            if isinstance(got, Choice):
                plan.chosen[signal] = got
                break
            reasons.append(got)
        else:
            plan.unavailable[signal] = "; ".join(dict.fromkeys(reasons))
    return plan


def _missing_text(plan: Plan) -> str:
    return "; ".join(f"{s}: {r}" for s, r in plan.missing_required.items())


def choose_plan(src: Source, profile: str | Path | None = None,
                topic_map: str | Path | None = None) -> Plan:
    """Resolve the profile to use for ``src``.

    ``profile`` (a shipped name or a .toml file) forces one; otherwise the shipped profiles
    of the log's format are tried (each overlaid with ``topic_map`` when given, plus the map
    alone) and the fitting one serving most signals wins.
    """
    tmap = read_toml(topic_map) if topic_map is not None else None
    origin = str(topic_map) if topic_map is not None else ""
    forced = profile if profile is not None else (tmap or {}).get("profile")
    if forced == "none":
        bases: list[Profile | None] = [None]
    elif forced is not None:
        bases = [load_profile(forced)]
        if bases[0].format != src.family:
            raise LogError(f"{src.path}: profile {bases[0].name} reads {bases[0].format} logs, "
                           f"this is a {src.format} log")
    else:
        bases = [p for p in shipped_profiles() if p.format == src.family]
        if tmap is not None and tmap.get("signals"):
            bases.append(None)
    candidates = []
    for base in bases:
        if tmap is None:
            candidates.append(base)
        elif base is None:
            try:
                candidates.append(apply_topic_map(None, {"format": src.family, **tmap},
                                                  origin))
            except LogError:
                if forced == "none":
                    raise       # else: a partial map, meant to overlay a shipped profile
        else:
            candidates.append(apply_topic_map(base, tmap, origin))
    plans = [resolve_profile(src, c) for c in candidates]
    if forced is not None:
        plan = plans[0]
        if plan.missing_required:
            raise LogError(f"{src.path}: profile {plan.profile.name} needs signal(s) this log "
                           f"lacks: {_missing_text(plan)}")
        return plan
    fitting = [p for p in plans if not p.missing_required]
    if fitting:
        return max(fitting, key=lambda p: len(p.chosen))
    tried = " | ".join(f"{p.profile.name}: {_missing_text(p)}" for p in plans) or \
        f"no shipped profile reads {src.family} logs"
    raise LogError(f"{src.path}: no topic profile matches this log ({tried}); choose one with "
                   "--profile NAME or map the topics with --topics MAP.toml")
