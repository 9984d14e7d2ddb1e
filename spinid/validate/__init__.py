"""Held-out validation of identified models (paper Sec. VI-C, Table III).

``held_out(tables, airframe, allocation=None, time_offset="auto") -> HeldOutResult``:
translational (``a_B``) and angular (``omega_dot``) acceleration RMSE per axis and pooled
vector RMSE for the tiers rigid body / + drag / + drag + rotational residual.
"""

from spinid.validate.heldout import TIERS, HeldOutResult, held_out, rmse_table

__all__ = ["TIERS", "HeldOutResult", "held_out", "rmse_table"]
