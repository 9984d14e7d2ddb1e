"""The NMPC's prediction model and condensed Gauss-Newton QP, generated as C by casadi.

One compiled call builds the whole condensed QP of a real-time iteration (paper Sec. V-A):

1. roll the nominal model out from the current state along the warm-start inputs ``U_bar``,
   keeping each interval's exact Jacobians ``A_k = dPhi/dx``, ``B_k = dPhi/du``;
2. evaluate the flatness references at every node (:mod:`spinid.sim.flatness`);
3. Gauss-Newton stage terms ``Q_k = C_k^T W C_k``, ``q_k = C_k^T W y_k`` of the error
   vector ``y`` (``C_k = dy/dx``);
4. condense: backward recursion ``P_k = Q_k + A_k^T P_{k+1} A_k``, ``lambda_k = q_k +
   A_k^T lambda_{k+1}``, giving ``H_ii = B_i^T P_{i+1} B_i + R_u``, ``g_i = B_i^T
   lambda_{i+1} + R_u (u_bar_i - u_ref_i)`` and, for ``i > j``, ``H_ij = (P_{i+1} B_i)^T
   A_i ... A_{j+1} B_j``.

The result is the QP ``min 1/2 du^T H du + g^T du`` over the input correction ``du``; the
input weight makes ``H`` positive definite (the state-space Gauss-Newton Hessian is singular
along yaw and ``|q|``, the condensed one is not).

Prediction model: :func:`spinid.model.rhs.rigid_body_rates` (eqs. 5-8, state layout
:mod:`spinid.model.state`) with the nominal coefficients
(:func:`spinid.sim.flatness.model_terms`; ``tau_ip`` in full when the airframe gives ``k_t``
and ``I_r``, zero otherwise). Rotor lag ``tau_m`` is
shorter than the node spacing, so inside each interval eq. (11) is solved exactly
(:func:`spinid.model.rhs.motor_lag_response`) and the rigid body integrated by ``substeps``
RK4 steps that read ``f`` and ``f_dot`` from that solution at their stage times; the
quaternion is renormalised after every sub-step.

All model coefficients and weights are a runtime parameter vector
(:func:`pack_parameters`), so one compiled library serves every airframe with the same rotor
count, horizon and sub-step count. The C is compiled with ``gcc -O2 -march=native`` (plain
``-O2`` if the compiler refuses) into the simulator's one library cache
(:mod:`spinid.sim.compile_cache`: keyed by code, compiler, flags and, for native builds, the
CPU; validated on every load, rebuilt when broken; concurrent processes compile it once),
found there by its recipe (sizes, casadi version, the generating sources' digest), so a
cached start-up neither builds the casadi graph nor generates C: the evaluators read their
argument shapes from the library itself. Without a working C compiler casadi evaluates the
same functions in its virtual machine, with a warning.
"""

from __future__ import annotations

import ctypes
import functools
import subprocess
import warnings
from dataclasses import dataclass

import casadi as ca
import numpy as np

from spinid.model import state as S
from spinid.model.airframe import Airframe
from spinid.model.allocation import GRAVITY_MPS2, allocation_matrix, thrust_roll_pitch_inverse
from spinid.model.rhs import motor_lag_response, rigid_body_rates, rotmat, rotor_speeds
from spinid.model.state import state_size
from spinid.sim.compile_cache import NATIVE_FLAG, compiler, compiler_failure, recipe_library
from spinid.sim.flatness import model_terms, node_reference, node_references, thrust_axis

COMPILER_FLAGS = ("-O2", "-shared", "-fPIC")   # + NATIVE_FLAG tried first (FMA etc., ~35 %
                                               # faster); dropped if unsupported
QP_NAME = "spinid_nmpc_qp"
ROLLOUT_NAME = "spinid_nmpc_rollout"


def error_size(n_rotors: int) -> int:
    """Length of ``z = [y, df]``: position 3, tilt 2, velocity 3, ``omega_xy`` 2, thrusts N."""
    return 10 + n_rotors


