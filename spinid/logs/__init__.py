"""Flight logs: readers, topic profiles, the canonical flight table and its derivatives.

Public API
----------
``read_log(path, *, profile=None, topic_map=None, msg_dirs=(), rate_hz=None, progress=False)``
    One log -> one :class:`pandas.DataFrame`, the *canonical flight table*.
``read_logs(paths, **same)``
    ``[read_log(p, **same) for p in paths]``.
``read_any(path, **same)``
    :func:`read_log`, or :func:`read_table` for a canonical ``.parquet`` (what commands read).
``inspect_log(path, msg_dirs=())``
    A :class:`LogInspection` (topics, types, counts, rates, duration, detected profile,
    available canonical signals, problems) - what ``spinid inspect`` prints.
``write_table(df, path)`` / ``read_table(path)``
    Parquet round trip preserving ``df.attrs["spinid"]`` (written atomically).
``concat_tables(dfs)``
    Several logs' tables as one, segment ids kept unique.

Inputs (each read with the real library, opened read-only): ROS 1 ``.bag``, ROS 2 bag
directories and ``.db3``/``.mcap`` files (rosbags), ROS 1-profile ``.mcap`` (mcap +
mcap-ros1-support), PX4 ``.ulg`` (pyulog), ``.csv`` (pandas). Which topic/field carries which
signal comes from a *topic profile* (``spinid/data/profiles/*.toml``: spinid-sim, neurobem,
fast-livo2-mavros, rotors, px4-ros2, px4-ulog), auto-detected unless ``profile`` names one;
a user ``topic_map`` TOML overrides any signal (see :mod:`spinid.logs.profiles`). Message
definitions: embedded in the log > ``msg_dirs`` > shipped (``spinid/data/msg``) > ROS base.

The canonical table
-------------------
* ``t_s``: uniform grid, ``k / rate_hz`` seconds after the log start, i.e. the earliest
  sample of any used signal (its absolute stamp is ``attrs["spinid"]["start_time_ns"]``, in
  the log's clock: header stamps, receive time or PX4 boot time). ``rate_hz`` defaults to
  the fastest native rate among position, velocity, attitude, angular rate and IMU.
* ``segment``: id of a gap-free stretch. A signal has a gap where consecutive samples are
  more than ``max(5 x its median period, 0.05 s)`` apart; rows inside any gap are removed
  rather than interpolated, and each remaining stretch is a segment.
* Signal columns of :mod:`spinid.logs.schema` (world ENU z-up, body FLU, SI units):
  position, world velocity (body-frame sources rotated with the logged attitude), attitude
  quaternion (slerp, sign-continuous), body rate, IMU specific force, rotor speeds [rad/s],
  thrust commands after INDI and NMPC commands [N] and normalised motor commands
  (zero-order hold), battery voltage, trajectory reference, the source's own angular
  acceleration ``omega_dot_log_b_*``. Absent signals are absent columns.
* Derivatives by a centred Savitzky-Golay filter (:mod:`spinid.logs.derivatives`; zero group
  delay, window ``max(0.05 s, 4 native periods)``, cubic): ``acc_w_*`` (of world velocity,
  or twice of position), ``omega_dot_b_*`` (of body rate), ``rotor_accel_*`` (of rotor
  speeds), computed within each segment.
* ``df.attrs["spinid"]``: sources with sha256, profile and rotor order, start time, rate,
  per-signal topic/type/fields/time base/frame/unit/native rate/sample count/conversions,
  unavailable signals with reasons, gaps, segments, derivative filters (window, bandwidth,
  zero lag), warnings (every repair made: salvaged files, sorted or duplicated stamps, clock
  jumps, NaN runs, dropped signals), ingest options.

Decoding: requested fields are read straight from the serialized bytes, vectorised with
numpy (:mod:`spinid.logs.rawdecode`, proven equal to rosbags' and mcap-ros1-support's
decoders); indexed MCAP files are read chunk by chunk through the mcap library without a
Python object per message (:mod:`spinid.logs.sources.mcapchunks`). Raw messages are held
only a batch at a time, so peak memory stays near the size of the output table.

Bad input raises :class:`spinid.errors.LogError` with one line naming the file, the
topic/column and what is wrong; repairs (salvaged prefixes of truncated files, sorted or
de-duplicated stamps, clock-jump fallbacks, dropped NaN runs) are warnings in the metadata,
printed by the CLI.
"""

from importlib import import_module

#: public name -> the submodule defining it; imported on first use, so that importing one
#: submodule (e.g. ``spinid.logs.typestore`` in the simulator's log writer) does not load the
#: readers and scipy.signal
_PUBLIC = {"read_log": "ingest", "read_logs": "ingest", "read_any": "ingest",
           "LogInspection": "inspection",
           "inspect_log": "inspection", "concat_tables": "table", "read_table": "table",
           "write_table": "table"}
__all__ = sorted(_PUBLIC)


def __getattr__(name: str):
    if name not in _PUBLIC:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(import_module(f"{__name__}.{_PUBLIC[name]}"), name)
