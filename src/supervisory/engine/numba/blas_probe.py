"""numba's BLAS probe answered without importing all of scipy.linalg (docs/engines.md, "Compile time").

The first time numba compiles or loads a function from its disk cache in a process, it imports its array
library (``numba.np.arraymath``), whose import asks whether a BLAS is there: ``import
scipy.linalg.cython_blas``.  That statement executes the whole of ``scipy.linalg``'s ``__init__`` first
(0.15-0.25 s on this machine, a quarter of a warm start to the first result), although the probe only needs
the one extension module.  :func:`import_numba_arrays` imports ``numba.np.arraymath`` with that extension
module loaded on its own, from scipy's folder and under its own name, so numba's probe finds it (and runs its
integer-width check on it as before); then it takes the module out of ``sys.modules`` again.  A later
``import scipy.linalg.cython_blas`` (numba's first BLAS call at run time does one) goes the usual way, through
``scipy.linalg``, and gets the same module object back (Cython keeps one module per process), so nothing
outside this one import sees a difference.  If ``numba.np.arraymath`` or ``scipy.linalg`` is already imported,
or the extension cannot be found or loaded, numba imports as it always does.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import os
import sys

BLAS_MODULE = "scipy.linalg.cython_blas"


def _load_blas_extension():
    """``scipy.linalg.cython_blas`` loaded by itself (into ``sys.modules``), or ``None``."""
    try:
        scipy_spec = importlib.util.find_spec("scipy")
        if scipy_spec is None or not scipy_spec.submodule_search_locations:
            return None
        for folder in scipy_spec.submodule_search_locations:
            for suffix in importlib.machinery.EXTENSION_SUFFIXES:
                path = os.path.join(folder, "linalg", "cython_blas" + suffix)
                if os.path.isfile(path):
                    loader = importlib.machinery.ExtensionFileLoader(BLAS_MODULE, path)
                    spec = importlib.util.spec_from_file_location(BLAS_MODULE, path, loader=loader)
                    module = importlib.util.module_from_spec(spec)
                    sys.modules[BLAS_MODULE] = module
                    try:
                        spec.loader.exec_module(module)
                    except BaseException:
                        sys.modules.pop(BLAS_MODULE, None)
                        raise
                    return module
    except Exception:  # (any surprise: numba imports scipy.linalg as it does without us)
        return None
    return None


def import_numba_arrays() -> bool:
    """Import ``numba.np.arraymath`` (numba's BLAS probe) without importing ``scipy.linalg``; whether the
    shortcut was taken."""
    if "numba.np.arraymath" in sys.modules or "scipy.linalg" in sys.modules or BLAS_MODULE in sys.modules:
        return False
    module = _load_blas_extension()
    try:
        import numba.np.arraymath  # noqa: F401  (its import runs the probe)
    finally:
        if module is not None and sys.modules.get(BLAS_MODULE) is module:
            del sys.modules[BLAS_MODULE]
    return module is not None
