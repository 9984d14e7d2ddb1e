"""Differential-flatness references for the NMPC (paper Sec. V-A), written once in casadi.

Given the reference position, velocity and acceleration of the trajectory at the shooting
nodes, the NMPC needs the reference thrust axis ``b3_ref``, the roll/pitch body rates
``omega_xy_ref`` and the rotor thrusts ``f_ref`` (= ``u_ref`` in steady state) that realise
them. All functions build casadi expressions (``SX`` or ``MX``), so the same equations are
evaluated inside the compiled QP builder (:mod:`spinid.sim.nmpc_codegen`) and numerically
through :func:`spinid.sim.nmpc_codegen.reference_function`.

The equations (eqs. (5) and (7) are the model's own functions of :mod:`spinid.model.rhs`
evaluated backwards, not restated here):

* thrust vector, eq. (5) solved for the thrust with the nominal drag:
  ``F R e3 / m = a_ref + g e3 + R (D/m) R^T v_ref``, so ``b3_ref`` is its direction and
  ``F_ref = m |.|``; ``R`` is the attitude of the linearisation trajectory at that node
  (drag is anisotropic in B);
* body rates from the motion of the thrust axis: ``omega_W,perp = b3 x b3_dot`` with
  ``b3_dot`` by finite differences over the nodes (the flat output's jerk), expressed in the
  reference attitude ``R_ref = [x_ref, y_ref, b3_ref]`` that keeps the heading of ``R``;
  the yaw rate is not a reference (yaw is left to the passive spin) but the measured spin
  rate ``omega_z`` enters the moments below;
* roll/pitch moment that holds ``omega_dot = 0`` in eq. (7) at ``omega_ref = [omega_xy_ref,
  omega_z]``: ``tau_xy = -[net_moment(tau = 0)]_xy = [tau_aero + omega x J omega -
  tau_ip,gyro]_xy`` with ``tau_aero`` of eq. (8) at the reference body velocity
  ``R_ref^T v_ref`` and ``tau_ip,gyro = -omega x h_r`` (the spin-up part of ``tau_ip`` acts
  on yaw only);
* rotor thrusts from the allocation, ``f_ref = M_Fxy^-1 [F_ref; tau_xy]`` (eq. 1 rows F,
  tau_x, tau_y; the pseudo-inverse for more than three rotors).
"""

from __future__ import annotations

import casadi as ca

from spinid.model import state as S
from spinid.model.backend import CASADI as XP
from spinid.model.rhs import (
    ModelTerms,
    aero_residual,
    net_moment,
    rotmat,
    rotor_inertia_moment,
    rotor_speed_from_thrust,
    specific_force,
)


def model_terms(prm: dict) -> ModelTerms:
    """The nominal model coefficients among the NMPC's runtime parameters
    (:func:`spinid.sim.nmpc_codegen.parameter_blocks`)."""
    return ModelTerms(
        mass_kg=prm["mass_kg"], inertia=prm["inertia"], inertia_inv=prm["inertia_inv"],
        allocation=prm["allocation"], spin_directions=prm["spin_directions"],
        k_t=prm["thrust_coefficient"], rotor_inertia=prm["rotor_inertia"],
        tau_m_s=prm["motor_time_constant_s"], drag_over_mass=prm["drag_over_mass"],
        c=prm["residual_bias"], A_v=prm["residual_velocity"], B_omega=prm["residual_rate"],
        gravity=prm["gravity_mps2"])


def thrust_vector(acc_ref, vel_ref, rot, terms: ModelTerms):
    """Mass-specific thrust vector ``F R e3 / m = a + g e3 + R (D/m) R^T v`` [m/s^2]: eq. (5)
    solved for the thrust, the drag term being the model's
    :func:`~spinid.model.rhs.specific_force` at zero thrust (``-(D/m) v_B``)."""
    drag_b = specific_force(0.0, XP.rotate_t(rot, vel_ref), terms, XP)
    return acc_ref + terms.gravity * XP.e3 - XP.rotate(rot, drag_b)


def reference_attitude(b3, rot):
    """``R_ref = [x_ref, y_ref, b3]``: the thrust axis ``b3`` with the heading of ``R``.

    ``y_ref = b3 x x_B / |.|``, ``x_ref = y_ref x b3`` (yaw is not a reference; it is taken
    from the attitude ``R`` of the linearisation trajectory).
    """
    y_axis = ca.cross(b3, rot[:, 0])
    y_axis = y_axis / ca.norm_2(y_axis)
    return ca.horzcat(ca.cross(y_axis, b3), y_axis, b3)


def body_rate_xy(b3_prev, b3_next, span_s, b3, ref_rotmat):
    """Roll/pitch body rates ``(R_ref^T (b3 x b3_dot))_xy`` [rad/s], ``b3_dot`` by finite
    difference over the nodes."""
    b3_dot = (b3_next - b3_prev) / span_s
    return XP.rotate_t(ref_rotmat, ca.cross(b3, b3_dot))[0:2]


