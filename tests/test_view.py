"""``smc-mujoco view FILE`` and, marked ``viewer``, a headless screenshot of the real viewer."""

from __future__ import annotations

import glob
import io
import os
import signal
import socket
import threading
import time
import types
from pathlib import Path

import numpy as np
import pytest

import smc_mujoco.outputs.viewer as viewer
from smc_mujoco.cli import main
from smc_mujoco.errors import UsageError
from smc_mujoco.outputs.recording import write_recording
from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.sim import ode

SC = SCENARIOS["C-1"].replace(duration=1.0)

#: Set to a path to keep the viewer screenshot there (e.g. docs/img/viewer.png); else pytest's tmp dir.
SCREENSHOT_ENV = "SMC_MUJOCO_SCREENSHOT"


@pytest.fixture(scope="module")
def rrd(tmp_path_factory) -> Path:
    trajs = [ode.simulate(SC), ode.simulate(SC, friction="karnopp")]
    return write_recording(tmp_path_factory.mktemp("view") / "C-1.rrd", trajs, scenario=SC)


@pytest.fixture
def no_spawn(monkeypatch):
    """Fail the test if anything tries to start a viewer."""

    def refuse(path):
        raise AssertionError(f"viewer started for {path}")

    monkeypatch.setattr(viewer, "open_in_viewer", refuse)


def test_without_a_display_it_prints_how_to_open(rrd, monkeypatch, capsys, no_spawn):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(viewer.sys, "platform", "linux")
    assert main(["view", str(rrd)]) == 0
    out = capsys.readouterr().out
    assert out.strip() == f"no display found; open it in a browser with:  smc-mujoco view {rrd} --web"


def test_print_only_never_starts_the_viewer(rrd, monkeypatch, capsys, no_spawn):
    monkeypatch.setenv("DISPLAY", ":0")
    assert main(["view", "--print", str(rrd)]) == 0
    assert capsys.readouterr().out.strip() == f"open the recording with:  rerun {rrd}"


def test_with_a_display_it_starts_the_viewer(rrd, monkeypatch, capsys):
    started = []
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setattr(viewer, "open_in_viewer", lambda path: started.append(Path(path)) or 4242)
    assert main(["view", str(rrd)]) == 0
    assert started == [rrd]
    assert "pid 4242" in capsys.readouterr().out


def test_viewer_binary_is_the_bundled_one():
    exe = Path(viewer.viewer_executable())
    assert exe.is_file() and os.access(exe, os.X_OK)


@pytest.mark.parametrize(
    "name, content, match",
    [
        ("missing.rrd", None, "does not exist"),
        ("figure.png", b"\x89PNG\r\n\x1a\n", "a .rrd file is required"),
        ("garbage.rrd", b"\x00\x01not a recording" * 50, "not a readable rerun recording"),
        ("empty.rrd", b"", "not a readable rerun recording"),
    ],
)
def test_bad_files_are_one_line_usage_errors(tmp_path, capsys, no_spawn, name, content, match):
    path = tmp_path / name
    if content is not None:
        path.write_bytes(content)
    assert main(["view", str(path)]) == 2
    err = capsys.readouterr().err
    assert match in err
    assert err.count("\n") == 1 and err.startswith("smc-mujoco: error: ")


# --------------------------------------------------------------------------- the real viewer, headless


def _lavapipe() -> bool:
    return bool(glob.glob("/usr/share/vulkan/icd.d/lvp_icd*.json"))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _view_names(path: Path) -> set[str]:
    from rerun.chunk import RrdReader

    reader = RrdReader(path)
    names = set()
    for ch in reader.stream(store=reader.blueprints()[0]).filter(content="/view/**"):
        rb = ch.to_record_batch()
        if "ViewBlueprint:display_name" in rb.schema.names:
            names |= {v[0] for v in rb.column("ViewBlueprint:display_name").to_pylist()}
    return names


