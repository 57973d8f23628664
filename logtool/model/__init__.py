"""Canonical flight-log model: FlightLog, channel registry, frames, time base."""

from logtool.model.channels import CHANNELS, ChannelSpec, make_channel, numbered
from logtool.model.flightlog import FlightLog, ParamValue, SourceInfo, empty_messages
from logtool.model.timebase import (
    align,
    median_rate,
    resample,
    sample_rate,
    to_seconds,
    uniform_grid,
)
from logtool.model.topics import Topics

__all__ = [
    'CHANNELS',
    'ChannelSpec',
    'FlightLog',
    'ParamValue',
    'SourceInfo',
    'Topics',
    'align',
    'empty_messages',
    'make_channel',
    'median_rate',
    'numbered',
    'resample',
    'sample_rate',
    'to_seconds',
    'uniform_grid',
]
