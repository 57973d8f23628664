"""Replay controllers and observers on a flight log: open loop, and closed loop with logtool.sim."""

from logtool.replay.closed_loop import run_closed_loop
from logtool.replay.engine import STACKS, ReplayConfigError, run_open_loop
from logtool.replay.inputs import ReplayInputError, ReplayInputs
from logtool.replay.metrics import nrmse, r2
from logtool.replay.observers import UnexplainedTorque, unexplained_torque
from logtool.replay.plant import RatePlant
from logtool.replay.result import AxisReplay, ReplayResult
from logtool.replay.whatif import WhatIf, what_if
from logtool.replay.whatif_results import what_if_result
from logtool.replay.yaw_experiment import YawDisturbanceResult, yaw_disturbance_test

__all__ = [
    'STACKS',
    'AxisReplay',
    'RatePlant',
    'ReplayConfigError',
    'ReplayInputError',
    'ReplayInputs',
    'ReplayResult',
    'UnexplainedTorque',
    'WhatIf',
    'YawDisturbanceResult',
    'nrmse',
    'r2',
    'run_closed_loop',
    'run_open_loop',
    'unexplained_torque',
    'what_if',
    'what_if_result',
    'yaw_disturbance_test',
]
