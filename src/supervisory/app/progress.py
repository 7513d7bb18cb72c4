"""What the ``supervisory`` command shows while it works: one live line on stderr (docs/cli.md, "Progress").

:class:`Progress` is a ``rich`` live display with a spinner, the current stage, a bar with
``done/total`` (chunks or runs), the rate, the elapsed time and the time left.  It refreshes on
a thread of its own, so the elapsed time keeps ticking through a long call that reports nothing
(the first numba compile of the engine's kernel, ~20-30 s).  The library's own notices on the
``supervisory`` logger (:mod:`supervisory.engine.notice`: "compiling ...") are shown above the
line and become the stage while they last.

It is shown only when stderr is a terminal, the output format is a table or Markdown, and
``--quiet`` was not given; otherwise every method is a no-op and the library's notices go
where logging sends them (stderr), or nowhere with ``--quiet``.
"""

from __future__ import annotations

import io
import logging
import time
from typing import Any, Callable

__all__ = ["Progress", "QUIET_FORMATS"]

#: Formats whose output is data for a program: no live display for them.
QUIET_FORMATS = ("json", "csv")

_LOG = "supervisory"


class _ToDisplay(logging.Handler):
    """Shows the ``supervisory`` logger's records above the live line and as its stage."""

    def __init__(self, owner: "Progress"):
        super().__init__(logging.INFO)
        self.owner = owner

    def emit(self, record: logging.LogRecord) -> None:  # pragma: no cover - exercised through the CLI
        try:
            msg = record.getMessage()
        except Exception:  # noqa: BLE001 - a bad record must not break the run
            return
        text = msg.removeprefix("supervisory: ")
        self.owner.log(text)
        if text.startswith("compiling"):  # shown while it lasts, then the stage it interrupted again
            self.owner.note(text.split(" (")[0] + " ...")
        elif text.startswith("compiled"):
            self.owner.note(None)


def _counts(done: int, total: int, done0: int, elapsed: float, unit: str,
            runs_per_step: float | None) -> dict[str, str]:
    """The ``count`` (``done/total unit, rate``) and ``eta`` fields of the line; the rate counts from ``done0``."""
    el = max(elapsed, 1e-9)
    new = done - done0
    rate = f"{new * runs_per_step / el:.3g} runs/s" if runs_per_step else f"{new / el:.3g} {unit}/s"
    eta = ""
    if new > 0 and done < total:
        left = el * (total - done) / new
        eta = f"~{left:.0f} s left" if left < 120 else f"~{left / 60:.1f} min left"
    return {"count": f"{done}/{total} {unit}, {rate}", "eta": eta}


class _Lines(io.TextIOBase):
    """``sys.stderr`` while a :class:`Progress` captures it: each line is printed above the display and is the stage."""

    def __init__(self, owner: "Progress"):
        self.owner = owner
        self.buf = ""

    def writable(self) -> bool:
        return True

    def write(self, text: str) -> int:
        self.buf += text
        while "\n" in self.buf:
            line, self.buf = self.buf.split("\n", 1)
            if line.strip():
                self.owner.log(line)
                self.owner.stage(line.strip())
        return len(text)


