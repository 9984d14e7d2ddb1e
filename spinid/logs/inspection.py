"""``spinid inspect``: what is in a log, which profile fits, what the table would hold."""

from __future__ import annotations

import datetime as _dt
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from spinid.errors import LogError
from spinid.logs import schema
from spinid.logs.canonical import TIME_UNITS
from spinid.logs.ingest import build_table, load_streams
from spinid.logs.profiles import shipped_profiles
from spinid.logs.resolve import Plan, choose_plan, resolve_profile
from spinid.logs.sources import open_source
from spinid.logs.table import read_table

EPOCH_AFTER_NS = 10**17   #: clocks past 1973 are taken as UNIX time, earlier ones as sim/boot
#: log parameters named in the text report (the rest are in --json)
SHOWN_PARAMETERS = ("THR_MDL_FAC", "MPC_THR_HOVER", "CA_ROTOR_COUNT", "SYS_AUTOSTART")


@dataclass
class TopicSummary:
    """One topic: type, message count, median rate and time span (s from log start)."""

    name: str
    type: str
    count: int
    rate_hz: float | None
    first_s: float | None
    last_s: float | None
    has_definition: bool


@dataclass
class SignalSummary:
    """Whether a canonical signal of the detected profile is available, and from where."""

    signal: str
    available: bool
    source: str                  #: "topic: fields" or the reason it is missing
    columns: list[str] = field(default_factory=list)