def parameter_blocks(n_rotors: int) -> tuple[tuple[str, int, int], ...]:
    """Names and (rows, cols) of the blocks of the runtime parameter vector, in order."""
    nz = error_size(n_rotors)
    return (
        ("dt_s", 1, 1), ("mass_kg", 1, 1), ("gravity_mps2", 1, 1),
        ("motor_time_constant_s", 1, 1), ("inertia", 3, 3), ("inertia_inv", 3, 3),
        ("drag_over_mass", 3, 3), ("residual_bias", 3, 1), ("residual_velocity", 3, 3),
        ("residual_rate", 3, 3), ("allocation", 4, n_rotors), ("spin_directions", n_rotors, 1),
        ("rotor_inertia", 1, 1), ("thrust_coefficient", 1, 1),
        ("m_fxy_pinv", n_rotors, 3), ("w_stage", nz, 1), ("w_terminal", nz, 1),
        ("r_u", n_rotors, 1),
    )


def parameter_size(n_rotors: int) -> int:
    """Length of the runtime parameter vector."""
    return sum(r * c for _, r, c in parameter_blocks(n_rotors))


def unpack_parameters(params, n_rotors: int) -> dict:
    """Split a casadi parameter vector into named matrices (column-major blocks)."""
    out, offset = {}, 0
    for name, rows, cols in parameter_blocks(n_rotors):
        block = params[offset:offset + rows * cols]
        out[name] = block if cols == 1 else ca.reshape(block, rows, cols)
        offset += rows * cols
    return out


def pack_parameters(airframe: Airframe, dt_s: float, stage_weights: np.ndarray,
                    terminal_weights: np.ndarray, input_weights: np.ndarray,
                    gravity: float = GRAVITY_MPS2) -> np.ndarray:
    """Runtime parameter vector from the nominal airframe (aero zeros where unknown).

    Parameters
    ----------
    airframe : Airframe
        Nominal airframe; ``aero`` entries that are ``None`` count as zero.
    dt_s : float
        Shooting-interval length [s].
    stage_weights, terminal_weights : (10 + N_rotors,) arrays
        Diagonals of ``Q`` and ``Q_N`` in the order of ``z`` (p, tilt, v, omega_xy, f).
    input_weights : (N_rotors,) array
        Diagonal of ``R_u``.
    """
    n = airframe.n_rotors
    bias, vel, rate = airframe.aero.residual_or_zero()
    have_rotor_inertia = (airframe.rotor_inertia_kg_m2 is not None
                          and airframe.thrust_coefficient_n_s2 is not None)
    values = {
        "dt_s": dt_s, "mass_kg": airframe.mass_kg, "gravity_mps2": gravity,
        "motor_time_constant_s": airframe.motor_time_constant_s,
        "inertia": airframe.inertia_kg_m2, "inertia_inv": np.linalg.inv(airframe.inertia_kg_m2),
        "drag_over_mass": airframe.aero.drag_or_zero(), "residual_bias": bias,
        "residual_velocity": vel, "residual_rate": rate,
        "allocation": allocation_matrix(airframe),
        "spin_directions": airframe.rotor_spin_directions,
        "rotor_inertia": airframe.rotor_inertia_kg_m2 if have_rotor_inertia else 0.0,
        "thrust_coefficient": airframe.thrust_coefficient_n_s2 if have_rotor_inertia else 1.0,
        "m_fxy_pinv": thrust_roll_pitch_inverse(airframe),
        "w_stage": stage_weights, "w_terminal": terminal_weights, "r_u": input_weights,
    }
    parts = []
    for name, rows, cols in parameter_blocks(n):
        arr = np.asarray(values[name], dtype=float)
        if arr.size != rows * cols:
            raise ValueError(f"parameter block {name}: expected {rows * cols} values, got "
                             f"{arr.size}")
        parts.append(arr.reshape(rows, cols).ravel(order="F"))
    return np.concatenate(parts)


# --------------------------------------------------------------------------- the model


