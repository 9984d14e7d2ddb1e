"""Column names of the canonical flight table: the contract between ingest and everything else.

A canonical table is a :class:`pandas.DataFrame` with one row per sample on a uniform time
base. Frames: world ``w`` is z-up, body ``b`` is front-left-up; quaternions are Hamilton,
scalar first, body -> world. Units are the name's suffix. Rotor columns are numbered from 1
in the airframe's rotor order. Optional signals are simply absent when a log lacks them.

Metadata lives in ``df.attrs["spinid"]`` (a JSON-serialisable dict: sources with sha256,
start time, topics/fields used, conversions applied, native rates, gaps, warnings).
"""

from __future__ import annotations

TIME = "t_s"                      #: seconds since log start (uniform grid)
SEGMENT = "segment"               #: integer id of a gap-free segment

POSITION = ["pos_w_x_m", "pos_w_y_m", "pos_w_z_m"]
VELOCITY = ["vel_w_x_mps", "vel_w_y_mps", "vel_w_z_mps"]
QUATERNION = ["quat_wb_w", "quat_wb_x", "quat_wb_y", "quat_wb_z"]
ANGULAR_RATE = ["omega_b_x_radps", "omega_b_y_radps", "omega_b_z_radps"]
SPECIFIC_FORCE = ["accel_b_x_mps2", "accel_b_y_mps2", "accel_b_z_mps2"]   #: IMU, gravity excluded
BATTERY = "battery_v"
#: trajectory reference, when the log records one (e.g. spinid's simulator)
REFERENCE_POSITION = ["ref_pos_w_x_m", "ref_pos_w_y_m", "ref_pos_w_z_m"]
REFERENCE_VELOCITY = ["ref_vel_w_x_mps", "ref_vel_w_y_mps", "ref_vel_w_z_mps"]

#: derivatives computed on ingest by the smoothing differentiator (zero net delay)
ACCELERATION = ["acc_w_x_mps2", "acc_w_y_mps2", "acc_w_z_mps2"]          #: p_ddot in W
ANGULAR_ACCELERATION = ["omega_dot_b_x_radps2", "omega_dot_b_y_radps2", "omega_dot_b_z_radps2"]
#: angular acceleration as recorded by the source (e.g. the controller's filtered value)
ANGULAR_ACCELERATION_LOGGED = ["omega_dot_log_b_x_radps2", "omega_dot_log_b_y_radps2",
                               "omega_dot_log_b_z_radps2"]


def rotor_speed(n: int) -> list[str]:
    """Rotor speed columns [rad/s] for rotors 1..n."""
    return [f"rotor_speed_{i}_radps" for i in range(1, n + 1)]


def rotor_accel(n: int) -> list[str]:
    """Rotor angular-acceleration columns [rad/s^2] (derivative of rotor speed)."""
    return [f"rotor_accel_{i}_radps2" for i in range(1, n + 1)]


def thrust_command(n: int) -> list[str]:
    """Rotor thrust commands after INDI [N] (what was sent to the ESCs)."""
    return [f"thrust_cmd_{i}_n" for i in range(1, n + 1)]


def nmpc_command(n: int) -> list[str]:
    """Rotor thrust commands from the NMPC, before INDI [N]."""
    return [f"nmpc_cmd_{i}_n" for i in range(1, n + 1)]


def motor_command(n: int) -> list[str]:
    """Normalised motor commands [-] as logged by the autopilot (e.g. PX4 actuator_motors,
    range [-1, 1] with 1 = full thrust), zero-order held; present when the log has them."""
    return [f"motor_cmd_{i}_norm" for i in range(1, n + 1)]


def motor_pwm(n: int) -> list[str]:
    """Motor outputs as pulse widths [us] (e.g. PX4 actuator_outputs), one per output
    channel, zero-order held; normalised with the log's PWM_MIN/MAX parameters on use."""
    return [f"motor_pwm_{i}_us" for i in range(1, n + 1)]


def column_block(table, names: list[str]):
    """``(n, len(names))`` float array of the named columns of a flight table: a
    DataFrame or any mapping of column name to array (the simulator's, pandas-free)."""
    import numpy as np

    return np.column_stack([np.asarray(table[name], dtype=float) for name in names])


def count_rotors(columns, prefix: str = "rotor_speed_") -> int:
    """Number of consecutive numbered rotor columns with ``prefix`` present."""
    cols = set(columns)
    n = 0
    while any(c.startswith(f"{prefix}{n + 1}_") for c in cols):
        n += 1
    return n
