"""From decoded topic fields to clean canonical signal streams (native rate, own stamps).

:func:`build_stream` applies a :class:`~spinid.logs.profiles.SignalSpec`: picks the time base,
masks invalid samples, trims unused array slots, reorders rotors, scales to SI and converts
NED/FRD to the canonical ENU/FLU frames. :func:`clean_stream` then repairs or rejects the
timeline (out-of-order and duplicated stamps, clock jumps) and drops non-finite samples,
recording each repair as a warning. Body-frame velocities are rotated to the world frame by
:func:`velocity_to_world` once the attitude stream is clean.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from spinid.errors import LogError
from spinid.logs.canonical import SIGNALS, TIME_UNITS
from spinid.logs.profiles import SignalSpec
from spinid.logs.resample import mean_period
from spinid.logs.sources.base import TopicData
from spinid.model.rotations import quat_multiply, rotate_body_to_world, rotmat_to_quat, slerp

_ENU_FROM_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
_FRD_FROM_FLU = np.diag([1.0, -1.0, -1.0])
#: q_ENU<-NED and q_FRD<-FLU: q_enu_flu = Q_ENU_NED (x) q_ned_frd (x) Q_FRD_FLU
Q_ENU_NED = rotmat_to_quat(_ENU_FROM_NED)
Q_FRD_FLU = rotmat_to_quat(_FRD_FROM_FLU)

HEADER_STAMP = ("header.stamp.sec", "header.stamp.nanosec")


class EmptySignal(LogError):
    """A signal has no usable samples left."""


@dataclass
class Stream:
    """One canonical signal at its native rate: ``values[i]`` at ``t_ns[i]``."""

    signal: str
    topic: str
    spec: SignalSpec
    t_ns: np.ndarray
    values: np.ndarray
    time_source: str
    body_frame: bool = False                 #: velocity still in the body frame
    notes: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    log_ns: np.ndarray | None = None         #: receive times, the clock-jump fallback

    @property
    def native_rate_hz(self) -> float:
        period = mean_period(self.t_ns * 1e-9)
        return 1.0 / period if period > 0 else float("nan")


def time_paths(spec: SignalSpec, mode: str) -> list[str]:
    """Field paths the time base ``mode`` needs."""
    if mode == "header":
        return list(HEADER_STAMP)
    if mode == "log":
        return []
    return [mode]


def request_paths(spec: SignalSpec, mode: str) -> list[str]:
    """Every field path a spec reads: values, time, validity flags, element count."""
    paths = list(spec.fields) + time_paths(spec, mode) + list(spec.valid)
    if isinstance(spec.count, str):
        paths.append(spec.count)
    return list(dict.fromkeys(paths))


def _stamps(spec: SignalSpec, mode: str, data: TopicData, label: str) -> tuple[np.ndarray, str]:
    if mode == "log":
        if data.log_ns is None:
            raise LogError(f"{label}: this log has no receive time; set time = \"<field>\"")
        return data.log_ns, "log time"
    if mode == "header":
        sec = data.fields[HEADER_STAMP[0]][:, 0].astype(np.int64)
        nsec = data.fields[HEADER_STAMP[1]][:, 0].astype(np.int64)
        return sec * 1_000_000_000 + nsec, "header.stamp"
    raw = data.fields[mode][:, 0]
    return np.round(raw * TIME_UNITS[spec.time_unit]).astype(np.int64), \
        f"{mode} [{spec.time_unit}]"


def _to_world(v: np.ndarray, frame: str | None) -> tuple[np.ndarray, str | None]:
    if frame == "ned":
        return v @ _ENU_FROM_NED.T, "NED -> ENU (x<-y, y<-x, z<--z)"
    return v, None


def _to_flu(v: np.ndarray, frame: str | None) -> tuple[np.ndarray, str | None]:
    if frame == "frd":
        return v @ _FRD_FROM_FLU.T, "FRD -> FLU (y, z negated)"
    return v, None


def build_stream(spec: SignalSpec, topic: str, mode: str, data: TopicData,
                 label: str) -> Stream:
    """Apply ``spec`` to one topic's decoded fields (``label`` prefixes error messages)."""
    kind = SIGNALS[spec.signal]
    if not all(data.fields[p].shape[0] for p in spec.fields):
        raise EmptySignal(f"{label}: no messages")
    values = np.hstack([data.fields[p] for p in spec.fields]).astype(np.float64, copy=False)
    t_ns, time_source = _stamps(spec, mode, data, label)
    notes: list[str] = []
    warns: list[str] = []
    if mode == "header" and t_ns.size and not t_ns.any():
        if data.log_ns is None:
            raise LogError(f"{label}: every header.stamp is zero and the log has no receive "
                           "time")
        t_ns, time_source = data.log_ns, "log time"
        warns.append(f"{label}: header stamps are all zero; using the log's receive time")
    if spec.valid:
        flags = np.hstack([data.fields[p] for p in spec.valid])
        if flags.shape[1] not in (1, values.shape[1]):
            raise LogError(f"{label}: valid gives {flags.shape[1]} flags for "
                           f"{values.shape[1]} values")
        values = np.where(flags != 0, values, np.nan)
        notes.append(f"samples with {', '.join(dict.fromkeys(spec.valid))} = 0 masked")
    if isinstance(spec.count, str):
        n = data.fields[spec.count][:, 0]
        values = np.where(np.arange(values.shape[1])[None, :] < n[:, None], values, np.nan)
    elif isinstance(spec.count, int):
        values = values[:, : spec.count]
    if kind.size is None:
        used = np.isfinite(values).any(axis=0)
        last = int(np.flatnonzero(used)[-1]) + 1 if used.any() else 0
        if last < values.shape[1]:
            notes.append(f"{values.shape[1] - last} unused trailing slot(s) dropped")
            values = values[:, :last]
        if values.shape[1] == 0:
            raise EmptySignal(f"{label}: no element of {', '.join(spec.fields)} is ever set")
    elif values.shape[1] != kind.size:
        raise LogError(f"{label}: fields {', '.join(spec.fields)} give {values.shape[1]} "
                       f"values per sample; {spec.signal} needs {kind.size}")
    if spec.order is not None:
        if len(spec.order) != values.shape[1]:
            raise LogError(f"{label}: order lists {len(spec.order)} rotors but the log has "
                           f"{values.shape[1]}")
        values = values[:, [i - 1 for i in spec.order]]
        notes.append(f"rotors reordered: airframe rotor i <- source {list(spec.order)}[i]")
    if spec.factor != 1.0:
        values = values * spec.factor
        notes.append(f"scaled x{spec.factor:.9g}" + (f" ({spec.unit} -> SI)" if spec.unit
                                                      else ""))
    if spec.signal == "motor_cmd":
        _check_normalised(values, label)
    body = False
    if spec.signal == "quaternion":
        if spec.frame == "ned_frd":
            values = quat_multiply(quat_multiply(Q_ENU_NED, values), Q_FRD_FLU)
            notes.append("attitude NED/FRD -> ENU/FLU: q = q(ENU<-NED) * q * q(FRD<-FLU)")
        norm = np.linalg.norm(values, axis=1, keepdims=True)
        values = np.where(np.abs(norm - 1.0) < 0.1, values / norm, np.nan)
    elif kind.size == 3:
        if spec.frame in ("ned", "world", "enu", None) and "world" in kind.frames:
            values, note = _to_world(values, spec.frame)
        else:
            values, note = _to_flu(values, spec.frame)
            body = spec.signal == "velocity"
        if note:
            notes.append(note)
    stream = Stream(spec.signal, topic, spec, t_ns, values, time_source, body, notes, warns,
                    data.log_ns)
    return stream


