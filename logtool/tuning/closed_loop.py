"""The autopilot's own rate controller closed around the identified rate-loop plant.

The loop is logtool.control.rate_loop.fly_rate_loop (the one rate-loop kernel, shared with the
what-if flights). Plant per axis (body FRD): dw/dt = b * lag_tau(u)(t - delay) + bias, w being
the rate the controller sees (so the gyro filters are inside the identified delay and lag).
Controllers: PX4 (`logtool.control.px4_rate.px4_rate_step`, MC_*RATE_* and IMU_DGYRO_CUTOFF)
and ArduPilot (`logtool.control.ardupilot_rate.acpid_step`, ATC_RAT_*), stepped one tick at a
time at the loop rate. The torque command is clamped to [-1, 1] (the normalised range of both
autopilots).
Where `hold` is True (on the ground) the plant follows the logged rates and the integrators do not
run, so every in-air window starts from the logged state.

The attitude loop is closed to first order: the logged rate setpoint was formed from the logged
attitude, so a simulated flight whose attitude has drifted by a = integral(w_sim - w_log) dt
would have asked for sp - K_att a (K_att = MC_ROLL_P/MC_PITCH_P/MC_YAW_P, ATC_ANG_*_P; small
angles). Without it the sim's rates drift at low frequency where the rate loop alone has little
gain.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from logtool._typing import Float1D, Float2D
from logtool.control.ardupilot_rate import ArdupilotRateParams
from logtool.control.indi import butter2
from logtool.control.px4_rate import Px4RateParams, param_float
from logtool.control.rate_loop import KIND_AP as KIND_ARDUPILOT
from logtool.control.rate_loop import KIND_PX4, N_CP, fly_rate_loop

__all__ = ['KIND_ARDUPILOT', 'KIND_PX4', 'LoopController', 'PlantParams', 'fly', 'loop_rate_hz']


@dataclass(frozen=True, slots=True)
class PlantParams:
    """Per-axis plant (roll, pitch, yaw): b [rad/s^2 per unit], delay [s], tau [s], bias
    [rad/s^2]; lead [rad/s per unit] the coefficient of d/dt lag(u) (yaw: the rotors' reaction
    torque), None for none."""

    b: Float1D
    delay: Float1D
    tau: Float1D
    bias: Float1D
    lead: Float1D | None = None


@dataclass(frozen=True, slots=True)
class LoopController:
    """An autopilot rate controller in the packed form the closed-loop kernel takes.

    kind: KIND_PX4 or KIND_ARDUPILOT; gains (4, 3); extra (3, 3): PX4 row 0 integrator limits,
    ArduPilot rows FLTT, FLTE, FLTD [Hz]; imax (3,) (ArduPilot IMAX); scalars as named.
    """

    kind: int
    gains: Float2D
    extra: Float2D
    imax: Float1D
    i_factor: bool
    dgyro_hz: float
    filter_rate_first: bool
    yaw_tq_hz: float
    name: str
    att_gain: Float1D = field(default_factory=lambda: np.zeros(3))

    @classmethod
    def from_parameters(cls, params: Mapping[str, float | int | str],
                        autopilot: str) -> LoopController:
        """PX4 or ArduPilot controller from parameters (overrides already merged).

        Raises:
            ValueError: The parameters hold no rate gains of that autopilot.
        """
        if autopilot == 'ardupilot':
            a = ArdupilotRateParams.from_parameters(params)
            att = np.array([param_float(params, f'ATC_ANG_{ax}_P', 4.5)
                            for ax in ('RLL', 'PIT', 'YAW')])
            return cls(KIND_ARDUPILOT, a.gains, a.filters, a.imax, False, 0.0, False, 0.0,
                       'ardupilot', att)
        p = Px4RateParams.from_parameters(params)
        extra = np.zeros((3, 3))
        extra[0] = p.int_limit
        att = np.array([param_float(params, f'MC_{ax}_P', d)
                        for ax, d in (('ROLL', 6.5), ('PITCH', 6.5), ('YAW', 2.8))])
        return cls(KIND_PX4, p.gains, extra, np.zeros(3), p.generation != 'legacy',
                   p.dgyro_cutoff_hz, p.generation != 'v1.12+', p.yaw_torque_cutoff_hz, 'px4',
                   att)


def loop_rate_hz(params: Mapping[str, float | int | str], autopilot: str, log_rate: float) -> float:
    """Rate the closed loop runs at [Hz]: the autopilot's loop rate, within [2 x log rate, 1000]."""
    key = 'SCHED_LOOP_RATE' if autopilot == 'ardupilot' else 'IMU_GYRO_RATEMAX'
    default = 400.0 if autopilot == 'ardupilot' else 500.0
    try:
        rate = float(params.get(key, default))
    except (TypeError, ValueError):
        rate = default
    if not np.isfinite(rate) or rate <= 0:
        rate = default
    return float(min(max(rate, 2.0 * log_rate, 100.0), 1000.0))