class Progress:
    """A live stage/progress line on stderr (a context manager).

    Parameters
    ----------
    title
        What the command does (the start of the line).
    enabled
        Show anything at all (the CLI passes ``False`` for ``--quiet`` and JSON/CSV output).
    console
        A rich console on stderr; the display is shown only when it is a terminal.
    unit
        What ``done/total`` counts (``"chunks"``, ``"runs"``, ``"steps"``).
    capture_stderr
        While shown, take the lines written to ``sys.stderr`` as stages (and print them above).

    Notes
    -----
    Inside the ``with`` block call :meth:`stage` with a stage name (a step counter is shown)
    and :meth:`update` with ``(done, total)``; :meth:`chunks` and :meth:`stages` return these as
    the callbacks the library's ``progress=`` parameters take.
    """

    def __init__(self, title: str, *, enabled: bool = True, console=None, unit: str = "steps",
                 capture_stderr: bool = False):
        self.title = title
        self.capture_stderr = capture_stderr
        self._saved_stderr = None
        self.unit = unit
        self.console = console
        self.enabled = bool(enabled) and console is not None and console.is_terminal
        self._live = None
        self._task = None
        self._handler = None
        self.n_stages = 0
        self._description = title
        self._base: tuple[int, float] | None = None
        self.t0 = time.perf_counter()

    # ------------------------------------------------------------------ context
    def __enter__(self) -> "Progress":
        self.t0 = time.perf_counter()
        if not self.enabled:
            return self
        from rich.progress import BarColumn, Progress as RichProgress, SpinnerColumn, TextColumn, TimeElapsedColumn

        self._live = RichProgress(
            SpinnerColumn(),
            TextColumn("{task.description}", markup=False),
            BarColumn(bar_width=20),
            TextColumn("{task.fields[count]}", markup=False),
            TimeElapsedColumn(),
            TextColumn("{task.fields[eta]}", markup=False),
            console=self.console, transient=True, refresh_per_second=4, redirect_stdout=False,
            redirect_stderr=False)
        self._live.__enter__()
        self._task = self._live.add_task(self.title, total=None, count="", eta="")
        self._handler = _ToDisplay(self)
        logging.getLogger(_LOG).addHandler(self._handler)
        if self.capture_stderr:  # lines the work prints on stderr become stages (bench's own progress lines)
            import sys

            self.console.file = self._saved_stderr = sys.stderr  # the display keeps the real stderr
            sys.stderr = _Lines(self)
        return self

    def __exit__(self, *exc) -> None:
        if self._saved_stderr is not None:
            import sys

            sys.stderr, self._saved_stderr = self._saved_stderr, None
        if self._handler is not None:
            logging.getLogger(_LOG).removeHandler(self._handler)
            self._handler = None
        if self._live is not None:
            self._live.__exit__(*exc)
            self._live = None

    # ------------------------------------------------------------------ what the commands call
    def stage(self, message: str) -> None:
        """Show ``title [k] message`` (``k`` counts the stages)."""
        self.n_stages += 1
        self._description = f"{self.title} [{self.n_stages}] {message}"
        if self._live is not None:  # drawn now: a stage shorter than the 4 Hz refresh is shown too
            self._live.update(self._task, description=self._description, refresh=True)

    def note(self, message: str | None) -> None:
        """Show ``message`` in place of the stage for a while (``None``: the stage again); no stage is counted."""
        if self._live is not None:
            self._live.update(self._task, description=f"{self.title}: {message}" if message else self._description)

    def update(self, done: int, total: int, *, runs_per_step: float | None = None) -> None:
        """Show ``done/total`` of :attr:`unit` with the rate (``runs_per_step``: also runs per second)."""
        if self._live is None:
            return
        now = time.perf_counter()
        if self._base is None:  # the rate counts from the first report (resumed chunks are done, not fast)
            self._base = (done, now if done else self.t0)
        d0, t_base = self._base
        self._live.update(self._task, completed=done, total=total,
                          **_counts(done, total, d0, now - t_base, self.unit, runs_per_step))

    def log(self, text: str) -> None:
        """Print one line above the live display (it stays after the display is gone)."""
        if self._live is not None:
            self._live.console.print(text, markup=False, highlight=False, style="dim")

    def stages(self) -> Callable[[str], None] | None:
        """A ``progress(message)`` callback (:func:`~supervisory.paper.reproduce.reproduce_lorenz`); None when off."""
        return self.stage if self._live is not None else None

    def chunks(self, runs_per_step: float | None = None) -> Callable[[int, int], None] | None:
        """A ``progress(done, total)`` callback (:func:`supervisory.sweep`, batches), or ``None`` when off."""
        if self._live is None:
            return None

        def cb(done: int, total: int) -> None:
            self.update(done, total, runs_per_step=runs_per_step)

        return cb


def quiet_notices(quiet: bool) -> Any:
    """A context manager that silences the ``supervisory`` logger's notices (``--quiet``)."""
    import contextlib

    if not quiet:
        return contextlib.nullcontext()

    @contextlib.contextmanager
    def cm():
        log = logging.getLogger(_LOG)
        old = log.level
        log.setLevel(logging.ERROR)
        try:
            yield
        finally:
            log.setLevel(old)

    return cm()
