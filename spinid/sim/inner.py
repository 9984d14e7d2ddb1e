"""The compiled inner loop: sensors, INDI and the RK4 plant for one NMPC period in one call.

One call of the block advances the truth by one NMPC period ``1/nmpc_hz``. Each of its
``indi_per_nmpc`` ticks samples the sensors (truth plus the pre-drawn errors of
:mod:`spinid.sim.sensors`), runs the INDI of :mod:`spinid.sim.indi`, holds the saturated
command and integrates the plant of :mod:`spinid.sim.plant` with ``plant_per_indi`` RK4 steps
(renormalising the quaternion after each). The casadi graph is generated as C, compiled once
with the system C compiler (``-O2``) into the simulator's library cache
(:mod:`spinid.sim.compile_cache`, keyed by the source, the compiler, its flags and casadi's
version; validated on every load), and called through casadi's zero-copy buffer interface (about
10 microseconds per NMPC period). Without a C compiler the same graph runs in casadi's virtual
machine (same numbers to rounding, about 5x slower).
"""

from __future__ import annotations

import functools
import os
import subprocess
import tempfile
import warnings
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from spinid.errors import SpinidError
from spinid.model import state
from spinid.model.rhs import rotor_speed_from_thrust
from spinid.sim.compile_cache import compiler, compiler_failure, recipe_library
from spinid.sim.indi import desired_rate_expr, indi_tick_expr, n_control_params, n_filter_states
from spinid.sim.plant import n_params, param_slice, rhs_expr, rk4_expr


@dataclass(frozen=True)
class LoopRates:
    """Multi-rate schedule: NMPC at ``nmpc_hz``; INDI and sensors ``indi_per_nmpc`` times per
    NMPC period; the plant ``plant_per_indi`` RK4 steps per INDI tick."""

    nmpc_hz: float = 100.0
    indi_per_nmpc: int = 5
    plant_per_indi: int = 2

    @property
    def indi_hz(self) -> float:
        """Inner-loop (INDI, IMU, rotor-speed) rate [Hz]."""
        return self.nmpc_hz * self.indi_per_nmpc

    @property
    def plant_hz(self) -> float:
        """Plant integration rate [Hz]."""
        return self.indi_hz * self.plant_per_indi

    def validate(self) -> None:
        """Raise unless the schedule meets the simulator's floor (plant >= 1 kHz, INDI above
        the NMPC rate and >= 300 Hz)."""
        if self.indi_per_nmpc < 2 or self.indi_hz < 300.0 or self.plant_hz < 1000.0:
            raise SpinidError(f"loop rates: need INDI >= 300 Hz above the NMPC rate and plant "
                              f">= 1 kHz (got NMPC {self.nmpc_hz:g} Hz, INDI {self.indi_hz:g} "
                              f"Hz, plant {self.plant_hz:g} Hz)")


def tick_input_layout(n: int) -> dict[str, slice]:
    """Columns of the per-tick input rows: sensor errors, then disturbances."""
    return _layout((("gyro_err", 3), ("accel_err", 3), ("speed_err", n), ("wind_w", 3),
                    ("force_w", 3), ("moment_b", 3), ("efficiency", n)))


def tick_output_layout(n: int) -> dict[str, slice]:
    """Columns of the per-tick output rows (values at the start of each tick)."""
    return _layout((("state", state.state_size(n)), ("specific_force", 3), ("speed", n),
                    ("gyro", 3), ("accel", 3), ("speed_meas", n), ("u_sent", n),
                    ("omega_dot_f", 3)))


def _layout(spec) -> dict[str, slice]:
    out, i = {}, 0
    for name, k in spec:
        out[name] = slice(i, i + k)
        i += k
    return out


def _width(layout: dict[str, slice]) -> int:
    return max(s.stop for s in layout.values())


BLOCK_NAME = "spinid_block"


