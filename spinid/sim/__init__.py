"""Closed-loop simulator: truth plant, sensors, disturbances, NMPC + INDI, real flight logs.

Public entry points: :class:`ScenarioSpec`, :func:`run_scenario`, :class:`SimResult` and
:func:`write_log` (see :mod:`spinid.sim.runner` and :mod:`spinid.sim.logwriter`).
"""
