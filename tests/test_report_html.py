"""report.html from a real ledger: every claim's row, the figures embedded, autoescaping, the optional columns."""

from __future__ import annotations

import base64
import copy
import re
from html.parser import HTMLParser
from pathlib import Path

import pytest

from smc_mujoco.errors import UsageError
from smc_mujoco.outputs.paper import run_paper
from smc_mujoco.outputs.report_html import cell_text, column_keys, write_report_html


@pytest.fixture(scope="module")
def paper(tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("paper")
    report = run_paper(out, quick=True, n_samples=2, engines=("ode",))
    return out, report


class _Page(HTMLParser):
    """What the tests look at: the ledger's rows and cells, the images, every URL the page refers to."""

    def __init__(self) -> None:
        super().__init__()
        self.rows: list[dict[str, object]] = []
        self.heads: list[str] = []
        self.images: list[str] = []
        self.urls: list[str] = []
        self.tags: set[str] = set()
        self._cell: list[str] | None = None
        self._in_head = False

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.add(tag)
        if tag == "tr" and a.get("class") == "claim":
            self.rows.append({"id": a["data-claim"], "cells": [], "classes": []})
        if tag in ("td", "th"):
            self._cell = []
            self._in_head = tag == "th"
            if tag == "td" and self.rows:
                self.rows[-1]["classes"].append(a.get("class", ""))
        if tag == "img":
            self.images.append(a["src"])
        for key in ("src", "href"):
            if key in a:
                self.urls.append(a[key])

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            text = "".join(self._cell).strip()
            if self._in_head and not self.rows:
                self.heads.append(text)
            elif not self._in_head and self.rows:
                self.rows[-1]["cells"].append(text)
            self._cell = None


def _render(out: Path, report: dict) -> tuple[str, _Page]:
    path = write_report_html(
        out, report, figures=report["outputs"]["figures"], recordings=report["outputs"]["recordings"]
    )
    assert path == out / "report.html"
    text = path.read_text(encoding="utf-8")
    page = _Page()
    page.feed(text)
    return text, page


def test_every_claim_has_its_row_with_verdict_and_colour(paper):
    out, report = paper
    _, page = _render(out, report)
    assert [r["id"] for r in page.rows] == [str(c["id"]) for c in report["claims"]] == [str(i) for i in range(1, 11)]
    verdict_col = page.heads.index("verdict")
    for row, c in zip(page.rows, report["claims"], strict=True):
        assert row["cells"][1] == c["title"]
        assert row["cells"][verdict_col] == f"{c['verdict']}{c['id']}"  # the verdict and its footnote number
    claim3 = page.rows[2]
    assert report["claims"][2]["verdict"] == "not reproduced"
    assert claim3["classes"][verdict_col] == "v-notrep" and page.rows[0]["classes"][verdict_col] == "v-holds"
    # the columns that ran and those that did not, with the box beside them
    assert page.heads[:3] == ["#", "claim", "paper"]
    assert {"design", "analytic check", "ODE", "MuJoCo callback", "MuJoCo native", "box"} <= set(page.heads)
    ode_col = page.heads.index("ODE")
    assert page.rows[8]["cells"][ode_col] == f"{cell_text(report['claims'][8]['columns']['ode']['value'])} (holds)"
    assert page.rows[8]["cells"][page.heads.index("MuJoCo native")] == "not run"
    box = report["claims"][1]["box"]
    assert page.rows[1]["cells"][page.heads.index("box")] == (
        f"{box['fraction_holds']:.0%} of {box['n_runs']}, worst: {box['worst_kind']} (no search)"
    )


def test_figures_are_embedded_and_nothing_is_fetched(paper):
    out, report = paper
    text, page = _render(out, report)
    assert len(report["outputs"]["figures"]) == 8 and len(page.images) == 8
    for src, name in zip(page.images, report["outputs"]["figures"], strict=True):
        head, data = src.split(",", 1)
        assert head == "data:image/png;base64"
        assert base64.b64decode(data) == (out / name).read_bytes()
    # self-contained: no script, no style sheet or font from elsewhere; links only to the recordings beside it
    assert "script" not in page.tags and "link" not in page.tags
    assert not re.search(r"https?://", text)
    links = [u for u in page.urls if not u.startswith(("data:", "#"))]
    assert links == report["outputs"]["recordings"] and all((out / u).is_file() for u in links)
    assert "smc-mujoco view C-1.rrd --web" in text
    for key, version in report["provenance"].items():
        assert f"<tr><th>{key}</th><td>{version}</td></tr>" in text


def test_text_is_escaped_never_interpreted(paper):
    out, report = paper
    r = copy.deepcopy(report)
    r["claims"][9]["title"] = 'k < pi h / (2 atan(gamma delta)) <script>alert("x")</script>'
    r["claims"][9]["tolerance"] = 'a "quoted" tolerance & more'
    text, page = _render(out, r)
    assert "<script>" not in text
    assert "k &lt; pi h / (2 atan(gamma delta)) &lt;script&gt;alert(&#34;x&#34;)&lt;/script&gt;" in text
    assert 'title="tolerance: a &#34;quoted&#34; tolerance &amp; more"' in text
    assert page.rows[9]["cells"][1] == r["claims"][9]["title"]  # shown as written


def test_unit_bound_value_margin_and_a_proof_column_are_shown_when_present(paper):
    out, report = paper
    r = copy.deepcopy(report)
    c = r["claims"][8]  # |u| <= 42 N m after 0.05 s
    c.update(unit="N m", bound=42.0, value=24.8612, margin_pct=40.81)
    r["claims"][4]["columns"]["proof"] = {"value": "proved", "verdict": "proved", "margin": 0.02}
    _, page = _render(out, r)
    heads = page.heads
    assert heads.index("unit") < heads.index("value") < heads.index("bound") < heads.index("design")
    assert heads.index("analytic check") < heads.index("proof") < heads.index("ODE")
    row = page.rows[8]["cells"]
    assert (row[heads.index("unit")], row[heads.index("value")], row[heads.index("bound")]) == ("N m", "24.86", "42")
    assert row[heads.index("margin")] == "+40.81 %"
    assert page.rows[4]["cells"][heads.index("proof")] == "proved"
    assert page.rows[4]["classes"][heads.index("proof")] == "v-holds"
    # claim 1's quantity is a ratio (unit ""), and it has no proof
    assert page.rows[0]["cells"][heads.index("unit")] == "1" and page.rows[0]["cells"][heads.index("proof")] == "-"
    # a report without those keys (schema 1): no such column, and the margin is the claim's own
    old = copy.deepcopy(report)
    for c in old["claims"]:
        for k in ("unit", "bound", "value", "margin_pct"):
            c.pop(k, None)
        c["columns"].pop("proof", None)
    _, plain = _render(out, old)
    assert not {"unit", "bound", "value", "proof"} & set(plain.heads)
    assert plain.rows[8]["cells"][plain.heads.index("margin")] == cell_text(report["claims"][8]["margin"])


def test_columns_follow_the_fixed_order_then_new_ones():
    claims = [{"columns": {"ode": {}, "zeta": {}}}, {"columns": {"proof": {}, "design": {}, "alpha": {}}}]
    assert column_keys(claims) == ["design", "proof", "ode", "zeta", "alpha"]


def test_cell_text_formats_numbers_in_one_way():
    assert cell_text(0.00023738) == "0.0002374" and cell_text(None) == "-" and cell_text(True) == "yes"
    assert cell_text(12.3456, percent=True) == "+12.35 %" and cell_text(-0.5, percent=True) == "-0.5 %"
    assert cell_text({"A": 42.0, "B": 45.0}) == "A 42, B 45"


def test_a_missing_figure_writes_nothing(paper, tmp_path):
    _, report = paper
    with pytest.raises(UsageError, match=r"figure .*fig2_position\.png' cannot be read"):
        write_report_html(tmp_path, report, figures=["figures/fig2_position.png"], recordings=[])
    (tmp_path / "notes.txt").write_text("text\n")
    with pytest.raises(UsageError, match=r"figure .*notes\.txt' is not an image file"):
        write_report_html(tmp_path, report, figures=["notes.txt"], recordings=[])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]
