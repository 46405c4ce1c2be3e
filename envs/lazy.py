"""PEP 562 lazy attributes for a package's ``__init__`` (one home for ``envs`` and ``policies``).

``import envs`` / ``import policies`` must stay cheap (``import gymnasium`` imports them wherever
forcetrack is installed): their public names load their modules, and numba, on first access.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_attributes(
    package: str, lazy: Mapping[str, str], namespace: dict[str, Any]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The package's ``__getattr__`` and ``__dir__``: a name of ``lazy`` (name -> module) is
    imported from its module on first access and kept in ``namespace`` (the package's globals);
    any other name is tried as a submodule (as ``import envs; envs.config`` found it when
    everything loaded eagerly); dunder probes fail at once."""

    def get_attribute(name: str) -> Any:
        if name in lazy:
            value = getattr(importlib.import_module(lazy[name]), name)
            namespace[name] = value
            return value
        if not name.startswith("__"):
            try:
                return importlib.import_module(f"{package}.{name}")
            except ModuleNotFoundError as error:
                if error.name != f"{package}.{name}":
                    raise
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def list_names() -> list[str]:
        return sorted({*namespace, *lazy})

    return get_attribute, list_names
