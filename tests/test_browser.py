"""A real browser (headless Chromium driven by Playwright) on ``report.html`` and on ``view --web``.

Marked ``browser`` (not run by default): ``pytest -m browser``. Chromium comes from the system's
packages (Debian: ``apt-get install chromium``); Playwright only drives it (``executable_path``), it
downloads nothing. Without the browser they fail while ``CI`` is set (.ci/run sets it, and so does the
test configuration unless ``CI`` is already in the environment); with ``CI=`` (empty) they skip.

Set ``SMC_MUJOCO_REPORT_SCREENSHOT`` to a path to keep the report's screenshot there (e.g.
docs/img/report.png), and ``SMC_MUJOCO_REPORT_DIR`` to a ``paper`` output folder to check that one
instead of a quick ODE-only run made here.
"""

from __future__ import annotations

import io
import json
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from smc_mujoco.outputs.report_html import write_report_html
from smc_mujoco.outputs.viewer import WebViewer

pytestmark = pytest.mark.browser

SCREENSHOT_ENV = "SMC_MUJOCO_REPORT_SCREENSHOT"
REPORT_DIR_ENV = "SMC_MUJOCO_REPORT_DIR"
#: Software rendering: WebGPU has no adapter in a headless container, WebGL 2 runs on SwiftShader.
CHROMIUM_ARGS = ["--no-sandbox", "--enable-unsafe-swiftshader", "--use-angle=swiftshader"]


def _chromium() -> str:
    found = shutil.which("chromium") or shutil.which("chromium-browser")
    if found:
        return found
    reason = "no Chromium on PATH: apt-get install chromium"
    if os.environ.get("CI"):
        pytest.fail(f"{reason} (CI installs it before running -m browser, so this is a failure there)")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    exe = _chromium()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=exe, args=CHROMIUM_ARGS)
        try:
            yield b
        finally:
            b.close()


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory) -> Path:
    given = os.environ.get(REPORT_DIR_ENV)
    if given:
        out = Path(given)
        report = json.loads((out / "report.json").read_text(encoding="utf-8"))
    else:
        from smc_mujoco.outputs.paper import run_paper

        out = tmp_path_factory.mktemp("paper")
        report = run_paper(out, quick=True, n_samples=2, engines=("ode",))
    write_report_html(out, report, figures=report["outputs"]["figures"], recordings=report["outputs"]["recordings"])
    return out


def _colours(png: bytes) -> tuple[int, float]:
    """Distinct colours and the grey-level spread of a screenshot."""
    from PIL import Image

    rgb = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).reshape(-1, 3)
    return int(np.unique(rgb, axis=0).shape[0]), float(rgb.std())


def test_report_html_in_chromium(browser, report_dir, tmp_path):
    report = json.loads((report_dir / "report.json").read_text(encoding="utf-8"))
    page = browser.new_page(viewport={"width": 1400, "height": 900})
    problems: list[str] = []
    page.on("console", lambda m: problems.append(f"console {m.type}: {m.text}") if m.type == "error" else None)
    page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
    requests: list[str] = []
    page.on("request", lambda r: requests.append(r.url))
    try:
        page.goto((report_dir / "report.html").resolve().as_uri(), wait_until="load")
        rows = page.eval_on_selector_all("#ledger tbody tr.claim", "rs => rs.map(r => r.dataset.claim)")
        assert rows == [str(c["id"]) for c in report["claims"]] == [str(i) for i in range(1, 11)]
        titles = page.eval_on_selector_all("#ledger tbody tr.claim td:nth-child(2)", "ts => ts.map(t => t.innerText)")
        assert titles == [c["title"] for c in report["claims"]]
        images = page.eval_on_selector_all(
            "img", "is => is.map(i => ({complete: i.complete, w: i.naturalWidth, h: i.naturalHeight}))"
        )
        assert len(images) == len(report["outputs"]["figures"]) == 8
        assert all(i["complete"] and i["w"] > 0 and i["h"] > 0 for i in images), images
        assert problems == []
        # self-contained: the page and nothing else (the figures are data: URIs)
        assert {u.split(":", 1)[0] for u in requests} <= {"file", "data"}, requests
        assert sum(u.startswith("file:") for u in requests) == 1
        png = page.screenshot()
    finally:
        page.close()
    colours, spread = _colours(png)
    assert colours >= 50 and spread > 5.0, (colours, spread)
    target = Path(os.environ.get(SCREENSHOT_ENV) or tmp_path / "report.png")
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_bytes(png)