def build_block(n: int, K: int, S: int) -> ca.Function:
    """``block(x, fs, x_ctrl, u_nmpc, T, p_truth, p_nom, p_ctrl, h) -> (x', fs', w_dot_des, Y)``.

    ``T`` is ``(n_in, K)`` (one column per tick, :func:`tick_input_layout`), ``Y`` is
    ``(n_out, K)`` (:func:`tick_output_layout`), ``h`` the plant step [s].
    """
    nx, nf, npl, npc = state.state_size(n), n_filter_states(n), n_params(n), n_control_params(n)
    li, lo = tick_input_layout(n), tick_output_layout(n)
    x, fs = ca.SX.sym("x", nx), ca.SX.sym("fs", nf)
    u_nmpc, w_des = ca.SX.sym("u_nmpc", n), ca.SX.sym("w_des", 3)
    tin = ca.SX.sym("tin", _width(li))
    p_truth, pc, h = ca.SX.sym("p_truth", npl), ca.SX.sym("p_ctrl", npc), ca.SX.sym("h")

    def col(name):
        return tin[li[name]]

    dist = (col("wind_w"), col("force_w"), col("moment_b"), col("efficiency"))
    _, sf = rhs_expr(x, u_nmpc, *dist, p_truth, n)
    k_t = p_truth[param_slice("k_t", n)]
    speed = rotor_speed_from_thrust(x[state.F(n)], k_t, ca)
    gyro = x[state.W] + col("gyro_err")
    accel = sf + col("accel_err")
    speed_meas = ca.fmax(speed + col("speed_err"), 0.0)
    u_sent, w_dot_f, fs_next = indi_tick_expr(fs, gyro, speed_meas, u_nmpc, w_des, pc, n)
    xn = x
    for _ in range(S):
        xn = rk4_expr(xn, u_sent, dist, p_truth, n, h)
    y = ca.vertcat(x, sf, speed, gyro, accel, speed_meas, u_sent, w_dot_f)
    assert y.shape[0] == _width(lo)
    tick = ca.Function("spinid_tick", [x, fs, u_nmpc, w_des, tin, p_truth, pc, h],
                       [xn, fs_next, y])

    X, FS = ca.MX.sym("x", nx), ca.MX.sym("fs", nf)
    XC, UN = ca.MX.sym("x_ctrl", nx), ca.MX.sym("u_nmpc", n)
    T = ca.MX.sym("T", _width(li), K)
    PT, PN, PC, H = (ca.MX.sym("p_truth", npl), ca.MX.sym("p_nom", npl),
                     ca.MX.sym("p_ctrl", npc), ca.MX.sym("h"))
    xs, xcs = ca.SX.sym("xc", nx), ca.SX.sym("un", n)
    pns = ca.SX.sym("pn", npl)
    wdes_fn = ca.Function("spinid_w_des", [xs, xcs, pns], [desired_rate_expr(xs, xcs, pns, n)])
    W = wdes_fn(XC, UN, PN)
    cols = []
    xk, fk = X, FS
    for j in range(K):
        xk, fk, yj = tick(xk, fk, UN, W, T[:, j], PT, PC, H)
        cols.append(yj)
    return ca.Function(BLOCK_NAME, [X, FS, XC, UN, T, PT, PN, PC, H],
                       [xk, fk, W, ca.horzcat(*cols)])


COMPILER_FLAGS = ("-O2", "-shared", "-fPIC")


def _block_source(n: int, K: int, S: int) -> str:
    """C source of :func:`build_block`."""
    fn = build_block(n, K, S)
    with tempfile.TemporaryDirectory() as tmp:
        cwd = os.getcwd()
        try:
            os.chdir(tmp)
            fn.generate(f"{BLOCK_NAME}.c", {"with_header": False})
        finally:
            os.chdir(cwd)
        return (Path(tmp) / f"{BLOCK_NAME}.c").read_text()


