"""A damaged entry of numba's disk cache reads as a miss: numba compiles the function again and overwrites it.

numba (0.59-0.68) unpickles a cache index (``.nbi``) and a data file (``.nbc``) without a guard: a truncated
or otherwise damaged file raises ``UnpicklingError`` (or worse) from every later compile of that function, in
every process, until someone deletes the file.  For the engine that meant a permanent ``ConfigError`` telling
the user to switch engines.  :func:`install` wraps two of numba's cache methods once (on the first import of
the numba engine): loading an overload whose index or data cannot be read returns "not cached", and reading
an index that cannot be read returns an empty one, so the compile that follows saves a fresh entry over it.
One line on the ``supervisory`` logger names the file.  If numba's cache classes ever look different, nothing
is wrapped and numba behaves as it does (docs/engines.md, "Compile time").
"""

from __future__ import annotations

import functools
import logging

LOG = logging.getLogger("supervisory")

_SAID: set = set()


def _note(path, exc) -> None:
    if path not in _SAID:
        _SAID.add(path)
        LOG.warning("supervisory: ignored a damaged numba cache entry (%s: %s: %s); compiling it again",
                    path, type(exc).__name__, str(exc)[:120])


def install() -> bool:
    """Wrap numba's cache loading (once); whether it is wrapped."""
    try:
        from numba.core import caching
    except ImportError:  # pragma: no cover - numba always has it
        return False
    index_cls, cache_cls = getattr(caching, "IndexDataCacheFile", None), getattr(caching, "Cache", None)
    load_index = getattr(index_cls, "_load_index", None)
    load_overload = getattr(cache_cls, "_load_overload", None)
    if load_index is None or load_overload is None:
        return False
    if getattr(load_index, "_supervisory_guard", False):
        return True

    @functools.wraps(load_index)
    def guarded_index(self):
        try:
            return load_index(self)
        except Exception as exc:  # a damaged index: empty (the next save writes a fresh one)
            _note(getattr(self, "_index_path", "?"), exc)
            return {}

    @functools.wraps(load_overload)
    def guarded_overload(self, sig, target_context):
        try:
            return load_overload(self, sig, target_context)
        except Exception as exc:  # a damaged data file (or one numba cannot rebuild): not cached
            _note(getattr(getattr(self, "_cache_file", None), "_index_path", "?"), exc)
            return None

    guarded_index._supervisory_guard = True
    guarded_overload._supervisory_guard = True
    index_cls._load_index = guarded_index
    cache_cls._load_overload = guarded_overload
    return True
