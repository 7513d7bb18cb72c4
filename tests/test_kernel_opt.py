"""The kernels compile at LLVM -O1 without changing numba's level for anyone else (docs/engines.md, "Compile time")."""

from __future__ import annotations

from numba.core import config

from supervisory.engine.numba import precompile


def test_the_level_is_lowered_only_inside_and_restored(monkeypatch):
    monkeypatch.delenv("NUMBA_OPT", raising=False)
    before = config.OPT
    with precompile.kernel_opt_level():
        assert int(config.OPT) == precompile.KERNEL_OPT == 1
        assert type(config.OPT) is type(before)
    assert config.OPT is before


def test_restored_after_an_error(monkeypatch):
    monkeypatch.delenv("NUMBA_OPT", raising=False)
    before = config.OPT
    try:
        with precompile.kernel_opt_level():
            raise RuntimeError("compile failed")
    except RuntimeError:
        pass
    assert config.OPT is before


def test_a_user_level_is_kept(monkeypatch):
    monkeypatch.setenv("NUMBA_OPT", "1")
    before = config.OPT
    with precompile.kernel_opt_level():
        assert config.OPT is before
