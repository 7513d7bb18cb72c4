"""Where generated sources live: a directory only this user can write (or the user's ``NUMBA_CACHE_DIR``).

The generated functions of declarative models (``models/_codegen.py``) and the system functions of the
numba engine (``engine/numba/sysfn.py``) are written to files so that numba can cache their machine code
next to them, and numba's cache files are pickles: a directory another user could write would let them
plant code.  So without ``NUMBA_CACHE_DIR`` (the user's own choice, used as given) the directory is
``<tmp>/supervisory-numba-<uid>``, created with mode 0o700 and used only while it is a real directory (no
symbolic link) owned by this user and writable by nobody else; otherwise nothing is written and the
functions are compiled in memory, once per process (docs/engines.md, "JIT compilation and caching").
"""

from __future__ import annotations

import os
import stat
import tempfile

__all__ = ["generated_dir"]


def generated_dir(sub: str) -> str | None:
    """The directory for generated sources of kind ``sub``, or ``None`` when there is no safe one."""
    base = os.environ.get("NUMBA_CACHE_DIR")
    if not base:
        uid = os.getuid() if hasattr(os, "getuid") else None
        base = os.path.join(tempfile.gettempdir(), "supervisory-numba" + ("" if uid is None else f"-{uid}"))
        if not _private(base):
            return None
    return os.path.join(base, sub)


def _private(path: str) -> bool:
    """Whether ``path`` is (now) a directory of this user's that no one else can write."""
    try:
        os.makedirs(path, mode=0o700, exist_ok=True)
        st = os.lstat(path)
    except OSError:
        return False
    if not stat.S_ISDIR(st.st_mode):  # a symbolic link or a file in its place
        return False
    if hasattr(os, "getuid") and st.st_uid != os.getuid():
        return False
    return not st.st_mode & (stat.S_IWGRP | stat.S_IWOTH)
