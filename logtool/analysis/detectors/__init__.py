"""Detectors that read the results of the later analysis stages (identification)."""
