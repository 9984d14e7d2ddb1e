"""Which commands can run on a canonical table, judged from its columns and metadata.

``spinid inspect`` prints, for ``fit logs``, ``fit motor`` and ``validate held-out``,
whether the log has what the command needs and, if not, what is missing. The verdicts follow
the requirements of :func:`spinid.identify.fit_logs`, :class:`~spinid.identify.MotorLagEstimator`
and :func:`spinid.validate.held_out`; the airframe (mass, inertia, geometry) is never in a
log and is always the user's to give.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from spinid.identify.allocation import px4_rotor_geometry
from spinid.identify.pipeline import LOW_INPUT_RATE_FRACTION
from spinid.logs import schema as S


def _input(cols: set[str], params: dict) -> tuple[str | None, str]:
    """The thrust input the fit would use, or ``None`` with the reason."""
    if S.count_rotors(cols):
        return "rotor speeds", ""
    if S.count_rotors(cols, "motor_cmd_"):
        return "motor commands (thrust curve and lag identified from the vertical force " \
               "balance)", ""
    if S.count_rotors(cols, "motor_pwm_"):
        if any(k.startswith(("PWM_MAIN_MIN", "PWM_MIN")) for k in params):
            return "PWM outputs (normalised by the log's PWM_MAIN_MIN/MAX)", ""
        return None, "PWM outputs without the log's PWM_MAIN_MIN/MAX parameters"
    return None, "no rotor speeds and no motor commands"


def _airframe_hint(params: dict) -> str:
    geo = px4_rotor_geometry(params)
    base = "--airframe must give body.mass_kg and body.inertia_kg_m2 (no log records them)"
    if geo is None:
        return base + " and the rotor geometry"
    pos, dirs = geo
    return (base + "; rotor geometry from the log's CA_ROTOR parameters (body FLU): "
            f"positions_m = {(np.round(pos, 3) + 0.0).tolist()}, spin_directions = "
            f"{dirs.astype(int).tolist()}")


def command_readiness(columns: Iterable[str], meta: dict) -> dict[str, str]:
    """``{"fit logs": "yes: ..." | "no: ...", "fit motor": ..., "validate held-out": ...}``
    for a table with these ``columns`` and metadata (``attrs["spinid"]``)."""
    cols = set(columns)
    params = meta.get("parameters") or {}
    have = lambda group: set(group) <= cols   # noqa: E731
    out: dict[str, str] = {}

    # fit logs
    missing = [n for n, g in (("attitude", S.QUATERNION), ("body rate", S.ANGULAR_RATE),
                              ("angular acceleration", S.ANGULAR_ACCELERATION)) if not have(g)]
    source, why = _input(cols, params)
    if source is None:
        missing.append(f"a thrust input ({why})")
    if missing:
        out["fit logs"] = "no: lacks " + ", ".join(missing)
    else:
        limits = []
        if not have(S.VELOCITY):
            limits.append("no velocity or position: D/m and A_v cannot be determined")
        elif not have(S.ACCELERATION):
            limits.append("no acceleration: D/m cannot be determined")
        if "velocity" not in meta.get("signals", {}) and have(S.VELOCITY):
            limits.append("velocity differentiated from the position")
        rate = meta.get("rate_hz") or 0
        for name in ("rotor_speed", "motor_cmd", "motor_pwm"):
            native = meta.get("signals", {}).get(name, {}).get("native_rate_hz")
            if native and native < LOW_INPUT_RATE_FRACTION * rate:
                limits.append(f"{name} at {native:.3g} Hz against the {rate:.4g} Hz table "
                              "(coarse input: the fit warns of its effect)")
                break
        out["fit logs"] = "; ".join([f"yes: input {source}", *limits, _airframe_hint(params)])

    # fit motor
    if S.count_rotors(cols, "thrust_cmd_") and S.count_rotors(cols):
        out["fit motor"] = "yes: thrust commands and rotor speeds"
    else:
        lacks = [c for c, p in (("thrust_cmd_<i>_n", "thrust_cmd_"),
                                ("rotor_speed_<i>_radps", "rotor_speed_"))
                 if not S.count_rotors(cols, p)]
        hint = ("; this log has motor commands: `fit logs` identifies tau_m from command vs "
                "measured acceleration" if S.count_rotors(cols, "motor_cmd_")
                or S.count_rotors(cols, "motor_pwm_") else "")
        out["fit motor"] = f"no: lacks {' and '.join(lacks)}{hint}"

    # validate held-out
    missing = []
    if not have(S.ACCELERATION) and not have(S.SPECIFIC_FORCE):
        missing.append("acceleration (a_B labels: needs a velocity, position or IMU)")
    if not (have(S.ANGULAR_ACCELERATION) or have(S.ANGULAR_ACCELERATION_LOGGED)):
        missing.append("angular acceleration")
    if source is None and not S.count_rotors(cols, "thrust_cmd_"):
        missing.append(f"a model input ({why})")
    if missing:
        out["validate held-out"] = "no: lacks " + ", ".join(missing)
    else:
        need = (" (with params fitted on a commands-only log)" if source
                and source.startswith(("motor", "PWM")) else "")
        out["validate held-out"] = f"yes: --params from `fit logs`{need}"
    return out