def interval_map(x, u, prm, substeps: int):
    """Transition ``Phi(x, u)`` over one shooting interval: eq. (11) solved exactly for the
    held command, the rigid body of :func:`spinid.model.rhs.rigid_body_rates` by RK4
    sub-steps reading ``f``, ``f_dot`` from that solution at their stage times."""
    terms = model_terms(prm)
    f0 = x[S.F(u.shape[0])]
    h = prm["dt_s"] / substeps
    lags = [motor_lag_response(f0, u, k * h / 2, terms.tau_m_s) for k in range(2 * substeps + 1)]
    xr = x[S.RIGID]

    def rates(xx, f, f_dot):
        return rigid_body_rates(xx, f, *rotor_speeds(f, f_dot, terms), terms)[0]

    for i in range(substeps):
        (fa, da), (fb, db), (fc, dc) = lags[2 * i], lags[2 * i + 1], lags[2 * i + 2]
        k1 = rates(xr, fa, da)
        k2 = rates(xr + h / 2 * k1, fb, db)
        k3 = rates(xr + h / 2 * k2, fb, db)
        k4 = rates(xr + h * k3, fc, dc)
        xr = xr + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        xr = ca.vertcat(xr[S.P], xr[S.Q] / ca.norm_2(xr[S.Q]), xr[S.Q.stop:S.N_RIGID])
    return ca.vertcat(xr, lags[-1][0])


def stage_error(x, ref):
    """``z = [p - p_ref, (R e3 x b3_ref)_xy, v - v_ref, omega_xy - omega_xy_ref, f - f_ref]``.

    ``ref`` holds the rows of :func:`spinid.sim.flatness.node_references`.
    """
    thrust_axis = rotmat(x[S.Q])[:, 2]
    return ca.vertcat(x[S.P] - ref[0:3], ca.cross(thrust_axis, ref[3:6])[0:2],
                      x[S.V] - ref[6:9], x[S.W][0:2] - ref[9:11], x[S.N_RIGID:] - ref[11:])


# --------------------------------------------------------------------------- casadi functions


@dataclass(frozen=True)
class QPFunctions:
    """The casadi Functions of one problem size (rotor count, horizon, sub-steps).

    ``qp(x0, U_bar, p_ref, v_ref, a_ref, params) -> (H, g, X_bar, U_ref)`` and
    ``rollout(x0, U, params) -> X``; matrices are casadi ``(rows, cols)``, i.e. ``U_bar``
    is ``(N_rotors, N)`` and the references ``(3, N+1)``.
    """

    qp: ca.Function
    rollout: ca.Function
    n_rotors: int
    horizon: int
    substeps: int


