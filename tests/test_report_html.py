"""``supervisory report`` without a browser (issue 18): the HTML is well formed, self-contained and says what ran.

* tags balanced, ids unique, every TOC entry has its section and every section its TOC entry;
* no external URL anywhere (every ``src``/``href`` is a ``data:`` URI or an ``#anchor``), every
  image a PNG with a positive size;
* the content checked against the objects themselves: the scenario text, the partition, and
  the status, switches and metrics of the same scenario run again here; the sweep's per-supervisor
  medians;
* the template is package data; bad targets are one-line user errors.
"""

from __future__ import annotations

import base64
import html as _html
import struct
import tomllib
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from supervisory.app.cli import main
from supervisory.core.reprs import value
from supervisory.io.formats import value_text

from report_fixtures import EXPECTED

VOID = {"area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta", "source", "track", "wbr"}


class Page(HTMLParser):
    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.stack, self.errors, self.ids, self.urls = [], [], [], []
        self.sections, self.toc, self.imgs, self.text = [], [], [], []
        self.tables_in = {}
        self._section = None
        self._nav = False
        self.style = []
        self._in_style = False

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag not in VOID:
            self.stack.append(tag)
        if "id" in a:
            self.ids.append(a["id"])
        for k in ("src", "href", "action", "data", "poster", "srcset"):
            if k in a:
                self.urls.append((tag, k, a[k]))
        if tag == "section":
            self._section = a.get("id")
            self.sections.append(self._section)
            self.tables_in[self._section] = [0, 0]
        if tag == "nav" and a.get("id") == "toc":
            self._nav = True
        if tag == "a" and self._nav:
            self.toc.append(a.get("href"))
        if tag == "table" and self._section:
            self.tables_in[self._section][0] += 1
        if tag == "img":
            self.imgs.append(a)
            if self._section:
                self.tables_in[self._section][1] += 1
        if tag == "style":
            self._in_style = True

    def handle_endtag(self, tag):
        if tag in VOID:
            return
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> but open: {self.stack[-3:]}")
            return
        self.stack.pop()
        if tag == "section":
            self._section = None
        if tag == "nav":
            self._nav = False
        if tag == "style":
            self._in_style = False

    def handle_data(self, data):
        (self.style if self._in_style else self.text).append(data)


def parse(path: Path) -> Page:
    p = Page()
    p.feed(path.read_text(encoding="utf-8"))
    p.close()
    return p


@pytest.fixture(scope="module")
def reports(report_files):
    return report_files


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_report_is_well_formed_and_self_contained(reports, name):
    _scn, rep = reports[name]
    page = parse(rep)
    assert page.errors == [] and page.stack == [], (page.errors, page.stack)
    assert len(page.ids) == len(set(page.ids)), "duplicate ids"
    assert page.toc == [f"#{s}" for s in page.sections]  # one TOC entry per section, in order
    assert set(EXPECTED[name]) <= set(page.sections)
    for sid, (tables, figures) in EXPECTED[name].items():
        got = page.tables_in[sid]
        assert got[0] >= tables and got[1] >= figures, (sid, got)
    for tag, attr, url in page.urls:
        assert url.startswith("#") or url.startswith("data:image/png;base64,"), (tag, attr, url[:80])
    raw = rep.read_text(encoding="utf-8")
    assert "http://" not in raw and "https://" not in raw and "//cdn" not in raw
    css = "".join(page.style)
    assert "@media print" in css and "url(" not in css and "@import" not in css
    assert "<script" not in raw.lower()
    assert page.imgs
    for img in page.imgs:
        assert img.get("alt")
        data = base64.b64decode(img["src"].split(",", 1)[1])
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
        w, h = struct.unpack(">II", data[16:24])
        assert w > 100 and h > 100


def test_single_run_report_says_what_ran(reports):
    from supervisory.io.scenario import run_scenario

    scn, rep = reports["pendulum"]
    page = parse(rep)
    text = "".join(page.text)
    assert scn.read_text(encoding="utf-8") in text  # the scenario text, escaped and shown as it is
    raw = rep.read_text(encoding="utf-8")
    assert "<run>" not in raw and "&lt;run&gt;" in raw  # the name is escaped
    spec = tomllib.loads(scn.read_text(encoding="utf-8"))
    import supervisory

    for needle in (f"supervisory {supervisory.__version__}", "dwell time (eq. 3)", spec["run"]["engine"],
                   f"rtol={spec['run']['options']['rtol']}"):
        assert needle in text, needle
    from supervisory.cases import pendulum as P

    part = P.pendulum_partition(spec["supervisor"]["entry_ratio"])
    assert ", ".join(value(v) for v in part.levels[1:]) in text
    assert ", ".join(value(v) for v in part.entry) in text
    assert ", ".join(part.modes) in text
    r = run_scenario(scn)
    assert f"status{r.status.value}" in text.replace("\n", "").replace(" ", "")
    assert f"{r.n_switches} switches, status {r.status.value}" in text  # the figure's caption
    for k, v in r.metrics.items():
        assert f"<td>{k}</td><td>{_html.escape(value_text(v))}</td>" in raw, k
    assert "Assumption 2" in text


def test_sweep_report_has_the_per_supervisor_medians(reports):
    from supervisory.io.scenario import run_scenario

    scn, rep = reports["sweep"]
    raw = rep.read_text(encoding="utf-8")
    res = run_scenario(scn)
    summ = res.summary()
    for name, row in summ.items():
        assert f"<td>{name}</td><td>{row['runs']}</td>" in raw
        q = row["J_e"]
        assert f"{value(q[0.5])} [{value(q[0.1])}, {value(q[0.9])}]" in raw
    assert raw.count("<figcaption>histogram of") == 3
    assert np.all(np.asarray(res.dataset["status_code"].values) >= 0)


def test_template_is_package_data():
    from importlib.resources import files

    assert files("supervisory.app").joinpath("templates", "report.html.j2").is_file()
    py = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text(encoding="utf-8"))
    assert "app/templates/*.j2" in py["tool"]["setuptools"]["package-data"]["supervisory"]
    assert any(d.startswith("jinja2") for d in py["project"]["dependencies"])


@pytest.mark.parametrize("args,needle", [
    (["report", "nosuch-target"], "TARGET"),
    (["report", "lorenz", "--engine", "fast"], "--engine"),
])
def test_report_user_errors_are_one_line(capsys, tmp_path, args, needle):
    code = main([*args, "--out", str(tmp_path / "r.html")])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("error: ") and needle in err and err.count("\n") == 1
    assert not (tmp_path / "r.html").exists()


def test_report_out_is_a_directory(capsys, tmp_path):
    code = main(["report", "lorenz", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2 and "directory" in err and err.count("\n") == 1
