"""Short reprs of the result objects: one screen of text, a compact HTML table for notebooks (docs/notebook.md).

Frozen dataclasses print every field, arrays included: pages for one run.  A result class
derives from :class:`Summarized` (with ``@dataclass(repr=False)``) and defines ``_summary()``
returning a :class:`Summary`; its ``repr`` is then :meth:`Summary.text` (at most
:data:`MAX_LINES` lines of at most :data:`MAX_COLUMNS` characters) and ``_repr_html_`` (what
Jupyter shows) :meth:`Summary.html`, every value escaped.
"""

from __future__ import annotations

import html
import math
from dataclasses import dataclass, field
from typing import Any, Sequence

__all__ = ["Summary", "Summarized", "value", "MAX_LINES", "MAX_COLUMNS", "MAX_ROWS"]

MAX_LINES = 25
MAX_COLUMNS = 100
#: Table rows shown before "… n more rows".
MAX_ROWS = 12


def value(v: Any) -> str:
    """A number as a short string (4 significant digits; ``inf``, ``nan``), anything else by ``str``."""
    if isinstance(v, bool) or v is None:
        return str(v)
    if isinstance(v, int):
        return str(v)
    try:
        f = float(v)
    except (TypeError, ValueError):
        return str(v)
    if math.isnan(f):
        return "nan"
    if math.isinf(f):
        return "inf" if f > 0 else "-inf"
    if f == int(f) and abs(f) < 1e6:
        return str(int(f))
    return f"{f:.4g}"


def _clip(line: str, width: int = MAX_COLUMNS) -> str:
    line = " ".join(line.split()) if "\n" in line else line
    return line if len(line) <= width else line[: width - 1] + "…"


@dataclass(frozen=True)
class Summary:
    """What a result shows of itself.

    Attributes
    ----------
    title
        One line, e.g. ``"SimulationResult: completed, 12 switches"``.
    fields
        ``(label, value)`` pairs (status, switches, settings, metrics ...).
    columns, rows
        An optional table (rows of strings): per supervisor, per observer ...
    notes
        Lines under the table.
    text_columns, text_rows
        A narrower table for :meth:`text` (default the same as the HTML's).
    """

    title: str
    fields: Sequence[tuple[str, str]] = ()
    columns: Sequence[str] = ()
    rows: Sequence[Sequence[str]] = ()
    notes: Sequence[str] = field(default_factory=tuple)
    text_columns: Sequence[str] | None = None
    text_rows: Sequence[Sequence[str]] | None = None

    def text(self) -> str:
        """Plain text, at most :data:`MAX_LINES` lines of :data:`MAX_COLUMNS` characters."""
        lines = [_clip(self.title)]
        width = max((len(k) for k, _ in self.fields), default=0)
        lines += [_clip(f"  {k:<{width}}  {v}") for k, v in self.fields]
        columns = self.columns if self.text_columns is None else self.text_columns
        rows = self.rows if self.text_rows is None else self.text_rows
        if columns:
            shown = [list(map(str, r)) for r in rows[:MAX_ROWS]]
            ws = [max([len(c)] + [len(r[j]) for r in shown if j < len(r)]) for j, c in enumerate(columns)]
            lines.append(_clip("  " + "  ".join(c.ljust(w) for c, w in zip(columns, ws)).rstrip()))
            lines += [_clip("  " + "  ".join(x.ljust(w) for x, w in zip(r, ws)).rstrip()) for r in shown]
            if len(rows) > MAX_ROWS:
                lines.append(f"  … {len(rows) - MAX_ROWS} more rows")
        lines += [_clip("  " + n) for n in self.notes]
        if len(lines) > MAX_LINES:
            lines = lines[: MAX_LINES - 1] + [f"  … ({len(lines) - MAX_LINES + 1} more lines)"]
        return "\n".join(lines)

    def html(self) -> str:
        """A compact HTML fragment (a title and one or two tables), every value escaped."""
        e = html.escape
        out = ['<div class="supervisory-summary">', f"<p><strong>{e(self.title)}</strong></p>"]
        if self.fields:
            out.append('<table class="supervisory-fields"><tbody>')
            out += [f'<tr><th style="text-align:left">{e(k)}</th><td style="text-align:left">{e(v)}</td></tr>'
                    for k, v in self.fields]
            out.append("</tbody></table>")
        if self.columns:
            out.append('<table class="supervisory-table"><thead><tr>'
                       + "".join(f"<th>{e(c)}</th>" for c in self.columns) + "</tr></thead><tbody>")
            out += ["<tr>" + "".join(f"<td>{e(str(x))}</td>" for x in r) + "</tr>" for r in self.rows]
            out.append("</tbody></table>")
        out += [f"<p>{e(n)}</p>" for n in self.notes]
        out.append("</div>")
        return "\n".join(out)


class Summarized:
    """Mixin: ``repr`` and ``_repr_html_`` from ``self._summary()`` (use with ``@dataclass(repr=False)``)."""

    __slots__ = ()

    def _summary(self) -> Summary:  # pragma: no cover - every subclass defines it
        raise NotImplementedError

    def __repr__(self) -> str:
        return self._summary().text()

    def _repr_html_(self) -> str:
        return self._summary().html()