@functools.lru_cache(maxsize=8)
def build_functions(n_rotors: int, horizon: int, substeps: int) -> QPFunctions:
    """Build the casadi graph of the condensed-QP builder and the rollout."""
    nx, nu, nz = state_size(n_rotors), n_rotors, error_size(n_rotors)
    n_par = parameter_size(n_rotors)
    x, u, par = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("p", n_par)
    prm = unpack_parameters(par, nu)
    x_next = interval_map(x, u, prm, substeps)
    jac_a, jac_b = ca.jacobian(x_next, x), ca.jacobian(x_next, u)
    f_int = ca.Function("interval", [x, u, par], [x_next, jac_a, jac_b])
    f_next = ca.Function("interval_next", [x, u, par], [x_next])

    lower = ca.Sparsity.lower(nx)
    ref, wts = ca.SX.sym("ref", nz + 1), ca.SX.sym("w", nz)
    err = stage_error(x, ref)
    jac_c = ca.jacobian(err, x)
    weighted_c = ca.mtimes(ca.diag(wts), jac_c)
    f_cost = ca.Function("stage_cost", [x, ref, wts], [
        ca.project(ca.tril(ca.mtimes(jac_c.T, weighted_c)), lower),
        ca.densify(ca.mtimes(weighted_c.T, err))])

    p_low, q_low = ca.SX.sym("P", lower), ca.SX.sym("Q", lower)
    lam, q_vec = ca.SX.sym("lam", nx), ca.SX.sym("q", nx)
    a_sym, b_sym = ca.SX.sym("A", jac_a.sparsity()), ca.SX.sym("B", jac_b.sparsity())
    u_bar, u_ref, r_u = ca.SX.sym("ubar", nu), ca.SX.sym("uref", nu), ca.SX.sym("r", nu)
    p_full = ca.tril2symm(p_low)
    pb = ca.mtimes(p_full, b_sym)
    f_back_u = ca.Function("backward_u", [p_low, lam, b_sym, u_bar, u_ref, r_u], [
        ca.densify(pb), ca.densify(ca.mtimes(b_sym.T, pb) + ca.diag(r_u)),
        ca.densify(ca.mtimes(b_sym.T, lam) + r_u * (u_bar - u_ref))])
    f_back_x = ca.Function("backward_x", [p_low, lam, a_sym, q_low, q_vec], [
        ca.project(ca.tril(ca.tril2symm(q_low) + ca.mtimes(a_sym.T, ca.mtimes(p_full, a_sym))),
                   lower),
        ca.densify(q_vec + ca.mtimes(a_sym.T, lam))])

    g_sym, pb_sym = ca.SX.sym("G", nx, nu), ca.SX.sym("PB", nx, nu)
    g_next = ca.mtimes(a_sym, g_sym)
    f_pair = ca.Function("pair", [g_sym, a_sym, pb_sym], [
        ca.densify(g_next), ca.densify(ca.mtimes(pb_sym.T, g_next))])

    n_nodes = horizon + 1
    vec3 = [ca.SX.sym(name, 3) for name in ("a", "v", "p")]
    quat, axes, span, spin = ca.SX.sym("q", 4), ca.SX.sym("axes", 4, 3), ca.SX.sym("span"), \
        ca.SX.sym("omega_z")
    f_axis = ca.Function("thrust_axis", [vec3[0], vec3[1], quat, par],
                         [thrust_axis(vec3[0], vec3[1], quat, prm)])
    f_node = ca.Function("node_reference", [x, vec3[2], vec3[1], axes, span, spin, par], [
        node_reference(x, vec3[2], vec3[1], axes[:, 0], axes[:, 1], axes[:, 2], span, spin,
                       prm)])

    # ---- the MX composition: rollout, references, costs, condensing
    x0, ubar = ca.MX.sym("x0", nx), ca.MX.sym("U_bar", nu, horizon)
    p_ref, v_ref, a_ref = (ca.MX.sym(name, 3, n_nodes) for name in ("p_ref", "v_ref", "a_ref"))
    par_mx = ca.MX.sym("params", n_par)
    offsets = _block_offsets(nu)
    w_stage, w_term, r_mx = (par_mx[offsets[k][0]:offsets[k][1]]
                             for k in ("w_stage", "w_terminal", "r_u"))
    xs, a_list, b_list = [x0], [], []
    for k in range(horizon):
        xn, ak, bk = f_int(xs[k], ubar[:, k], par_mx)
        xs.append(xn)
        a_list.append(ak)
        b_list.append(bk)
    x_traj = ca.horzcat(*xs)
    prm_mx = unpack_parameters(par_mx, nu)
    refs = node_references(
        x_traj, p_ref, v_ref, a_ref, x0[S.YAW_RATE], prm_mx["dt_s"], prm_mx,
        axis_fn=lambda a, v, q: f_axis(a, v, q, par_mx),
        node_fn=lambda st, p, v, ax, ax_lo, ax_hi, sp, om: f_node(
            st, p, v, ca.horzcat(ax, ax_lo, ax_hi), sp, om, par_mx))
    u_refs = refs[11:, :horizon]
    q_mats, q_vecs = [None], [None]
    for k in range(1, n_nodes):
        qm, qv = f_cost(xs[k], refs[:, k], w_term if k == horizon else w_stage)
        q_mats.append(qm)
        q_vecs.append(qv)
    p_k, lam_k = q_mats[horizon], q_vecs[horizon]
    pb_list, blocks, grads = [None] * horizon, {}, [None] * horizon
    for i in range(horizon - 1, -1, -1):
        pb_list[i], blocks[i, i], grads[i] = f_back_u(p_k, lam_k, b_list[i], ubar[:, i],
                                                      u_refs[:, i], r_mx)
        if i > 0:
            p_k, lam_k = f_back_x(p_k, lam_k, a_list[i], q_mats[i], q_vecs[i])
    for j in range(horizon - 1):
        g_mat = ca.densify(b_list[j])
        for i in range(j + 1, horizon):
            g_mat, blocks[i, j] = f_pair(g_mat, a_list[i], pb_list[i])
    hess = ca.blockcat([[blocks[i, j] if i >= j else blocks[j, i].T for j in range(horizon)]
                        for i in range(horizon)])
    qp = ca.Function(QP_NAME, [x0, ubar, p_ref, v_ref, a_ref, par_mx],
                     [hess, ca.vertcat(*grads), x_traj, u_refs],
                     ["x0", "U_bar", "p_ref", "v_ref", "a_ref", "params"],
                     ["H", "g", "X_bar", "U_ref"])

    u_mx = ca.MX.sym("U", nu, horizon)
    xr = [x0]
    for k in range(horizon):
        xr.append(f_next(xr[k], u_mx[:, k], par_mx))
    rollout = ca.Function(ROLLOUT_NAME, [x0, u_mx, par_mx], [ca.horzcat(*xr)],
                          ["x0", "U", "params"], ["X"])
    return QPFunctions(qp=qp, rollout=rollout, n_rotors=nu, horizon=horizon,
                       substeps=substeps)


