"""Run one or more cupball node classes in this process.

    python -m cupball_bringup.host module:Class [module:Class ...] --ros-args --params-file F
"""
from __future__ import annotations

import importlib
import sys

from cupball_plant.node_main import host


def load_class(path: str):
    """Import ``module:Class``; raises ValueError naming the path when it cannot."""
    module, _, name = path.partition(":")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError, ValueError) as exc:
        raise ValueError(f"cannot load node class {path!r}: {exc}") from exc


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    split = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    classes = [load_class(p) for p in argv[:split]]
    return host(classes, [sys.argv[0]] + argv[split:])


if __name__ == "__main__":
    sys.exit(main())
