"""Reading a user's TOML file into a dict, every I/O and syntax problem as one line.

One reader for every TOML input (airframes, params, topic profiles and maps, uncertainty
profiles, regressor libraries); each caller passes the :class:`~spinid.errors.SpinidError`
subclass its layer raises. Standard library only, so the lazy CLI can use it.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from spinid.errors import SpinidError


def read_toml(path: str | Path, error: type[SpinidError] = SpinidError) -> dict:
    """Parse the TOML file ``path``.

    Raises
    ------
    error
        One line naming the file: missing, not a regular file, unreadable, not UTF-8 text
        (a binary file: the first offending byte and its offset) or not valid TOML.
    """
    p = Path(path)
    if not p.exists():
        raise error(f"{p}: no such file")
    if not p.is_file():
        raise error(f"{p}: not a regular file (a directory or device); give a TOML file")
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{p}: not valid TOML ({exc})") from None
    except UnicodeDecodeError as exc:
        byte = exc.object[exc.start]
        raise error(f"{p}: not valid TOML (not UTF-8 text: byte 0x{byte:02x} at offset "
                    f"{exc.start}; a binary file?)") from None
    except OSError as exc:
        raise error(f"{p}: cannot read ({exc.strerror or exc})") from None
