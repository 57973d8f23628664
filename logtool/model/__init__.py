"""Canonical flight-log model: FlightLog, channel registry, frames, time base."""

from logtool.model.channels import CHANNELS, ChannelSpec, make_channel, numbered
from logtool.model.flightlog import FlightLog, ParamValue, SourceInfo
from logtool.model.messages import (
    SEVERITIES,
    empty_messages,
    make_messages,
    merge_messages,
    severity_rank,
    syslog_severity,
)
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
    'SEVERITIES',
    'ChannelSpec',
    'FlightLog',
    'ParamValue',
    'SourceInfo',
    'Topics',
    'align',
    'empty_messages',
    'make_channel',
    'make_messages',
    'median_rate',
    'merge_messages',
    'numbered',
    'resample',
    'sample_rate',
    'severity_rank',
    'syslog_severity',
    'to_seconds',
    'uniform_grid',
]
