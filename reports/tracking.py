"""Tracking metrics, kept importable here: they live in logtool.analysis.model_steps."""

from logtool.analysis.model_steps import (
    StepEstimate,
    StepMetrics,
    deconvolved_step,
    detect_steps,
    step_metrics,
    tracking_errors,
)

__all__ = ['StepEstimate', 'StepMetrics', 'deconvolved_step', 'detect_steps', 'step_metrics',
           'tracking_errors']
