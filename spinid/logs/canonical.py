"""The canonical signals a topic profile can map, with their columns, frames and units.

Each signal becomes a fixed group of columns of :mod:`spinid.logs.schema`. ``frames`` lists
the frames a profile may declare the source in; ingest converts to the canonical one (world
ENU z-up, body FLU). ``interpolation`` is how the signal is brought onto the uniform grid:
``linear`` for states and measurements, ``slerp`` for attitude, ``hold`` (zero-order hold)
for commands, which are piecewise constant between their updates.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from spinid.logs import schema

WORLD_FRAMES = ("world", "enu", "ned")     #: world-fixed: ENU (z up) or NED (z down)
BODY_FRAMES = ("body", "flu", "frd")       #: body-fixed: FLU or FRD
QUAT_FRAMES = ("enu_flu", "ned_frd")       #: (world, body) pair a quaternion maps between


@dataclass(frozen=True)
class SignalKind:
    """What a canonical signal is: its columns, size, frames and interpolation."""

    columns: Callable[[int], list[str]]
    size: int | None                 #: values per sample (None: one per rotor)
    frames: tuple[str, ...] = ()
    interpolation: str = "linear"
    description: str = ""


def _fixed(cols: list[str] | str) -> Callable[[int], list[str]]:
    cols = [cols] if isinstance(cols, str) else list(cols)
    return lambda _n: cols


SIGNALS: dict[str, SignalKind] = {
    "position": SignalKind(_fixed(schema.POSITION), 3, WORLD_FRAMES,
                           description="position [m] in the world frame"),
    "velocity": SignalKind(_fixed(schema.VELOCITY), 3, WORLD_FRAMES + BODY_FRAMES,
                           description="velocity [m/s]; body-frame sources are rotated to world"),
    "quaternion": SignalKind(_fixed(schema.QUATERNION), 4, QUAT_FRAMES, "slerp",
                             "attitude quaternion [w, x, y, z], body -> world"),
    "angular_rate": SignalKind(_fixed(schema.ANGULAR_RATE), 3, BODY_FRAMES,
                               description="body angular rate [rad/s]"),
    "specific_force": SignalKind(_fixed(schema.SPECIFIC_FORCE), 3, BODY_FRAMES,
                                 description="IMU specific force [m/s^2] in the body frame"),
    "angular_acceleration": SignalKind(_fixed(schema.ANGULAR_ACCELERATION_LOGGED), 3,
                                       BODY_FRAMES,
                                       description="angular acceleration recorded by the "
                                                   "source [rad/s^2], body frame"),
    "rotor_speed": SignalKind(schema.rotor_speed, None, description="rotor speeds [rad/s]"),
    "thrust_cmd": SignalKind(schema.thrust_command, None, interpolation="hold",
                             description="rotor thrust commands after INDI [N]"),
    "nmpc_cmd": SignalKind(schema.nmpc_command, None, interpolation="hold",
                           description="NMPC rotor thrust commands before INDI [N]"),
    "motor_cmd": SignalKind(schema.motor_command, None, interpolation="hold",
                            description="normalised motor commands (e.g. PX4 actuator_motors)"),
    "motor_pwm": SignalKind(schema.motor_pwm, None, interpolation="hold",
                            description="motor outputs as pulse widths [us] (e.g. PX4 "
                                        "actuator_outputs), one per output channel"),
    "battery": SignalKind(_fixed(schema.BATTERY), 1, description="battery voltage [V]"),
    "ref_position": SignalKind(_fixed(schema.REFERENCE_POSITION), 3, WORLD_FRAMES,
                               description="reference position [m], world"),
    "ref_velocity": SignalKind(_fixed(schema.REFERENCE_VELOCITY), 3, WORLD_FRAMES,
                               description="reference velocity [m/s], world"),
}

#: scale factors of the ``unit`` key into the canonical SI unit of the signal
UNITS: dict[str, float] = {
    "1": 1.0, "m": 1.0, "mm": 1e-3, "cm": 1e-2, "m/s": 1.0, "mm/s": 1e-3,
    "m/s^2": 1.0, "g": 9.80665, "rad": 1.0, "deg": math.pi / 180.0,
    "rad/s": 1.0, "deg/s": math.pi / 180.0, "rpm": 2.0 * math.pi / 60.0,
    "rad/s^2": 1.0, "deg/s^2": math.pi / 180.0, "N": 1.0, "V": 1.0, "mV": 1e-3, "dV": 0.1,
    "us": 1.0,
}

#: nanoseconds per unit of a time field
TIME_UNITS: dict[str, float] = {"s": 1e9, "ms": 1e6, "us": 1e3, "ns": 1.0}
