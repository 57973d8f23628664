"""PX4 events (the ULog 'event' topic) as rows of the canonical `messages` channel.

An event is an id plus packed arguments; its text comes from the event definitions (JSON) the
logger embeds as the lzma-compressed info-multiple 'metadata_events'. They are decoded with
pyulog's libevents parser, as pyulog's PX4Events does (same levels, only the 'default' group);
logs without embedded definitions get '[Unknown event with ID n]' rows (nothing is downloaded).
"""

from __future__ import annotations

from typing import Final

import numpy as np

from logtool.errors import ImportIssue
from logtool.model.messages import RawMessages, message_arrays, syslog_severity

SOURCE: Final = 'event'
_MAX_ARGS: Final = 64


def event_messages(columns: dict[str, np.ndarray] | None, t: np.ndarray | None,
                   info_multiple: dict[str, list[list[object]]],
                   issues: list[ImportIssue]) -> RawMessages:
    """Return the decodable events as `messages` rows (source 'event'; .frame() a DataFrame).

    Args:
        columns: The 'event' topic's fields (id, log_levels, arguments[i]), or None.
        t: Their times [s from log start].
        info_multiple: The log's info-multiple messages (for 'metadata_events').
        issues: Receives an issue when the embedded definitions cannot be read.
    """
    if columns is None or t is None or 'id' not in columns or 'log_levels' not in columns:
        return message_arrays([], [], SOURCE, [])
    levels = (columns['log_levels'].astype(np.int64) >> 4) & 0xF  # as pyulog's PX4Events
    keep = levels < 8
    args = [columns[f'arguments[{i}]'] for i in range(_MAX_ARGS) if f'arguments[{i}]' in columns]
    packed = (np.column_stack(args).astype(np.uint8) if args
              else np.zeros((len(levels), 0), dtype=np.uint8))
    parser = _parser(info_multiple, issues)
    times, sev, text = [], [], []
    for i in np.flatnonzero(keep):
        event_id = int(columns['id'][i])
        line = f'[Unknown event with ID {event_id}]'
        if parser is not None:
            try:
                event = parser.parse(event_id, packed[i].tobytes())
            except (KeyError, IndexError, ValueError, TypeError, AttributeError):
                event = None
            if event is not None:
                if event.group() != 'default':
                    continue
                try:
                    line = event.message()
                except (KeyError, IndexError, ValueError, TypeError, AttributeError):
                    line = f'[event {event.name()} ID {event_id}: undecodable message]'
        times.append(t[i])
        sev.append(int(levels[i]))
        text.append(line.strip())  # PX4 event texts can end in a tab ('...Low battery\t')
    return message_arrays(np.asarray(times, dtype=np.float64), syslog_severity(sev), SOURCE, text)


def _parser(info_multiple: dict[str, list[list[object]]], issues: list[ImportIssue]) -> object:
    """The libevents parser over the embedded definitions, or None without (readable) ones."""
    chunks = info_multiple.get('metadata_events')
    if not chunks:
        return None
    import json  # only logs with embedded definitions pay these imports
    import lzma

    try:
        from pyulog.libevents_parse.parser import Parser

        definitions = json.loads(lzma.decompress(b''.join(bytes(c) for c in chunks[0])))
        parser = Parser()
        parser.load_definitions(definitions)
        parser.set_profile('dev')
    except (lzma.LZMAError, ValueError, TypeError, KeyError, AttributeError, ImportError) as err:
        issues.append(ImportIssue('decode', f'embedded event definitions unreadable ({err})'))
        return None
    return parser