@dataclass
class LogInspection:
    """Everything ``spinid inspect`` reports about one log."""

    path: str
    format: str
    size_bytes: int
    start_time_ns: int | None
    duration_s: float | None
    topics: list[TopicSummary]
    profile: str | None
    profiles: dict[str, str]     #: every profile tried -> "fits" or what it misses
    signals: list[SignalSummary]
    columns: list[str]
    problems: list[str]
    #: the log's parameters kept for fits (PX4: PWM range, THR_MDL_FAC, CA_ROTOR geometry)
    parameters: dict = field(default_factory=dict)
    #: the table metadata (``attrs["spinid"]``) without parameters, gaps and warnings
    table: dict = field(default_factory=dict)
    #: command -> whether it can run on this log and what is missing (filled by the CLI)
    commands: dict[str, str] = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-ready form."""
        return asdict(self)

    def to_text(self) -> str:
        """Human-readable report."""
        lines = [f"{self.path}  ({self.format}, {self.size_bytes / 2**20:.2f} MiB)"]
        if self.start_time_ns is not None:
            if self.start_time_ns > EPOCH_AFTER_NS:
                start = _dt.datetime.fromtimestamp(self.start_time_ns / 1e9, _dt.UTC)
                when = start.isoformat(timespec="milliseconds")
            else:
                when = f"{self.start_time_ns / 1e9:.3f} s on the log's clock (not wall time)"
            lines.append(f"start {when}   duration {self.duration_s or 0:.3f} s")
        width = max([5, *(len(t.name) for t in self.topics)])
        twidth = max([4, *(len(t.type) for t in self.topics)])
        lines.append(f"{'topic':<{width}}  {'type':<{twidth}}  {'count':>8}  {'rate_hz':>8}"
                     "  defined")
        for t in self.topics:
            rate = f"{t.rate_hz:8.1f}" if t.rate_hz else f"{'-':>8}"
            lines.append(f"{t.name or '(csv)':<{width}}  {t.type:<{twidth}}  {t.count:>8}  "
                         f"{rate}  {'yes' if t.has_definition else 'NO'}")
        lines.append(f"profile: {self.profile or 'none matches'}")
        for name, verdict in self.profiles.items():
            if name != self.profile:
                lines.append(f"  not {name}: {verdict}")
        if self.signals:
            lines.append("signals:")
            for s in self.signals:
                mark = "+" if s.available else "-"
                lines.append(f"  {mark} {s.signal:<21} {s.source}")
        if self.columns:
            lines.append(f"table columns ({len(self.columns)}): {', '.join(self.columns)}")
        if self.parameters:
            shown = ", ".join(f"{k}={self.parameters[k]:g}" for k in SHOWN_PARAMETERS
                              if k in self.parameters)
            lines.append(f"log parameters kept: {len(self.parameters)}"
                         + (f" ({shown}; all in --json)" if shown else " (in --json)"))
        lines.append("problems:" if self.problems else "problems: none found")
        lines.extend(f"  - {p}" for p in self.problems)
        if self.commands:
            lines.append("commands on this log:")
            lines.extend(f"  {k:<18} {v}" for k, v in self.commands.items())
        return "\n".join(lines)


def _best(plans: list[Plan]) -> Plan | None:
    fitting = [p for p in plans if not p.missing_required]
    return max(fitting, key=lambda p: len(p.chosen)) if fitting else None


def _table_meta(meta: dict) -> dict:
    return {k: v for k, v in meta.items() if k not in ("parameters", "gaps", "warnings")}


def inspect_table(path: str | Path) -> LogInspection:
    """Inspect a canonical Parquet table written by ``spinid ingest``."""
    path = Path(path)
    df = read_table(path)
    meta = df.attrs["spinid"]
    t = df[schema.TIME].to_numpy()
    signals = [SignalSummary(k, True, f"{m.get('topic') or '(csv)'}: "
                             f"{', '.join(m.get('fields', []))}", m.get("columns", []))
               for k, m in meta.get("signals", {}).items()]
    signals += [SignalSummary(k, False, r) for k, r in meta.get("unavailable", {}).items()]
    topics = [TopicSummary("(table)", "canonical parquet", len(df), meta.get("rate_hz"),
                           float(t[0]) if t.size else None, float(t[-1]) if t.size else None,
                           True)]
    return LogInspection(
        path=str(path), format="parquet (canonical table)", size_bytes=path.stat().st_size,
        start_time_ns=meta.get("start_time_ns"),
        duration_s=float(t[-1] - t[0]) if t.size else None, topics=topics,
        profile=meta.get("profile"), profiles={}, signals=signals, columns=list(df.columns),
        problems=list(meta.get("warnings", [])), parameters=meta.get("parameters") or {},
        table=_table_meta(meta))


def inspect_log(path: str | Path, msg_dirs: Iterable[str | Path] = (),
                profile: str | Path | None = None,
                topic_map: str | Path | None = None) -> LogInspection:
    """Inspect one log (or a canonical ``.parquet`` table); unreadable files raise
    :class:`LogError`, anything else wrong is listed in :attr:`LogInspection.problems`.

    ``profile`` / ``topic_map`` check a topic profile or user map against the log exactly as
    ``spinid ingest --profile/--topics`` would use it; by default the shipped profiles of
    the log's format are tried and the best is shown.
    """
    if Path(path).suffix == ".parquet":
        return inspect_table(path)
    src = open_source(path, msg_dirs)
    try:
        problems: list[str] = []
        if profile is not None or topic_map is not None:
            try:
                plans = [choose_plan(src, profile, topic_map)]
            except LogError as exc:
                plans = []
                problems.append(str(exc))
        else:
            plans = [resolve_profile(src, p) for p in shipped_profiles()
                     if p.format == src.family]
        plan = _best(plans)
        verdicts = {p.profile.name: ("fits" if not p.missing_required else
                                     "; ".join(f"{s}: {r}" for s, r in
                                               p.missing_required.items())) for p in plans}
        columns: list[str] = []
        built: dict = {}
        table_meta: dict = {}
        data = {}
        if plan is None:
            if not problems:
                problems.append("no shipped topic profile matches; ingest needs --profile or "
                                "--topics MAP.toml")
            problems.extend(src.warnings)
            data = src.read({t: [] for t in src.topics})
        else:
            try:
                streams, warns, data = load_streams(src, plan, extra_topics=list(src.topics))
                df = build_table(src, plan, loaded=(streams, warns))
                columns = list(df.columns)
                table_meta = df.attrs["spinid"]
                built = table_meta["signals"]
                problems.extend(df.attrs["spinid"]["warnings"])
                gaps = df.attrs["spinid"]["gaps"]
                if gaps:
                    longest = max(gaps, key=lambda g: g["duration_s"])
                    problems.append(f"{len(gaps)} gap(s) in the signals, longest "
                                    f"{longest['duration_s']:.3f} s in {longest['signal']} "
                                    f"at t={longest['start_s']:.3f} s; the table keeps "
                                    f"{len(df.attrs['spinid']['segments'])} gap-free "
                                    "segment(s)")
            except LogError as exc:
                problems.append(str(exc))
        for name, meta in src.topics.items():
            if src.family == "ros" and not meta.has_definition:
                problems.append(f"topic {name}: type {meta.type} has no definition (pass "
                                "--msg-dir)")
        if plan is not None:
            _csv_times(plan, data)
        topics, first, last = _topic_stats(src, data)
        signals = []
        if plan is not None:
            for sig in plan.profile.signals:
                if sig in plan.chosen and (sig in built or not columns):
                    ch = plan.chosen[sig]
                    cols = built.get(sig, {}).get("columns", [])
                    cands = plan.profile.signals[sig]
                    which = (f"  [candidate {cands.index(ch.spec) + 1} of {len(cands)}]"
                             if len(cands) > 1 and ch.spec in cands else "")
                    signals.append(SignalSummary(sig, True, f"{ch.topic or '(csv)'}: "
                                                 f"{', '.join(ch.spec.fields)}{which}", cols))
                else:
                    signals.append(SignalSummary(sig, False, plan.unavailable.get(
                        sig, "in the log but unusable (see problems)")))
        size = sum(p.stat().st_size for p in ([src.path] if src.path.is_file()
                                              else src.path.iterdir()) if p.is_file())
        return LogInspection(
            path=str(src.path), format=src.format, size_bytes=size,
            start_time_ns=first, duration_s=None if first is None else (last - first) * 1e-9,
            topics=topics, profile=None if plan is None else plan.profile.name,
            profiles=verdicts, signals=signals, columns=columns, problems=problems,
            parameters=table_meta.get("parameters") or {}, table=_table_meta(table_meta))
    finally:
        src.close()


def _csv_times(plan: Plan, data: dict) -> None:
    """Give topics without receive times (CSV) the times of their time column."""
    for ch in plan.chosen.values():
        d = data.get(ch.topic)
        if d is not None and d.log_ns is None and ch.time in d.fields:
            d.log_ns = np.round(d.fields[ch.time][:, 0] * TIME_UNITS[ch.spec.time_unit]
                                ).astype(np.int64)


def _topic_stats(src, data) -> tuple[list[TopicSummary], int | None, int | None]:
    firsts = [int(d.log_ns.min()) for d in data.values() if d.log_ns is not None
              and d.log_ns.size]
    start = getattr(src, "start_ns", None) or (min(firsts) if firsts else None)
    last = max((int(d.log_ns[-1]) for d in data.values() if d.log_ns is not None
                and d.log_ns.size), default=None)
    out = []
    for name, meta in src.topics.items():
        d = data.get(name)
        ns = None if d is None or d.log_ns is None else np.sort(d.log_ns)
        rate = first_s = last_s = None
        if ns is not None and ns.size:
            period = float(np.median(np.diff(ns))) * 1e-9 if ns.size > 1 else 0.0
            rate = 1.0 / period if period > 0 else None
            first_s, last_s = (ns[0] - start) * 1e-9, (ns[-1] - start) * 1e-9
        out.append(TopicSummary(name, meta.type, meta.count, rate, first_s, last_s,
                                meta.has_definition))
    return out, start, last
