"""The report page in a real browser: headless Chromium, with every host name unresolvable
(so nothing can come from the network), runs the page's plotly.js and draws every
interactive figure; a screenshot is taken. Chromium: ``apt-get install chromium``
(.ci/run installs it)."""

from __future__ import annotations

import re
import shutil
import subprocess

import pytest
from demo_flight import DemoFlight, mission_text, write_demo_log

from logs.cli import main
from logs.plots import PLOTS

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
OFFLINE = "--host-resolver-rules=MAP * ~NOTFOUND"  # every name lookup fails


def _chromium(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
         OFFLINE, "--virtual-time-budget=8000", *args],
        capture_output=True, text=True, timeout=180,
    )  # fmt: skip


@pytest.mark.timeout(900)  # a report and two page loads on a busy 2-core machine
@pytest.mark.skipif(CHROMIUM is None, reason="no chromium on this machine (apt-get install)")
def test_the_report_draws_every_figure_offline_in_headless_chromium(tmp_path):
    flight = DemoFlight(failsafe_at_s=40.0)  # with IMU samples: the vibration spectra too
    path = write_demo_log(tmp_path, flight)
    mission = tmp_path / "demo.waypoints"
    mission.write_text(mission_text(flight))
    out = tmp_path / "report"
    assert main(["report", str(path), "--out", str(out), "--mission", str(mission)]) == 0
    page = out / "report.html"
    expected = [name for name, _, _ in PLOTS if f'id="plot_{name}"' in page.read_text()]
    assert len(expected) >= len(PLOTS) - 1  # all but the battery (no SYS_STATUS frames)

    dom = _chromium("--dump-dom", page.as_uri())
    assert dom.returncode == 0, dom.stderr[-2000:]
    # plotly.js marks each div it has drawn; an SVG per figure holds the axes
    drawn = set(re.findall(r'<div id="plot_(\w+)" class="[^"]*js-plotly-plot', dom.stdout))
    assert drawn == set(expected), set(expected) - drawn
    assert dom.stdout.count('class="main-svg"') >= len(expected)

    shot = tmp_path / "report.png"
    done = _chromium("--window-size=1280,2400", f"--screenshot={shot}", page.as_uri())
    assert done.returncode == 0 and shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert shot.stat().st_size > 50_000  # a page with figures, not a blank one
