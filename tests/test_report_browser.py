"""The report page (ctrl_bench.report) in a real browser: headless Chromium loads it with no
console error, draws it (a screenshot of the size asked for, not blank), and decodes every
embedded figure; skipped where no Chromium is installed (.ci/run installs Debian's)."""

import base64
import json
import re
import shutil
import struct
import subprocess
from html.parser import HTMLParser

import numpy as np
import pandas as pd
import pytest
import yaml
from PIL import Image  # matplotlib's own dependency

from ctrl_bench import report
from ctrl_bench.run.records import CONTROL_COLUMNS, EPISODE_COLUMNS

WIDTH, HEIGHT = 1280, 2000
TIMEOUT = 60  # seconds for one Chromium call
S, E = 3, 60  # sessions, episodes: the study figure's moving average over E // 20 = 3
# a copy of the page only (the report has no script): on load, each image as decoded
# ("WxH", "pending" if not loaded) and the number of tables, written into <body>'s attributes
PROBE = """<script>
window.addEventListener("load", () => {
  const b = document.body;
  b.dataset.images = Array.from(document.images,
    (i) => (i.complete && i.naturalWidth ? `${i.naturalWidth}x${i.naturalHeight}` : "pending")
  ).join(" ");
  b.dataset.tables = String(document.querySelectorAll("table").length);
});
</script>
"""


def _chromium() -> str:
    found = shutil.which("chromium") or shutil.which("chromium-browser")
    found = found or shutil.which("google-chrome")
    if found is None:
        pytest.skip("no headless Chromium here (Debian's chromium package; .ci/run installs it)")
    return found


def _browse(page, tmp_path, *args) -> subprocess.CompletedProcess:
    """Headless Chromium on ``page`` with ``args`` (its own profile under ``tmp_path``), the
    page's console on stderr."""
    profile = tmp_path / f"profile{len(list(tmp_path.glob('profile*')))}"
    cmd = [_chromium(), "--headless", "--no-sandbox", "--disable-gpu", f"--user-data-dir={profile}",
           "--enable-logging=stderr", "--v=0", *args, page.as_uri()]  # fmt: skip
    try:
        return subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT, check=True)
    except subprocess.TimeoutExpired:
        pytest.fail(f"Chromium did not finish within {TIMEOUT} s: {' '.join(cmd)}")
    except subprocess.CalledProcessError as e:
        pytest.fail(f"Chromium failed ({e.returncode}): {e.stderr[-2000:]}")


def console_errors(stderr: str) -> list[str]:
    """The lines of Chromium's log that the page's console wrote (``INFO:CONSOLE``: every
    console message, errors and uncaught exceptions among them)."""
    return [line for line in stderr.splitlines() if "CONSOLE" in line or "Uncaught" in line]


def _png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR", "not a PNG"
    return struct.unpack(">II", data[16:24])


def _run(root, name, algo, offset, omega=None, run_json=None):
    """A hand-made CartPole run (as tests/test_report.py makes them): ``S`` sessions of ``E``
    episodes, returns rising from ``offset`` with noise, a greedy return per session."""
    d = root / name
    d.mkdir(parents=True)
    cfg = {"env": {"name": "gym", "id": "CartPole-v1"}, "algo": {"name": algo}, "omega": omega}
    cfg.update(seed=0, sessions=S, episodes=E, steps=500)
    (d / "config.yaml").write_text(yaml.safe_dump(cfg))
    rng = np.random.default_rng(len(name))
    goal = {s: 30 + 5 * s + len(name) for s in range(S)}  # the episode after which it holds
    ep = [
        (s, e, offset + 3.0 * e + rng.normal(0, 15), 200, int(e > goal[s]), 0.0, 0.0, 0.0)
        for s in range(S)
        for e in range(1, E + 1)
    ]
    pd.DataFrame(ep, columns=EPISODE_COLUMNS).to_csv(d / "episodes.csv", index=False)
    ctrl = [(s, None, None, offset + 150.0 + 10 * s) for s in range(S)]
    pd.DataFrame(ctrl, columns=CONTROL_COLUMNS).to_csv(d / "control.csv", index=False)
    if run_json is not None:
        (d / "run.json").write_text(json.dumps(run_json))


@pytest.fixture
def page(tmp_path):
    """The report page of a CartPole study of three rows (its table, interval estimates and
    learning curves with a legend), written under ``tmp_path``."""
    root = tmp_path / "runs"
    prov = {"command": ["ctrl-bench", "run", "algo=dqn"], "git_commit": "0" * 40}
    _run(root, "dqn", "dqn", 20.0, run_json=prov)
    _run(root, "ctdqn", "ctdqn", 60.0, omega=0.05)
    _run(root, "qrdqn", "qrdqn", 0.0)
    return report.write(root, tmp_path / "page.html")


def test_the_page_draws_in_chromium(page, tmp_path):
    shot = tmp_path / "shot.png"
    done = _browse(page, tmp_path, f"--window-size={WIDTH},{HEIGHT}", f"--screenshot={shot}")
    assert not console_errors(done.stderr), console_errors(done.stderr)
    assert shot.is_file(), done.stderr[-2000:]
    assert _png_size(shot.read_bytes()) == (WIDTH, HEIGHT)
    with Image.open(shot) as im:
        pixels = np.asarray(im.convert("RGB"))
    assert pixels.shape == (HEIGHT, WIDTH, 3)
    packed = pixels.astype(np.uint32) @ np.array([1 << 16, 1 << 8, 1], dtype=np.uint32)
    colours = np.unique(packed)
    assert len(colours) > 200, f"{len(colours)} colours: a blank page?"  # text, tables, curves
    ink = (pixels.min(axis=2) < 200).mean()  # the share of pixels that are not near-white
    assert 0.01 < ink < 0.6, ink


class _Body(HTMLParser):
    def __init__(self, text):
        super().__init__()
        self.attrs, self.titles = {}, []
        self.feed(text)

    def handle_starttag(self, tag, attrs):
        if tag == "body":
            self.attrs = dict(attrs)
        elif tag == "th" and dict(attrs).get("title"):
            self.titles.append(dict(attrs)["title"])


def test_every_table_and_figure_is_in_the_loaded_page(page, tmp_path):
    text = page.read_text(encoding="utf-8")
    assert "<script" not in text  # the probe goes into a copy only
    probe = tmp_path / "probe.html"
    probe.write_text(text.replace("</body>", PROBE + "</body>"), encoding="utf-8")
    done = _browse(probe, tmp_path, "--dump-dom")
    assert not console_errors(done.stderr), console_errors(done.stderr)
    body = _Body(done.stdout)
    assert int(body.attrs["data-tables"]) == text.count("<table") >= 4  # study, stats, tidy, prov
    # each figure decoded, at the size its PNG says: the study's learning curves
    embedded = re.findall(r'<img [^>]*src="data:image/png;base64,([^"]+)"', text)
    sizes = ["{}x{}".format(*_png_size(base64.b64decode(b))) for b in embedded]
    assert body.attrs["data-images"].split() == sizes and len(sizes) == 1
    assert any(t.startswith("J^pi_g: the return of the greedy policy") for t in body.titles)


def test_a_console_error_is_seen(tmp_path):
    bad = tmp_path / "bad.html"
    bad.write_text("<!DOCTYPE html><p>x</p><script>undefinedFunction();</script>")
    done = _browse(bad, tmp_path, "--dump-dom")
    assert any("Uncaught ReferenceError" in line for line in console_errors(done.stderr))
