"""Plain-text (Markdown) tables: the one formatter of every table the commands and experiments print."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any


def format_table(headers: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """Formats rows as a Markdown table with right-aligned numeric columns."""
    cells = [[str(h) for h in headers]] + [[_format_cell(c) for c in row] for row in rows]
    widths = [max(len(row[i]) for row in cells) for i in range(len(headers))]

    def line(row: list[str]) -> str:
        first, *rest = row
        return "| " + " | ".join([first.ljust(widths[0])] + [c.rjust(w) for c, w in zip(rest, widths[1:])]) + " |"

    return "\n".join(
        [line(cells[0]), "|" + "|".join("-" * (w + 2) for w in widths) + "|"] + [line(r) for r in cells[1:]]
    )


def _format_cell(value: object) -> str:
    if isinstance(value, float):
        return f"{value:,.0f}" if abs(value) >= 100 else f"{value:.3g}"
    return str(value)


def rate_text(rate: float | None) -> str:
    """A rate with four decimals, or ``n/a`` when there was nothing to count it on (None)."""
    return "n/a" if rate is None else f"{rate:.4f}"


def json_line(value: Any) -> str:
    """The one line a ``--json`` option prints: strict JSON, with NaN and infinities as null."""

    def strict(item: Any) -> Any:
        if isinstance(item, float) and not math.isfinite(item):
            return None
        if isinstance(item, dict):
            return {key: strict(inner) for key, inner in item.items()}
        if isinstance(item, list | tuple):
            return [strict(inner) for inner in item]
        return item

    return json.dumps(strict(value), allow_nan=False)
