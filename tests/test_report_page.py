"""The report's HTML page: well formed, every link resolves, and it renders in a real
headless browser (Debian's chromium, where it is installed)."""

from __future__ import annotations

import os
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from pe_mujoco.studies.reproduce import reproduce

VOID = {"meta", "img", "br", "hr", "link", "input", "source"}
CASE1 = (
    Path(__file__).resolve().parents[1] / "pe_mujoco" / "spec" / "builtin" / "pursuit-case1.toml"
)


class _Checker(HTMLParser):
    """Tag balance, and the src/href of every element."""

    def __init__(self) -> None:
        super().__init__()
        self.stack: list[str] = []
        self.errors: list[str] = []
        self.links: list[str] = []
        self.tags: dict[str, int] = {}

    def handle_starttag(self, tag, attrs):
        self.tags[tag] = self.tags.get(tag, 0) + 1
        self.links += [v for k, v in attrs if k in ("src", "href") and v]
        if tag not in VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes {self.stack[-1:]}")
        else:
            self.stack.pop()


def _short_case(tmp_path: Path, t_final: float = 3.0) -> Path:
    """pursuit-case1 cut to t_final seconds, as a scenario file."""
    text = CASE1.read_text().replace('name = "pursuit-case1"', 'name = "short"')
    text = text.replace("t_final = 100.0", f"t_final = {t_final}")
    path = tmp_path / "short.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> Path:
    """A report of a 3 s case, both models, with a recording (no video: see the
    rendering test below)."""
    tmp = tmp_path_factory.mktemp("report")
    reproduce(tmp / "r", [str(_short_case(tmp))], models="both", videos=False, progress=False)
    return tmp / "r"


def test_page_is_well_formed_and_every_link_resolves(report):
    text = (report / "index.html").read_text()
    assert text.startswith("<!DOCTYPE html>")
    p = _Checker()
    p.feed(text)
    p.close()
    assert not p.errors and not p.stack
    assert p.tags["table"] >= 4 and p.tags["img"] == 1 and p.tags.get("video", 0) == 0
    local = [u for u in p.links if not u.startswith(("http", "#"))]
    assert "short/figure.png" in local and "short/recording.rrd" in local
    assert "short/comparison.json" in local and "short/mujoco/summary.json" in local
    for u in local:
        assert (report / u).is_file(), u
    anchors = [u[1:] for u in p.links if u.startswith("#")]
    assert anchors == ["short"] and 'id="short"' in text
    assert "kinematic / MuJoCo" in text and "Guarantees" in text


def _chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.rendering
@pytest.mark.skipif(
    _chromium() is None and os.environ.get("CI", "").lower() not in ("1", "true"),
    reason="no chromium (apt-get install chromium); CI=true makes this a failure",
)
def test_page_renders_in_headless_chromium(report, tmp_path):
    """Chromium loads the page and draws the figure: the MuJoCo line's vermilion appears
    in the screenshot only if the PNG was found and decoded. Under CI (.ci/run installs
    chromium) a missing browser fails rather than skips."""
    assert _chromium() is not None, "CI=true but no chromium: .ci/run installs it"
    from PIL import Image

    from pe_mujoco.outputs.plots import MODEL_STYLES

    shot = tmp_path / "page.png"
    cmd = [_chromium(), "--headless", "--no-sandbox", "--disable-gpu",
           "--disable-dev-shm-usage", "--hide-scrollbars", "--window-size=1300,4000",
           "--virtual-time-budget=5000", f"--screenshot={shot}",
           (report / "index.html").as_uri()]  # fmt: skip
    subprocess.run(cmd, capture_output=True, timeout=120, check=True)
    img = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    assert img.shape[:2] == (4000, 1300)
    hexcol = MODEL_STYLES["mujoco"].color.lstrip("#")
    rgb = np.array([int(hexcol[i : i + 2], 16) for i in (0, 2, 4)])
    vermilion = np.abs(img - rgb).max(axis=2) < 30
    assert vermilion.sum() > 200  # the figure's MuJoCo lines
    assert (img.min(axis=2) < 60).mean() > 0.002  # text was drawn
    dom = subprocess.run([*cmd[:-2], "--dump-dom", cmd[-1]], capture_output=True, text=True,
                         timeout=120, check=True).stdout  # fmt: skip
    assert dom.count("<table") >= 4 and "short/figure.png" in dom


@pytest.mark.rendering
@pytest.mark.skipif(
    _chromium() is None and os.environ.get("CI", "").lower() not in ("1", "true"),
    reason="no chromium (apt-get install chromium); CI=true makes this a failure",
)
def test_page_video_shows_its_poster_not_a_black_box(tmp_path):
    """A report with a video: the <video> names its poster frame (the end state, a JPEG
    beside the MP4) and chromium draws it: the video's floor colour fills most of a 640x480
    box before anything is played (the page is otherwise white, grey and black)."""
    assert _chromium() is not None, "CI=true but no chromium: .ci/run installs it"
    from PIL import Image

    out = tmp_path / "r"
    reproduce(out, [str(_short_case(tmp_path, 2.0))], models="kinematic", recordings=False,
              progress=False)  # fmt: skip
    text = (out / "index.html").read_text()
    assert 'poster="short/kinematic.jpg"' in text and (out / "short" / "kinematic.jpg").is_file()
    shot = tmp_path / "page.png"
    cmd = [
        _chromium(),
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--hide-scrollbars",
        "--window-size=1300,3000",
        "--virtual-time-budget=5000",
        f"--screenshot={shot}",
        (out / "index.html").as_uri(),
    ]
    subprocess.run(cmd, capture_output=True, timeout=120, check=True)  # fmt: skip
    img = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    poster = np.asarray(Image.open(out / "short" / "kinematic.jpg").convert("RGB")).astype(int)
    floor = np.median(poster.reshape(-1, 3), axis=0)  # the lit floor, most of the frame
    assert (np.abs(img - floor).max(axis=2) < 30).sum() > 0.5 * 640 * 480
