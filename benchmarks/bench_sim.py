"""Closed-loop simulator speed: a 30 s lemniscate (plant 1 kHz, INDI 500 Hz, NMPC 100 Hz).

    .venv/bin/python benchmarks/bench_sim.py [--seconds 30] [--speed 3] [--numpy-seconds 2]

Printed, all measured in this run (compiled libraries are built by a warm-up flight first):

* the full flight (truth plant + sensors + NMPC + INDI + canonical table): wall time and
  real-time factor, against the target of 1.5 s (20x real time);
* NMPC step time (median / p95 / max) and its share of the wall time;
* baseline 1, the same runner with a zero-cost outer loop (constant hover command): the cost of
  everything but the NMPC (compiled inner loop, sensor draws, glue, table);
* baseline 2, the plant-only inner loop (3000 compiled block calls) alone, and the same graph
  in casadi's virtual machine (not compiled);
* baseline 3, a plain Python RK4 loop of the same plant at 1 kHz calling the model's
  right-hand side from numpy once per stage (extrapolated from ``--numpy-seconds``);
* writing the flight as a ROS 2 mcap (``write_log``: CDR encoding + file; messages per second,
  best of 3; target >= 200 k msg/s), against baseline 4: the same serialised messages
  written one at a time by a bare rosbags ``rosbag2.Writer`` loop (storage plugin mcap, best
  of 3; the encoding is not timed there), measured here.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from spinid.logs.typestore import make_typestore
from spinid.model.airframe import load_airframe
from spinid.model.allocation import hover_thrusts
from spinid.model.rotations import quat_normalize
from spinid.model.state import Q
from spinid.model.yaw_damping import calibrated_yaw_law
from spinid.sim.indi import IndiConfig, control_parameters
from spinid.sim.inner import InnerLoop, LoopRates, tick_input_layout, tick_output_layout
from spinid.sim.logwriter import bulk_streams, write_log
from spinid.sim.mcapbulk import time_order
from spinid.sim.models import truth_airframe
from spinid.sim.plant import hover_state, model_parameters, rhs_function, truth_parameters
from spinid.sim.runner import ScenarioSpec, run_scenario, simulate


@dataclass
class _Config:
    horizon: int = 20
    dt_s: float = 0.05


@dataclass
class HoverCommand:
    """Zero-cost outer loop: always the hover thrusts."""

    u: np.ndarray
    config: _Config = field(default_factory=_Config)
    timing_ms: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def step(self, x, p_ref, v_ref, a_ref):
        return self.u


def inner_loop_only(af, law, seconds: float, compiled: bool) -> float:
    """Wall time of ``seconds`` of plant + INDI with a held hover command."""
    rates = LoopRates()
    n, K = af.n_rotors, rates.indi_per_nmpc
    n_k = int(seconds * rates.nmpc_hz)
    li, lo = tick_input_layout(n), tick_output_layout(n)
    tin = np.zeros((n_k * K, max(s.stop for s in li.values())))
    tin[:, li["efficiency"]] = 1.0
    tout = np.zeros((n_k * K, max(s.stop for s in lo.values())))
    loop = InnerLoop(n, rates, truth_parameters(af, law).vector(), model_parameters(af).vector(),
                     control_parameters(af, IndiConfig(), rates.indi_hz, True), tin, tout,
                     compiled=compiled)
    f0 = hover_thrusts(af)
    loop.x[:] = hover_state([0, 0, 1], f0, 7.0)
    loop.x_ctrl[:] = loop.x
    loop.u_nmpc[:] = f0
    start = time.perf_counter()
    for k in range(n_k):
        loop.advance(k)
    return time.perf_counter() - start


def numpy_rk4(af, law, seconds: float) -> float:
    """Wall time of a 1 kHz RK4 loop in Python over the model's right-hand side, evaluated
    per call from numpy (:func:`spinid.sim.plant.rhs_function`, no compiled inner loop)."""
    u = hover_thrusts(af)
    fn, p = rhs_function(af.n_rotors), truth_parameters(af, law).vector()
    env = (np.zeros(3), np.zeros(3), np.zeros(3), np.ones(af.n_rotors))

    def rhs(x):
        return np.asarray(fn(x, u, *env, p)[0]).ravel()

    x, h = hover_state([0, 0, 1], u, 7.0), 1e-3
    start = time.perf_counter()
    for _ in range(int(seconds * 1000)):
        k1 = rhs(x)
        k2 = rhs(x + 0.5 * h * k1)
        k3 = rhs(x + 0.5 * h * k2)
        k4 = rhs(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        x[Q] = quat_normalize(x[Q])
    return time.perf_counter() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--speed", type=float, default=3.0)
    ap.add_argument("--numpy-seconds", type=float, default=2.0)
    args = ap.parse_args()
    af = truth_airframe(load_airframe("II"))
    law = calibrated_yaw_law().law
    spec = ScenarioSpec(af, "lemniscate", args.speed, duration_s=args.seconds)
    run_scenario(ScenarioSpec(af, "lemniscate", args.speed, duration_s=1.0))     # warm-up

    start = time.perf_counter()
    result = run_scenario(spec)
    wall = time.perf_counter() - start
    m = result.metrics
    print(f"== closed loop: {args.seconds:g} s lemniscate at {args.speed:g} m/s, prototype II, "
          f"plant {m['plant_hz']:g} Hz, INDI {m['indi_hz']:g} Hz, NMPC {m['nmpc_hz']:g} Hz")
    print(f"wall {wall:.3f} s   real-time factor {args.seconds / wall:.1f}x   "
          f"(target <= 1.5 s for 30 s, i.e. >= 20x)   e_RMSE {m['e_rmse_m']:.4f} m")
    print(f"NMPC step  median {m['solver_ms_median']:.3f} ms   p95 {m['solver_ms_p95']:.3f} ms   "
          f"max {m['solver_ms_max']:.3f} ms   (targets 0.5 / 1.0 ms)")

    start = time.perf_counter()
    simulate(spec, HoverCommand(hover_thrusts(af)))
    rest = time.perf_counter() - start
    print(f"\n== baselines (same run)\n1. runner with a zero-cost outer loop: {rest:.3f} s "
          f"({args.seconds / rest:.0f}x real time); NMPC share of the full flight "
          f"{(wall - rest) / wall:.0%}")
    t_c = inner_loop_only(af, law, args.seconds, compiled=True)
    t_vm = inner_loop_only(af, law, args.seconds, compiled=False)
    n_calls = int(args.seconds * 100)
    print(f"2. inner loop only ({n_calls} calls, {n_calls * 10} RK4 steps): compiled "
          f"{t_c:.3f} s ({t_c / n_calls * 1e6:.1f} us/call), casadi VM {t_vm:.3f} s "
          f"-> compiled {t_vm / t_c:.1f}x faster")
    t_np = numpy_rk4(af, law, args.numpy_seconds) * args.seconds / args.numpy_seconds
    print(f"3. numpy RK4 plant at 1 kHz (model rhs per call, no sensors/INDI), "
          f"{args.seconds:g} s extrapolated: {t_np:.2f} s -> compiled inner loop "
          f"{t_np / t_c:.0f}x faster")

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.mcap"
        n_msgs = sum(len(s) for s in result.streams.values())
        t_w = best_of(3, lambda: write_log(result, path))
        t_z = best_of(3, lambda: write_log(result, Path(tmp) / "bench_zstd.mcap", compress=True))
        t_r = min(rosbags_loop(result, Path(tmp) / f"rosbags{k}") for k in range(3))
        print(f"\n== log: {n_msgs} messages to ROS 2 mcap in {t_w:.3f} s "
              f"({n_msgs / t_w / 1e3:.0f} k msg/s, target >= 200 k; "
              f"{path.stat().st_size / 1e6:.1f} MB); zstd chunks {t_z:.3f} s "
              f"({n_msgs / t_z / 1e3:.0f} k msg/s)")
        print(f"4. bare rosbags rosbag2.Writer loop (mcap), same bytes: {t_r:.3f} s "
              f"({n_msgs / t_r / 1e3:.0f} k msg/s) -> ours {t_r / t_w:.1f}x faster")


def best_of(k: int, run) -> float:
    """Best wall time [s] of ``k`` calls of ``run`` (the first pays one-off costs)."""
    times = []
    for _ in range(k):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return min(times)


def rosbags_loop(result, path: Path) -> float:
    """Wall time of writing ``result``'s serialised messages one by one with rosbags."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = make_typestore()
    streams = bulk_streams(result, store)
    order = [a.tolist() for a in time_order(streams)]
    start = time.perf_counter()
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = [writer.add_connection(s.topic, s.msgtype, typestore=store) for s in streams]
        for stream, row, ns in zip(*order, strict=True):
            writer.write(conns[stream], ns, streams[stream].data[row].tobytes())
    return time.perf_counter() - start

if __name__ == "__main__":
    main()
