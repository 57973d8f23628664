"""ReplayResult: what a replayed controller stack produced, on the log's time base."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from logtool._typing import Float1D
from logtool.replay.metrics import max_abs, none_if_nan, nrmse, r2, rms


@dataclass(frozen=True, slots=True)
class AxisReplay:
    """One axis: tracking error seen by the controller, and the replayed vs logged output."""

    error: Float1D                      # reference - measurement [rad/s, rad or m/s]
    output: str                         # name of the replayed output column compared
    logged: Float1D | None = None       # the log's own output of this axis, if recorded


@dataclass(frozen=True, slots=True)
class ReplayResult:
    """Replay of one controller/observer stack over a log; t [s] from log start.

    Attributes:
        t: Sample times [s], shape (n,).
        outputs: Commands the stack produced ('torque_x', 'u_roll', ...), SI or normalised.
        states: Observer estimates and internal states ('f_hat_roll', 'yr_dot_hat_roll', ...).
        axes: Per-axis tracking error and fidelity inputs (keys roll, pitch, yaw, x, y, z).
        controller: Stack name ('px4', 'mcc', ...). mode: 'open' or 'closed'.
        notes: What was missing or approximated, in sentences.
        active: Samples the metrics use (e.g. armed), shape (n,); None = all.
        tracking: The stack's own tracking per axis when it was flown on a model (what-if
            flight, logtool.replay.whatif): replaces rms_error / max_error of `metrics`.
        as_flown: The logged tracking per axis (rms_error, max_error, effort_rms, saturation_s).
        extra: More JSON blocks ('units', 'plant', 'own', ...).
    """

    t: Float1D
    outputs: Mapping[str, Float1D]
    states: Mapping[str, Float1D]
    axes: Mapping[str, AxisReplay]
    controller: str
    mode: str = 'open'
    notes: tuple[str, ...] = field(default=())
    active: np.ndarray | None = None
    tracking: Mapping[str, Mapping[str, float | None]] | None = None
    as_flown: Mapping[str, Mapping[str, float | None]] | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)

    def to_frame(self) -> pd.DataFrame:
        """Outputs, states, tracking errors and logged outputs as columns indexed by 't' [s]."""
        cols: dict[str, Any] = {**self.outputs, **self.states}
        if self.active is not None:
            cols['active'] = np.asarray(self.active, dtype=bool)
        for axis, ax in self.axes.items():
            cols[f'error_{axis}'] = ax.error
            if ax.logged is not None:
                cols[f'logged_{ax.output}'] = ax.logged
        return pd.DataFrame(cols, index=pd.Index(np.asarray(self.t, np.float64), name='t'))

    def metrics(self) -> dict[str, dict[str, float | None]]:
        """Per axis: rms_error, max_error (tracking) and fidelity_r2, fidelity_nrmse (or None)."""
        out: dict[str, dict[str, float | None]] = {}
        m = slice(None) if self.active is None else np.asarray(self.active, dtype=bool)
        for axis, ax in self.axes.items():
            fid_r2 = fid_n = None
            if ax.logged is not None:
                fid_r2 = none_if_nan(r2(ax.logged[m], self.outputs[ax.output][m]))
                fid_n = none_if_nan(nrmse(ax.logged[m], self.outputs[ax.output][m]))
            own = None if self.tracking is None else self.tracking.get(axis)
            if own is not None:
                rms_e, max_e = own.get('rms_error'), own.get('max_error')
            else:
                rms_e = none_if_nan(rms(ax.error[m]))
                max_e = none_if_nan(max_abs(ax.error[m]))
            out[axis] = {'rms_error': rms_e, 'max_error': max_e,
                         'fidelity_r2': fid_r2, 'fidelity_nrmse': fid_n}
        return out

    def summary(self) -> dict[str, Any]:
        """The stable `logtool replay --json` dictionary (plus 'as_flown', 'units', ...)."""
        out: dict[str, Any] = {'controller': self.controller, 'mode': self.mode,
                               'axes': self.metrics()}
        if self.as_flown is not None:
            out['as_flown'] = {k: dict(v) for k, v in self.as_flown.items()}
        out.update(self.extra)
        out['notes'] = list(self.notes)
        return out
