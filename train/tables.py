"""The result tables' formatting (``forcetrack report``'s tables and the Panda's goal table)."""

from __future__ import annotations

import math
from collections.abc import Sequence


def sig3(value: float) -> str:
    """Three significant digits without an exponent: 0.0377, 0.113, 14.0, 394, 3610, 10500."""
    if not math.isfinite(value):
        return "—"
    if value == 0.0:
        return "0"
    digits = 3 - 1 - math.floor(math.log10(abs(value)))
    rounded = round(value, digits)
    # Rounding may carry into the next decade (0.0999 -> 0.100): recount the digits after it.
    digits = 3 - 1 - math.floor(math.log10(abs(rounded))) if rounded else digits
    return f"{rounded:.{max(digits, 0)}f}"


def num(value: float) -> str:
    """The tables' numbers: three decimals below 1 (0.045, 0.100), else three significant digits
    (1.89, 46.6, 160, 3610)."""
    if math.isfinite(value) and abs(value) < 1.0:
        return f"{value:.3f}"
    return sig3(value)


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def bold(cells: Sequence[str]) -> list[str]:
    return [f"**{c}**" for c in cells]
