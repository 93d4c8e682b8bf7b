"""Write the parameters' metadata file the ground station reads (core/param_meta.json).

    python -m companion.autopilot.param_meta          # rewrite core/param_meta.json
    python -m companion.autopilot.param_meta --check  # exit 1 when it is out of date

Run it after changing `PARAMS` (companion/autopilot/state.py); tests/unit checks it.
"""

from __future__ import annotations

import argparse
import json
import sys

from companion.autopilot.state import PARAMS
from core.param_meta import FILE_VERSION, PATH


def document() -> str:
    params = {
        spec.name: {
            "default": spec.default,
            "min": spec.min,
            "max": spec.max,
            "units": spec.units,
            "integer": spec.integer,
            "allowed": list(spec.allowed),
            "description": spec.description,
        }
        for spec in PARAMS.values()
    }
    return json.dumps({"version": FILE_VERSION, "params": params}, indent=1) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only check; exit 1 if stale")
    args = parser.parse_args(argv)
    text = document()
    current = PATH.read_text(encoding="utf-8") if PATH.exists() else ""
    if args.check:
        if current != text:
            print(f"{PATH} is out of date: python -m companion.autopilot.param_meta")
            return 1
        return 0
    PATH.write_text(text, encoding="utf-8")
    print(f"wrote {len(PARAMS)} parameters to {PATH}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