def _block_offsets(n_rotors: int) -> dict[str, tuple[int, int]]:
    out, offset = {}, 0
    for name, rows, cols in parameter_blocks(n_rotors):
        out[name] = (offset, offset + rows * cols)
        offset += rows * cols
    return out


@functools.lru_cache(maxsize=8)
def reference_function(n_nodes: int, n_rotors: int) -> ca.Function:
    """Numeric Function ``(X (13 + N_rotors, n), p_ref, v_ref, a_ref (3, n), params) -> refs``.

    The flatness references of :func:`spinid.sim.flatness.node_references` with the spin rate
    taken from the first column's yaw rate (rows ``[p_ref, b3_ref, v_ref, omega_xy_ref, f_ref]``).
    """
    xs = ca.SX.sym("X", state_size(n_rotors), n_nodes)
    refs = [ca.SX.sym(name, 3, n_nodes) for name in ("pr", "vr", "ar")]
    par = ca.SX.sym("p", parameter_size(n_rotors))
    prm = unpack_parameters(par, n_rotors)
    out = node_references(xs, *refs, xs[S.YAW_RATE, 0], prm["dt_s"], prm)
    return ca.Function("flat_refs", [xs, *refs, par], [out])


# --------------------------------------------------------------------------- evaluation


def _buffer_shape(rows: int, cols: int) -> tuple[int, ...]:
    """numpy shape whose C order is casadi's dense column-major layout of ``rows x cols``."""
    return (rows,) if cols == 1 else (cols, rows)


class _Evaluator:
    """Persistent numpy input/output buffers of one casadi Function (dense, column-major).

    Write inputs with ``np.copyto(ev.inputs[i], value)``, call ``ev()``, read ``ev.outputs``.
    A casadi ``(rows, cols)`` matrix is stored as a numpy ``(cols, rows)`` array.
    """

    def __init__(self, in_sizes: list[tuple[int, int]], out_sizes: list[tuple[int, int]]):
        self.inputs = [np.zeros(_buffer_shape(*rc)) for rc in in_sizes]
        self.outputs = [np.zeros(_buffer_shape(*rc)) for rc in out_sizes]

    def __call__(self) -> None:
        raise NotImplementedError


class NativeEvaluator(_Evaluator):
    """Calls the gcc-compiled C function ``name`` through ctypes on the buffers, without
    copies; argument shapes are read from the library (casadi's ``<name>_sparsity_in``)."""

    def __init__(self, lib: ctypes.CDLL, name: str):
        super().__init__(*(_library_sizes(lib, name, side) for side in ("in", "out")))
        sizes = [ctypes.c_longlong() for _ in range(4)]
        getattr(lib, f"{name}_work")(*[ctypes.byref(s) for s in sizes])
        n_arg, n_res, n_iw, n_w = (int(s.value) for s in sizes)
        self._iw = np.zeros(max(n_iw, 1), dtype=np.int64)
        self._w = np.zeros(max(n_w, 1))
        self._arg = (ctypes.c_void_p * max(n_arg, 1))(*[b.ctypes.data for b in self.inputs])
        self._res = (ctypes.c_void_p * max(n_res, 1))(*[b.ctypes.data for b in self.outputs])
        self._fn = getattr(lib, name)
        self._fn.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_int]
        self._fn.restype = ctypes.c_int
        self._call_args = (ctypes.cast(self._arg, ctypes.c_void_p),
                           ctypes.cast(self._res, ctypes.c_void_p),
                           self._iw.ctypes.data, self._w.ctypes.data, 0)

    def __call__(self) -> None:
        if self._fn(*self._call_args) != 0:
            raise RuntimeError("compiled NMPC function reported an evaluation error")


