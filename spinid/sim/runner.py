"""Closed-loop scenarios: truth plant + sensors + NMPC + INDI, returned as a flight log would be.

:func:`run_scenario` is the entry point the alpha-sweep calls (a :class:`ScenarioSpec` is a
frozen, picklable dataclass, so it can be shipped to process pools or Dask workers).

Schedule (:class:`~spinid.sim.inner.LoopRates`, default NMPC 100 Hz, INDI/IMU/rotor speeds
500 Hz, plant RK4 1 kHz). At each NMPC tick ``t_k``:

1. odometry = truth at ``t_k - latency`` (attitude and body rate at ``t_k - attitude
   latency``) + estimator errors (:mod:`spinid.sim.sensors`);
   the controller state is ``[p, q, v, omega]`` of the odometry and the thrusts from the
   latest measured rotor speeds (nominal ``k_t``);
2. the NMPC gets the reference at ``t_k + i dt`` (``i = 0..N``) and returns ``u_NMPC``;
3. the compiled inner loop (:mod:`spinid.sim.inner`) runs the INDI ticks and the plant up to
   ``t_{k+1}`` with the disturbances of the spec.
"""

from __future__ import annotations

import functools
import math
from collections import deque
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

import numpy as np

from spinid.errors import SimulationError, SpinidError
from spinid.logs import schema
from spinid.model import state as S
from spinid.model.airframe import Airframe
from spinid.model.allocation import hover_thrusts, require_hoverable
from spinid.model.dynamics import body_point_kinematics
from spinid.model.rotations import (
    quat_multiply,
    rotate_body_to_world,
    rotate_world_to_body,
    slerp,
)
from spinid.model.state import hover_state, state_size
from spinid.model.yaw_damping import YawDampingLaw, calibrated_yaw_law
from spinid.sim import metrics as met
from spinid.sim.budget import check_flight
from spinid.sim.disturbances import disturbance_inputs, onset_s
from spinid.sim.indi import (
    IndiConfig,
    control_parameters,
    filter_coefficients,
    initial_filter_state,
)
from spinid.sim.inner import InnerLoop, LoopRates, tick_input_layout, tick_output_layout
from spinid.sim.models import nominal_airframe, passive_rate
from spinid.sim.nmpc import NMPC, NMPCConfig
from spinid.sim.noise import gauss_markov, named_stream
from spinid.sim.plant import model_parameters, truth_parameters
from spinid.sim.sensors import (
    SensorConfig,
    imu_errors,
    latency_ticks,
    odometry_errors,
    rotor_speed_errors,
)
from spinid.sim.trajectories import Passage, make_trajectory

if TYPE_CHECKING:
    import pandas as pd

#: a run stops early (``metrics["diverged"] = 1``) when the truth leaves the reference this far
DIVERGENCE_M = 20.0