def fly(controller: LoopController, plant: PlantParams, t: Float1D, setpoint: Float2D,
        w_log: Float2D, u_log: Float2D, hold: np.ndarray, rate_hz: float,
        noise: Float2D | None = None,
        disturbance: Float2D | None = None,
        setpoint_source: tuple[Float1D, Float2D] | None = None,
        ) -> tuple[Float1D, Float2D, Float2D]:
    """Fly the closed loop at rate_hz over [t0, t_end] with the setpoint held between samples.

    Args:
        t: Log sample times [s]; setpoint, w_log, u_log (n, 3) on them; hold (n,) bool.
        noise: Rate noise added to what the controller sees (m, 3) on the loop grid, or None.
        disturbance: Angular acceleration [rad/s^2] added to the plant (n, 3), row k held over
            [t_k, t_k+1), or None.
        setpoint_source: (times, values) of the setpoint at its own rate, held; replaces
            `setpoint` where given.

    Returns:
        (t_loop, simulated rates (m, 3) [rad/s], torque command (m, 3)).
    """
    dt = 1.0 / rate_hz
    tl = np.arange(t[0], t[-1], dt)
    idx = np.clip(np.searchsorted(t, tl, side='right') - 1, 0, len(t) - 1)
    if setpoint_source is None:
        sp = np.ascontiguousarray(setpoint[idx], np.float64)
    else:
        ts, vs = setpoint_source
        i_sp = np.clip(np.searchsorted(ts, tl, side='right') - 1, 0, len(ts) - 1)
        sp = np.ascontiguousarray(np.asarray(vs, np.float64)[i_sp][:, :3])
    wl = np.ascontiguousarray(np.column_stack([np.interp(tl, t, w_log[:, j]) for j in range(3)]))
    ul = np.ascontiguousarray(np.column_stack([np.interp(tl, t, u_log[:, j]) for j in range(3)]))
    hl = np.ascontiguousarray(np.asarray(hold, bool)[idx])
    fc = controller.dgyro_hz
    dcoef = butter2(fc, rate_hz) if 0 < fc < 0.5 * rate_hz else np.empty(0)
    wn = np.zeros((len(tl), 3)) if noise is None else np.ascontiguousarray(noise, np.float64)
    dist = (np.zeros((len(tl), 3)) if disturbance is None
            else np.ascontiguousarray(disturbance[idx], np.float64))
    n = len(tl)
    px4 = controller.kind == KIND_PX4
    z43, z33, z3 = np.zeros((4, 3)), np.zeros((3, 3)), np.zeros(3)
    gains = np.ascontiguousarray(controller.gains, np.float64)
    extra = np.ascontiguousarray(controller.extra, np.float64)
    delay = np.clip(np.asarray(plant.delay, np.float64), 0.0, 0.5)
    out = fly_rate_loop(
        controller.kind, dt, 1, sp, np.zeros((n, 3)),
        np.ascontiguousarray(dist + np.asarray(plant.bias, np.float64)), np.zeros((n, 3)),
        np.zeros(n), wl[0].copy(), np.asarray(plant.b, np.float64),
        np.asarray(plant.tau, np.float64), delay / dt, 1.0, False, np.zeros((4, 4)),
        np.zeros(4), gains if px4 else z43, extra[0].copy() if px4 else z3,
        controller.i_factor, controller.yaw_tq_hz if px4 else 0.0, dcoef,
        controller.filter_rate_first, z43 if px4 else gains, z33 if px4 else extra,
        np.asarray(controller.imax, np.float64), np.zeros(64), np.zeros((3, N_CP)),
        np.array([1.0, 0.0, 0.0, 1.0, 0.0]), hl, wl, ul, wn,
        np.asarray(controller.att_gain, np.float64),
        None if plant.lead is None else np.asarray(plant.lead, np.float64))
    return tl, out[:, :3], out[:, 6:9]
