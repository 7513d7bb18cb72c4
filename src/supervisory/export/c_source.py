"""The supervisor as dependency-free C: ``export_c`` (docs/deployment.md).

The generated ``name.h`` / ``name.c`` hold the design as ``static const`` data and the library's
rules (``engine/logic.py``, ``engine/sampling.Decider``) with the same operations in the same order;
``README.md`` documents the API, the data and the design's fingerprint.  Everything is checked
before anything is written, and the files are written to a temporary directory first and moved
into place, so a failure leaves nothing half-written.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from pathlib import Path

from ..errors import ConfigError
from .design import ExportedDesign, check_c_name, exported_design

__all__ = ["export_c", "render_c", "writable_target"]


def _c(v: float) -> str:
    """A C99 double literal with the exact value (hexadecimal, so no decimal rounding on either side)."""
    v = float(v)
    if math.isnan(v):
        return "NAN"
    if math.isinf(v):
        return "HUGE_VAL" if v > 0 else "(-HUGE_VAL)"
    return v.hex()


def _cstr(s: str) -> str:
    out = []
    for b in s.encode("utf-8"):
        ch = chr(b)
        if ch in '"\\?':
            out.append("\\" + ch)
        elif 0x20 <= b < 0x7F:
            out.append(ch)
        else:
            out.append(f"\\{b:03o}")
    return '"' + "".join(out) + '"'


def _env():
    import jinja2

    env = jinja2.Environment(loader=jinja2.PackageLoader("supervisory.export", "templates"), trim_blocks=True,
                             lstrip_blocks=True, keep_trailing_newline=True, undefined=jinja2.StrictUndefined,
                             autoescape=False)
    env.filters["c"] = _c
    env.filters["r"] = lambda v: repr(float(v))
    env.filters["cstr"] = _cstr
    return env


def _context(d: ExportedDesign, name: str) -> dict:
    closed = any(e is not None for e in d.dwell_exp)
    ex = [e or (0.0, 0.0, 0.0) for e in d.dwell_exp]
    quant = None if d.quantization is None else (list(d.quantization) * d.p if len(d.quantization) == 1
                                                 else list(d.quantization))
    return dict(d=d, name=name, NAME=name.upper(), closed=closed, quant=quant,
                closed_flags=[int(e is not None) for e in d.dwell_exp], gains=[e[0] for e in ex],
                rates=[e[1] for e in ex], targets=[e[2] for e in ex])


def render_c(d: ExportedDesign, name: str) -> dict[str, str]:
    """``{file name: text}`` of the C export of ``d`` (``name.h``, ``name.c``, ``README.md``)."""
    env = _env()
    ctx = _context(d, name)
    return {f"{name}.h": env.get_template("supervisor.h.j2").render(ctx),
            f"{name}.c": env.get_template("supervisor.c.j2").render(ctx),
            "README.md": env.get_template("README.md.j2").render(ctx)}


def writable_target(path, field: str) -> Path:
    """``path`` as a Path whose nearest existing ancestor is a writable directory (else a ConfigError naming ``field``)."""
    if isinstance(path, bytes) or not isinstance(path, (str, os.PathLike)):
        raise ConfigError(field, f"must be a path, got {type(path).__name__}")
    p = Path(path)
    if str(p) == "":
        raise ConfigError(field, "is empty")
    anc = p.absolute()
    while not anc.exists():
        anc = anc.parent
    if not anc.is_dir():
        raise ConfigError(field, f"{str(anc)!r} is not a directory")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise ConfigError(field, f"{str(anc)!r} is not writable")
    return p


def _write_files(files: dict[str, str], directory: Path, field: str) -> None:
    """Write ``files`` into ``directory`` through a temporary directory beside it, then move them in."""
    if directory.exists() and not directory.is_dir():
        raise ConfigError(field, f"{str(directory)!r} exists and is not a directory")
    if directory.exists():
        for f in files:
            if (directory / f).is_dir():
                raise ConfigError(field, f"{str(directory / f)!r} is a directory")
    parent = directory.absolute().parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=".supervisory-export-", dir=parent))
    except OSError as exc:
        raise ConfigError(field, f"cannot write in {str(parent)!r}: {exc.strerror or exc}") from None
    try:
        for f, text in files.items():
            (tmp / f).write_text(text, encoding="utf-8")
        if not directory.exists():
            os.replace(tmp, directory)
            return
        if not os.access(directory, os.W_OK | os.X_OK):
            raise ConfigError(field, f"{str(directory)!r} is not writable")
        for f in files:
            os.replace(tmp / f, directory / f)
    except OSError as exc:
        raise ConfigError(field, f"cannot write {str(directory)!r}: {exc.strerror or exc}") from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def export_c(supervisor, directory, *, name: str = "supervisor", outputs: int | None = None,
             mode_names=None) -> Path:
    """Write ``name.h``, ``name.c`` and ``README.md`` of the sampled ``supervisor`` into ``directory``.

    Parameters
    ----------
    supervisor
        A :class:`~supervisory.SampledSupervisor` over a hysteresis, dwell-time (constant dwell
        times, or a :class:`~supervisory.analysis.dwell.DwellTimeFunction` of exponential bounds)
        or fixed-mode supervisor.
    directory
        Created if missing; existing files of the same names are replaced.
    name
        The C prefix of every exported name (a C identifier).
    outputs
        The output dimension ``p`` (default: from a per-component quantization or noise, else 1).
    mode_names
        The system's modes in order: the mode indices the C returns index this list (default: the
        supervisor's modes in order of first use).

    Returns the directory.  Raises :class:`~supervisory.ConfigError` naming the argument for a
    supervisor that is not sampled, a dwell function without a closed form, a name that is not a C
    identifier, an output dimension that does not fit the design, or a directory that cannot be
    written; then nothing is written.
    """
    name = check_c_name(name, "name")
    d = exported_design(supervisor, outputs=outputs, mode_names=mode_names)
    directory = writable_target(directory, "directory")
    _write_files(render_c(d, name), directory, "directory")
    return directory
