"""Canonical flight-log model: FlightLog, channel registry, frames, time base.

Names are imported from their submodules on first access; pandas loads only when a DataFrame
is built (topics, channels and messages are held as numpy arrays until then).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Final

from logtool._lazy import lazy_getattr

if TYPE_CHECKING:
    from logtool.model.battery import normalised_command, reference_voltage
    from logtool.model.channels import (
        CHANNELS,
        Channels,
        ChannelSpec,
        RawChannel,
        channel_arrays,
        make_channel,
        numbered,
    )
    from logtool.model.flightlog import FlightLog, ParamValue, SourceInfo
    from logtool.model.limits import OutputLimits, output_limits, saturated
    from logtool.model.messages import (
        SEVERITIES,
        RawMessages,
        empty_messages,
        make_messages,
        merge_message_arrays,
        merge_messages,
        message_arrays,
        severity_rank,
        syslog_severity,
    )
    from logtool.model.phases import FlightPhases, flight_phases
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
    'Channels',
    'FlightLog',
    'FlightPhases',
    'OutputLimits',
    'ParamValue',
    'RawChannel',
    'RawMessages',
    'SourceInfo',
    'Topics',
    'align',
    'channel_arrays',
    'empty_messages',
    'flight_phases',
    'make_channel',
    'make_messages',
    'median_rate',
    'merge_message_arrays',
    'merge_messages',
    'message_arrays',
    'normalised_command',
    'numbered',
    'output_limits',
    'reference_voltage',
    'resample',
    'sample_rate',
    'saturated',
    'severity_rank',
    'syslog_severity',
    'to_seconds',
    'uniform_grid',
]


# name -> submodule that defines it
_LAZY: Final = {
    'CHANNELS': '.channels', 'ChannelSpec': '.channels', 'make_channel': '.channels',
    'numbered': '.channels', 'Channels': '.channels', 'RawChannel': '.channels',
    'channel_arrays': '.channels', 'RawMessages': '.messages', 'message_arrays': '.messages',
    'merge_message_arrays': '.messages', 'FlightLog': '.flightlog', 'ParamValue': '.flightlog',
    'SourceInfo': '.flightlog', 'SEVERITIES': '.messages', 'empty_messages': '.messages',
    'make_messages': '.messages', 'merge_messages': '.messages', 'severity_rank': '.messages',
    'syslog_severity': '.messages', 'align': '.timebase', 'median_rate': '.timebase',
    'resample': '.timebase', 'sample_rate': '.timebase', 'to_seconds': '.timebase',
    'uniform_grid': '.timebase', 'Topics': '.topics',
    'FlightPhases': '.phases', 'flight_phases': '.phases', 'OutputLimits': '.limits',
    'output_limits': '.limits', 'saturated': '.limits', 'normalised_command': '.battery',
    'reference_voltage': '.battery',
}


__getattr__ = lazy_getattr(__name__, _LAZY)