def _library_sizes(lib: ctypes.CDLL, name: str, side: str) -> list[tuple[int, int]]:
    """``(rows, cols)`` of each input (``side="in"``) or output of a generated function.

    casadi's compressed sparsity is ``[rows, cols, 1]`` for a dense matrix, else ``[rows,
    cols, colind..., row...]`` (``colind[0] = 0``); the buffers need dense arguments.
    """
    count = getattr(lib, f"{name}_n_{side}")
    count.restype = ctypes.c_longlong
    pattern = getattr(lib, f"{name}_sparsity_{side}")
    pattern.restype, pattern.argtypes = ctypes.POINTER(ctypes.c_longlong), [ctypes.c_longlong]
    sizes = []
    for i in range(count()):
        sp = pattern(i)
        if sp[2] != 1:
            raise RuntimeError(f"{name}: argument {side} {i} is not dense")
        sizes.append((int(sp[0]), int(sp[1])))
    return sizes


class InMemoryEvaluator(_Evaluator):
    """Evaluates the casadi Function in memory (the no-compiler fallback and the baseline)."""

    def __init__(self, fn: ca.Function):
        super().__init__([fn.size_in(i) for i in range(fn.n_in())],
                         [fn.size_out(i) for i in range(fn.n_out())])
        self._fn = fn

    def __call__(self) -> None:
        args = [b if b.ndim == 1 else b.T for b in self.inputs]
        for buf, val in zip(self.outputs, self._fn(*args) if self._fn.n_out() > 1
                            else [self._fn(*args)], strict=True):
            arr = np.asarray(val)
            np.copyto(buf, arr.ravel() if buf.ndim == 1 else arr.T)


@functools.lru_cache(maxsize=8)
def _load_library(n_rotors: int, horizon: int, substeps: int) -> ctypes.CDLL | None:
    """Load the C library of the QP builder and rollout (found in the library cache by its
    recipe; generated and compiled once per code hash); None if impossible."""
    cc = compiler()
    if cc is None:
        warnings.warn("no C compiler found (set CC); the NMPC evaluates its QP in casadi's "
                      "virtual machine, roughly an order of magnitude slower", stacklevel=3)
        return None

    @functools.lru_cache(maxsize=1)
    def code() -> str:
        fns = build_functions(n_rotors, horizon, substeps)
        gen = ca.CodeGenerator("spinid_nmpc.c", {"with_header": False, "verbose": False,
                                                 "casadi_int": "long long int"})
        gen.add(fns.qp)
        gen.add(fns.rollout)
        return gen.dump()

    recipe = (QP_NAME, ROLLOUT_NAME, str(n_rotors), str(horizon), str(substeps),
              ca.__version__)
    failure = ""
    for flags in ((*COMPILER_FLAGS, NATIVE_FLAG), COMPILER_FLAGS):
        try:
            return ctypes.CDLL(str(recipe_library("nmpc", recipe, code, cc, flags,
                                                  symbols=(QP_NAME, ROLLOUT_NAME))))
        except (OSError, subprocess.CalledProcessError) as exc:
            failure = compiler_failure(exc)
    warnings.warn(f"compiling the NMPC QP builder with {cc} failed ({failure}); falling back "
                  "to casadi's in-memory evaluation", stacklevel=3)
    return None


def evaluators(n_rotors: int, horizon: int, substeps: int, *, compiled: bool = True
               ) -> tuple[_Evaluator, _Evaluator]:
    """Fresh ``(qp, rollout)`` evaluators: compiled C if possible (and asked), else in-memory."""
    lib = _load_library(n_rotors, horizon, substeps) if compiled else None
    if lib is None:
        fns = build_functions(n_rotors, horizon, substeps)
        return InMemoryEvaluator(fns.qp), InMemoryEvaluator(fns.rollout)
    return NativeEvaluator(lib, QP_NAME), NativeEvaluator(lib, ROLLOUT_NAME)