def _not_blank(png: bytes, *, min_colors: int) -> tuple[int, int]:
    import matplotlib.image as mpimg

    img = mpimg.imread(io.BytesIO(png), format="png")
    rgb = (np.asarray(img)[..., :3] * 255).astype(np.uint8).reshape(-1, 3)
    colors = np.unique(rgb, axis=0).shape[0]
    assert colors >= min_colors, f"screenshot has only {colors} colours"
    assert rgb.std() > 5.0, "screenshot is flat"
    return img.shape[1], img.shape[0]


@pytest.mark.viewer
def test_headless_viewer_shows_the_blueprint(rrd, tmp_path, monkeypatch):
    if not _lavapipe():
        reason = "no Vulkan software driver (lavapipe): apt-get install mesa-vulkan-drivers"
        if os.environ.get("CI"):
            pytest.fail(f"{reason} (CI installs it before running -m viewer, so this is a failure there)")
        pytest.skip(reason)
    from rerun.experimental import ViewerClient

    monkeypatch.setenv("CI", "1")
    monkeypatch.setenv("WGPU_BACKEND", "vulkan")
    runtime = tmp_path / "xdg"
    runtime.mkdir(mode=0o700)
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(runtime))
    client = ViewerClient.spawn(
        headless=True, port=_free_port(), executable_path=viewer.viewer_executable(), hide_welcome_screen=True
    )
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                client.get_state()
                break
            except Exception:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
        client.open(str(rrd.resolve()))
        while True:
            state = client.get_state()
            if not state.loading and state.recordings and state.recordings[0].timelines:
                break
            assert time.monotonic() < deadline, f"recording did not load: {state.loading}"
            time.sleep(0.25)
        client.set_time("time", duration=0.5, play_state="paused")
        # let the start-up notifications fade before the picture is taken
        time.sleep(4.0)
        state = client.get_state()
        views = {v.name: v for v in state.views}
        assert _view_names(rrd) <= set(views), sorted(views)
        for v in views.values():
            assert v.visible, v.name
            assert not [r for r in v.reports if r.severity == "error"], (v.name, v.reports)
        png = client.take_screenshot()
        phase = next(v for v in state.views if v.view_class == "2D")
        phase_png = client.take_screenshot(phase.view_id)
    finally:
        client.quit()
    assert _not_blank(png, min_colors=200) == (1920, 1080)
    _not_blank(phase_png, min_colors=20)
    target = Path(os.environ.get(SCREENSHOT_ENV) or tmp_path / "viewer.png")
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_bytes(_small_png(png))
    assert _not_blank(target.read_bytes(), min_colors=50) == (1440, 810)


def _small_png(png: bytes, width: int = 1440) -> bytes:
    """The screenshot at ``width`` px with a 256-colour palette: about 80 kB instead of 350 kB."""
    from PIL import Image

    img = Image.open(io.BytesIO(png)).convert("RGB")
    img = img.resize((width, round(width * img.height / img.width)), Image.LANCZOS)
    out = io.BytesIO()
    img.quantize(colors=256, method=Image.Quantize.FASTOCTREE).save(out, format="PNG", optimize=True)
    return out.getvalue()


# --------------------------------------------------------------------------- folders and the web viewer


def test_a_folder_opens_every_recording_in_one_viewer(rrd, tmp_path, monkeypatch, capsys):
    folder = tmp_path / "runs"
    folder.mkdir()
    for name in ("B-1.rrd", "A-origin.rrd"):
        (folder / name).write_bytes(rrd.read_bytes())
    (folder / "report.md").write_text("not a recording\n")
    started = []
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setattr(viewer, "open_recordings", lambda paths: started.append(list(paths)) or 77)
    assert main(["view", str(folder)]) == 0
    assert started == [[folder / "A-origin.rrd", folder / "B-1.rrd"]]
    assert "pid 77" in capsys.readouterr().out
    monkeypatch.delenv("DISPLAY")
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(viewer.sys, "platform", "linux")
    assert main(["view", str(folder)]) == 0
    assert (
        capsys.readouterr().out.strip()
        == f"no display found; open it in a browser with:  smc-mujoco view {folder} --web"
    )


