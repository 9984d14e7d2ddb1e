"""Log -> canonical flight table: resolve, read, clean, align, differentiate, describe."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pandas as pd

from spinid import __version__
from spinid.digest import file_sha256
from spinid.errors import LogError
from spinid.limits import check_memory, release_free_memory
from spinid.logs import schema
from spinid.logs.canonical import SIGNALS
from spinid.logs.derivatives import make_differentiator
from spinid.logs.resample import INTERPOLATORS, coverage, grid, intersect, total
from spinid.logs.resolve import Plan, choose_plan
from spinid.logs.signals import EmptySignal, Stream, build_stream, clean_stream, velocity_to_world
from spinid.logs.sources import Source, TopicData, open_source
from spinid.logs.table import TableMeta

#: highest table rate accepted [Hz] (IMUs log at most a few kHz)
MAX_RATE_HZ = 100_000.0
_KINEMATIC = ("position", "velocity", "quaternion", "angular_rate", "specific_force")
_ZERO_SUSPECT = ("position", "velocity", "angular_rate", "specific_force", "rotor_speed")
#: log parameters kept in the table metadata (PX4: rotor geometry, PWM range, thrust curve)
PARAMETER_PREFIXES = ("CA_ROTOR", "CA_AIRFRAME", "PWM_MAIN_", "PWM_AUX_", "THR_MDL_FAC",
                      "MPC_THR_HOVER", "SYS_AUTOSTART")


def log_parameters(src: Source) -> dict[str, float]:
    """The log parameters a fit can use (:data:`PARAMETER_PREFIXES`), sorted by name."""
    return {k: v for k, v in sorted(src.parameters.items())
            if k.startswith(PARAMETER_PREFIXES)}


def log_files(path: Path) -> list[Path]:
    """The files of a log: the file itself, or every file in a bag directory (sorted)."""
    return sorted(p for p in path.iterdir() if p.is_file()) if path.is_dir() else [path]


def sha256_of(path: Path) -> list[dict]:
    """``[{path, bytes, sha256}]`` of a file, or of every file in a bag directory."""
    return [{"path": str(f.resolve()), "bytes": f.stat().st_size, "sha256": file_sha256(f)}
            for f in log_files(path)]


def _label(src: Source, choice) -> str:
    where = f"topic {choice.topic}" if choice.topic else "columns"
    return f"{src.path}: {where} ({choice.signal})"


def load_streams(src: Source, plan: Plan, *, progress: bool = False, vectorised: bool = True,
                 extra_topics: Iterable[str] = (), release: bool = False
                 ) -> tuple[dict[str, Stream], list[str], dict[str, TopicData]]:
    """Read and clean every chosen signal; returns ``(streams, warnings, raw topic data)``.

    Optional signals that turn out empty are dropped with a warning; required ones raise.
    ``extra_topics`` are read too (receive times only), for :func:`spinid.logs.inspect_log`.
    ``release`` drops each topic's decoded fields as soon as the last signal read from it is
    built (the raw topic data returned then has empty ``fields``), so a long log's raw
    fields and its streams are not all held at once.
    """
    requests: dict[str, list[str]] = {t: [] for t in extra_topics}
    for ch in plan.chosen.values():
        requests.setdefault(ch.topic, [])
        requests[ch.topic] = list(dict.fromkeys(requests[ch.topic] + ch.paths))
    data = src.read(requests, progress=progress, vectorised=vectorised)
    warns = list(src.warnings)
    last_use = {ch.topic: sig for sig, ch in plan.chosen.items()}
    built: dict[str, Stream] = {}
    for sig, ch in plan.chosen.items():
        try:
            built[sig] = build_stream(ch.spec, ch.topic, ch.time, data[ch.topic],
                                      _label(src, ch))
        except EmptySignal as exc:
            _drop_optional(ch, exc, warns)
        finally:
            if release and last_use[ch.topic] == sig:
                data[ch.topic].fields = {}
    firsts = [int(s.t_ns[0]) for s in built.values() if s.t_ns.size]
    ref = min(firsts) if firsts else 0
    streams: dict[str, Stream] = {}
    for sig, s in built.items():
        ch = plan.chosen[sig]
        label = _label(src, ch)
        try:
            s = clean_stream(s, label, ref, plan.profile.options["clock_jump_s"])
        except EmptySignal as exc:
            _drop_optional(ch, exc, warns)
            continue
        warns.extend(s.warnings)
        if sig in _ZERO_SUSPECT and not s.values.any():
            if sig == "velocity" and "position" in plan.chosen:
                warns.append(f"{label}: values are identically zero (field not filled by this "
                             "stack); velocity taken from the position instead")
                continue
            warns.append(f"{label}: values are identically zero (field probably not filled "
                         "by this stack); map another source with --topics")
        streams[sig] = s
    vel = streams.get("velocity")
    if vel is not None and vel.body_frame:
        if "quaternion" not in streams:
            raise LogError(f"{src.path}: velocity is body-frame but the log has no attitude "
                           "to rotate it to the world frame")
        streams["velocity"] = velocity_to_world(vel, streams["quaternion"])
    return streams, warns, data


def _drop_optional(choice, exc: EmptySignal, warns: list[str]) -> None:
    """Required signals re-raise; optional ones are omitted with a warning."""
    if choice.spec.required:
        raise exc
    warns.append(f"{exc}; optional signal {choice.signal} omitted")


def _default_rate(streams: dict[str, Stream]) -> float:
    rates = [streams[s].native_rate_hz for s in _KINEMATIC if s in streams]
    rates = [r for r in rates if np.isfinite(r)] or [s.native_rate_hz for s in streams.values()]
    return float(max(1, round(max(rates))))


def _span(src: Source, plan: Plan, streams: dict[str, Stream], rel: dict[str, np.ndarray],
          warns: list[str]) -> tuple[list, list[dict]]:
    """Intervals covered by every included signal (optional signals covering too little of
    the required ones' span are dropped from ``streams``), and every signal's gaps."""
    opts = plan.profile.options
    covers, gaps = {}, []
    for k, t in rel.items():
        covers[k], g = coverage(t, opts["max_gap_factor"], opts["min_gap_s"])
        gaps += [{"signal": k, "start_s": round(a, 6), "end_s": round(b, 6),
                  "duration_s": round(b - a, 6)} for a, b in g]
    required = [k for k in streams if plan.chosen[k].spec.required] or list(streams)
    span = [(-np.inf, np.inf)]
    for k in required:
        span = intersect(span, covers[k])
    if total(span) <= 0:
        raise LogError(f"{src.path}: the required signals ({', '.join(required)}) never "
                       "overlap in time")
    for k in [k for k in streams if k not in required]:
        joint = intersect(span, covers[k])
        share = total(joint) / total(span)
        if share < opts["min_optional_coverage"]:
            warns.append(f"{src.path}: optional signal {k} ({streams[k].topic}) covers only "
                         f"{100 * share:.0f}% of the flight; omitted")
            del streams[k]
        else:
            span = joint
    return span, gaps


def _derivative_specs(streams: dict[str, Stream]) -> dict[str, tuple]:
    """name -> (source signal, output columns, derivative order, input columns)."""
    out = {}
    if "velocity" in streams:
        out["acc_w"] = ("velocity", schema.ACCELERATION, 1, schema.VELOCITY)
    elif "position" in streams:
        out["vel_w"] = ("position", schema.VELOCITY, 1, schema.POSITION)
        out["acc_w"] = ("position", schema.ACCELERATION, 2, schema.POSITION)
    if "angular_rate" in streams:
        out["omega_dot_b"] = ("angular_rate", schema.ANGULAR_ACCELERATION, 1,
                              schema.ANGULAR_RATE)
    if "rotor_speed" in streams:
        n = streams["rotor_speed"].values.shape[1]
        out["rotor_accel"] = ("rotor_speed", schema.rotor_accel(n), 1, schema.rotor_speed(n))
    return out


def build_table(src: Source, plan: Plan, *, rate_hz: float | None = None,
                progress: bool = False, vectorised: bool = True,
                loaded: tuple[dict[str, Stream], list[str]] | None = None) -> pd.DataFrame:
    """The canonical table of one opened log under a resolved plan (``loaded``: the
    ``(streams, warnings)`` of an earlier :func:`load_streams`, consumed).

    Columns are written straight into one preallocated float matrix that becomes the
    DataFrame's single block, so the table is never copied while it is assembled.
    """
    opts = plan.profile.options
    if loaded is None:
        streams, warns = load_streams(src, plan, progress=progress, vectorised=vectorised,
                                      release=True)[:2]
    else:
        streams, warns = loaded
    if not streams:
        raise LogError(f"{src.path}: none of the profile's signals has usable samples")
    t0 = min(int(s.t_ns[0]) for s in streams.values())
    rel = {k: (s.t_ns - t0) * 1e-9 for k, s in streams.items()}
    span, gaps = _span(src, plan, streams, rel, warns)
    rate = float(rate_hz) if rate_hz is not None else _default_rate(streams)
    check_rate(rate)
    n_cols = 1 + sum(s.values.shape[1] for s in streams.values()) * 2     # + derivatives
    check_memory(total(span) * rate * n_cols * 8 * 3,
                 f"{src.path}: the table at {rate:g} Hz", "a lower --rate")
    t, seg = grid(span, rate)
    diffs = _derivative_specs(streams)
    filters = {name: make_differentiator(opts["derivative_window_s"],
                                         int(opts["derivative_polyorder"]),
                                         streams[sig].native_rate_hz)
               for name, (sig, *_rest) in diffs.items()}
    min_rows = max((f.window(rate) for f in filters.values()), default=1)
    keep_seg = np.bincount(seg, minlength=len(span)) >= min_rows
    if not keep_seg.all():
        warns.append(f"{src.path}: {int((~keep_seg).sum())} gap-free stretch(es) shorter than "
                     f"the {min_rows}-sample derivative window dropped")
    if not keep_seg.any():
        raise LogError(f"{src.path}: no gap-free stretch is long enough ({min_rows} samples at "
                       f"{rate:g} Hz) for the derivatives; gaps: {len(gaps)}")
    rows = keep_seg[seg]
    t, seg = t[rows], (np.cumsum(keep_seg) - 1)[seg[rows]].astype(np.int64)
    bounds = np.flatnonzero(np.diff(seg)) + 1

    layout = [(k, SIGNALS[k].columns(streams[k].values.shape[1])) for k in SIGNALS
              if k in streams]
    names = [schema.TIME] + [c for _, cols in layout for c in cols] + \
        [c for d in diffs.values() for c in d[1]]
    where = {c: i for i, c in enumerate(names)}
    signals = {k: _signal_meta(plan, k, s) for k, s in streams.items()}
    n_rotors = max((streams[k].values.shape[1] for k in streams
                    if SIGNALS[k].size is None and k != "motor_pwm"), default=0)
    position_topic = streams["position"].topic if "position" in streams else None
    release_free_memory()            # the raw decoded fields are gone: before the table
    mat = np.empty((len(names), t.size))
    mat[0] = t
    for k, cols in layout:           # each stream is freed once it is on the grid
        kind = SIGNALS[k]
        stream, t_src = streams.pop(k), rel.pop(k)
        vals = INTERPOLATORS[kind.interpolation](t_src, stream.values, t)
        del stream, t_src
        mat[where[cols[0]]:where[cols[-1]] + 1] = vals.T
        del vals
    release_free_memory()
    derivs = {}
    for name, (_sig, out_cols, order, in_cols) in diffs.items():
        x = mat[where[in_cols[0]]:where[in_cols[-1]] + 1]           # (columns, time) rows
        out = mat[where[out_cols[0]]:where[out_cols[-1]] + 1]
        for a, b in zip(np.concatenate([[0], bounds]), np.concatenate([bounds, [t.size]]),
                        strict=True):
            out[:, a:b] = filters[name].apply(x[:, a:b], rate, order, axis=1)
        derivs[name] = {"columns": out_cols, "from": in_cols,
                        **filters[name].describe(rate, order)}
    df = pd.DataFrame(mat.T, columns=names, copy=False)
    df.insert(1, schema.SEGMENT, seg)
    segments = [{"id": int(i), "start_s": float(part[0]), "end_s": float(part[-1]),
                 "rows": int(part.size)} for i, part in enumerate(np.split(t, bounds))]
    notes = []
    if "vel_w" in derivs:
        d = derivs["vel_w"]
        notes.append(f"no velocity logged: {', '.join(schema.VELOCITY)} differentiated from "
                     f"the position ({position_topic or 'columns'}) by the ingest "
                     f"Savitzky-Golay differentiator ({d['window_samples']} samples = "
                     f"{d['window_s']:.3f} s, order {d['polyorder']}, bandwidth "
                     f"{d['bandwidth_hz']:g} Hz)")
    df.attrs["spinid"] = TableMeta({
        "spinid_version": __version__,
        "sources": [{**f, "format": src.format} for f in sha256_of(src.path)],
        "log": str(src.path),
        "profile": plan.profile.name,
        "profile_file": plan.profile.origin,
        "rotor_order": plan.profile.rotor_order,
        "rotors": n_rotors,
        "start_time_ns": t0,
        "rate_hz": rate,
        "rows": len(df),
        "signals": signals,
        "unavailable": dict(plan.unavailable),
        "gaps": gaps,
        "segments": segments,
        "derivatives": derivs,
        "warnings": warns,
        "notes": notes,
        "parameters": log_parameters(src),
        "options": dict(opts),
    })
    return df


def check_rate(rate_hz: float | None) -> None:
    """Refuse a table rate that is not a number of Hz in ``(0, MAX_RATE_HZ]`` (None: the
    default, the fastest native rate)."""
    if rate_hz is not None and not (np.isfinite(rate_hz) and 0 < rate_hz <= MAX_RATE_HZ):
        raise LogError(f"--rate must be a number of Hz in (0, {MAX_RATE_HZ:g}] "
                       f"(got {rate_hz:g})")


def _signal_meta(plan: Plan, k: str, s: Stream) -> dict:
    spec = plan.chosen[k].spec
    return {"topic": s.topic, "type": plan.chosen[k].msgtype, "fields": list(spec.fields),
            "time": s.time_source, "frame": spec.frame, "unit": spec.unit,
            "scale": spec.factor, "native_rate_hz": round(s.native_rate_hz, 3),
            "samples": int(s.t_ns.size), "interpolation": SIGNALS[k].interpolation,
            "columns": SIGNALS[k].columns(s.values.shape[1]), "conversions": s.notes}


def read_log(path: str | Path, *, profile: str | Path | None = None,
             topic_map: str | Path | None = None, msg_dirs: Iterable[str | Path] = (),
             rate_hz: float | None = None, progress: bool = False) -> pd.DataFrame:
    """Read one flight log into the canonical flight table (see :mod:`spinid.logs`)."""
    check_rate(rate_hz)
    src = open_source(path, msg_dirs)
    try:
        plan = choose_plan(src, profile, topic_map)
        return build_table(src, plan, rate_hz=rate_hz, progress=progress)
    finally:
        src.close()


def read_any(path: str | Path, *, profile: str | Path | None = None,
             topic_map: str | Path | None = None, msg_dirs: Iterable[str | Path] = (),
             rate_hz: float | None = None) -> pd.DataFrame:
    """A raw log through :func:`read_log`, or a canonical ``.parquet`` table written by
    ``spinid ingest`` through :func:`spinid.logs.table.read_table` (its messages then name
    the file given: ``attrs["spinid"]["table_file"]``); what every command reads."""
    if Path(path).suffix == ".parquet":
        from spinid.logs.table import read_table

        tab = read_table(path)
        tab.attrs["spinid"]["table_file"] = str(path)
        return tab
    return read_log(path, profile=profile, topic_map=topic_map, msg_dirs=msg_dirs,
                    rate_hz=rate_hz)


def read_logs(paths: Iterable[str | Path], **kwargs) -> list[pd.DataFrame]:
    """:func:`read_log` for each path (same keyword arguments)."""
    return [read_log(p, **kwargs) for p in paths]
