"""Lazy package exports: a module `__getattr__` that imports a public name on first access."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from typing import Any


def lazy_getattr(package: str, table: Mapping[str, str]) -> Callable[[str], Any]:
    """Return a module-level `__getattr__` for `package`.

    Args:
        package: The package's `__name__`.
        table: Public name -> module that defines it; a module starting with '.' is relative
            to `package`.
    """
    def __getattr__(name: str) -> Any:
        if name not in table:
            msg = f'module {package!r} has no attribute {name!r}'
            raise AttributeError(msg)
        target = table[name]
        module = importlib.import_module(package + target if target.startswith('.') else target)
        value = getattr(module, name)
        setattr(sys.modules[package], name, value)  # later lookups skip __getattr__
        return value

    return __getattr__
