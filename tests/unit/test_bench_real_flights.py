"""bench/real_flights.py without the shared data (a clone): a clear message, no rows."""

import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_the_bench_skips_with_a_message_when_the_shared_data_is_absent(tmp_path):
    # the bench finds ../shared next to the repository: run a copy of it where there is none
    # (bench/ copied: it finds the repository from its own path, which a link would not move)
    clone = tmp_path / "clone"
    shutil.copytree(REPO / "bench", clone / "bench", ignore=shutil.ignore_patterns("out"))
    for part in ("companion", "core", "logs"):
        (clone / part).symlink_to(REPO / part)
    out = tmp_path / "rows.json"
    command = [sys.executable, str(clone / "bench" / "real_flights.py"), "--json", str(out)]
    run = subprocess.run(command, capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert run.returncode == 0, run.stderr
    assert "skipped: the shared data is not at" in run.stderr
    assert str(tmp_path / "shared") in run.stderr and not out.exists()
