"""Write the truth parameter files of the bundled datasets: ``truth/prototype_<P>.toml``.

Usage: ``python datasets/make_truth.py OUT_DIR [I II III]`` (``make datasets`` runs it).

Each file is what ``spinid simulate --airframe <P>`` flies as its *truth* (see
:mod:`spinid.sim.models` and :func:`spinid.sim.plant.truth_parameters`):

* the prototype's airframe tables (``[body]``, ``[rotors]``, ``[lidar]``) as loaded;
* ``[aero]``: the effective truth coefficients. The roll and pitch rows of ``c, A_v,
  B_omega`` and ``D/m`` are the paper's identified prototype-II values (Sec. VI-C; prototypes
  I and III borrow them, they share the hardware); the yaw row is the simulator's calibrated
  yaw-damping law ``D(Omega) = b Omega``, written as ``B_omega[z, z] = b`` with ``c_z = 0``,
  ``A_v[z, :] = 0`` (eq. 8 form; exact for the linear law);
* ``[yaw_damping]``: the law, its coefficients and calibration source, and the predicted
  steady hover spin rate;
* ``[sensors]``, ``[loop_rates]``, ``[nominal]``: the simulator's sensor-noise levels, loop
  rates and the controller's model mismatch (informational).

The file is itself an airframe TOML: ``spinid simulate --airframe truth/prototype_II.toml``
flies the same vehicle, and a fit's ``[aero]`` can be compared with it key by key.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import tomllib
from pathlib import Path

import numpy as np

from spinid.model.airframe import load_airframe
from spinid.model.allocation import residual_yaw_torque
from spinid.model.yaw_damping import CALIBRATION_TABLE, calibrated_yaw_law
from spinid.sim.indi import IndiConfig
from spinid.sim.inner import LoopRates
from spinid.sim.models import NOMINAL_INERTIA_SCALE, passive_rate, truth_airframe
from spinid.sim.sensors import SensorConfig


def _list(a) -> list:
    return np.asarray(a, dtype=float).tolist()


def truth_document(prototype: str) -> dict:
    """The truth TOML of ``prototype`` (I, II or III) as a dictionary."""
    af = truth_airframe(load_airframe(prototype))
    cal = calibrated_yaw_law()
    law = cal.law
    if law.kind != "linear":
        raise SystemExit(f"calibrated yaw law is {law.kind!r}; its [aero] yaw row is not linear")
    c, A_v, B = (np.array(x, dtype=float) for x in af.aero.residual_or_zero())
    c[2], A_v[2, :], B[2, :] = 0.0, 0.0, 0.0
    B[2, 2] = law.b_n_m_s
    rotors = {
        "layout": "tricopter", "front_arm_m": af.front_arm_m, "alpha": af.alpha,
        "thrust_coefficient_n_s2": af.thrust_coefficient_n_s2,
        "torque_coefficient_m": af.torque_coefficient_m,
        "motor_time_constant_s": af.motor_time_constant_s,
        "rotor_inertia_kg_m2": af.rotor_inertia_kg_m2,
        "thrust_min_n": af.thrust_min_n, "thrust_max_n": af.thrust_max_n,
    }
    lid = af.lidar
    return {
        "name": f"{af.name} (simulator truth)",
        "body": {"mass_kg": af.mass_kg, "inertia_kg_m2": _list(af.inertia_kg_m2)},
        "rotors": {k: v for k, v in rotors.items() if v is not None},
        "lidar": {"tilt_deg": lid.tilt_deg,
                  "vertical_fov_deg": [lid.lower_deg, lid.upper_deg],
                  "range_m": [lid.range_min_m, lid.range_max_m]},
        "aero": {"drag_over_mass_per_s": _list(af.aero.drag_or_zero()),
                 "residual_bias_n_m": _list(c), "residual_velocity_n_s": _list(A_v),
                 "residual_rate_n_m_s": _list(B)},
        "yaw_damping": {
            "kind": law.kind, "a_n_m": law.a_n_m, "b_n_m_s": law.b_n_m_s, "k": law.k,
            "n": law.n, "law": law.describe(),
            "calibration": f"spinid/data/reference/{Path(CALIBRATION_TABLE).name} "
                           "(paper Table II hover rates), smallest leave-one-out error",
            "loo_rmse_radps": dict(sorted(cal.loo_rmse_radps.items())),
            "residual_yaw_torque_n_m": residual_yaw_torque(af),
            "steady_hover_spin_radps": passive_rate(af, law),
        },
        "sensors": dataclasses.asdict(SensorConfig()),
        "loop_rates": {**dataclasses.asdict(LoopRates()), "indi_cutoff_hz": IndiConfig().cutoff_hz},
        "nominal": {"inertia_scale": NOMINAL_INERTIA_SCALE,
                    "mismatch": "J 10 % low; roll-pitch residual unknown; yaw row linearised "
                                "at the passive rate (spinid/sim/models.py)"},
    }


def _value(v) -> str:
    """A TOML value: floats as Python reprs, matrices one row per line."""
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    if v and isinstance(v[0], list):
        return "[\n" + "".join(f"  {_value(row)},\n" for row in v) + "]"
    return "[" + ", ".join(_value(x) for x in v) + "]"


def dumps(doc: dict) -> str:
    """Readable TOML of a two-level document (top-level keys, tables, sub-tables)."""
    lines, tables = [], []
    for key, val in doc.items():
        (tables.append((key, val)) if isinstance(val, dict)
         else lines.append(f"{key} = {_value(val)}"))
    for name, tbl in tables:
        lines.append(f"\n[{name}]")
        subs = [(k, v) for k, v in tbl.items() if isinstance(v, dict)]
        lines += [f"{k} = {_value(v)}" for k, v in tbl.items() if not isinstance(v, dict)]
        for k, v in subs:
            lines.append(f"\n[{name}.{k}]")
            lines += [f"{kk} = {_value(vv)}" for kk, vv in v.items()]
    text = "\n".join(lines) + "\n"
    if tomllib.loads(text) != json.loads(json.dumps(doc)):
        raise SystemExit("internal error: truth TOML does not round-trip")
    return text


def main(argv: list[str]) -> None:
    """Write ``OUT_DIR/prototype_<P>.toml`` for each prototype given (default I II III)."""
    if not argv:
        raise SystemExit(__doc__.splitlines()[2])
    out = Path(argv[0])
    out.mkdir(parents=True, exist_ok=True)
    for p in argv[1:] or ["I", "II", "III"]:
        text = (f"# Truth of the bundled datasets, prototype {p}\n"
                "# written by datasets/make_truth.py (see its docstring)\n"
                + dumps(truth_document(p)))
        (out / f"prototype_{p}.toml").write_text(text, encoding="utf-8")


if __name__ == "__main__":
    main(sys.argv[1:])
