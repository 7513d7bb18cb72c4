"""One convention for what the package writes as text: JSON-safe values, numbers, CSV and Markdown tables.

* :func:`json_safe`: a JSON-able copy (numpy scalars and arrays as Python values, keys as
  strings); a non-finite float becomes ``null`` (the reproductions, the sweeps) or, with
  ``nonfinite="string"``, the string ``"inf"``, ``"-inf"`` or ``"nan"`` (the analysis report).
* :func:`num`: a number in a table cell of the reproductions (three decimals from 0.1 up,
  four significant digits below); :func:`value_text`: a cell of the analysis report (four
  significant digits, ``yes``/``NO`` for flags).
* :func:`csv_text`: rows as CSV (floats by ``repr``, so they read back to the same bits).
* :func:`markdown_table`: a header, its ``---`` line and the rows, as Markdown lines.

Only the standard library and numpy are imported.
"""

from __future__ import annotations

import csv
import io
import math
from typing import Any, Iterable, Sequence

import numpy as np

__all__ = ["json_safe", "num", "value_text", "csv_text", "markdown_row", "markdown_table", "NONE_TEXT"]

NONE_TEXT = "—"
"""What a missing value (``None``) prints as in a table."""


def _nonfinite(v: float, mode: str | None):
    if mode == "string":
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return None


def json_safe(obj: Any, nonfinite: str | None = None) -> Any:
    """A JSON-able copy of ``obj`` (``json.dumps(..., allow_nan=False)`` accepts it).

    Dicts (keys as ``str``), lists and tuples (as lists) are copied recursively; numpy arrays
    become lists, numpy booleans, integers and floats Python ones.  A non-finite float becomes
    ``None`` (default) or, with ``nonfinite="string"``, ``"inf"``, ``"-inf"`` or ``"nan"``.
    """
    if isinstance(obj, dict):
        return {str(k): json_safe(v, nonfinite) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v, nonfinite) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist(), nonfinite)
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else _nonfinite(f, nonfinite)
    if hasattr(obj, "item") and callable(obj.item) and not isinstance(obj, str):  # other numpy scalars
        return json_safe(obj.item(), nonfinite)
    return obj


def num(v: float | None) -> str:
    """A number in a reproduction table: ``0.123``, ``0.01234``; ``never`` for +inf, ``—`` for ``None``."""
    if v is None:
        return NONE_TEXT
    if not math.isfinite(v):
        return "never" if v > 0 else "-inf"
    a = abs(v)
    if a == 0.0:
        return "0"
    if a >= 0.1:
        return f"{v:.3f}"
    return f"{v:.4g}"


def value_text(v: Any) -> str:
    """A cell of the analysis report: ``yes``/``NO`` for flags, four significant digits, ``—`` for ``None``."""
    if isinstance(v, bool):
        return "yes" if v else "NO"
    if isinstance(v, float):
        return "0" if v == 0.0 else f"{v:.4g}"
    if v is None:
        return NONE_TEXT
    return str(v)


def csv_text(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    """``header`` and ``rows`` as CSV text (``\\n`` line ends; ``None`` empty; floats by ``repr``)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        w.writerow(["" if v is None else (repr(v) if isinstance(v, float) else v) for v in r])
    return buf.getvalue()


def _escape(text: str) -> str:
    return text.replace("|", "\\|")


def markdown_row(cells: Sequence[str], escape: bool = False) -> str:
    """One Markdown table row ``| a | b |`` (``escape``: ``|`` inside a cell written ``\\|``)."""
    return "| " + " | ".join(_escape(c) if escape else c for c in cells) + " |"


def markdown_table(header: Sequence[str], rows: Iterable[Sequence[str]] = (), escape: bool = False) -> list[str]:
    """The lines of a Markdown table: the header, the ``|---|`` line, one line per row (cells as text)."""
    lines = [markdown_row(header, escape), "|" + "---|" * len(header)]
    lines += [markdown_row(r, escape) for r in rows]
    return lines