@functools.lru_cache(maxsize=8)
def compiled_block(n: int, K: int, S: int, compiled: bool = True) -> ca.Function:
    """The block of :func:`build_block`, compiled C through the simulator's library cache
    (:mod:`spinid.sim.compile_cache`, found by its recipe without building the graph; cached
    per process and on disk); the casadi Function itself when ``compiled`` is False or, with
    a warning, when no compiler works."""
    if not compiled:
        return build_block(n, K, S)
    cc = compiler()
    if cc is None:
        warnings.warn("no C compiler found (set CC): the simulator's inner loop runs in "
                      "casadi's virtual machine (same numbers, about 5x slower)", stacklevel=3)
        return build_block(n, K, S)
    try:
        library = recipe_library(BLOCK_NAME, (str(n), str(K), str(S)),
                                 lambda: _block_source(n, K, S), cc, COMPILER_FLAGS,
                                 extra_key=(ca.__version__,), symbols=(BLOCK_NAME,))
        return ca.external(BLOCK_NAME, str(library))
    except (OSError, RuntimeError, subprocess.CalledProcessError) as exc:
        warnings.warn(f"compiling the simulator's inner loop with {cc} failed "
                      f"({compiler_failure(exc)}); using "
                      "casadi's virtual machine", stacklevel=3)
        return build_block(n, K, S)


class InnerLoop:
    """Zero-copy caller of the block: bind the run's arrays once, then :meth:`advance`.

    Parameters
    ----------
    n, rates : rotor count and schedule.
    p_truth, p_nominal, p_ctrl : packed parameter vectors.
    tick_inputs : (n_ticks, n_in) C-contiguous array, the whole run's per-tick inputs.
    tick_outputs : (n_ticks, n_out) C-contiguous array the block writes into.
    compiled : use the compiled library (default) or casadi's virtual machine.
    ticks_per_call : inner-loop ticks per :meth:`advance` (default: one NMPC period); 1 lets
        the runner change the command between ticks (a command delay off the NMPC grid).
    """

    def __init__(self, n: int, rates: LoopRates, p_truth: np.ndarray, p_nominal: np.ndarray,
                 p_ctrl: np.ndarray, tick_inputs: np.ndarray, tick_outputs: np.ndarray, *,
                 compiled: bool = True, ticks_per_call: int | None = None) -> None:
        self.n, self.K = n, ticks_per_call or rates.indi_per_nmpc
        fn = compiled_block(n, self.K, rates.plant_per_indi, compiled)
        self._fn = fn
        self._buf, self._eval = fn.buffer()
        nx, nf = state.state_size(n), n_filter_states(n)
        self.x = np.zeros(nx)
        self.fs = np.zeros(nf)
        self.x_ctrl = np.zeros(nx)
        self.u_nmpc = np.zeros(n)
        self._x_out, self._fs_out = np.zeros(nx), np.zeros(nf)
        self.w_dot_des = np.zeros(3)
        self._const = [np.ascontiguousarray(p, dtype=float) for p in
                       (p_truth, p_nominal, p_ctrl, [1.0 / rates.plant_hz])]
        self._tin, self._tout = tick_inputs, tick_outputs
        for i, arr in enumerate((self.x, self.fs, self.x_ctrl, self.u_nmpc)):
            self._buf.set_arg(i, memoryview(arr))
        for i, arr in enumerate(self._const, start=5):
            self._buf.set_arg(i, memoryview(arr))
        for i, arr in enumerate((self._x_out, self._fs_out, self.w_dot_des)):
            self._buf.set_res(i, memoryview(arr))

    def advance(self, k: int) -> None:
        """Run call ``k`` (ticks ``k K .. k K + K - 1``; an NMPC period by default) from
        :attr:`x` and :attr:`fs` with the command in :attr:`u_nmpc` computed from
        :attr:`x_ctrl`; updates both."""
        K = self.K
        self._buf.set_arg(4, memoryview(self._tin[k * K:(k + 1) * K]))
        self._buf.set_res(3, memoryview(self._tout[k * K:(k + 1) * K]))
        self._eval()
        self.x[:] = self._x_out
        self.fs[:] = self._fs_out
