"""A torque command logged too slowly for the rate loop, rebuilt by replaying the autopilot's law.

Logged below SLOW_HZ (PX4's default logging profile before v1.10 wrote actuator_controls_0 at
10 Hz), the torque command is a series of snapshots that alias the loop's own dynamics: no
rate-loop model fits them (fit R^2 0.00-0.09 on such logs). Where the rates the loop ran on and
its rate setpoint are logged at least REPLAY_FASTER times as fast, PX4's rate law with the gains
in force (the open-loop replay, logtool.replay.engine.replay_px4: logged integrator, the
generation's D path and gyro filters) rebuilds the command on the rates' own clock. It is used
only where it reproduces the logged command, at the command's own samples in the air, with R^2
of at least REPLAY_R2_MIN on roll and pitch; elsewhere the reason is kept. Body FRD, rad/s; the
command is dimensionless as the autopilot's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from logtool._typing import Float1D, Float2D
from logtool.errors import LogtoolError
from logtool.model import FlightLog, median_rate

SLOW_HZ = 20.0        # a command logged below this aliases the rate loop's dynamics
REPLAY_FASTER = 2.0   # the rates and setpoint must be logged this much faster than the command
REPLAY_R2_MIN = 0.7   # design choice: the replay must reproduce the logged command this well
REBUILT = 'PX4 rate law (the gains in force) replayed on the rates'  # a rebuilt command's source


@dataclass(frozen=True, slots=True)
class ReplayedCommand:
    """The rate-loop signals on the replay's clock t [s]: the rates the law ran on and its
    setpoint [rad/s] (n, 3), the replayed command (n, 3), and how it was made."""

    t: Float1D
    gyro: Float2D
    setpoint: Float2D
    command: Float2D
    source: str


def replayed_command(log: FlightLog, command_hz: float) -> ReplayedCommand | str:
    """The command rebuilt by PX4's rate law where the logged one (at command_hz [Hz]) is too
    slow, or the reason it is not (a sentence)."""
    from logtool.replay.engine import replay_px4

    if str(log.source.autopilot or '').lower() != 'px4':
        return 'only PX4\'s rate law is replayed faster than its log here'
    gyro_hz = median_rate(log.channel('gyro').index.to_numpy(np.float64))
    if not gyro_hz >= REPLAY_FASTER * command_hz:
        return f'the rates are logged at {gyro_hz:.0f} Hz, not faster than the command'
    try:
        result = replay_px4(log)
    except LogtoolError as err:
        return f'the rate law cannot be replayed: {err}'
    fidelity = result.metrics()
    r2 = [fidelity[a]['fidelity_r2'] for a in ('roll', 'pitch', 'yaw')]
    said = ' / '.join('-' if v is None else f'{v:.2f}' for v in r2)
    if any(v is None or v < REPLAY_R2_MIN for v in r2[:2]):
        cap = result.extra.get('fidelity_ceiling', {}).get('axes', {})
        caps = [cap.get(a, {}).get('r2_ceiling') for a in ('roll', 'pitch')]
        why = ('' if None in caps else
               f'; the D term of the raw gyro samples the log does not hold caps it at '
               f'{caps[0]:.2f} / {caps[1]:.2f} (logtool.replay.px4_fidelity)')
        return (f'PX4\'s rate law replayed at {gyro_hz:.0f} Hz reproduces the logged command '
                f'at R^2 {said} (roll / pitch / yaw; needs {REPLAY_R2_MIN:g} on roll and '
                f'pitch){why}')
    t = np.asarray(result.t, np.float64)
    errors = np.column_stack([result.axes[a].error for a in ('roll', 'pitch', 'yaw')])
    from logtool.replay.inputs import ReplayInputs

    setpoint = ReplayInputs.from_log(log, ('rate_setpoint',))['rate_setpoint'][:, :3]
    if len(setpoint) != len(t):
        return 'the replay and the setpoint are not on one clock'
    command = np.column_stack([result.outputs[f'torque_{a}'] for a in ('x', 'y', 'z')])
    how = '; '.join(n for n in result.notes if n.startswith(('integrator', 'rates from',
                                                             'sensor_combined', 'legacy')))
    return ReplayedCommand(
        t, setpoint - errors, setpoint, command,
        f'{REBUILT} at {gyro_hz:.0f} Hz, the '
        f'logged command being {command_hz:.1f} Hz snapshots that it reproduces at R^2 '
        f'{said} (roll / pitch / yaw){"; " + how if how else ""}')
