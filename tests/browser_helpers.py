"""Open an HTML report in headless Chromium and read back what the browser made of it (issue 18).

:func:`browser_check` copies the report with a small script appended that, once the page has
loaded, writes what the DOM holds (sections, TOC targets, tables, figures, every image's
``naturalWidth``/``naturalHeight``) as JSON into a ``<pre id="browser-check">``; Chromium's
``--dump-dom`` prints the DOM after the scripts ran.  :func:`screenshot` saves a PNG of the page.
Run as ``python tests/browser_helpers.py REPORT.html SHOT.png`` to check a report by hand.
"""

from __future__ import annotations

import html
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

PROBE = """
<script>
window.addEventListener("load", function () {
  var secs = Array.prototype.slice.call(document.querySelectorAll("main > section"));
  var r = {
    title: document.title,
    sections: secs.map(function (s) {
      return {id: s.id, title: (s.querySelector("h2") || {}).textContent || "",
              tables: s.querySelectorAll("table").length, figures: s.querySelectorAll("figure img").length,
              rows: s.querySelectorAll("tbody tr").length};
    }),
    toc: Array.prototype.slice.call(document.querySelectorAll("nav#toc a")).map(function (a) {
      var id = a.getAttribute("href").slice(1);
      return {href: a.getAttribute("href"), target: !!document.getElementById(id)};
    }),
    images: Array.prototype.slice.call(document.images).map(function (i) {
      return {w: i.naturalWidth, h: i.naturalHeight, complete: i.complete, alt: i.alt};
    }),
    tables: document.querySelectorAll("table").length,
    height: document.documentElement.scrollHeight
  };
  var pre = document.createElement("pre");
  pre.id = "browser-check";
  pre.textContent = JSON.stringify(r);
  document.body.appendChild(pre);
});
</script>
"""


def chromium() -> str | None:
    """The Chromium executable (``chromium``, ``chromium-browser`` or ``google-chrome``), or ``None``."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def _run(args: list[str], timeout: float = 120.0) -> subprocess.CompletedProcess:
    exe = chromium()
    if exe is None:
        raise RuntimeError("no Chromium on PATH (Debian: apt-get install chromium; .ci/run installs it)")
    with tempfile.TemporaryDirectory(prefix="chromium-profile-") as profile:
        cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
               "--no-first-run", "--disable-extensions", f"--user-data-dir={profile}", *args]
        return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False)


def browser_check(report: Path) -> dict:
    """What headless Chromium finds in ``report`` once loaded (see the module docstring)."""
    page = Path(report).read_text(encoding="utf-8")
    probed = page.replace("</body>", PROBE + "</body>") if "</body>" in page else page + PROBE
    with tempfile.TemporaryDirectory(prefix="report-check-") as d:
        copy = Path(d) / "probed.html"
        copy.write_text(probed, encoding="utf-8")
        p = _run(["--virtual-time-budget=10000", "--dump-dom", copy.resolve().as_uri()])
    m = re.search(r'<pre id="browser-check">(.*?)</pre>', p.stdout, re.S)
    if m is None:
        raise RuntimeError(f"the browser wrote no check (exit {p.returncode}): {p.stderr[-2000:]}")
    return json.loads(html.unescape(m.group(1)))


def screenshot(report: Path, png: Path, width: int = 1280, height: int | None = None) -> Path:
    """A PNG of ``report`` as Chromium draws it (``height`` default: the page's own, at most 12000 px)."""
    if height is None:
        height = min(12000, int(browser_check(report)["height"]) + 40)
    png = Path(png)
    png.parent.mkdir(parents=True, exist_ok=True)
    p = _run([f"--screenshot={png.resolve()}", f"--window-size={width},{height}", "--hide-scrollbars",
              Path(report).resolve().as_uri()])
    if not png.is_file() or png.stat().st_size == 0:
        raise RuntimeError(f"no screenshot written (exit {p.returncode}): {p.stderr[-2000:]}")
    return png


if __name__ == "__main__":  # pragma: no cover - a tool
    rep, shot = Path(sys.argv[1]), Path(sys.argv[2]) if len(sys.argv) > 2 else None
    res = browser_check(rep)
    print(json.dumps({k: v for k, v in res.items() if k != "images"}, indent=1))
    print("images:", len(res["images"]), "broken:", sum(1 for i in res["images"] if not i["w"]))
    if shot:
        print("screenshot:", screenshot(rep, shot))
    os._exit(0)
