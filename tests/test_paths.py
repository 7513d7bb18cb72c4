"""Generated sources go only to a directory this user owns and no one else can write (supervisory._paths)."""

from __future__ import annotations

import os
import stat
import tempfile

import pytest

from supervisory import _paths

pytestmark = pytest.mark.skipif(not hasattr(os, "getuid"), reason="POSIX ownership")


@pytest.fixture
def tmp_root(tmp_path, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setattr(tempfile, "gettempdir", lambda: str(tmp_path))
    return tmp_path / f"supervisory-numba-{os.getuid()}"


def test_a_private_directory_is_made_and_used(tmp_root):
    d = _paths.generated_dir("supervisory_models")
    assert d == str(tmp_root / "supervisory_models")
    assert stat.S_IMODE(os.lstat(tmp_root).st_mode) & 0o077 == 0  # (0o700, whatever the umask adds)


def test_a_directory_others_can_write_is_not_used(tmp_root):
    tmp_root.mkdir()
    os.chmod(tmp_root, 0o777)
    assert _paths.generated_dir("supervisory_models") is None
    os.chmod(tmp_root, 0o700)
    assert _paths.generated_dir("supervisory_models") is not None


def test_a_symbolic_link_in_its_place_is_not_used(tmp_root, tmp_path):
    elsewhere = tmp_path / "planted"
    elsewhere.mkdir(mode=0o700)
    os.symlink(elsewhere, tmp_root)
    assert _paths.generated_dir("supervisory_sysfn") is None


def test_the_users_numba_cache_dir_is_used_as_given(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    assert _paths.generated_dir("supervisory_models") == str(tmp_path / "mine" / "supervisory_models")


def test_without_a_safe_directory_a_model_still_builds_in_memory(tmp_root, monkeypatch):
    import numpy as np

    import supervisory as sv
    from supervisory.models import _codegen, linear_family

    tmp_root.mkdir()
    os.chmod(tmp_root, 0o777)
    monkeypatch.setattr(_codegen, "_MODULES", {})
    fam = linear_family((np.array([[-1.0]]), np.array([[1.0]]), np.array([[1.0]])), {"a": [[2.0]]})
    assert fam.modes["a"].rhs.__code__.co_filename.startswith("<")  # no file written
    assert not any(tmp_root.iterdir())
    r = sv.simulate(fam, sv.FixedMode("a"), [1.0], (0.0, 1.0), rtol=1e-10, atol=1e-12)
    assert r.x[-1, 0] == pytest.approx(np.exp(-3.0), rel=1e-8)
