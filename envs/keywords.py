"""The plant table (``envs.config.PLANT_PARAMETERS``) as the envs' keywords.

Both envs (``TwoLinkWallEnv``, ``TwoLinkWallVectorEnv``) take every plant parameter as a keyword
of their constructor: this module gives them the signature that spells those keywords out, fills
their docstrings' ``<plant keywords>`` line and refuses an unknown keyword as Python would.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from typing import Any, TypeVar

from forcetrack.envs.config import PLANT, PLANT_DEFAULTS, PLANT_PARAMETERS, field_docs

F = TypeVar("F", bound=Callable[..., Any])


def plant_keyword_docs(indent: str = "    ") -> str:
    """The plant keywords as a docstring bullet list (for the envs' Arguments sections)."""
    rows = []
    for p in PLANT_PARAMETERS:
        unit = f"{p.unit}, " if p.unit else ""
        rows.append((p.name, f"({unit}default {p.default!r}): {p.description}"))
    return field_docs(rows, indent)


def check_plant_keywords(plant: Mapping[str, Any], caller: str) -> dict[str, Any]:
    """``plant`` with the table's defaults filled in; ``TypeError`` for an unknown keyword, as
    Python raises for a function's keyword parameters (values are checked by ``PlantParams``)."""
    for name in plant:
        if name not in PLANT:
            raise TypeError(f"{caller}() got an unexpected keyword argument {name!r}")
    return {**PLANT_DEFAULTS, **plant}


def with_plant_keywords(annotation: str | None = None) -> Callable[[F], F]:
    """Decorate an env's ``__init__(..., task, *, ..., **plant)``: give it the signature that
    spells out every plant keyword of ``PLANT_PARAMETERS`` (keyword-only, after ``task``) with its
    default, so ``help()``, ``inspect.signature`` and IDEs show them as real keywords."""

    def decorate(init: F) -> F:
        signature = inspect.signature(init)
        params = [p for p in signature.parameters.values() if p.kind is not p.VAR_KEYWORD]
        after = [p.name for p in params].index("task") + 1
        plant = [
            inspect.Parameter(
                p.name,
                inspect.Parameter.KEYWORD_ONLY,
                default=p.default,
                annotation=annotation or p.annotation,
            )
            for p in PLANT_PARAMETERS
        ]
        init.__signature__ = signature.replace(  # type: ignore[attr-defined]
            parameters=params[:after] + plant + params[after:]
        )
        return init

    return decorate


def document_plant_keywords(cls: type) -> type:
    """Fill the ``<plant keywords>`` line of ``cls``'s docstring from ``PLANT_PARAMETERS``."""
    marker = "<plant keywords>"
    lines = (cls.__doc__ or "").splitlines()
    for k, line in enumerate(lines):
        if line.strip() == marker:
            lines[k] = plant_keyword_docs(line[: line.index(marker)])
    cls.__doc__ = "\n".join(lines)
    return cls
