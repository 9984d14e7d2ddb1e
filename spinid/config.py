"""Defaults that several layers and the command line share, each written once here.

The bottom layer (no numerics, no other spinid import), so the lazy command line states a
default in its help without importing numpy. A default used by one module only stays in that
module (e.g. :class:`spinid.identify.options.FitOptions`, :class:`spinid.model.lidar.LidarModel`).
"""

#: the prototype used when none is given: II, the one the paper identifies (Sec. VI-C) and
#: the base of its alpha sweep (a bundled airframe name, :data:`spinid.model.airframe.PROTOTYPES`)
DEFAULT_AIRFRAME = "II"

#: steady-hover window of the spin-rate estimate [s] (the paper's 12 s)
SPIN_WINDOW_S = 12.0

#: length of a simulated hover run of the sweep and the calibration [s]
HOVER_DURATION_S = 20.0