def test_a_folder_without_recordings_is_a_usage_error(tmp_path, capsys, no_spawn):
    (tmp_path / "report.md").write_text("text\n")
    assert main(["view", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    expected = f"folder {str(tmp_path)!r} holds no .rrd recording; give a .rrd file or a folder with some"
    assert err == f"smc-mujoco: error: {expected}\n"


def _refused(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(2.0)
        return s.connect_ex(("127.0.0.1", port)) != 0


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["Ctrl-C", "SIGTERM"])
def test_view_web_serves_the_recording_prints_the_url_and_stops_on_a_signal(rrd, signum):
    """Ctrl-C is the user stopping the server (exit 0, "stopped"); SIGTERM ends the run as any command (143)."""
    import re
    import subprocess
    import sys
    import urllib.request

    env = {**os.environ, "CI": "1", "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "smc_mujoco", "view", str(rrd), "--web"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
        # a test run started in the background of a shell without job control ignores SIGINT, and a child
        # inherits that: Ctrl-C is the user's, so the child starts with the default disposition
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip
    try:
        lines = [proc.stdout.readline(), proc.stdout.readline()]
        assert lines[0] == "rerun's web viewer serves C-1.rrd; open in a browser (Ctrl-C stops it):\n", lines
        m = re.fullmatch(
            r"  (http://127\.0\.0\.1:(\d+)\?url=rerun%2Bhttp%3A%2F%2F127\.0\.0\.1%3A(\d+)%2Fproxy)\n", lines[1]
        )
        assert m, lines
        url, web_port, grpc_port = m[1], int(m[2]), int(m[3])
        with urllib.request.urlopen(url, timeout=10) as r:
            assert r.status == 200 and b"re_viewer" in r.read()
        assert not _refused(grpc_port)
        proc.send_signal(signum)
        out, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    if signum == signal.SIGINT:
        assert proc.returncode == 0, err
        assert out == "stopped\n" and err == ""
    else:
        assert proc.returncode == 143, err
        assert out == "" and err == "smc-mujoco: terminated: the web viewer was stopped\n"
    assert _refused(web_port) and _refused(grpc_port)  # the viewer binary went with it


def test_web_viewer_that_cannot_start_says_why(rrd, tmp_path, monkeypatch):
    fake = tmp_path / "rerun"
    fake.write_text('#!/bin/sh\necho "starting" >&2\necho "\033[31mERROR\033[0m address in use" >&2\nexit 1\n')
    fake.chmod(0o755)
    monkeypatch.setattr(viewer, "viewer_executable", lambda: str(fake))
    with pytest.raises(UsageError, match=r"^rerun's web viewer did not start \(ERROR address in use\)$"):
        viewer.WebViewer([rrd], timeout=5.0)


def test_web_viewer_interrupted_while_it_starts_is_stopped(rrd, tmp_path, monkeypatch):
    """Ctrl-C (or SIGTERM, which takes its path) before the server says where it listens: the server ends too."""
    fake = tmp_path / "rerun"
    fake.write_text('#!/bin/sh\necho "starting" >&2\nexec sleep 60\n')
    fake.chmod(0o755)
    monkeypatch.setattr(viewer, "viewer_executable", lambda: str(fake))
    started = []
    real_popen = viewer.subprocess.Popen

    def popen(*args, **kwargs):
        started.append(real_popen(*args, **kwargs))
        return started[-1]

    class Interrupted(threading.Event):
        def wait(self, timeout=None):
            raise KeyboardInterrupt("while the web viewer started")

    monkeypatch.setattr(viewer.subprocess, "Popen", popen)
    # the viewer module's own view of threading: its wait for the address is interrupted, nothing else
    monkeypatch.setattr(viewer, "threading", types.SimpleNamespace(Event=Interrupted, Thread=threading.Thread))
    with pytest.raises(KeyboardInterrupt, match="web viewer started"):
        viewer.WebViewer([rrd], timeout=30.0)
    assert len(started) == 1 and started[0].returncode == -signal.SIGTERM
