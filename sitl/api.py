"""The SITL harness from Python: start a run, fly it, read its summary.

A run is ``quad-sitl run`` as its own process (the simulator, companion, recorder and
ground station below it are processes too), writing into one directory:

    from sitl import api
    summary = api.fly(run_dir, "--imu-hz", "50", "--fault", "gps-loss:20:30")
    summary["completed"], summary["kf_h_rmse_m"], summary["log_path"]

or, to fly several at once (each lockstep stack keeps about one core busy):

    runs = [api.SitlRun.start(root / f"run{i}", *args) for i, args in enumerate(arg_lists)]
    summaries = [run.finish(timeout_s=240) for run in runs]

`run_command` gives the command line alone, for a caller that starts and watches the
process itself (the tests' `spawn` fixture). The summary is vehicle 1's ``summary.json``
(docs/SITL.md, "The summary"). In process, without the command line: `sitl.stack.Stack`
starts a stack and `sitl.run.run_mission` flies one.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from core.errors import QuadError

RUN_TIMEOUT_S = 1800.0  # wall seconds for one default survey at 250 Hz on a busy machine


class SitlRunError(QuadError):
    """A run ended without a summary (the message holds the end of its output)."""


def run_command(run_dir: Path, *args: str, report: bool = False) -> tuple[list[str], Path]:
    """(command line of ``quad-sitl run ARGS`` writing into ``run_dir``, its summary
    path). Without ``report`` the HTML report (about 3 s of figures) is skipped."""
    run_dir = Path(run_dir)
    summary_path = run_dir / "summary.json"
    argv = [sys.executable, "-m", "sitl.cli", "run", "--out", str(run_dir / "run"),
            "--summary-json", str(summary_path), *([] if report else ["--no-report"]),
            *args]  # fmt: skip
    return argv, summary_path


def read_summary(summary_path: Path, output: str = "") -> dict:
    """The summary a run wrote; SitlRunError (with the end of ``output``) if it wrote none."""
    summary_path = Path(summary_path)
    if not summary_path.exists():
        raise SitlRunError(f"{summary_path}: no summary; output:\n{output.strip()[-4000:]}")
    return json.loads(summary_path.read_text(encoding="utf-8"))


class SitlRun:
    """One started ``quad-sitl run``; `finish` waits for it and returns its summary."""

    def __init__(self, popen: subprocess.Popen, summary_path: Path) -> None:
        self.popen = popen
        self.summary_path = summary_path

    @classmethod
    def start(cls, run_dir: Path, *args: str, report: bool = False) -> SitlRun:
        Path(run_dir).mkdir(parents=True, exist_ok=True)
        argv, summary_path = run_command(run_dir, *args, report=report)
        popen = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                 stdin=subprocess.DEVNULL, text=True)  # fmt: skip
        return cls(popen, summary_path)

    def finish(self, timeout_s: float = RUN_TIMEOUT_S) -> dict:
        """Wait for the run (stopping it after ``timeout_s``) and return its summary."""
        try:
            output, _ = self.popen.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.stop()
            output, _ = self.popen.communicate()
            output += f"\n(stopped after {timeout_s:g} s)"
        return read_summary(self.summary_path, output or "")

    def stop(self, timeout_s: float = 30.0) -> None:
        """SIGTERM (quad-sitl then stops its processes), SIGKILL if it does not end."""
        if self.popen.poll() is None:
            self.popen.terminate()
            try:
                self.popen.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(5)

    def __enter__(self) -> SitlRun:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def fly(run_dir: Path, *args: str, report: bool = False,
        timeout_s: float = RUN_TIMEOUT_S) -> dict:  # fmt: skip
    """Run ``quad-sitl run ARGS`` into ``run_dir`` to its end; its summary."""
    with SitlRun.start(run_dir, *args, report=report) as run:
        return run.finish(timeout_s)