class OuterLoop(Protocol):
    """What the runner needs from a tracking controller (the NMPC or a test stand-in)."""

    config: object          # with ``horizon`` (N) and ``dt_s``
    timing_ms: np.ndarray

    def step(self, x: np.ndarray, p_ref: np.ndarray, v_ref: np.ndarray,
             a_ref: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class ScenarioSpec:
    """One closed-loop flight.

    Attributes
    ----------
    airframe : the truth airframe (its ``aero`` is the truth's; see :mod:`spinid.sim.models`).
    trajectory : ``hover``, ``lemniscate``, ``gates`` or ``passage``.
    speed_mps, duration_s : reference speed; duration (``None``: the trajectory's default).
    seed : seeds every random draw (sensors, turbulence).
    nominal : the controller's airframe (``None``: :func:`~spinid.sim.models.nominal_airframe`).
    disturbances : :mod:`spinid.sim.disturbances` objects.
    use_indi : ``False`` sends the NMPC command straight to the rotors.
    yaw_law : truth yaw damping (``None``: the law calibrated on the paper's hover rates).
    initial_spin_radps : yaw rate at t = 0 (``None``: the passive rate of the law).
    initial_offset_m : start position minus the reference start [m, world].
    attitude_latency_s : latency of the odometry's attitude and body rate [s] (``None``: the
        sensors' ``odom_latency_s``, like position and velocity). A LiDAR-inertial EKF
        propagates attitude with the gyro at IMU rate, so its attitude can be far fresher than
        its scan-corrected position and velocity.
    rotor_thrust_noise : relative standard deviation of each rotor's thrust fluctuation at a
        given rotor speed (unsteady rotor aerodynamics, wake recirculation): the delivered
        thrust and drag torque are ``(1 + e_i(t))`` times the speed's, ``e_i`` first-order
        Gauss-Markov with correlation time ``rotor_thrust_noise_time_s``; the controller's
        thrust estimate from the measured speeds does not see it (0: none).
    imu_lever_arm_m : position of the estimator's IMU relative to the centre of mass [m,
        body FLU]. Unless ``lever_arm_compensated``, the odometry reports that point's
        position and velocity (:func:`~spinid.model.dynamics.body_point_kinematics`): while
        the body spins at ``Omega_z`` the estimate circles the centre with radius ``|r_xy|``
        and its velocity is off by ``Omega_z |r_xy|``.
    lever_arm_compensated : the estimator transforms its estimate to the centre of mass.
    command_delay_s : NMPC -> flight-controller command delay [s], a multiple of the
        inner-loop period: the flight controller's INDI receives (and logs) the command and
        the state it was computed from this much later, at the inner-loop tick it arrives
        (within an NMPC period when the delay is not a multiple of it); until the first
        arrives it holds hover thrust.
    estimator_errors : ``(mechanism, value)`` pairs of estimator-side mechanisms
        (:mod:`spinid.sim.mechanisms`): each one's :meth:`odometry_hook` is built once per run
        with its own named random stream and corrupts the controller's state at every NMPC
        tick (the loop's one estimator hook); the truth never sees them.
    motor_spin_down_ratio : the truth motors' spin-down time constant over their spin-up one
        (eq. 11; 1: symmetric, as the controller assumes).
    truth_rotor_aero : ``(name, coefficient)`` pairs of rotor-level terms the truth plant flies
        besides ``airframe.aero`` (:func:`spinid.sim.plant.rotor_aero_vector`: ``k_d, k_z,
        k_h, c_b, k_d_m, k_z_m, k_h_m, k_f, dk_t_i``), e.g. a model identified from real flights
        by ``spinid fit logs --regressors rotor-aero``; the controller does not know them.
    """

    airframe: Airframe
    trajectory: str = "lemniscate"
    speed_mps: float = 2.0
    duration_s: float | None = None
    seed: int = 0
    nominal: Airframe | None = None
    disturbances: tuple = ()
    use_indi: bool = True
    yaw_law: YawDampingLaw | None = None
    sensors: SensorConfig = field(default_factory=SensorConfig)
    rates: LoopRates = field(default_factory=LoopRates)
    indi: IndiConfig = field(default_factory=IndiConfig)
    initial_spin_radps: float | None = None
    initial_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    attitude_latency_s: float | None = None
    rotor_thrust_noise: float = 0.0
    rotor_thrust_noise_time_s: float = 0.2
    imu_lever_arm_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    lever_arm_compensated: bool = True
    command_delay_s: float = 0.0
    truth_rotor_aero: tuple[tuple[str, float], ...] = ()
    estimator_errors: tuple = ()
    motor_spin_down_ratio: float = 1.0

    def resolved_yaw_law(self) -> YawDampingLaw:
        """The truth's yaw damping law."""
        return self.yaw_law if self.yaw_law is not None else calibrated_yaw_law().law

    def resolved_nominal(self) -> Airframe:
        """The controller's airframe."""
        if self.nominal is not None:
            return self.nominal
        return nominal_airframe(self.airframe, self.resolved_yaw_law())


@dataclass
class SimResult:
    """A simulated flight.

    Attributes
    ----------
    table_columns : canonical flight table (:mod:`spinid.logs.schema`) as a log gives it, on
        the inner-loop time base, as columns (name -> array).
    truth_columns : true state, thrusts, rotor speeds, specific force, disturbances and the
        INDI's ``omega_dot_des`` per tick, as columns.
    metrics : :mod:`spinid.sim.metrics` values plus run facts.
    stream_columns : per-topic samples at their native rates (what :func:`write_log`
        writes), topic key -> columns.
    spec : the scenario.

    :attr:`table`, :attr:`truth` and :attr:`streams` are the same as DataFrames, built on
    first use (a simulation that only writes its log never imports pandas).
    """

    table_columns: dict[str, np.ndarray]
    truth_columns: dict[str, np.ndarray]
    metrics: dict[str, float]
    stream_columns: dict[str, dict[str, np.ndarray]]
    spec: ScenarioSpec

    @functools.cached_property
    def table(self) -> pd.DataFrame:
        """The canonical flight table."""
        import pandas as pd

        table = pd.DataFrame(self.table_columns)
        table.attrs["spinid"] = {"source": "spinid simulator", "trajectory": self.spec.trajectory}
        return table

    @functools.cached_property
    def truth(self) -> pd.DataFrame:
        """True state and inputs per inner-loop tick."""
        import pandas as pd

        return pd.DataFrame(self.truth_columns)

    @functools.cached_property
    def streams(self) -> dict[str, pd.DataFrame]:
        """Per-topic sample tables at their native rates."""
        import pandas as pd

        return {key: pd.DataFrame(cols) for key, cols in self.stream_columns.items()}


def default_controller(nominal: Airframe, rates: LoopRates) -> OuterLoop:
    """The paper's NMPC (:mod:`spinid.sim.nmpc`, Table I settings) on the nominal airframe,
    warm-started for the runner's control period."""
    return NMPC(nominal, NMPCConfig(control_period_s=1.0 / rates.nmpc_hz))


def _check(spec: ScenarioSpec) -> None:
    af = spec.airframe
    if af.thrust_coefficient_n_s2 is None:
        raise SpinidError(f"{af.source}: rotors.thrust_coefficient_n_s2 is needed to simulate "
                          "rotor speeds")
    spec.rates.validate()
    require_hoverable(af)
    if spec.seed < 0:
        raise SpinidError(f"seed must be >= 0 (got {spec.seed})")
    if not (spec.rotor_thrust_noise >= 0 and spec.rotor_thrust_noise_time_s > 0):
        raise SpinidError("rotor_thrust_noise must be >= 0 and rotor_thrust_noise_time_s > 0 "
                          f"(got {spec.rotor_thrust_noise}, {spec.rotor_thrust_noise_time_s})")
    command_delay_ticks(spec.command_delay_s, spec.rates.indi_hz)


#: the longest command delay the runner accepts [s] (the registry's bound is tighter)
MAX_COMMAND_DELAY_S = 1.0


def command_delay_ticks(delay_s: float, indi_hz: float) -> int:
    """A command delay [s] as a whole number of inner-loop ticks (error off that grid or
    beyond :data:`MAX_COMMAND_DELAY_S`)."""
    ticks = delay_s * indi_hz
    if not (math.isfinite(delay_s) and 0 <= delay_s <= MAX_COMMAND_DELAY_S
            and abs(ticks - round(ticks)) < 1e-6):
        raise SpinidError(f"command delay {delay_s} s must be a multiple of the inner-loop "
                          f"period {1e3 / indi_hz:g} ms in [0, {MAX_COMMAND_DELAY_S:g}] s")
    return int(round(ticks))


def run_scenario(spec: ScenarioSpec) -> SimResult:
    """Simulate ``spec`` with the NMPC + INDI stack (picklable entry point)."""
    _check(spec)
    return simulate(spec, default_controller(spec.resolved_nominal(), spec.rates))


def simulate(spec: ScenarioSpec, controller: OuterLoop) -> SimResult:
    """Simulate ``spec`` with any :class:`OuterLoop` (the NMPC, or a stand-in in tests)."""
    _check(spec)
    truth_af, nominal = spec.airframe, spec.resolved_nominal()
    law = spec.resolved_yaw_law()
    n, rates = truth_af.n_rotors, spec.rates
    K = rates.indi_per_nmpc
    traj = make_trajectory(spec.trajectory, spec.speed_mps, spec.duration_s)
    at = "" if spec.trajectory == "hover" else f" at {spec.speed_mps:g} m/s"
    check_flight(traj.duration_s, f"a {traj.duration_s:.4g} s {spec.trajectory} flight{at}",
                 "a shorter --duration" + ("" if spec.duration_s is not None or not at
                                           else " or a higher --speed"))
    n_k = max(int(math.floor(traj.duration_s * rates.nmpc_hz + 1e-9)), 2)
    n_ticks = n_k * K
    t_tick = np.arange(n_ticks) / rates.indi_hz
    t_k = np.arange(n_k) / rates.nmpc_hz

    horizon, dt_ref = int(controller.config.horizon), float(controller.config.dt_s)
    t_ref = t_k[:, None] + dt_ref * np.arange(horizon + 1)[None, :]
    ref = traj.sample(t_ref.ravel())
    P_ref, V_ref, A_ref = (a.reshape(n_k, horizon + 1, 3)
                           for a in (ref.position, ref.velocity, ref.acceleration))

    seeds = np.random.SeedSequence(spec.seed).spawn(5)
    rng_imu, rng_rotor, rng_odom, rng_dist, rng_att = (np.random.default_rng(s) for s in seeds)
    li, lo = tick_input_layout(n), tick_output_layout(n)
    tin = np.zeros((n_ticks, max(s.stop for s in li.values())))
    tin[:, li["gyro_err"]], tin[:, li["accel_err"]] = imu_errors(
        spec.sensors, n_ticks, 1.0 / rates.indi_hz, rng_imu)
    tin[:, li["speed_err"]] = rotor_speed_errors(spec.sensors, n_ticks, n, rng_rotor)
    dist = disturbance_inputs(spec.disturbances, t_tick, truth_af.rotor_spin_directions,
                              rng_dist)
    for key, val in dist.items():
        tin[:, li[key]] = val
    if spec.rotor_thrust_noise > 0:
        rng_thrust = named_stream(spec.seed, "rotor_thrust")
        tin[:, li["efficiency"]] *= 1.0 + gauss_markov(
            rng_thrust, n_ticks, n, spec.rotor_thrust_noise,
            spec.rotor_thrust_noise_time_s, 1.0 / rates.indi_hz)
    odo_err = odometry_errors(spec.sensors, n_k, 1.0 / rates.nmpc_hz, rng_odom)
    tout = np.zeros((n_ticks, max(s.stop for s in lo.values())))

    p_ctrl = control_parameters(nominal, spec.indi, rates.indi_hz, spec.use_indi)
    p_truth = truth_parameters(truth_af, law, dict(spec.truth_rotor_aero),
                               spec.motor_spin_down_ratio)
    delay_ticks = command_delay_ticks(spec.command_delay_s, rates.indi_hz)
    # a delay off the NMPC grid switches the command within a period: one tick per call
    per_tick = delay_ticks % K != 0
    loop = InnerLoop(n, rates, p_truth.vector(), model_parameters(nominal).vector(), p_ctrl, tin,
                     tout, ticks_per_call=1 if per_tick else None)
    f0 = hover_thrusts(truth_af)
    spin0 = (passive_rate(truth_af, law) if spec.initial_spin_radps is None
             else float(spec.initial_spin_radps))
    x0 = hover_state(P_ref[0, 0] + np.asarray(spec.initial_offset_m, float), f0, spin0)
    loop.x[:] = x0
    loop.fs[:] = initial_filter_state(filter_coefficients(spec.indi.cutoff_hz, rates.indi_hz),
                                      x0[S.W], f0)

    lat = spec.sensors.latency_ticks(rates.indi_hz)
    lat_att = (lat if spec.attitude_latency_s is None
               else latency_ticks(spec.attitude_latency_s, rates.indi_hz))
    k_t_nom = float(nominal.thrust_coefficient_n_s2)
    u_lo, u_hi = nominal.thrust_min_n, nominal.thrust_max_n
    sl_state, sl_speed = lo["state"], lo["speed_meas"]
    odo = np.zeros((n_k, S.N_RIGID))
    u_nmpc = np.zeros((n_k, n))
    w_des = np.zeros((n_k, 3))
    x_c = np.zeros(state_size(n))
    f_meas = f0.copy()
    lever = np.asarray(spec.imu_lever_arm_m, dtype=float)
    off_centre = not spec.lever_arm_compensated and bool(np.any(lever))
    delay = 0 if per_tick else delay_ticks // K
    in_flight: deque = deque()
    sent: list = []
    hooks = [m.odometry_hook(v, spec, n_k, 1.0 / rates.nmpc_hz,
                             named_stream(spec.seed, m.stream) if m.stream else None)
             for m, v in spec.estimator_errors]
    done = n_k
    for k in range(n_k):
        src, att = (_delayed(k * K - d, k * K, x0, loop.x, tout, sl_state)
                    for d in (lat, lat_att))
        x_c[S.P] = src[S.P] + odo_err.position_m[k]
        x_c[S.Q] = quat_multiply(att[S.Q], odo_err.attitude_quat[k])
        x_c[S.V] = src[S.V] + odo_err.velocity_mps[k]
        x_c[S.W] = att[S.W] + odo_err.rate_radps[k]
        if off_centre:
            x_c[S.P], x_c[S.V] = body_point_kinematics(x_c[S.P], src[S.Q], x_c[S.V],
                                                       src[S.W], lever)
        for hook in hooks:
            hook(k, x_c, src)
        if k:
            f_meas = k_t_nom * np.square(tout[k * K - 1, sl_speed])
        x_c[S.N_RIGID:] = f_meas
        odo[k] = x_c[S.RIGID]
        u = np.clip(controller.step(x_c.copy(), P_ref[k], V_ref[k], A_ref[k]), u_lo, u_hi)
        if per_tick:
            sent.append((x_c.copy(), u))
            hold = (sent[0][0], f0)
            for i in range(k * K, (k + 1) * K):
                x_fc, u_fc = sent[(i - delay_ticks) // K] if i >= delay_ticks else hold
                if i == k * K:
                    u_nmpc[k] = u_fc
                loop.x_ctrl[:] = x_fc
                loop.u_nmpc[:] = u_fc
                loop.advance(i)
        else:
            if delay:
                if k == 0:
                    in_flight.extend((x_c.copy(), f0.copy()) for _ in range(delay))
                in_flight.append((x_c.copy(), u))
                x_fc, u = in_flight.popleft()
            else:
                x_fc = x_c
            u_nmpc[k] = u
            loop.x_ctrl[:] = x_fc
            loop.u_nmpc[:] = u
            loop.advance(k)
        w_des[k] = loop.w_dot_des
        if not (np.all(np.isfinite(loop.x))
                and np.linalg.norm(loop.x[S.P] - P_ref[k, 0]) < DIVERGENCE_M):
            done = k + 1
            break

    n_ticks, diverged = done * K, done < n_k
    if done < 2:
        raise SimulationError(f"{truth_af.source}: the flight diverged in its first NMPC "
                              f"period (state non-finite or > {DIVERGENCE_M:g} m off); check "
                              "the airframe and params")
    streams = _streams(t_k[:done], t_tick[:n_ticks], odo[:done], u_nmpc[:done],
                       P_ref[:done, 0], V_ref[:done, 0], A_ref[:done, 0], tout[:n_ticks], lo,
                       n, spec, rng_att)
    table = _table(streams, n)
    truth = _truth(t_tick[:n_ticks], tout[:n_ticks], tin[:n_ticks], lo, li, n, traj,
                   np.repeat(w_des[:done], K, axis=0))
    m = met.flight_metrics(table, k_t=k_t_nom, u_max=truth_af.thrust_max_n,
                           metric_start_s=traj.metric_start_s,
                           onset_s=onset_s(spec.disturbances))
    err_truth = np.linalg.norm(schema.column_block(truth, _cols("pos", "m"))
                               - schema.column_block(truth, schema.REFERENCE_POSITION), axis=1)
    m["e_rmse_truth_m"] = met.rms(err_truth[truth[schema.TIME] >= traj.metric_start_s])
    m.update(met.solver_timing(controller.timing_ms))
    if isinstance(traj, Passage):
        m.update(met.passage_metrics(table, traj.length_m, traj.height_m))
    m.update({"diverged": float(diverged), "duration_s": float(t_tick[n_ticks - 1]),
              "omega_z_passive_radps": passive_rate(truth_af, law),
              "indi_hz": rates.indi_hz, "plant_hz": rates.plant_hz, "nmpc_hz": rates.nmpc_hz})
    return SimResult(table, truth, m, streams, spec)


def _delayed(j: int, now: int, x0: np.ndarray, x_now: np.ndarray, tout: np.ndarray,
             sl_state: slice) -> np.ndarray:
    """True state at inner-loop tick ``j`` (``x0`` before the start, the live state at
    ``now``)."""
    return x0 if j < 0 else (x_now if j == now else tout[j, sl_state])


def _cols(prefix: str, unit: str, axes: str = "xyz") -> list[str]:
    return [f"{prefix}_{a}_{unit}" for a in axes]


def _streams(t_k, t_tick, odo, u_nmpc, p_ref, v_ref, a_ref, tout, lo, n, spec,
             rng_att) -> dict[str, dict[str, np.ndarray]]:
    """Per-topic samples at native rates (the content of the written log)."""
    q_odo = odo[:, S.Q]
    v_body = rotate_world_to_body(q_odo, odo[:, S.V])
    state = tout[:, lo["state"]]
    rot = rng_att.normal(0.0, spec.sensors.odom_attitude_noise_rad, (len(t_tick), 3))
    dq = np.column_stack([np.ones(len(t_tick)), 0.5 * rot])
    q_imu = quat_multiply(state[:, S.Q], dq / np.linalg.norm(dq, axis=1, keepdims=True))

    def frame(t, blocks):
        return _columns({"t_s": t}, blocks)

    quat = ["qw", "qx", "qy", "qz"]
    rotor = [f"rotor_{i}" for i in range(1, n + 1)]
    return {
        "odometry": frame(t_k, [(_cols("pos", "m"), odo[:, S.P]), (quat, q_odo),
                                (_cols("vel_body", "mps"), v_body),
                                (_cols("omega_body", "radps"), odo[:, S.W])]),
        "imu": frame(t_tick, [(_cols("gyro", "radps"), tout[:, lo["gyro"]]),
                              (_cols("accel", "mps2"), tout[:, lo["accel"]]), (quat, q_imu)]),
        "rotor_speeds": frame(t_tick, [(rotor, tout[:, lo["speed_meas"]])]),
        "thrust_command": frame(t_tick, [(rotor, tout[:, lo["u_sent"]])]),
        "nmpc_command": frame(t_k, [(rotor, u_nmpc)]),
        "reference": frame(t_k, [(_cols("pos", "m"), p_ref), (_cols("vel", "mps"), v_ref),
                                 (_cols("acc", "mps2"), a_ref)]),
        "angular_acceleration": frame(t_tick, [(_cols("omega_dot", "radps2"),
                                                tout[:, lo["omega_dot_f"]])]),
    }


def _columns(cols: dict[str, np.ndarray], blocks) -> dict[str, np.ndarray]:
    """``cols`` plus one contiguous column per name of each ``(names, (m, k) array)`` block
    (copied, as a DataFrame would hold them)."""
    for names, arr in blocks:
        cols.update(zip(names, np.array(np.asarray(arr).T, order="C"), strict=True))
    return cols


def _table(streams: dict[str, dict[str, np.ndarray]], n: int) -> dict[str, np.ndarray]:
    """The canonical table on the inner-loop grid, as an ingester would build it from the log:
    odometry and reference interpolated (quaternions by slerp), commands zero-order held."""
    odo, imu = streams["odometry"], streams["imu"]
    t_o = odo["t_s"]
    t = imu["t_s"]
    t = t[t <= t_o[-1]]
    quat = schema.column_block(odo, ["qw", "qx", "qy", "qz"])
    q = slerp(t_o, quat, t)
    pos = np.column_stack([np.interp(t, t_o, odo[c]) for c in _cols("pos", "m")])
    v_odo = rotate_body_to_world(quat, schema.column_block(odo, _cols("vel_body", "mps")))
    v_w = np.column_stack([np.interp(t, t_o, v_odo[:, i]) for i in range(3)])
    hold = np.searchsorted(t_o, t, side="right") - 1
    m = len(t)
    ref = streams["reference"]
    rotor = [f"rotor_{i}" for i in range(1, n + 1)]

    def block(key, names):
        return schema.column_block(streams[key], names)

    return _columns({schema.TIME: t, schema.SEGMENT: np.zeros(m, dtype=np.int64)}, [
        (schema.POSITION, pos),
        (schema.VELOCITY, v_w),
        (schema.QUATERNION, q),
        (schema.ANGULAR_RATE, block("imu", _cols("gyro", "radps"))[:m]),
        (schema.SPECIFIC_FORCE, block("imu", _cols("accel", "mps2"))[:m]),
        (schema.rotor_speed(n), block("rotor_speeds", rotor)[:m]),
        (schema.thrust_command(n), block("thrust_command", rotor)[:m]),
        (schema.nmpc_command(n), block("nmpc_command", rotor)[hold]),
        *((names, np.column_stack([np.interp(t, t_o, ref[c]) for c in src]))
          for names, src in ((schema.REFERENCE_POSITION, _cols("pos", "m")),
                             (schema.REFERENCE_VELOCITY, _cols("vel", "mps")))),
        (schema.ANGULAR_ACCELERATION_LOGGED,
         block("angular_acceleration", _cols("omega_dot", "radps2"))[:m]),
    ])


def _truth(t, tout, tin, lo, li, n, traj, w_des) -> dict[str, np.ndarray]:
    """True state, inputs and the INDI's desired angular acceleration per inner-loop tick."""
    s = tout[:, lo["state"]]
    rotor = range(1, n + 1)
    return _columns({schema.TIME: t}, [
        (_cols("pos", "m"), s[:, S.P]), (["quat_w", "quat_x", "quat_y", "quat_z"], s[:, S.Q]),
        (_cols("vel", "mps"), s[:, S.V]), (_cols("omega", "radps"), s[:, S.W]),
        ([f"thrust_{i}_n" for i in rotor], s[:, S.F(n)]),
        ([f"rotor_speed_{i}_radps" for i in rotor], tout[:, lo["speed"]]),
        (_cols("specific_force", "mps2"), tout[:, lo["specific_force"]]),
        ([f"thrust_cmd_{i}_n" for i in rotor], tout[:, lo["u_sent"]]),
        (_cols("wind", "mps"), tin[:, li["wind_w"]]), (_cols("force", "n"), tin[:, li["force_w"]]),
        ([f"efficiency_{i}" for i in rotor], tin[:, li["efficiency"]]),
        (_cols("omega_dot_des", "radps2"), w_des),
        (schema.REFERENCE_POSITION, traj.sample(t).position),
    ])

