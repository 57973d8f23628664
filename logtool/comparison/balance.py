"""Which rotor changed between two flights: the change of the hover trim over the rotor layout.

Each flight's mean commands split over the layout (logtool.analysis.rotor.split_trim) into a
collective c and roll/pitch/yaw trims; dividing the trims by c gives shares that a common scale of
every command (battery voltage, vehicle mass: thrust ~ command^2 on every motor alike) leaves
unchanged. Between two flights of one vehicle the baseline's own asymmetry (CG, a slow motor)
cancels in the difference of the shares.

On a quad X four motors meet four equations (thrust, roll, pitch, yaw): a rotor losing thrust at an
unchanged torque/thrust ratio is compensated by its own command alone, a change delta c e_i whose
trims are delta g_i (logtool.analysis.rotor.rotor_signatures): toward that rotor on roll, pitch and
yaw with equal weight. The roll/pitch part names the rotor and its size delta; the yaw part says
whether it is a rotor (yaw moves with it: ratio ~1, more when the cut propeller's torque fell more
than its thrust) or a CG shift toward that corner (yaw stays: ratio ~0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from logtool.analysis.rotor import rotor_signatures

ROTOR_COSINE = 0.9    # roll/pitch change must point at one rotor this closely
YAW_RATIO_MIN = 0.4   # a rotor moves the yaw trim with it; a CG shift does not


@dataclass(frozen=True)
class Pattern:
    """The one-rotor reading of a trim change (share units: fraction of the collective).

    Attributes:
        motor: 0-based index of the rotor the roll/pitch change points at.
        cosine: Cosine between the roll/pitch change and that rotor's signature.
        delta: Extra command of that rotor, fraction of the collective.
        yaw_ratio: Measured yaw change / the yaw change of the pure one-rotor pattern.
        residual: (roll, pitch, yaw) change left after the one-rotor pattern.
    """

    motor: int
    cosine: float
    delta: float
    yaw_ratio: float
    residual: np.ndarray


def shares(g: np.ndarray, means: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Collective (...,) and trims / collective (..., 3) of mean commands (..., n)."""
    coef = means @ g
    c = coef[..., 0]
    return c, coef[..., 1:] / np.where(np.abs(c) > 1e-9, c, np.nan)[..., None]


def signatures(rotors) -> np.ndarray:
    """(n, 4) signatures g_i of the layout (collective, roll, pitch, yaw per unit command)."""
    return rotor_signatures(rotors)


def one_rotor(g: np.ndarray, change: np.ndarray) -> Pattern:
    """Read a (roll, pitch, yaw) share change as one rotor's extra command."""
    rp, yaw = change[:2], float(change[2])
    g_rp, g_y = g[:, 1:3], g[:, 3]
    norms = np.linalg.norm(g_rp, axis=1)
    size = float(np.linalg.norm(rp))
    cos = (g_rp @ rp) / np.maximum(norms * size, 1e-12)
    i = int(np.argmax(cos))
    delta = float(g_rp[i] @ rp / norms[i] ** 2)
    pure = delta * g_y[i]
    ratio = yaw / pure if abs(pure) > 1e-12 else float('nan')
    residual = change - delta * g[i, 1:]
    return Pattern(i, float(cos[i]), delta, float(ratio), residual)


def delta_for(g: np.ndarray, change: np.ndarray, motor: int) -> np.ndarray:
    """Extra command share of rotor `motor` (0-based) for changes (..., 3), roll/pitch part."""
    g_rp = g[motor, 1:3]
    return change[..., :2] @ g_rp / float(g_rp @ g_rp)
