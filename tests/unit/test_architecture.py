"""The floors of docs/ARCHITECTURE.md, held against every import in the code.

Imports inside functions count as much as those at the top of a module: the walk below
reads every `import` and `from ... import` statement of every module with `ast`.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
OURS = ("core", "sim", "companion", "gcs", "logs", "sitl")

# package -> the packages of ours it may import (besides itself)
ALLOWED = {
    "core": set(),
    "sim": {"core"},
    "companion": {"core"},
    "gcs": {"core"},
    "logs": {"core"},
    "sitl": {"core", "sim", "companion", "gcs", "logs"},
}
# The one import across applications by design: the log replay and the tuner run the
# companion's own estimators and pipeline over a log (docs/ARCHITECTURE.md).
BY_DESIGN = {("logs/replay.py", "companion"), ("logs/tune.py", "companion"),
             ("logs/replay_real.py", "companion")}  # fmt: skip


def imports_of(path: Path) -> list[tuple[int, str]]:
    """(line, top-level package) of every absolute import of one of our packages."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        else:
            continue
        found += [(node.lineno, n.split(".")[0]) for n in names if n.split(".")[0] in OURS]
    return found


def violations(repo: Path) -> list[str]:
    bad = []
    for package, allowed in ALLOWED.items():
        for path in sorted((repo / package).rglob("*.py")):
            rel = path.relative_to(repo).as_posix()
            for line, target in imports_of(path):
                if target == package or target in allowed or (rel, target) in BY_DESIGN:
                    continue
                bad.append(f"{rel}:{line} imports {target}")
    return bad


def test_no_import_runs_up_a_floor_or_between_applications():
    assert violations(REPO) == []


def test_the_check_sees_an_import_made_inside_a_function(tmp_path):
    (tmp_path / "core").mkdir()
    (tmp_path / "core" / "x.py").write_text("def f():\n    from companion import pipeline\n")
    assert violations(tmp_path) == ["core/x.py:2 imports companion"]


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_every_floor_exists(package):
    assert (REPO / package / "__init__.py").is_file()
