"""Airframe-configuration design: the alpha sweep of the paper's prototype selection.

Sections III-B (residual yaw torque, eq. 3), VI-B and Table II of Liu et al.:

* :mod:`spinid.design.grid`      -- parse and validate the alpha grid and the speed list;
* :mod:`spinid.design.spin_model` -- steady spin rate Omega_z(alpha) from eq. (3) against the
  identified yaw-damping law, with its leave-one-out error;
* :mod:`spinid.design.plan`      -- the runs of a sweep, with seeds derived from their keys;
* :mod:`spinid.design.executor`  -- run them on local processes or a Dask cluster;
* :mod:`spinid.design.table`     -- aggregate the runs into the prototype-selection table;
* :mod:`spinid.design.selection` -- the explicit selection rule and its reason;
* :mod:`spinid.design.compare`   -- the simulated table beside the paper's measurements;
* :mod:`spinid.design.calibration` -- one uncertainty profile fitted to several measured
  prototype rows, and its leave-one-out check;
* :mod:`spinid.design.sweep`     -- the whole sweep, end to end.

The modules are imported individually (this package imports nothing heavy on its own).
"""
