"""Which vehicle flew a log: the identity the autopilot writes, or the owner's name for it.

From the log: PX4 ULog `sys_uuid` (newer PX4) or the board serial in the info messages
(`ver_hw_subtype`/`sys_mcu` are board types, not identities); ArduPilot's board serial in its
start-up message ("<board>" then three groups of 8 hex digits, the STM32 unique id),
BRD_SERIAL_NUM when set, then SYSID_THISMAV with the hardware name (weak: many vehicles keep
the default 1). A TOML file maps paths (or glob patterns, or file names) to vehicle names
and overrides all of these::

    [vehicles]
    "logs/v7/*.ulg" = "vehicle-7"
    "flight_0012.bin" = "vehicle-3"
"""

from __future__ import annotations

import fnmatch
import re
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from logtool.errors import ConfigError

_BOARD_ID = re.compile(r'^\s*(\S+)\s+([0-9A-Fa-f]{8})\s+([0-9A-Fa-f]{8})\s+([0-9A-Fa-f]{8})\s*$')
_PX4_KEYS = ('sys_uuid', 'sys_serial', 'hw_serial', 'board_serial')


def vehicle_identity(log: Any) -> tuple[str | None, str]:
    """(identity or None, where it came from) of one log."""
    meta = getattr(log, 'metadata', None) or {}
    info = meta.get('info') if isinstance(meta, Mapping) else None
    if isinstance(info, Mapping):
        for key in _PX4_KEYS:
            value = info.get(key)
            if value not in (None, '', 0):
                return f'px4:{value}', f'ULog info {key}'
    msgs = getattr(log, 'messages', None)
    if msgs is not None and len(msgs):
        for text in msgs['text'].head(200):
            m = _BOARD_ID.match(str(text))
            if m:
                return f'{m.group(1)}:{m.group(2)}{m.group(3)}{m.group(4)}', 'board serial message'
    params = getattr(log, 'parameters', None) or {}
    serial = params.get('BRD_SERIAL_NUM')
    if isinstance(serial, int | float) and serial:
        return f'ardupilot-serial:{int(serial)}', 'BRD_SERIAL_NUM'
    hw = getattr(getattr(log, 'source', None), 'hardware', None)
    for name in ('SYSID_THISMAV', 'MAV_SYSID', 'MAV_SYS_ID'):
        sysid = params.get(name)
        if isinstance(sysid, int | float) and hw:
            return f'{hw}:sysid{int(sysid)}', f'{name} and hardware (weak: a default id is common)'
    return None, 'the log names no vehicle'


def load_names(path: Path | str | None) -> dict[str, str]:
    """Path pattern -> vehicle name from a TOML file's [vehicles] table (or its top level)."""
    if path is None:
        return {}
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding='utf-8'))
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        msg = f'{path}: not a readable vehicle-name TOML ({err})'
        raise ConfigError(msg) from None
    table = data.get('vehicles', data)
    if not isinstance(table, Mapping) or not all(isinstance(v, str) for v in table.values()):
        msg = f'{path}: [vehicles] must map path patterns to vehicle names (text)'
        raise ConfigError(msg)
    return {str(k): v for k, v in table.items()}


def name_for(path: Path | str, names: Mapping[str, str]) -> str | None:
    """The owner's vehicle name for a log path (exact path, file name or glob), or None."""
    p = Path(path)
    text = p.as_posix()
    for pattern, name in names.items():
        if pattern in (text, p.name, str(p.resolve())) or fnmatch.fnmatch(text, pattern) \
                or fnmatch.fnmatch(p.name, pattern):
            return name
    return None
