"""Data files shipped inside the package (``spinid/data/``), found through importlib.resources.

Nothing at run time reads the source checkout: airframes, topic profiles, message definitions,
the paper's reference tables and the calibrated uncertainty profiles all install with the
package (``[tool.setuptools.package-data]``), so a wheel works from any directory.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def data_path(*parts: str) -> Path:
    """Path of ``spinid/data/<parts...>`` in the installed package.

    spinid installs as ordinary files (never zipped), where ``importlib.resources.files``
    returns a real filesystem path.
    """
    return Path(str(resources.files("spinid").joinpath("data", *parts)))