#: largest |value| a normalised motor command may take ([-1, 1], a little slack)
MAX_NORMALISED_COMMAND = 1.05


def _check_normalised(values: np.ndarray, label: str) -> None:
    """Normalised motor commands lie in [-1, 1]; PWM or rpm mapped here is an error."""
    peak = np.nanmax(np.abs(values)) if np.isfinite(values).any() else 0.0
    if peak > MAX_NORMALISED_COMMAND:
        hint = (" (pulse widths in us? map them as signal motor_pwm)" if 800 <= peak <= 2500
                else "")
        raise LogError(f"{label}: motor_cmd values reach {peak:.6g}, outside the normalised "
                       f"range [-1, 1]{hint}")


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[start, stop)`` index ranges where ``mask`` is True."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True))


def clean_stream(s: Stream, label: str, ref_ns: int, clock_jump_s: float) -> Stream:
    """Order the timeline, drop duplicates and non-finite samples (warnings say what).

    A step back in time larger than ``clock_jump_s`` is a clock jump: the stream falls back
    to the log's receive time when that is monotonic, else :class:`LogError` is raised.
    """
    def rel(ns: int) -> float:
        return (ns - ref_ns) * 1e-9

    t, v = s.t_ns, s.values
    if t.size == 0:
        raise EmptySignal(f"{label}: no messages")
    limit = clock_jump_s * 1e9
    alt = s.log_ns if s.time_source != "log time" else None
    if alt is not None:
        # the stamp clock against the receive clock: latency jitters and clocks drift
        # (sim time vs wall time), a jump is one step of the offset between samples
        offset = t - alt
        moved = np.flatnonzero(np.abs(np.diff(offset)) > limit)
        if moved.size:
            i = int(moved[0]) + 1
            what = (f"{label}: clock jump, {s.time_source} jumps "
                    f"{(offset[i] - offset[i - 1]) * 1e-9:.3f} s against the receive time "
                    f"at t={rel(alt[i]):.3f} s (sample {i})")
            if not (np.diff(alt) >= 0).all():
                raise LogError(f"{what}, and the receive time is not monotonic; cannot order "
                               "its samples")
            s.warnings.append(f"{what}; using the log's receive time for this signal")
            t, s.time_source = alt, "log time"
    steps = np.diff(t)
    jump = np.flatnonzero(steps < -limit)
    if jump.size:
        i = int(jump[0])
        raise LogError(f"{label}: clock jump, {s.time_source} steps back "
                       f"{-steps[i] * 1e-9:.3f} s after t={rel(t[i]):.3f} s (sample {i + 1}); "
                       "cannot order its samples (fix the clock or split the log)")
    back = steps < 0
    if back.any():
        order = np.argsort(t, kind="stable")
        s.warnings.append(f"{label}: {int(back.sum())} timestamp(s) out of order (largest step "
                          f"back {-steps.min() * 1e-9:.4f} s); samples sorted by time")
        t, v = t[order], v[order]
    dup = np.concatenate([[False], np.diff(t) == 0])
    if dup.any():
        s.warnings.append(f"{label}: {int(dup.sum())} duplicated timestamp(s); kept the first "
                          "sample of each")
        t, v = t[~dup], v[~dup]
    bad = ~np.isfinite(v).all(axis=1)
    if bad.all():
        raise EmptySignal(f"{label}: every sample is NaN/Inf or flagged invalid")
    if bad.any():
        runs = _runs(bad)
        longest = max(runs, key=lambda r: t[min(r[1], t.size - 1)] - t[max(r[0] - 1, 0)])
        a, b = t[max(longest[0] - 1, 0)], t[min(longest[1], t.size - 1)]
        s.warnings.append(f"{label}: {int(bad.sum())} NaN/Inf or invalid sample(s) in "
                          f"{len(runs)} run(s), longest {(b - a) * 1e-9:.3f} s from "
                          f"t={rel(a):.3f} s; dropped (long runs become gaps)")
        t, v = t[~bad], v[~bad]
    if t.size < 2:
        raise EmptySignal(f"{label}: fewer than two usable samples")
    s.t_ns, s.values = t, v
    return s


def velocity_to_world(vel: Stream, quat: Stream) -> Stream:
    """Rotate a body-frame velocity stream into the world frame with the attitude stream
    (slerped to the velocity stamps; samples outside the attitude's span are dropped)."""
    inside = (vel.t_ns >= quat.t_ns[0]) & (vel.t_ns <= quat.t_ns[-1])
    if not inside.any():
        raise EmptySignal(f"{vel.topic}: velocity and attitude do not overlap in time")
    t = vel.t_ns[inside]
    t0 = quat.t_ns[0]
    q = slerp((quat.t_ns - t0) * 1e-9, quat.values, (t - t0) * 1e-9)
    vel.values = rotate_body_to_world(q, vel.values[inside])
    vel.t_ns = t
    vel.body_frame = False
    vel.notes.append(f"body-frame velocity rotated to world with {quat.topic or 'the'} "
                     "attitude (slerped to its stamps)")
    return vel
