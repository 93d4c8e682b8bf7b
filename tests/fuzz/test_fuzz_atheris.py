"""Coverage-guided fuzzing with atheris (libFuzzer) of the mission parsers, the
companion's ground-station server and the simulator's HIL input (tests/fuzz_atheris.py),
a bounded, seeded run: skipped with the reason when atheris is not installed."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("atheris", reason="atheris is not installed (pip install atheris)")

SCRIPT = Path(__file__).resolve().parents[1] / "fuzz_atheris.py"
RUNS = 20000


def test_atheris_finds_no_crash_in_the_input_paths(tmp_path):
    result = subprocess.run(
        [sys.executable, str(SCRIPT), f"-runs={RUNS}", "-max_len=600", "-seed=1",
         f"-artifact_prefix={tmp_path}/"],
        capture_output=True,
        text=True,
        timeout=300,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    assert f"Done {RUNS} runs" in result.stderr
    assert not list(tmp_path.glob("crash-*"))
