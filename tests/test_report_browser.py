"""The HTML report in a real browser (issue 18): headless Chromium opens it, the DOM has every part, no image is broken.

Chromium (Debian's ``chromium``; ``.ci/run`` installs it when missing) loads each report of
:mod:`report_fixtures` with a probe script (tests/browser_helpers.py) and reports what its DOM
holds.  A screenshot of each is saved under the test's tmp dir and, when
``SUPERVISORY_SCREENSHOT_DIR`` is set, there too.  A missing browser is a failure, not a skip.
"""

from __future__ import annotations

import os
import re
import shutil
import struct
from pathlib import Path

import pytest

from browser_helpers import browser_check, chromium, screenshot
from report_fixtures import EXPECTED


@pytest.fixture(scope="module")
def reports(report_files):
    assert chromium() is not None, "no Chromium on PATH: apt-get install chromium (.ci/run does it)"
    return report_files


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_report_in_headless_chromium(reports, name, tmp_path):
    _scn, rep = reports[name]
    got = browser_check(rep)
    raw = rep.read_text(encoding="utf-8")
    assert got["title"].startswith(re.search(r"<title>(.*?) —", raw).group(1).replace("&lt;", "<")
                                   .replace("&gt;", ">").replace("&amp;", "&"))
    secs = {s["id"]: s for s in got["sections"]}
    for sid, (tables, figures) in EXPECTED[name].items():
        assert sid in secs, sid
        assert secs[sid]["tables"] >= tables and secs[sid]["figures"] >= figures, secs[sid]
        assert secs[sid]["title"].strip()
    assert [t["href"] for t in got["toc"]] == [f"#{s['id']}" for s in got["sections"]]
    assert all(t["target"] for t in got["toc"])
    assert got["tables"] == raw.count("<table")
    imgs = got["images"]
    assert len(imgs) == raw.count("<img ") and imgs
    broken = [i for i in imgs if not (i["complete"] and i["w"] > 0 and i["h"] > 0)]
    assert broken == [], broken
    png = screenshot(rep, tmp_path / f"report-{name}.png")
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    w, h = struct.unpack(">II", data[16:24])
    assert w == 1280 and h > 1000
    keep = os.environ.get("SUPERVISORY_SCREENSHOT_DIR")
    if keep:
        Path(keep).mkdir(parents=True, exist_ok=True)
        shutil.copy(png, Path(keep) / png.name)
