"""The supervisor as an FMI 2.0 co-simulation FMU: ``export_fmu`` (docs/deployment.md).

The FMU wraps the C of :func:`~supervisory.export.export_c` (its ``sources/``) and a shared library
built for this platform with the system C compiler (``binaries/<platform>/``).  FMI 2.0 rather than
3.0: every importer at hand (FMPy, the tools that import co-simulation FMUs) runs 2.0, the
supervisor needs nothing 3.0 adds (clocks would be the natural model of the sample instants, but
a fixed communication step equal to the period does the same here), and 2.0 is what FMPy validates
most completely.
"""

from __future__ import annotations

import os
import platform
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from pathlib import Path

from ..errors import ConfigError
from .c_source import _env, render_c, writable_target
from .design import check_c_name, exported_design

__all__ = ["export_fmu", "FMU_CFLAGS"]

FMU_CFLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-fPIC", "-shared", "-fvisibility=hidden")
"""How the FMU's shared library is compiled (no -ffast-math, no contraction: the library's doubles)."""


def _platform() -> tuple[str, str]:
    sysname, machine = platform.system(), platform.machine().lower()
    bits64 = machine in ("x86_64", "amd64", "aarch64", "arm64")
    if sysname == "Linux":
        return ("linux64" if bits64 else "linux32"), ".so"
    if sysname == "Darwin":
        return "darwin64", ".dylib"
    raise ConfigError("path", f"building the FMU's binary on {sysname} is not supported (Linux and macOS are)")


def _compiler(compiler) -> str:
    cc = compiler or os.environ.get("CC") or "cc"
    found = shutil.which(cc)
    if found is None:
        raise ConfigError("compiler", f"no C compiler {cc!r} on PATH (the FMU's binary is built with it)")
    return found


def export_fmu(supervisor, path, *, name: str = "supervisor", outputs: int | None = None, mode_names=None,
               compiler: str | None = None) -> Path:
    """Write the FMI 2.0 co-simulation FMU ``path`` (a ``.fmu`` file) of the sampled ``supervisor``.

    Inputs ``y[1]..y[p]`` (Real: the measured output, noise included, before quantization), outputs
    ``mode`` and ``interval`` (Integer), no parameters (the levels are the design: changing them
    would void its analysis), the sample period as the default (and only) communication step.
    ``name`` (a C identifier) is the model identifier; ``outputs`` and ``mode_names`` as in
    :func:`~supervisory.export.export_c`; ``compiler`` defaults to ``$CC`` or ``cc``.

    Raises :class:`~supervisory.ConfigError` naming the argument (as ``export_c``, and for a path
    that is a directory or cannot be written, a missing compiler, or a failed compilation);
    the FMU is built in a temporary directory and moved into place only when complete.
    """
    name = check_c_name(name, "name")
    d = exported_design(supervisor, outputs=outputs, mode_names=mode_names)
    target = writable_target(path, "path")
    if target.is_dir():
        raise ConfigError("path", f"{str(target)!r} is a directory; give the path of a .fmu file")
    if target.suffix != ".fmu":
        raise ConfigError("path", f"must end in .fmu, got {str(target)!r}")
    plat, ext = _platform()
    cc = _compiler(compiler)
    guid = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"supervisory:{d.fingerprint}:{name}:{d.p}")) + "}"
    files = render_c(d, name)
    env = _env()
    ctx = dict(d=d, name=name, NAME=name.upper(), guid=guid, deps=" ".join(str(i + 1) for i in range(d.p)))
    files[f"{name}_fmi2.c"] = env.get_template("fmi2_wrapper.c.j2").render(ctx)
    xml = env.get_template("modelDescription.xml.j2").render(ctx)
    parent = target.absolute().parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=".supervisory-fmu-", dir=parent))
    except OSError as exc:
        raise ConfigError("path", f"cannot write in {str(parent)!r}: {exc.strerror or exc}") from None
    try:
        src = tmp / "sources"
        src.mkdir()
        for f, text in files.items():
            (src / f).write_text(text, encoding="utf-8")
        binary = tmp / "binaries" / plat / f"{name}{ext}"
        binary.parent.mkdir(parents=True)
        cmd = [cc, *FMU_CFLAGS, "-o", str(binary), str(src / f"{name}.c"), str(src / f"{name}_fmi2.c"), "-lm"]
        p = subprocess.run(cmd, capture_output=True, text=True)
        if p.returncode != 0:
            raise ConfigError("compiler", f"{' '.join(cmd)} failed: {p.stderr.strip()[:2000]}")
        (tmp / "modelDescription.xml").write_text(xml, encoding="utf-8")
        zpath = tmp / "out.fmu"
        with zipfile.ZipFile(zpath, "w", zipfile.ZIP_DEFLATED) as z:
            z.write(tmp / "modelDescription.xml", "modelDescription.xml")
            for f in sorted(files):
                z.write(src / f, f"sources/{f}")
            z.write(binary, f"binaries/{plat}/{binary.name}")
        os.replace(zpath, target)
    except OSError as exc:
        raise ConfigError("path", f"cannot write {str(target)!r}: {exc.strerror or exc}") from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return target
