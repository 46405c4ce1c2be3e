"""Command-line options generated from a config dataclass: each option is defined once.

A field becomes ``--field-name`` with its type, default (shown in ``--help``), ``choices`` and
``help`` from ``field(metadata={...})``; ``bool`` fields become ``--x/--no-x``; a nested
dataclass field contributes its own fields (flattened); a field with ``metadata["cli"] = False``
is left out. ``from_namespace`` rebuilds the dataclass (its ``__post_init__`` validates).
"""

from __future__ import annotations

import argparse
import types
import typing
from dataclasses import MISSING, fields, is_dataclass
from typing import Any, TypeVar

T = TypeVar("T")


def _scalar_type(hint: Any) -> tuple[type, bool]:
    """(the value type, whether ``None`` is allowed) of a field's type hint."""
    args = typing.get_args(hint)
    if typing.get_origin(hint) in (typing.Union, types.UnionType) and type(None) in args:
        rest = [a for a in args if a is not type(None)]
        return rest[0], True
    return hint, False


def _default(f: Any) -> Any:
    if f.default is not MISSING:
        return f.default
    if f.default_factory is not MISSING:
        return f.default_factory()
    return None


def add_dataclass_arguments(parser: argparse.ArgumentParser, cls: type) -> None:
    """Add one option per field of ``cls`` (recursively for nested dataclasses)."""
    hints = typing.get_type_hints(cls)
    for f in fields(cls):
        if not f.metadata.get("cli", True):
            continue
        hint = hints[f.name]
        if is_dataclass(hint):
            add_dataclass_arguments(parser, hint)
            continue
        kind, optional = _scalar_type(hint)
        flag = "--" + f.name.replace("_", "-")
        options: dict[str, Any] = {"default": _default(f), "help": f.metadata.get("help", " ")}
        if kind is bool:
            options["action"] = argparse.BooleanOptionalAction
        else:
            options["type"] = kind
            if "choices" in f.metadata:
                options["choices"] = f.metadata["choices"]
            if optional:
                options["metavar"] = f.name.upper()
        parser.add_argument(flag, dest=f.name, **options)


def from_namespace(cls: type[T], args: argparse.Namespace, **overrides: Any) -> T:
    """An instance of ``cls`` from parsed options (``overrides`` win; nested dataclasses too)."""
    hints = typing.get_type_hints(cls)
    values: dict[str, Any] = {}
    for f in fields(cls):
        if f.name in overrides:
            values[f.name] = overrides[f.name]
        elif is_dataclass(hints[f.name]):
            values[f.name] = from_namespace(hints[f.name], args)
        elif f.metadata.get("cli", True) and hasattr(args, f.name):
            values[f.name] = getattr(args, f.name)
    return cls(**values)