def roll_pitch_moment(omega, v_body, thrusts_n, terms: ModelTerms):
    """Rotor moment ``tau_xy`` [N m] that gives ``omega_dot = 0`` in eq. (7) at ``omega``:
    minus the model's :func:`~spinid.model.rhs.net_moment` without rotor moment, with
    ``tau_aero`` of eq. (8) and the gyroscopic ``tau_ip`` of the thrusts' rotor speeds (no
    spin-up); only the x, y rows are returned.
    """
    speeds = rotor_speed_from_thrust(thrusts_n, terms.k_t, ca)
    tau_ip = rotor_inertia_moment(omega, speeds, ca.DM.zeros(speeds.shape), terms, XP)
    return -net_moment(omega, 0.0, tau_ip, aero_residual(v_body, omega, terms), terms, XP)[0:2]


def thrust_axis(acc_ref, vel_ref, q, prm):
    """Reference thrust axis ``b3_ref`` and collective thrust ``F_ref`` [N] at one node.

    ``q`` is the node's attitude on the linearisation trajectory (for the body-frame drag).
    Returns the 4-vector ``[b3_ref, F_ref]``.
    """
    terms = model_terms(prm)
    vec = thrust_vector(acc_ref, vel_ref, rotmat(q), terms)
    norm = ca.norm_2(vec)
    return ca.vertcat(vec / norm, terms.mass_kg * norm)


def node_reference(state, p_ref, v_ref, axis, axis_prev, axis_next, span_s, omega_z, prm):
    """Reference column ``[p_ref, b3_ref, v_ref, omega_xy_ref, f_ref]`` at one node.

    Parameters
    ----------
    state : (13 + N_rotors,) casadi vector
        The node's state on the linearisation trajectory (attitude and rotor thrusts).
    p_ref, v_ref : (3,) casadi vectors
        Reference position [m] and velocity [m/s] in W.
    axis, axis_prev, axis_next : (4,) casadi vectors
        :func:`thrust_axis` at this node and its neighbours (for ``b3_dot``).
    span_s : casadi scalar
        Time between the neighbours [s].
    omega_z : casadi scalar
        Measured spin rate [rad/s].
    prm : dict
        Nominal model terms (keys of :func:`spinid.sim.nmpc_codegen.parameter_blocks`).
    """
    b3 = axis[0:3]
    ref_rot = reference_attitude(b3, rotmat(state[S.Q]))
    omega_xy = body_rate_xy(axis_prev[0:3], axis_next[0:3], span_s, b3, ref_rot)
    omega = ca.vertcat(omega_xy, omega_z)
    tau_xy = roll_pitch_moment(omega, ca.mtimes(ref_rot.T, v_ref), state[S.N_RIGID:],
                               model_terms(prm))
    f_ref = ca.mtimes(prm["m_fxy_pinv"], ca.vertcat(axis[3], tau_xy))
    return ca.vertcat(p_ref, b3, v_ref, omega_xy, f_ref)


def node_references(states, p_ref, v_ref, a_ref, omega_z, dt_s, prm, *, axis_fn=None,
                    node_fn=None):
    """References at all ``N+1`` nodes as a ``(11 + N_rotors, N+1)`` casadi matrix.

    Parameters
    ----------
    states : (13 + N_rotors, N+1) casadi matrix
        Linearisation trajectory ``[p, q, v, omega, f]``.
    p_ref, v_ref, a_ref : (3, N+1) casadi matrices
        Reference position [m], velocity [m/s], acceleration [m/s^2] in W.
    omega_z : casadi scalar
        Measured spin rate [rad/s] used for every node.
    dt_s : casadi scalar
        Node spacing [s].
    prm : dict
        Nominal model terms; unused when both functions below are given.
    axis_fn, node_fn : callables, optional
        Stand-ins for :func:`thrust_axis` / :func:`node_reference` without the ``prm``
        argument (e.g. casadi Functions, so a compiled graph calls one per-node routine).

    Returns
    -------
    Rows ``[p_ref (3), b3_ref (3), v_ref (3), omega_xy_ref (2), f_ref (N_rotors)]``.
    """
    if axis_fn is None:
        def axis_fn(a, v, q):
            return thrust_axis(a, v, q, prm)
    if node_fn is None:
        def node_fn(*args):
            return node_reference(*args, prm)
    n_nodes = states.shape[1]
    axes = [axis_fn(a_ref[:, k], v_ref[:, k], states[S.Q, k]) for k in range(n_nodes)]
    cols = []
    for k in range(n_nodes):
        lo, hi = max(k - 1, 0), min(k + 1, n_nodes - 1)
        cols.append(node_fn(states[:, k], p_ref[:, k], v_ref[:, k], axes[k], axes[lo],
                            axes[hi], (hi - lo) * dt_s, omega_z))
    return ca.horzcat(*cols)