def _local_only(page) -> list[str]:
    """Let the page reach 127.0.0.1 only; returns the list the refused URLs are added to.

    rerun's web viewer asks for web fonts, release notes and telemetry: nothing leaves this machine.
    """
    refused: list[str] = []

    def route(r) -> None:
        host = r.request.url.split("/")[2].rsplit(":", 1)[0]
        if host in ("127.0.0.1", "localhost"):
            r.continue_()
        else:
            refused.append(r.request.url)
            r.abort()

    page.route("**/*", route)
    return refused


def _palette_pixels(png: bytes, tol: int = 12) -> dict[str, int]:
    """Pixels within ``tol`` per channel of each colour the recordings draw with (sets and engines, style.py).

    The viewer's own interface uses none of them, so they appear only where the recording is drawn.
    """
    from PIL import Image

    from smc_mujoco.outputs.style import ENGINE_STYLES, SET_COLORS, rgb

    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).reshape(-1, 3).astype(int)
    wanted = {f"set {k}": rgb(v) for k, v in SET_COLORS.items()}
    wanted |= {f"engine {k}": rgb(s.color_on_dark()) for k, s in ENGINE_STYLES.items()}
    return {k: int((np.abs(img - np.array(c)).max(axis=1) <= tol).sum()) for k, c in wanted.items()}


def test_web_viewer_fetches_the_recording_and_draws_it(browser, report_dir):
    # the same viewer with nothing to show: what a canvas without the recording looks like
    with WebViewer([]) as empty:
        page = browser.new_page(viewport={"width": 1400, "height": 900})
        _local_only(page)
        try:
            page.goto(empty.url)
            page.wait_for_selector("canvas", timeout=60_000)
            page.wait_for_timeout(3000)
            shot = page.screenshot(timeout=60_000)
            baseline, _ = _colours(shot)
            palette0 = _palette_pixels(shot)
        finally:
            page.close()
    with WebViewer([report_dir / "C-1.rrd"]) as web:
        page = browser.new_page(viewport={"width": 1400, "height": 900})
        refused = _local_only(page)
        try:
            with page.expect_response(lambda r: "MessageProxyService/ReadMessages" in r.url, timeout=90_000) as got:
                page.goto(web.url)
            response = got.value
            # the recording's stream from the viewer binary's gRPC server (gRPC-web over HTTP)
            assert response.status == 200, response.status
            assert response.headers.get("content-type", "").startswith("application/grpc-web"), response.headers
            page.wait_for_selector("canvas", timeout=60_000)
            gl = page.evaluate(
                "async () => ({webgpu: !!(navigator.gpu && await navigator.gpu.requestAdapter()),"
                " webgl2: !!document.createElement('canvas').getContext('webgl2')})"
            )
            if not (gl["webgpu"] or gl["webgl2"]):
                pytest.skip(f"the recording was fetched (200), but this Chromium has neither WebGPU nor WebGL 2: {gl}")
            # the views fill as the recording streams in: plots, the phase plane and the arm add colours
            colours, spread, palette = 0, 0.0, {}
            for _ in range(20):
                page.wait_for_timeout(2000)
                shot = page.screenshot(timeout=60_000)
                colours, spread = _colours(shot)
                palette = _palette_pixels(shot)
                if sum(n >= 200 for n in palette.values()) >= 2:
                    break
        finally:
            page.close()
    # drawn: at least two of the recording's own colours cover 200 pixels or more each, where the viewer
    # without a recording shows (almost) none of them; and the picture is not a flat fill. Measured on
    # C-1's recording: Gamma 1125 and Omega 3819 pixels, 0 in the empty viewer. (The count of distinct
    # colours, which this replaced, is only 1.8x the empty viewer's with the Okabe-Ito palette.)
    drawn = {k: n for k, n in palette.items() if n >= 200 and palette0.get(k, 0) * 10 <= n}
    assert len(drawn) >= 2 and spread > 5.0, (palette, palette0, colours, baseline, spread, gl)
    assert not [u for u in refused if "127.0.0.1" in u]
