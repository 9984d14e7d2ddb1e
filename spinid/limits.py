"""Resource bounds checked before any large allocation.

Commands estimate the memory a request needs (the simulated flight's arrays, the
resampled table, the LiDAR ray scan, a sweep's concurrent runs) from its sizes alone and
refuse it, with one line naming the option to lower, when the estimate exceeds the limit:

* default :data:`DEFAULT_LIMIT_GIB` GiB, but never more than half the machine's RAM;
* lifted (or lowered) with ``spinid --max-memory GIB COMMAND ...`` or the environment
  variable ``SPINID_MAX_MEMORY_GIB`` (the flag sets the variable, so process-pool workers
  see the same limit).

Estimates are deliberately simple upper-bound style sums of the arrays a request allocates;
they are refusals of the absurd (a 20 GiB simulation), not an accounting of every byte.
"""

from __future__ import annotations

import functools
import math
import os

from spinid.errors import ResourceError

DEFAULT_LIMIT_GIB = 8.0
ENV = "SPINID_MAX_MEMORY_GIB"
GIB = float(2**30)


def _physical_bytes() -> float | None:
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return None


def memory_limit_bytes() -> float:
    """The limit in bytes: ``$SPINID_MAX_MEMORY_GIB`` if set, else the default (8 GiB,
    capped at half the RAM)."""
    raw = os.environ.get(ENV)
    if raw:
        try:
            gib = float(raw)
        except ValueError:
            raise ResourceError(f"{ENV}={raw!r}: expected a number of GiB") from None
        if not (math.isfinite(gib) and gib > 0):
            raise ResourceError(f"{ENV}={raw!r}: must be a positive number of GiB")
        return gib * GIB
    ram = _physical_bytes()
    limit = DEFAULT_LIMIT_GIB * GIB
    return min(limit, ram / 2) if ram else limit


def set_memory_limit(gib: float) -> None:
    """Set the limit for this process and its workers (``spinid --max-memory``)."""
    if not (math.isfinite(gib) and gib > 0):
        raise ResourceError(f"--max-memory must be a positive number of GiB (got {gib})")
    os.environ[ENV] = repr(float(gib))


def check_memory(estimate_bytes: float, what: str, lower: str) -> None:
    """Refuse a request whose estimated memory exceeds the limit.

    Parameters
    ----------
    estimate_bytes : float
        Estimated peak memory of the request [bytes].
    what : str
        The request, e.g. ``"simulate --duration 1e+06 s"``.
    lower : str
        What to change instead, e.g. ``"a shorter --duration"``.

    Raises
    ------
    ResourceError
        ``<what> needs about X GiB of memory, over the Y GiB limit; use <lower>, or raise
        the limit with spinid --max-memory GIB``.
    """
    limit = memory_limit_bytes()
    if not estimate_bytes <= limit:     # also refuses NaN/inf estimates
        need = "an unbounded amount" if not math.isfinite(estimate_bytes) else \
            f"about {estimate_bytes / GIB:.3g} GiB"
        raise ResourceError(f"{what} needs {need} of memory, over the {limit / GIB:.3g} GiB "
                            f"limit; use {lower}, or raise the limit with "
                            "`spinid --max-memory GIB`")


def check_count(value: float, name: str, low: float, high: float) -> None:
    """Refuse a count or size outside ``[low, high]`` (or not finite) before allocating."""
    if not (math.isfinite(value) and low <= value <= high):
        raise ResourceError(f"{name} must lie in [{low:g}, {high:g}] (got {value:g})")


def release_free_memory() -> None:
    """Give the heap's free pages back to the operating system (glibc ``malloc_trim``;
    a no-op elsewhere).

    Arrays below glibc's (self-raising) mmap threshold live on the heap, and their pages
    stay resident after they are freed until the heap is trimmed; a long log's raw decoded
    fields and streams would otherwise still count in the process's memory while the table
    that replaces them is filled in. Called between the stages of ingest and fit.
    """
    libc = _libc()
    if libc is not None:
        libc.malloc_trim(0)


@functools.cache
def _libc():
    """The process's C library when it has ``malloc_trim`` (glibc), else ``None``."""
    import ctypes

    try:
        libc = ctypes.CDLL(None)
    except OSError:
        return None
    return libc if hasattr(libc, "malloc_trim") else None
