"""Closed-loop simulator: plant, sensors, NMPC + INDI control, trajectories and flight logs."""
