"""The simulator is the independent check on the companion: importing it loads nothing of
the companion or the ground station, not even through `core` (the static rule for every
import is tests/unit/test_architecture.py)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

SIM = Path(__file__).resolve().parents[2] / "sim"
FORBIDDEN = ("companion", "gcs", "logs", "sitl")


def test_importing_every_sim_module_loads_no_companion_module():
    names = [f"sim.{f.stem}" for f in sorted(SIM.glob("*.py")) if f.stem != "__init__"]
    assert "sim.realism" in names and "sim.vehicle" in names
    code = (
        "import importlib, sys\n"
        f"for n in {names!r}: importlib.import_module(n)\n"
        f"print(sorted(m for m in sys.modules if m.split('.')[0] in {FORBIDDEN!r}))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=SIM.parent, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
